# mk/monitor.mk - the monitor (firmware/core/thmb_monitor.c): cmocka unit tests and the Eigen cross-check.
#
#   make test-monitor   cmocka: config errors, envelope constants vs the exact l1 kernel sum, BOX = 512-vertex
#                       enumeration, model-constant bounds, synthetic closed loop (detection, isolation,
#                       substitution, persistence, latching, cycle handling, bad input), 100k-input fuzz loop
#   make test-bounds    Eigen: JacobiSVD of each row of X = C row norm; BOX = vertex enumeration in double
#
# The unit test includes thmb_monitor.c itself (intrusive tests of its private helpers), so it links the other
# core objects only.

MONITOR_TEST_BIN := $(BUILD)/test/test_monitor
BOUND_CHECK_BIN := $(BUILD)/test/bound_check
MONITOR_OTHER_OBJS := $(filter-out $(HOST_BUILD)/core/thmb_monitor.o,$(CORE_OBJS))
MONITOR_HDRS := $(wildcard firmware/include/*.h firmware/core/*.h test/common/*.h) $(CORE_PARTS)
# Test code uses double for its references: the core's -Wdouble-promotion/-Wconversion do not apply to it.
CFLAGS_MONITOR_TEST := $(CSTD) -D_DEFAULT_SOURCE -Wall -Wextra -Werror -pedantic -Wshadow -Wundef $(FPFLAGS) $(OPT) \
                       -Ifirmware/include -I$(ROBOT_GEN_DIR)
CXXFLAGS_BOUNDS := -std=c++17 -O2 -ffp-contract=off -Wall -Wextra -Werror -isystem /usr/include/eigen3 -Ifirmware/include -I$(ROBOT_GEN_DIR)

.PHONY: test-monitor test-bounds
TEST_TARGETS += test-monitor test-bounds

$(MONITOR_TEST_BIN): test/unit/test_monitor.c firmware/core/thmb_monitor.c $(MONITOR_OTHER_OBJS) $(MONITOR_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_MONITOR_TEST) test/unit/test_monitor.c $(MONITOR_OTHER_OBJS) -lcmocka -lm -o $@

test-monitor: $(MONITOR_TEST_BIN)
	@$(MONITOR_TEST_BIN) 2>&1

$(BOUND_CHECK_BIN): test/eigen/bound_check.cpp $(LIBTHMB) $(MONITOR_HDRS)
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS_BOUNDS) test/eigen/bound_check.cpp $(LIBTHMB) -lm -o $@

test-bounds: $(BOUND_CHECK_BIN)
	@$(BOUND_CHECK_BIN) 2>&1

# ---- the core for every shipped robot (test/unit/test_robot.c) ---------------------------------------------------
#   make test-robot-core   for each robot of robots/*/robot.toml: the core built for it (build/<robot>/), cmocka:
#                          defaults accepted by thmb_init(), LDL^T inverse == solve bit for bit, a fault-free
#                          rigid-arm closed loop on the robot's own model (no flag, no fallback, finite outputs), a
#                          stuck joint-1 encoder flagged and isolated, two encoders drifting at once (two joints
#                          undecided: no false flag, no wrong isolation; joints 2 and 3 of a six-joint arm: at most
#                          10 % model fallbacks), thmb_forcing_bound()'s argument checks, the boxes' per-angle motion
#                          rows against the model at random state pairs (robots with them)
#   make test-robot-one    the same for ROBOT only
ROBOT_TEST_BIN := $(BUILD)/test/test_robot

.PHONY: test-robot-core test-robot-one
TEST_TARGETS += test-robot-core

# test_robot.c includes thmb_monitor.c (its private helpers, as test_monitor.c): linked with the other core objects
$(ROBOT_TEST_BIN): test/unit/test_robot.c firmware/core/thmb_monitor.c test/common/thmb_rigid_plant.h \
                   test/common/thmb_robot_loop.h $(MONITOR_OTHER_OBJS) $(MONITOR_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_MONITOR_TEST) test/unit/test_robot.c $(MONITOR_OTHER_OBJS) -lcmocka -lm -o $@

test-robot-one: $(ROBOT_TEST_BIN)
	@echo "--- robot $(ROBOT)"
	@$(ROBOT_TEST_BIN) 2>&1

test-robot-core:
	@set -e; for r in $(sort $(patsubst robots/%/robot.toml,%,$(wildcard robots/*/robot.toml))); do \
	  $(MAKE) --no-print-directory ROBOT=$$r test-robot-one; done
