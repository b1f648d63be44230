# mk/robots.mk - robot descriptions and their generated models: robots/<name>/robot.toml -> robots/<name>/gen/
# (tools/gen_robot.py, thmb_host.robot; docs/robots.md).
#
#   make regen-robot ROBOT=<name>  regenerate robots/<name>/gen from its robot.toml (default ROBOT=puma560)
#   make regen-robots              every shipped robot (robots/*/robot.toml); also part of `make regen`
#   make check-robots              regenerate every shipped robot into a temporary folder and diff: fails on any
#                                  difference; prints each robot's figures (NP, FLOPs, table sizes)
#   make test-robots               check-robots; each generated thmb_robot_gen.c compiled alone with the core's
#                                  flags by gcc and arm-none-eabi-gcc; the proofs against Pinocchio
#                                  (test/py/test_robots.py, test/py/test_robot_toml.py, figures printed)
#   make check-robots-urdf         (check-long) robots/ur5/ur5_robot.urdf equals example-robot-data 6.0.0's file
#                                  (pip downloads the 131 MB wheel into a temporary folder)

ROBOT ?= puma560
ROBOT_NAMES := $(sort $(patsubst robots/%/robot.toml,%,$(wildcard robots/*/robot.toml)))
ROBOT_BUILD := $(BUILD)/robots
ROBOT_HOST_OBJS := $(foreach r,$(ROBOT_NAMES),$(ROBOT_BUILD)/$(r)/thmb_robot_gen.o)
ROBOT_M4_OBJS := $(foreach r,$(ROBOT_NAMES),$(ROBOT_BUILD)/$(r)/thmb_robot_gen.m4.o)
ROBOT_PY_TESTS := test/py/test_robots.py test/py/test_robot_toml.py

.PHONY: regen-robot regen-robots check-robots test-robots robots-compile check-robots-urdf
TEST_TARGETS += test-robots
LONG_TARGETS += check-robots-urdf

regen: regen-robots

regen-robot: $(SETUP_STAMP)
	$(PY) tools/gen_robot.py robots/$(ROBOT)

regen-robots: $(SETUP_STAMP)
	$(PY) tools/gen_robot.py --all

check-robots: $(SETUP_STAMP)
	@$(PY) tools/gen_robot.py --all --check

$(ROBOT_BUILD)/%/thmb_robot_gen.o: robots/%/gen/thmb_robot_gen.c robots/%/gen/thmb_robot_gen.h robots/%/gen/thmb_robot.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_CORE) -Irobots/$*/gen -c $< -o $@

$(ROBOT_BUILD)/%/thmb_robot_gen.m4.o: robots/%/gen/thmb_robot_gen.c robots/%/gen/thmb_robot_gen.h robots/%/gen/thmb_robot.h
	@mkdir -p $(dir $@)
	$(TGT_CC) $(CSTD) $(WARN) $(FPFLAGS) $(OPT) $(MCU) -Irobots/$*/gen -c $< -o $@

robots-compile: $(ROBOT_HOST_OBJS) $(ROBOT_M4_OBJS)
	@for o in $(ROBOT_M4_OBJS); do $(TGT_SIZE) $$o | tail -1 | awk -v o=$$o '{printf "%s: text %d B, data %d B\n", o, $$1, $$2}'; done

# the proofs run here (with their figures), not in test-py
test-robots: $(SETUP_STAMP) check-robots robots-compile
	@$(PY) -m pytest -q -s -p no:cacheprovider $(ROBOT_PY_TESTS) 2>&1 | grep -v '^$$'; test $${PIPESTATUS[0]} -eq 0

check-robots-urdf: $(SETUP_STAMP)
	@tmp=$$(mktemp -d) && trap 'rm -rf $$tmp' EXIT && \
	$(PY) -m pip download -q --no-deps -d $$tmp example-robot-data==6.0.0 && \
	unzip -q -o $$tmp/example_robot_data-6.0.0-0-py3-none-any.whl \
	  'cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur5_robot.urdf' -d $$tmp && \
	cmp $$tmp/cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur5_robot.urdf robots/ur5/ur5_robot.urdf && \
	echo "check-robots-urdf: robots/ur5/ur5_robot.urdf is example-robot-data 6.0.0's file (sha256 $$(sha256sum robots/ur5/ur5_robot.urdf | cut -c1-16)...)"
