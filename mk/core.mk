# mk/core.mk - the portable C core as a host static library and a shared library for the Python binding.

HOST_BUILD := $(BUILD)/host
CORE_OBJS := $(patsubst firmware/%.c,$(HOST_BUILD)/%.o,$(CORE_SRCS))
CORE_PIC_OBJS := $(call fw_objs,$(HOST_BUILD)/pic,$(CORE_SRCS) $(CAN_SRCS))
LIBTHMB := $(HOST_BUILD)/libthmb.a
LIBTHMB_SO := $(HOST_BUILD)/libthmb.so

.PHONY: lib
lib: $(LIBTHMB) $(LIBTHMB_SO)

$(HOST_BUILD)/%.o: firmware/%.c $(wildcard firmware/include/*.h firmware/core/*.h firmware/can/*.h) $(CORE_PARTS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_CORE) -c $< -o $@

$(HOST_BUILD)/pic/%.o: firmware/%.c $(wildcard firmware/include/*.h firmware/core/*.h) $(CAN_GEN_HDRS) $(CORE_PARTS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_CORE) -fPIC $(CAN_GEN_INC) -c $< -o $@

$(HOST_BUILD)/pic/robots/%.o: robots/%.c $(wildcard firmware/include/*.h) $(CAN_GEN_HDRS) $(CORE_PARTS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_CORE) -fPIC $(CAN_GEN_INC) -c $< -o $@

$(LIBTHMB): $(CORE_OBJS)
	@mkdir -p $(dir $@)
	rm -f $@; $(AR) rcs $@ $^

$(LIBTHMB_SO): $(CORE_PIC_OBJS)
	$(CC) -shared -o $@ $^ -lm
