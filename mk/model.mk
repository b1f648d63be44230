# mk/model.mk - the PUMA 560 model: generator, cmocka unit test, Eigen oracle (the pytest oracles run in test-py).
#
#   make regen-model   regenerate test/eigen/puma_links_gen.h (the Eigen oracle's links) from the table; the core's model
#                      is robots/<name>/gen (make regen-robot)
#   make test-model    cmocka: test vectors, SPD grid, Y p + tau0 == M qdd + N, limits, error codes, LDL^T;
#                      then the sin/cos kernel's error on a sampled sweep of [-pi, pi] (test/unit/test_sincos.c)
#   make sincos-sweep  the kernel's error over every float in [-pi, pi] (about 2 minutes; in check-long)
#   make test-eigen    independent double-precision RNE (Eigen) vs the C float model, 10^4 random states
#
# The model tests build from the model's own sources (not the whole core), so they do not wait for other modules.

MODEL_SRCS := firmware/core/thmb_model.c firmware/core/thmb_status.c
MODEL_OBJS := $(patsubst firmware/%.c,$(HOST_BUILD)/%.o,$(MODEL_SRCS))
MODEL_TEST_BIN := $(BUILD)/test/test_model
EIGEN_TEST_BIN := $(BUILD)/test/rne_check
SINCOS_TEST_BIN := $(BUILD)/test/test_sincos
# Test code uses double for its references: the core's -Wdouble-promotion/-Wconversion do not apply to it.
CFLAGS_TEST := $(CSTD) -Wall -Wextra -Werror -pedantic -Wshadow -Wundef $(FPFLAGS) $(OPT) -Ifirmware/include -I$(ROBOT_GEN_DIR)
CXXFLAGS_EIGEN := -std=c++17 -O2 -ffp-contract=off -Wall -Wextra -Werror -I/usr/include/eigen3 -Ifirmware/include -I$(ROBOT_GEN_DIR)

.PHONY: regen regen-model test-model test-eigen sincos-sweep
TEST_TARGETS += test-model test-eigen
LONG_TARGETS += sincos-sweep

# `make regen` regenerates every generated source; this fragment contributes the model.
regen: regen-model

regen-model: $(SETUP_STAMP)
	$(PY) tools/gen_model.py

$(MODEL_TEST_BIN): test/unit/test_model.c $(MODEL_OBJS) $(wildcard firmware/include/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_TEST) test/unit/test_model.c $(MODEL_OBJS) -lcmocka -lm -o $@

$(SINCOS_TEST_BIN): test/unit/test_sincos.c $(MODEL_OBJS) $(wildcard firmware/include/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_TEST) -pthread test/unit/test_sincos.c $(MODEL_OBJS) -lcmocka -lm -o $@

test-model: $(MODEL_TEST_BIN) $(SINCOS_TEST_BIN)
	@$(MODEL_TEST_BIN) 2>&1
	@$(SINCOS_TEST_BIN) 2>&1

sincos-sweep: $(SINCOS_TEST_BIN)
	@$(SINCOS_TEST_BIN) --all -j 2 2>&1

$(EIGEN_TEST_BIN): test/eigen/rne_check.cpp test/eigen/puma_links_gen.h $(MODEL_OBJS) $(wildcard firmware/include/*.h)
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS_EIGEN) test/eigen/rne_check.cpp $(MODEL_OBJS) -lm -o $@

test-eigen: $(EIGEN_TEST_BIN)
	@$(EIGEN_TEST_BIN) 2>&1
