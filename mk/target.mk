# mk/target.mk - the Cortex-M4F controller target: cross-built core library, the profiling image on QEMU's
# mps2-an386, size/stack/cycle budgets, the host comparison benchmark.
#
#   make target         core (and CAN) static libraries for the M4, the profiling image + link map, image checks
#   make size-report    text/data/bss of the core library and of the image, sizeof(thmb_t), stack of thmb_step
#   make test-target    image checks, emulated-M4 outputs == host outputs, budgets, forced overrun (in make test);
#                       ROBOT=<name>: that robot's image and its [robot.<name>] budgets
#   make test-target-robots  test-target for every shipped robot but the default                     (in make test)
#   make profile        per-step instruction and estimated-cycle counts over the whole canned scenarios
#   make bench          callgrind: closed-form row bounds vs Eigen JacobiSVD vs 512-vertex enumeration
#
# Embedded overrides: CROSS_COMPILE=arm-none-eabi- (prefix of gcc/ar/nm/objdump/size), MCU="-mcpu=... -mthumb
# -mfloat-abi=hard -mfpu=..." (also used to link, so the matching newlib multilib is picked), QEMU_ARM=.
# Budgets: test/target/budgets.toml. Method and figures: docs/benchmarks.md.

CROSS_COMPILE ?= arm-none-eabi-
MCU ?= -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
QEMU_ARM ?= qemu-system-arm
VALGRIND ?= valgrind

TGT_CC := $(CROSS_COMPILE)gcc
TGT_AR := $(CROSS_COMPILE)ar
TGT_NM := $(CROSS_COMPILE)nm
TGT_OBJDUMP := $(CROSS_COMPILE)objdump
TGT_SIZE := $(CROSS_COMPILE)size
TGT_ADDR2LINE := $(CROSS_COMPILE)addr2line

TGT := $(BUILD)/target
M4_PORT := firmware/port/cortex-m4

# The same warnings, FP and language flags as the host build ($(CSTD) $(WARN) $(FPFLAGS) $(OPT) from the
# Makefile), plus section-per-function (for --gc-sections), stack usage (.su) and call-graph (.ci) files.
# -g only adds debug sections (the profiler maps PCs to inlined functions with them); the code is the same.
# -fno-jump-tables: a switch becomes compares and branches, not a tbb/tbh table read from flash (data in the code
# stream, which the instruction-trace profile cannot time, and which a flash with wait states makes slower still).
# -fira-loop-pressure: the register allocator weighs the pressure inside the step's loop over the joints before it
# hoists loop invariants out of it (fewer spills: -49 est. cycles on the PUMA-3's worst step, -97 and -99 on the
# six-joint ones; docs/benchmarks.md). Only the register allocation changes: the results are the same.
TGT_CFLAGS := $(CSTD) $(WARN) $(FPFLAGS) $(OPT) $(MCU) -ffunction-sections -fdata-sections -g -fno-jump-tables \
              -fira-loop-pressure \
              -fstack-usage -fcallgraph-info=su -Ifirmware/include -I$(ROBOT_GEN_DIR)
TGT_LDFLAGS := $(MCU) -nostartfiles -L$(M4_PORT) -Wl,--gc-sections -Wl,--no-warn-rwx-segments

TGT_PY_LIB ?= $(abspath $(LIBTHMB_SO))

TGT_CORE_OBJS := $(patsubst firmware/%.c,$(TGT)/%.o,$(CORE_SRCS))
TGT_CAN_OBJS := $(call fw_objs,$(TGT),$(CAN_SRCS))
TGT_LIB := $(TGT)/libthmb.a
TGT_CAN_LIB := $(if $(CAN_SRCS),$(TGT)/libthmb_can.a)
TGT_PORT_SRCS := $(wildcard $(M4_PORT)/*.c)
TGT_PORT_OBJS := $(patsubst firmware/%.c,$(TGT)/%.o,$(TGT_PORT_SRCS))
TGT_CANNED_C := $(TGT)/gen/thmb_canned.c
TGT_CANNED_O := $(TGT)/gen/thmb_canned.o
TGT_ELF := $(TGT)/thmb_profile.elf
TGT_MAP := $(TGT)/thmb_profile.map
TGT_G474_ELF := $(TGT)/thmb_profile_g474.elf
TGT_G474_ITM_ELF := $(TGT)/thmb_profile_g474_itm.elf
TGT_HOST_REF := $(TGT)/host_ref
TGT_HOST_REF_TRIG := $(TGT)/host_ref_trig
TGT_HOST_REF_GENERAL := $(TGT)/host_ref_general
TGT_TRIG_ELF := $(TGT)/thmb_trig.elf
TGT_WIN_CANNED_C := $(TGT)/gen/thmb_canned_window.c
TGT_WIN_ELF := $(TGT)/thmb_profile_window.elf
# Cycles [start, end) of every canned run kept in the windowed image whose profile the cycle budget is asserted
# on in make test (the monitor starts fresh at `start`, a multiple of the 200-step consistency window so the
# steps cost what they cost in the full run). It holds the paper's encoder failure (first faulty sample: cycle
# 1301; detection, isolation, substitution), which is also the most expensive step of the whole scenarios in
# `make profile`, and the fault-free run's steady state up to cycle 1650 (docs/benchmarks.md compares the two).
PROFILE_WINDOW ?= 1200:1650
TGT_HEADERS := $(wildcard firmware/include/*.h firmware/core/*.h $(M4_PORT)/*.h) $(CAN_GEN_HDRS) $(CORE_PARTS)
# The compiler and flags of the target objects, rewritten only when they change: every object depends on it, so a
# change of TGT_CFLAGS rebuilds them (an existing build tree would otherwise keep objects of the old flags).
TGT_FLAGS_STAMP := $(TGT)/.cflags
$(shell mkdir -p $(TGT) && { echo '$(TGT_CC) $(TGT_CFLAGS)' | cmp -s - $(TGT_FLAGS_STAMP) || \
                            echo '$(TGT_CC) $(TGT_CFLAGS)' > $(TGT_FLAGS_STAMP); })
TGT_LIBS := -Wl,--start-group $(TGT_LIB) -lm -lc -lgcc -Wl,--end-group
QEMU_M4 := $(QEMU_ARM) -M mps2-an386 -nographic -monitor none -serial none \
           -semihosting-config enable=on,target=native
# Deterministic virtual time: 2^7 ns per instruction, so SysTick (25 MHz) counts 3.2 ticks per instruction.
QEMU_ICOUNT_SHIFT := 7
QEMU_ICOUNT := -icount shift=$(QEMU_ICOUNT_SHIFT),align=off,sleep=off
TGT_PY_ENV := THMB_LIB=$(TGT_PY_LIB) CROSS_COMPILE=$(CROSS_COMPILE)
TGT_CHECK := $(TGT_PY_ENV) $(PY) test/target/check_image.py --build $(TGT) --robot $(ROBOT) --cc "$(TGT_CC) $(TGT_CFLAGS)"

.PHONY: target size-report test-target profile bench
TEST_TARGETS += test-target

target: $(TGT_LIB) $(TGT_CAN_LIB) $(TGT_ELF) $(TGT_G474_ELF) $(TGT_G474_ITM_ELF)
	@$(TGT_CHECK) image

$(TGT)/%.o: firmware/%.c $(TGT_HEADERS) $(TGT_FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(TGT_CC) $(TGT_CFLAGS) -I$(M4_PORT) $(CAN_GEN_INC) -c $< -o $@

$(TGT)/robots/%.o: robots/%.c $(TGT_HEADERS) $(TGT_FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(TGT_CC) $(TGT_CFLAGS) -I$(M4_PORT) $(CAN_GEN_INC) -c $< -o $@

$(TGT_LIB): $(TGT_CORE_OBJS)
	@rm -f $@
	rm -f $@; $(TGT_AR) rcs $@ $^

$(TGT)/libthmb_can.a: $(TGT_CAN_OBJS)
	@rm -f $@
	rm -f $@; $(TGT_AR) rcs $@ $^

# Canned inputs: the harness's scenarios, recorded (host build of the core, through the Python binding).
# CANNED_RUNS="SCENARIO[:MODE] ..." replaces the default runs (e.g. a drift scenario to profile undecided steps, in
# its own BUILD directory); empty: tools/export_canned.py's defaults.
CANNED_RUNS ?=
ifeq ($(ROBOT),puma560)
$(TGT_CANNED_C): tools/export_canned.py $(wildcard host/scenarios/*.toml host/thmb_host/*.py) $(LIBTHMB_SO) $(SIM_SO) \
                 | $(SETUP_STAMP)
	$(TGT_PY_ENV) $(PY) tools/export_canned.py --out $@ $(foreach r,$(CANNED_RUNS),--run $(r))
else
# Any other robot: the closed loop of test/common/thmb_robot_loop.h (a sine on every joint on the rigid arm of the
# robot's own model; fault-free, and joint 1's encoder stuck from cycle 1300), run by the host core built for the
# robot (test/target/canned_robot.c), cycles ROBOT_CANNED_WINDOW of each (the monitor starts fresh there).
ROBOT_CANNED_WINDOW ?= 1100:1500
TGT_CANNED_GEN := $(TGT)/canned_robot
$(TGT_CANNED_GEN): test/target/canned_robot.c test/common/thmb_robot_loop.h test/common/thmb_rigid_plant.h $(LIBTHMB) \
                   $(TGT_HEADERS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_MONITOR_TEST) test/target/canned_robot.c $(LIBTHMB) -lm -o $@
$(TGT_CANNED_C): $(TGT_CANNED_GEN)
	@mkdir -p $(dir $@)
	$(TGT_CANNED_GEN) $@ $(ROBOT_CANNED_WINDOW)
endif

$(TGT_CANNED_O): $(TGT_CANNED_C) $(TGT_HEADERS) $(TGT_FLAGS_STAMP)
	$(TGT_CC) $(TGT_CFLAGS) -I$(M4_PORT) -c $< -o $@

$(TGT_ELF): $(TGT_PORT_OBJS) $(TGT_CANNED_O) $(TGT_LIB) $(M4_PORT)/mps2_an386.ld $(M4_PORT)/thmb_m4_sections.ld
	$(TGT_CC) $(TGT_LDFLAGS) -T mps2_an386.ld -Wl,-Map=$(TGT_MAP) -Wl,--cref \
	    $(TGT_PORT_OBJS) $(TGT_CANNED_O) $(TGT_LIBS) -o $@

$(TGT_G474_ELF): $(TGT_PORT_OBJS) $(TGT_CANNED_O) $(TGT_LIB) $(M4_PORT)/stm32g474.ld $(M4_PORT)/thmb_m4_sections.ld
	$(TGT_CC) $(TGT_LDFLAGS) -T stm32g474.ld -Wl,-Map=$(TGT)/thmb_profile_g474.map \
	    $(TGT_PORT_OBJS) $(TGT_CANNED_O) $(TGT_LIBS) -o $@

# The trig-log variant: the same objects, every sinf/cosf of the core logged (test/target/trig_log_m4.c).
$(TGT)/test/%.o: test/target/%.c $(TGT_HEADERS) $(TGT_FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(TGT_CC) $(TGT_CFLAGS) -I$(M4_PORT) -c $< -o $@

$(TGT_TRIG_ELF): $(TGT_PORT_OBJS) $(TGT_CANNED_O) $(TGT_LIB) $(TGT)/test/trig_log_m4.o $(M4_PORT)/mps2_an386.ld
	$(TGT_CC) $(TGT_LDFLAGS) -T mps2_an386.ld -Wl,--wrap=sinf -Wl,--wrap=cosf \
	    $(TGT_PORT_OBJS) $(TGT_CANNED_O) $(TGT)/test/trig_log_m4.o $(TGT_LIBS) -o $@

# The short profiling image for the cycle budget in make test: the canned runs cut to PROFILE_WINDOW.
ifeq ($(ROBOT),puma560)
$(TGT_WIN_CANNED_C): tools/export_canned.py $(wildcard host/scenarios/*.toml host/thmb_host/*.py) $(LIBTHMB_SO) $(SIM_SO) \
                     | $(SETUP_STAMP)
	$(TGT_PY_ENV) $(PY) tools/export_canned.py --out $@ --window $(PROFILE_WINDOW)
else
$(TGT_WIN_CANNED_C): $(TGT_CANNED_C)
	cp $< $@
endif

$(TGT_WIN_ELF): $(TGT_PORT_OBJS) $(TGT_WIN_CANNED_C) $(TGT_LIB) $(M4_PORT)/mps2_an386.ld
	$(TGT_CC) $(TGT_CFLAGS) -I$(M4_PORT) -c $(TGT_WIN_CANNED_C) -o $(TGT)/gen/thmb_canned_window.o
	$(TGT_CC) $(TGT_LDFLAGS) -T mps2_an386.ld $(TGT_PORT_OBJS) $(TGT)/gen/thmb_canned_window.o $(TGT_LIBS) -o $@

# Board variant with SWO/ITM output instead of semihosting (runs without a semihosting debugger).
$(TGT)/port/m4_main_itm.o: $(M4_PORT)/m4_main.c $(TGT_HEADERS) $(TGT_FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(TGT_CC) $(TGT_CFLAGS) -DTHMB_M4_OUT_ITM -I$(M4_PORT) -c $< -o $@

$(TGT_G474_ITM_ELF): $(filter-out %/m4_main.o,$(TGT_PORT_OBJS)) $(TGT)/port/m4_main_itm.o $(TGT_CANNED_O) $(TGT_LIB) \
                     $(M4_PORT)/stm32g474.ld
	$(TGT_CC) $(TGT_LDFLAGS) -T stm32g474.ld $(filter-out %/m4_main.o,$(TGT_PORT_OBJS)) $(TGT)/port/m4_main_itm.o \
	    $(TGT_CANNED_O) $(TGT_LIBS) -o $@

# Host reference: the same application and inputs on the host core (same flags as every host build).
$(TGT_HOST_REF): test/target/host_ref.c $(M4_PORT)/profile_app.c $(TGT_CANNED_C) $(LIBTHMB) \
                 $(TGT_HEADERS)
	$(CC) $(CFLAGS_CORE) -I$(M4_PORT) test/target/host_ref.c $(M4_PORT)/profile_app.c $(TGT_CANNED_C) \
	    $(LIBTHMB) -lm -o $@

# The same with every joint through the general copy of its front half (-DTHMB_NO_COMMON_COPY, the core compiled in):
# its outputs must equal host_ref's bit for bit.
$(TGT_HOST_REF_GENERAL): test/target/host_ref.c $(M4_PORT)/profile_app.c $(TGT_CANNED_C) $(CORE_SRCS) $(TGT_HEADERS)
	$(CC) $(CFLAGS_CORE) -DTHMB_NO_COMMON_COPY -I$(M4_PORT) test/target/host_ref.c $(M4_PORT)/profile_app.c \
	    $(TGT_CANNED_C) $(CORE_SRCS) -lm -o $@

$(TGT_HOST_REF_TRIG): test/target/host_ref.c test/target/trig_replay_host.c $(M4_PORT)/profile_app.c $(TGT_CANNED_C) \
                      $(LIBTHMB) $(TGT_HEADERS)
	$(CC) $(CFLAGS_CORE) -I$(M4_PORT) test/target/host_ref.c test/target/trig_replay_host.c \
	    $(M4_PORT)/profile_app.c $(TGT_CANNED_C) $(LIBTHMB) -lm \
	    -Wl,--wrap=sinf -Wl,--wrap=cosf -Wl,--wrap=sincosf -o $@

size-report: target
	@$(TGT_CHECK) size

# The emulated run (no trace: fast) and the host reference run, then every check.
$(TGT)/m4_run.txt: $(TGT_ELF)
	@set -o pipefail; timeout 120 $(QEMU_M4) $(QEMU_ICOUNT) -kernel $< > $@.tmp; rc=$$?; \
	  mv $@.tmp $@; if [ $$rc -ne 0 ]; then echo "qemu: image exited with status $$rc (see $@)"; fi

$(TGT)/host_run.txt: $(TGT_HOST_REF)
	./$< "compare overrun" > $@.tmp || { echo "host_ref failed"; mv $@.tmp $@; exit 1; }; mv $@.tmp $@

$(TGT)/host_general_run.txt: $(TGT_HOST_REF_GENERAL)
	./$< compare > $@.tmp || { echo "host_ref_general failed"; mv $@.tmp $@; exit 1; }; mv $@.tmp $@

$(TGT)/m4_trig_run.txt: $(TGT_TRIG_ELF)
	@timeout 120 $(QEMU_M4) -append compare -kernel $< > $@.tmp; rc=$$?; mv $@.tmp $@; \
	  if [ $$rc -ne 0 ]; then echo "qemu: trig-log image exited with status $$rc"; fi

$(TGT)/host_trig_run.txt: $(TGT_HOST_REF_TRIG) $(TGT)/m4_trig_run.txt
	THMB_TRIG_TABLE=$(TGT)/m4_trig_run.txt ./$< compare > $@.tmp 2> $(TGT)/host_trig_stats.txt \
	  || { echo "host_ref_trig failed"; }; mv $@.tmp $@

# The cycle budget is asserted on the profile of the windowed image (every run cut to PROFILE_WINDOW).
$(TGT)/m4_window_run.txt: $(TGT_WIN_ELF)
	@timeout 120 $(QEMU_M4) $(QEMU_ICOUNT) -append compare -kernel $< > $@.tmp; rc=$$?; mv $@.tmp $@; \
	  if [ $$rc -ne 0 ]; then echo "qemu: windowed image exited with status $$rc"; fi

$(TGT)/profile-window.json: $(TGT_WIN_ELF) $(TGT)/m4_window_run.txt tools/m4_profile.py tools/m4_timing.py
	$(TGT_PY_ENV) $(PY) tools/m4_profile.py --elf $(TGT_WIN_ELF) --qemu "$(QEMU_M4)" --json $@ --quiet --no-init \
	    --icount-run $(TGT)/m4_window_run.txt --icount-shift $(QEMU_ICOUNT_SHIFT) --report $(TGT)/profile-window.txt

TGT_TEST_INPUTS := $(TGT)/m4_run.txt $(TGT)/host_run.txt $(TGT)/m4_trig_run.txt $(TGT)/host_trig_run.txt \
                   $(TGT)/host_general_run.txt $(TGT)/profile-window.json
# Every other shipped robot's image, canned runs and budgets ([robot.<name>] of test/target/budgets.toml).
.PHONY: test-target-robots
TEST_TARGETS += test-target-robots
test-target-robots:
	@set -e; for r in $(filter-out puma560,$(sort $(patsubst robots/%/robot.toml,%,$(wildcard robots/*/robot.toml)))); do \
	  echo "--- target of robot $$r"; $(MAKE) --no-print-directory -s ROBOT=$$r test-target; done

test-target: target $(TGT_TEST_INPUTS)
	@$(TGT_CHECK) test --m4-run $(TGT)/m4_run.txt --host-run $(TGT)/host_run.txt \
	    --m4-trig-run $(TGT)/m4_trig_run.txt --host-trig-run $(TGT)/host_trig_run.txt \
	    --host-trig-stats $(TGT)/host_trig_stats.txt --host-general-run $(TGT)/host_general_run.txt \
	    --profile $(TGT)/profile-window.json

profile: target $(TGT)/m4_run.txt
	$(TGT_PY_ENV) $(PY) tools/m4_profile.py --elf $(TGT_ELF) --qemu "$(QEMU_M4)" --json $(TGT)/profile.json \
	    --icount-run $(TGT)/m4_run.txt --icount-shift $(QEMU_ICOUNT_SHIFT) --report $(TGT)/profile.txt

# ---- host benchmark (callgrind) -----------------------------------------------------------------------
BENCH_BIN := $(TGT)/bench_bounds
$(BENCH_BIN): test/bench/bench_bounds.cpp $(LIBTHMB) $(TGT_HEADERS)
	@mkdir -p $(dir $@)
	$(CXX) -std=c++17 -O2 -g -ffp-contract=off -fno-math-errno -Wall -Wextra -Werror -isystem /usr/include/eigen3 \
	    -Ifirmware/include -I$(ROBOT_GEN_DIR) $< $(LIBTHMB) -lm -o $@

bench: $(BENCH_BIN) | $(SETUP_STAMP)
	$(TGT_PY_ENV) $(PY) test/bench/run_bench.py --bin $(BENCH_BIN) --valgrind $(VALGRIND) --out $(TGT)/bench
