# firmware/Makefile - the three boards (node, flgw, glgw) for the ATmega328P, the host
# unit tests, and the simavr harness. Everything lands under build/.
#
#   make            build node/flgw/glgw .elf + .hex, print avr-size, enforce the budgets
#   make test       build and run the host unit tests (gcc, ASan + UBSan)
#   make sim        build the simavr harness build/sim/lorasim
#   make test-images  test-only images under build/avr-test/ (never shipped, not in `all`):
#                   BOARD_hang.elf  hal_avr.c with -DFW_TEST_HANG_AFTER_MS=3000: the main loop
#                                   stops 3 s after each boot, the watchdog must reset it;
#                   BOARD_nowdt.elf the same with -DFW_TEST_NO_WATCHDOG: the control, never recovers
#   make clean

MCU      ?= atmega328p
F_CPU    ?= 16000000UL
BAUD     ?= 9600UL
FLASH_MAX := 32768
RAM_MAX   := 1536
PYTHON   ?= python3

BUILD    := build
AVR_CC   := avr-gcc
AVR_OBJCOPY := avr-objcopy
AVR_SIZE := avr-size
CC_HOST  ?= gcc

COMMON_WARN := -Wall -Wextra -Werror -Wshadow -Wstrict-prototypes -std=c11
INCLUDES := -Iinclude -Isim -Ihost -I$(BUILD)/gen
AVR_CFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DUART_BAUD=$(BAUD) -Os -ffunction-sections -fdata-sections \
              $(COMMON_WARN) -Iinclude -MMD -MP
AVR_LDFLAGS := -mmcu=$(MCU) -Wl,--gc-sections

# Sanitizers where the toolchain has them (probe once).
SAN := $(shell echo 'int main(void){return 0;}' | $(CC_HOST) -x c -fsanitize=address,undefined -o /dev/null - \
         >/dev/null 2>&1 && echo -fsanitize=address,undefined -fno-omit-frame-pointer)
HOST_CFLAGS := -O1 -g $(COMMON_WARN) $(SAN) $(INCLUDES) -DHOST_BUILD -MMD -MP

SIMAVR_CFLAGS := $(shell pkg-config --cflags simavr 2>/dev/null || echo -I/usr/include/simavr)
SIMAVR_LIBS   := $(shell pkg-config --libs simavr 2>/dev/null || echo -lsimavr) -lelf
SIM_CFLAGS := -O2 -g $(COMMON_WARN) -Wno-shadow -D_GNU_SOURCE $(INCLUDES) $(SIMAVR_CFLAGS) -MMD -MP

LIB_SRC := src/lora_math.c src/sx1278.c src/nmea.c src/wire.c
APP_SRC := src/node_app.c src/flgw_app.c src/glgw_app.c
PROGRAMS := node flgw glgw

node_SRC := src/main_node.c src/node_app.c src/hal_avr.c $(LIB_SRC)
flgw_SRC := src/main_flgw.c src/flgw_app.c src/hal_avr.c $(LIB_SRC)
glgw_SRC := src/main_glgw.c src/glgw_app.c src/hal_avr.c $(LIB_SRC)

GOLDEN_JSON := protocol/golden_vectors.json
GOLDEN_H := $(BUILD)/gen/golden_vectors.h

# The three main() files are in the host tests too (test/test_watchdog.c runs their loops),
# each renamed to host_main_BOARD.
MAIN_SRC := $(foreach p,$(PROGRAMS),src/main_$(p).c)
HOST_SRC := $(wildcard test/*.c) host/hal_host.c sim/sx1278_model.c $(LIB_SRC) $(APP_SRC) $(MAIN_SRC)
HOST_OBJ := $(patsubst %.c,$(BUILD)/host/%.o,$(HOST_SRC))
$(foreach p,$(PROGRAMS),$(eval $(BUILD)/host/src/main_$(p).o: HOST_CFLAGS += -Dmain=host_main_$(p)))
HOST_BIN := $(BUILD)/host/test_firmware

SIM_SRC := $(wildcard sim/*.c) src/lora_math.c
SIM_OBJ := $(patsubst %.c,$(BUILD)/simobj/%.o,$(SIM_SRC))
SIM_BIN := $(BUILD)/sim/lorasim

ELFS := $(foreach p,$(PROGRAMS),$(BUILD)/avr/$(p).elf)
HEXS := $(ELFS:.elf=.hex)

.PHONY: all test sim clean size budget test-images
all: $(HEXS) budget

define avr_program
$(1)_OBJ := $$(patsubst %.c,$(BUILD)/avr/$(1)/%.o,$$($(1)_SRC))
$(BUILD)/avr/$(1)/%.o: %.c
	@mkdir -p $$(dir $$@)
	$(AVR_CC) $(AVR_CFLAGS) -c $$< -o $$@
$(BUILD)/avr/$(1).elf: $$($(1)_OBJ)
	$(AVR_CC) $(AVR_LDFLAGS) $$^ -o $$@
-include $$($(1)_OBJ:.o=.d)
endef
$(foreach p,$(PROGRAMS),$(eval $(call avr_program,$(p))))

# Test-only images: the shipped objects of each board, linked with a hal_avr.o built with the
# variant's switches (see the top of src/hal_avr.c). The hang time is fixed: the simavr test
# (tests/firmware/test_simavr_watchdog.py) times the resets against it.
TEST_HANG_MS := 3000
TEST_VARIANTS := hang nowdt
hang_DEFS := -DFW_TEST_HANG_AFTER_MS=$(TEST_HANG_MS)
nowdt_DEFS := -DFW_TEST_HANG_AFTER_MS=$(TEST_HANG_MS) -DFW_TEST_NO_WATCHDOG
TEST_ELFS := $(foreach p,$(PROGRAMS),$(foreach v,$(TEST_VARIANTS),$(BUILD)/avr-test/$(p)_$(v).elf))

define avr_test_variant
$(BUILD)/avr-test/$(1)/hal_avr.o: src/hal_avr.c
	@mkdir -p $$(dir $$@)
	$(AVR_CC) $(AVR_CFLAGS) $$($(1)_DEFS) -c $$< -o $$@
-include $(BUILD)/avr-test/$(1)/hal_avr.d
endef
$(foreach v,$(TEST_VARIANTS),$(eval $(call avr_test_variant,$(v))))

define avr_test_image
$(BUILD)/avr-test/$(1)_$(2).elf: $$(filter-out %/hal_avr.o,$$($(1)_OBJ)) $(BUILD)/avr-test/$(2)/hal_avr.o
	$(AVR_CC) $(AVR_LDFLAGS) $$^ -o $$@
endef
$(foreach p,$(PROGRAMS),$(foreach v,$(TEST_VARIANTS),$(eval $(call avr_test_image,$(p),$(v)))))

test-images: $(TEST_ELFS)

$(BUILD)/avr/%.hex: $(BUILD)/avr/%.elf
	$(AVR_OBJCOPY) -O ihex -R .eeprom $< $@

# Flash = .text + .data (initialisers live in flash); static RAM = .data + .bss.
# Always runs (it takes milliseconds) so every build prints the sizes.
budget: $(ELFS)
	@$(AVR_SIZE) --format=berkeley $(ELFS)
	@fail=0; for elf in $(ELFS); do \
	  set -- $$($(AVR_SIZE) --format=berkeley $$elf | tail -n 1); \
	  flash=$$(($$1 + $$2)); ram=$$(($$2 + $$3)); \
	  echo "budget $$elf: flash $$flash / $(FLASH_MAX) B, static RAM $$ram / $(RAM_MAX) B"; \
	  if [ $$flash -gt $(FLASH_MAX) ] || [ $$ram -gt $(RAM_MAX) ]; then echo "OVER BUDGET: $$elf"; fail=1; fi; \
	done; [ $$fail -eq 0 ]

size: $(ELFS)
	$(AVR_SIZE) --format=avr --mcu=$(MCU) $(ELFS)

$(GOLDEN_H): $(GOLDEN_JSON) tools/gen_vectors.py
	@mkdir -p $(dir $@)
	$(PYTHON) tools/gen_vectors.py $(GOLDEN_JSON) $@

$(BUILD)/host/%.o: %.c $(GOLDEN_H)
	@mkdir -p $(dir $@)
	$(CC_HOST) $(HOST_CFLAGS) -c $< -o $@

$(HOST_BIN): $(HOST_OBJ)
	$(CC_HOST) $(SAN) $^ -o $@

$(BUILD)/host/test.ok: $(HOST_BIN)
	$(HOST_BIN)
	@touch $@

test: $(BUILD)/host/test.ok

$(BUILD)/simobj/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC_HOST) $(SIM_CFLAGS) -c $< -o $@

$(SIM_BIN): $(SIM_OBJ)
	@mkdir -p $(dir $@)
	$(CC_HOST) $^ $(SIMAVR_LIBS) -o $@

sim: $(SIM_BIN)

-include $(HOST_OBJ:.o=.d) $(SIM_OBJ:.o=.d)

clean:
	rm -rf $(BUILD)
