# mk/can.mk - the CAN layer: frame codec from the DBC, E2E, receive/transmit, the SocketCAN monitor daemon,
# the host-side frame tests and the virtual-CAN hardware-in-the-loop suite.
#
#   make thmb-monitor   $(BUILD)/host/thmb-monitor, and the ASan+UBSan build $(BUILD)/host-san/thmb-monitor
#   make check-codec    every robot's DBC is what tools/gen_dbc.py writes from its joint count (puma560:
#                       firmware/can/thmb.dbc, others robots/<name>/can/thmb.dbc), regenerating each thmb_frames.[ch]
#                       from its DBC gives the committed files (ignoring cantools' date line), docs/frames.md's frame
#                       tables and per-robot bus loads match, and the CAN layer links on Cortex-M4F without any
#                       soft-double helper (__aeabi_d*, __aeabi_f2d)
#   make regen-codec    regenerate the DBCs, the codecs and the frame tables of docs/frames.md (also part of
#                       `make regen`)
#   make test-can       cmocka (E2E golden vectors, classification, rx assembly, tx range checks, config
#                       reader, the daemon's socket-free loop), check-codec, pytest test/py/test_frames.py (C/Python byte equality, the
#                       protocol over a python-can virtual bus)                                  (make test)
#   make test-can-robots  the CAN layer of every shipped robot (test/unit/test_can_robot.c, ROBOT=<name>
#                       test-can-robot for one)                                                  (make test)
#   make hil            pytest test/hil against thmb-monitor on vcan0 (and the HIL_ROBOTS' own, default ur5,
#                       test/hil/test_robots.py): natively when this kernel has vcan,
#                       else inside a throw-away virtme-ng guest (tools/vng_run.sh); results in
#                       $(OUT)/hil (junit.xml, pytest.log, candump logs, reports)               (make test)
#   make hil-soak       >= HIL_SOAK_CYCLES (100000) cycles over vcan with injected bad traffic (check-long)
#
# HIL_ARGS=... passes extra pytest arguments (e.g. HIL_ARGS="-k paper"); HIL_GUEST=1 forces the guest.

CAN_INC := -Ifirmware/include -I$(ROBOT_GEN_DIR) $(CAN_GEN_INC) -Ifirmware/port/linux
CAN_HDRS := $(wildcard firmware/include/*.h firmware/core/*.h firmware/port/linux/*.h) $(CAN_GEN_HDRS) $(CORE_PARTS)
CAN_MON_SRCS := $(sort $(wildcard firmware/port/linux/*.c))
THMB_MONITOR := $(HOST_BUILD)/thmb-monitor
THMB_MONITOR_SAN := $(BUILD)/host-san/thmb-monitor
CAN_SAN_FLAGS := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g -O1
# Test code may use double (references); the firmware it links keeps the core's flags.
CAN_TEST_CFLAGS := $(CSTD) -Wall -Wextra -Werror -pedantic -Wshadow -Wundef $(FPFLAGS) $(OPT) $(CAN_INC)
CAN_TEST_BIN := $(BUILD)/test/test_can
CAN_CFG_TEST_BIN := $(BUILD)/test/test_config_file
CAN_DAEMON_TEST_BIN := $(BUILD)/test/test_daemon
CAN_M4_ELF := $(BUILD)/can-m4/can_m4_link.elf
CAN_M4_FLAGS := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -ffunction-sections -fdata-sections
ARM_CC ?= arm-none-eabi-gcc
ARM_NM ?= arm-none-eabi-nm
HIL_OUT := $(abspath $(OUT))/hil
HIL_SOAK_CYCLES ?= 100000
HIL_ARGS ?=
CAN_PY_ENV := THMB_LIB=$(abspath $(LIBTHMB_SO)) THMB_SIMLIB=$(abspath $(HOST_BUILD)/libthmbsim.so) \
              THMB_MONITOR=$(abspath $(THMB_MONITOR)) \
              THMB_MONITOR_SAN=$(abspath $(THMB_MONITOR_SAN))

.PHONY: thmb-monitor check-codec regen-codec test-can hil hil-soak
TEST_TARGETS += test-can hil
LONG_TARGETS += hil-soak

regen: regen-codec

regen-codec: $(SETUP_STAMP)
	@$(PY) tools/gen_dbc.py
	@bash tools/gen_codec.sh
	@$(PY) tools/gen_fmap.py
	@$(PY) tools/gen_frames_doc.py

# ---- the daemon -------------------------------------------------------------------------------------------
$(THMB_MONITOR): $(CAN_MON_SRCS) $(CORE_SRCS) $(CAN_SRCS) $(CAN_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_CORE) $(CAN_INC) $(CAN_MON_SRCS) $(CORE_SRCS) $(CAN_SRCS) -lm -o $@

# -Werror dropped only here: GCC -O1 + ASan adds bogus -Wstringop warnings (the normal build is the gate).
$(THMB_MONITOR_SAN): $(CAN_MON_SRCS) $(CORE_SRCS) $(CAN_SRCS) $(CAN_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CSTD) $(filter-out -Werror,$(WARN)) $(FPFLAGS) $(CAN_SAN_FLAGS) $(CAN_INC) $(CAN_MON_SRCS) \
	  $(CORE_SRCS) $(CAN_SRCS) -lm -o $@

thmb-monitor: $(THMB_MONITOR) $(THMB_MONITOR_SAN)

# ---- codec check ------------------------------------------------------------------------------------------
$(CAN_M4_ELF): test/unit/can_m4_link.c $(CAN_SRCS) $(CAN_HDRS)
	@mkdir -p $(dir $@)
	$(ARM_CC) $(CSTD) $(WARN) $(FPFLAGS) -Os $(CAN_M4_FLAGS) $(CAN_INC) -nostartfiles --specs=nano.specs \
	  --specs=nosys.specs -Wl,--gc-sections -Wl,-e,can_m4_entry -Wl,-Map,$(@:.elf=.map) \
	  $(CAN_SRCS) test/unit/can_m4_link.c -o $@

check-codec: $(SETUP_STAMP) $(CAN_M4_ELF)
	@$(PY) tools/gen_dbc.py --check
	@bash tools/gen_codec.sh --check
	@$(PY) tools/gen_fmap.py --check
	@$(PY) tools/gen_frames_doc.py --check
	@if $(ARM_NM) $(CAN_M4_ELF) | grep -E ' __aeabi_(d[a-z0-9]+|f2d|[iu]2d|l2d|ul2d)$$'; then \
	  echo "check-codec: FAILED: soft-double helpers linked into the Cortex-M4F CAN layer (above)"; exit 1; \
	else echo "check-codec: Cortex-M4F link of firmware/can: no soft-double helper ($$(arm-none-eabi-size $(CAN_M4_ELF) | awk 'NR==2{print $$1}') B text)"; fi

# ---- unit + host tests ------------------------------------------------------------------------------------
$(CAN_TEST_BIN): test/unit/test_can.c $(CAN_SRCS) $(CAN_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CAN_TEST_CFLAGS) test/unit/test_can.c $(CAN_SRCS) -lcmocka -lm -o $@

# The reader's refusal messages name parameters and status codes: the model and status sources of the core.
CAN_CFG_CORE := firmware/core/thmb_model.c firmware/core/thmb_status.c
$(CAN_CFG_TEST_BIN): test/unit/test_config_file.c firmware/port/linux/thmb_config_file.c $(CAN_CFG_CORE) $(CAN_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CAN_TEST_CFLAGS) test/unit/test_config_file.c $(CAN_CFG_CORE) -lcmocka -lm -o $@

$(CAN_DAEMON_TEST_BIN): test/unit/test_daemon.c firmware/port/linux/thmb_daemon.c $(CORE_SRCS) $(CAN_SRCS) $(CAN_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CAN_TEST_CFLAGS) test/unit/test_daemon.c firmware/port/linux/thmb_daemon.c $(CORE_SRCS) $(CAN_SRCS) \
	  -lcmocka -lm -o $@

# The CAN layer of each shipped robot (test/unit/test_can_robot.c): make ROBOT=<name> test-can-robot runs one robot's,
# test-can-robots every robot's (in make test).
CAN_ROBOT_TEST_BIN := $(BUILD)/test/test_can_robot
$(CAN_ROBOT_TEST_BIN): test/unit/test_can_robot.c test/common/thmb_robot_loop.h test/common/thmb_rigid_plant.h \
                       firmware/port/linux/thmb_daemon.c $(CORE_SRCS) $(CAN_SRCS) $(CAN_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CAN_TEST_CFLAGS) -D_DEFAULT_SOURCE test/unit/test_can_robot.c firmware/port/linux/thmb_daemon.c \
	  $(CORE_SRCS) $(CAN_SRCS) -lcmocka -lm -o $@

.PHONY: test-can-robot test-can-robots
TEST_TARGETS += test-can-robots
test-can-robot: $(CAN_ROBOT_TEST_BIN)
	@echo "--- CAN layer of robot $(ROBOT)"
	@$(CAN_ROBOT_TEST_BIN) 2>&1

test-can-robots:
	@set -e; for r in $(sort $(patsubst robots/%/robot.toml,%,$(wildcard robots/*/robot.toml))); do \
	  $(MAKE) --no-print-directory ROBOT=$$r test-can-robot; done

test-can: $(SETUP_STAMP) $(CAN_TEST_BIN) $(CAN_CFG_TEST_BIN) $(CAN_DAEMON_TEST_BIN) $(LIBTHMB_SO) $(THMB_MONITOR)
	@set -o pipefail; fails=0; \
	$(CAN_TEST_BIN) 2>&1 || fails=$$((fails+1)); \
	$(CAN_CFG_TEST_BIN) 2>&1 || fails=$$((fails+1)); \
	$(CAN_DAEMON_TEST_BIN) 2>&1 || fails=$$((fails+1)); \
	$(MAKE) --no-print-directory check-codec || fails=$$((fails+1)); \
	$(CAN_PY_ENV) $(PY) -m pytest -q -p no:cacheprovider test/py/test_frames.py 2>&1 || fails=$$((fails+1)); \
	test $$fails -eq 0

# ---- hardware in the loop ---------------------------------------------------------------------------------
# HIL_ROBOTS: the other arms the suite runs over the bus (test/hil/test_robots.py), each with its own thmb-monitor and
# library (build/<robot>/host/).
HIL_ROBOTS ?= ur5
.PHONY: hil-robots
hil-robots:
	@set -e; for r in $(HIL_ROBOTS); do $(MAKE) --no-print-directory -s ROBOT=$$r thmb-monitor lib; done

hil: $(SETUP_STAMP) $(LIBTHMB_SO) $(THMB_MONITOR) $(THMB_MONITOR_SAN) $(HOST_BUILD)/libthmbsim.so hil-robots
	@$(CAN_PY_ENV) HIL_OUT=$(HIL_OUT) PY=$(PY) bash tools/hil.sh $(HIL_ARGS)

hil-soak: $(SETUP_STAMP) $(LIBTHMB_SO) $(THMB_MONITOR) $(THMB_MONITOR_SAN) $(HOST_BUILD)/libthmbsim.so
	@$(CAN_PY_ENV) HIL_OUT=$(abspath $(OUT))/hil-soak PY=$(PY) THMB_HIL_SOAK_CYCLES=$(HIL_SOAK_CYCLES) \
	  bash tools/hil.sh -m soak $(HIL_ARGS)
