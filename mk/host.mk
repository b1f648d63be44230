# mk/host.mk - the host test bed (host/thmb_host): closed-loop simulator, demo, pytest, benchmark.
#
#   make demo        the paper's two scenarios, BOX vs PAPER_L2 vs FIXED: one-screen summary, reports + plots in $(OUT)/
#                    (ROBOT=<name>: the arm's <name>-fault-free and <name>-encoder-fault instead)
#   make test-py     every pytest file under test/py (all areas but test_frames.py, which test-can runs, and the
#                    robot proofs, which test-robots runs), against $(LIBTHMB_SO)
#   make bench-sim   simulated cycles per second in-process (not a timed test)
#   make sim         the C++ closed-loop speed path $(SIM_SO) (Pinocchio headers from the venv; ~80 s to compile;
#                    tools/setup.sh builds it, so every simulating command uses it)
#   make bench-campaign  campaign throughput: runs/s per core on the local pool and on Dask against one core
#   make check-long  adds check-long-testbed: the full-length closed-loop proofs (long runs, all vertices) and
#                    the gap and drift campaigns' long grids
#   make sharpness   minimum detectable faults vs the monitor's uncertainty -> docs/sharpness.md, docs/sharpness.png
#                    (ROBOT=<name>: docs/sharpness-<name>.md and .png)
#
# Python always runs with THMB_LIB=$(abspath $(LIBTHMB_SO)); the simulator library is found next to it.

SIM_SO := $(HOST_BUILD)/libthmbsim.so
# Pinocchio (pin 4.1) ships its headers inside the venv; its CMake config requires these definitions.
PIN_PREFIX = $(shell $(PY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/cmeel.prefix
SIM_DEFS := -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS \
            -DBOOST_FUSION_INVOKE_MAX_ARITY=12 -DNDEBUG
CXXFLAGS_SIM = -std=c++17 -O3 -fPIC -shared -Wall -Wextra $(SIM_DEFS) -isystem $(PIN_PREFIX)/include \
               -isystem /usr/include/eigen3
PYENV = THMB_LIB=$(abspath $(LIBTHMB_SO)) THMB_SIMLIB=$(abspath $(SIM_SO)) THMB_MONITOR=$(abspath $(THMB_MONITOR))
PYTEST_ARGS ?=

.PHONY: sim demo test-py bench-sim bench-campaign check-long-testbed print-sim-so sharpness
TEST_TARGETS += test-py
LONG_TARGETS += check-long-testbed

sim: $(SIM_SO)

print-sim-so:
	@echo $(SIM_SO)

$(SIM_SO): host/thmb_host/_simcore.cpp | $(SETUP_STAMP)
	@mkdir -p $(dir $@)
	@echo "c++ $< -> $@ (Pinocchio C++, about 80 s)"
	$(CXX) $(CXXFLAGS_SIM) $< -o $@

# demo runs on the C++ plant: the set-up builds it (and this rule rebuilds it after a `make clean`); the report
# and the summary name the plant that ran.
# ROBOT=<name>: the same two runs on that arm (its <name>-fault-free and <name>-encoder-fault scenarios).
demo: $(SETUP_STAMP) lib sim
	@$(PYENV) $(PY) -m thmb_host.cli demo --out $(OUT) --robot $(ROBOT)

# test/py/test_frames.py (the C/Python frame byte equality) is run by test-can, with the codec it checks.
# thmb-monitor: test_uncertainty.py checks that the daemon prints the harness's refusal messages
test-py: $(SETUP_STAMP) lib sim $(THMB_MONITOR)
	@$(PYENV) $(PY) -m pytest -q test/py --ignore=test/py/test_frames.py $(addprefix --ignore=,$(ROBOT_PY_TESTS)) $(PYTEST_ARGS)

bench-sim: $(SETUP_STAMP) lib sim
	@$(PYENV) $(PY) -m thmb_host.cli bench

BENCH_CAMPAIGN_ARGS ?=
bench-campaign: $(SETUP_STAMP) lib sim
	@$(PYENV) $(PY) -m thmb_host.cli bench-campaign $(BENCH_CAMPAIGN_ARGS)

check-long-testbed: $(SETUP_STAMP) lib sim
	@$(PYENV) THMB_LONG=1 $(PY) -m pytest -q test/py/test_closed_loop_proofs.py test/py/test_gap_campaign.py \
	    test/py/test_drift_campaign.py $(PYTEST_ARGS)

sharpness: $(SETUP_STAMP) lib sim
	@$(PYENV) $(PY) tools/sharpness.py --out docs $(if $(filter-out puma560,$(ROBOT)),--robot $(ROBOT))
