# thmb - adaptive-threshold fault monitor for robot joints.
#
#   make demo      set up (if needed), build, run the paper's two scenarios, print a summary, plots in out/
#   make test      set up (if needed), build and run every test suite (cmocka, Eigen, pytest, target, HIL)
#
# Other targets: setup, lib, target, profile, bench, bench-sim, hil, coverage, fuzz, check-long,
# regen (regenerate the model and the frame codec), clean. `make help` lists them.
# Each area keeps its rules in mk/<area>.mk; this file holds the shared flags.

.DEFAULT_GOAL := all
SHELL := /bin/bash
.SUFFIXES:

ROOT := $(abspath .)
# The robot the core, harness, bus and target are built for (robots/<name>/; docs/robots.md). The default robot keeps
# build/ and out/, every other one builds into build/<robot>/ and writes out/<robot>/.
ROBOT ?= puma560
ROBOT_GEN_DIR := robots/$(ROBOT)/gen
ifeq ($(wildcard $(ROBOT_GEN_DIR)/thmb_robot.h),)
$(error ROBOT=$(ROBOT): no $(ROBOT_GEN_DIR)/thmb_robot.h (generate it: make regen-robot ROBOT=$(ROBOT)))
endif
BUILD ?= $(if $(filter puma560,$(ROBOT)),build,build/$(ROBOT))
OUT ?= $(if $(filter puma560,$(ROBOT)),out,out/$(ROBOT))
VENV := .venv
PY := $(ROOT)/$(VENV)/bin/python
SETUP_STAMP := $(VENV)/.thmb-setup

# ---- C flags: identical meaning on host gcc/clang and arm-none-eabi-gcc ----------------------------------
# -ffp-contract=off: no FMA contraction, so host, target and the Eigen oracle round alike (bit-exact checks).
# -fno-math-errno:   sqrtf() becomes one instruction, no errno side path (the core never reads errno).
CSTD := -std=c99
WARN := -Wall -Wextra -Werror -pedantic -Wdouble-promotion -Wconversion -Wsign-conversion -Wfloat-equal \
        -Wshadow -Wundef -Wcast-align -Wstrict-prototypes -Wmissing-prototypes -Wswitch-enum
FPFLAGS := -ffp-contract=off -fno-math-errno
OPT ?= -O2
CC ?= gcc
CXX ?= g++
CFLAGS_CORE := $(CSTD) $(WARN) $(FPFLAGS) $(OPT) -Ifirmware/include -I$(ROBOT_GEN_DIR)

# Sources of the portable core (no I/O). Generated files are committed. firmware/core/thmb_model.c includes the
# robot's generated model (robots/$(ROBOT)/gen/thmb_robot_gen.c, found through -I$(ROBOT_GEN_DIR)).
CORE_SRCS := $(sort $(wildcard firmware/core/*.c))
# The monitor's files by concern: included by firmware/core/thmb_monitor.c (one translation unit), so only
# dependencies here, never compiled on their own.
CORE_PARTS := $(sort $(wildcard firmware/core/monitor/*)) $(wildcard $(ROBOT_GEN_DIR)/thmb_robot*)
# The CAN layer: firmware/can, with the robot's generated frame codec and map (thmb_frames.[ch], thmb_frames_map.[ch],
# make regen-codec) from firmware/can for the default robot and from robots/<name>/can otherwise. Its includes name
# the generated headers with <...>, so the robot's folder, searched first, wins over firmware/can.
CAN_GEN_DIR := $(if $(filter puma560,$(ROBOT)),firmware/can,robots/$(ROBOT)/can)
CAN_GEN_SRCS := $(CAN_GEN_DIR)/thmb_frames.c $(CAN_GEN_DIR)/thmb_frames_map.c
CAN_SRCS := $(sort $(filter-out firmware/can/thmb_frames.c firmware/can/thmb_frames_map.c,$(wildcard firmware/can/*.c)) \
              $(CAN_GEN_SRCS))
CAN_GEN_INC := $(if $(filter puma560,$(ROBOT)),-Ifirmware/can,-I$(CAN_GEN_DIR) -Ifirmware/can)
CAN_GEN_HDRS := $(wildcard firmware/can/*.h $(CAN_GEN_DIR)/*.h)
# Object of a firmware/ or robots/ source under folder $(1): firmware/x/y.c -> $(1)/x/y.o, robots/r/can/y.c ->
# $(1)/robots/r/can/y.o.
fw_objs = $(patsubst robots/%.c,$(1)/robots/%.o,$(patsubst firmware/%.c,$(1)/%.o,$(2)))

TEST_TARGETS :=
LONG_TARGETS :=

.PHONY: all setup help test demo clean check-long
all: lib

$(SETUP_STAMP): requirements.txt host/pyproject.toml tools/setup.sh
	@bash tools/setup.sh

setup:
	@bash tools/setup.sh

include mk/core.mk
include $(filter-out mk/core.mk,$(sort $(wildcard mk/*.mk)))

test: $(SETUP_STAMP)
	@set -o pipefail; fails=0; \
	for t in $(TEST_TARGETS); do \
	  echo "=== make $$t"; t0=$$SECONDS; \
	  if ! $(MAKE) --no-print-directory $$t; then echo "=== FAILED: $$t"; fails=$$((fails+1)); fi; \
	  echo "=== $$t: $$((SECONDS-t0)) s"; \
	done; \
	echo "=== test suites: $$(( $(words $(TEST_TARGETS)) - fails )) passed, $$fails failed"; \
	test $$fails -eq 0

check-long: $(SETUP_STAMP) $(LONG_TARGETS)

help:
	@sed -n '1,12p' Makefile
	@echo "test suites run by 'make test': $(TEST_TARGETS)"

clean:
	rm -rf $(BUILD) $(OUT)
