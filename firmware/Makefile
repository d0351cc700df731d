# firmware/Makefile - `make -C firmware` builds the native firmware (host gcc) and, where
# avr-gcc is installed, the AVR build and its simavr harness (firmware/avr, firmware/sim).
#
#   make            native + (avr, sim if the toolchain is present)
#   make native     build/native/rhino-fw: the core on a pty, coupled to the Python physics
#   make lib        build/lib/librhinofw.so: the core for the ctypes tests (tests/firmware)
#   make avr|sim|size   delegate to avr/Makefile and sim/Makefile (skipped without avr-gcc)
#   make check-core the core alone with the strict flags (what every HAL compiles)
#   make clean

CC ?= gcc
CSTD := -std=c99 -Wall -Wextra -Werror -pedantic
CFLAGS_NATIVE ?= -O2 -g
BUILD := build
CORE_SRC := core/codec.c core/rx.c core/core.c
CORE_HDR := core/codec.h core/rx.h core/core.h core/hal.h core/config.h
NATIVE_SRC := native/main.c
NATIVE_HDR := native/plant_link.h
AVR_GCC := $(shell command -v avr-gcc 2>/dev/null)

.PHONY: all native lib check-core avr sim size clean

all: native lib avr sim

native: $(BUILD)/native/rhino-fw

lib: $(BUILD)/lib/librhinofw.so

$(BUILD)/native/rhino-fw: $(CORE_SRC) $(CORE_HDR) $(NATIVE_SRC) $(NATIVE_HDR)
	@mkdir -p $(dir $@)
	$(CC) $(CSTD) $(CFLAGS_NATIVE) -DCFG_SENT_RING=256u -o $@ $(NATIVE_SRC) $(CORE_SRC) -lutil

# The core plus a test HAL (tests/hal_test.c): codec, receiver and the whole state machine
# driven from Python through ctypes, with the clock, the UART and the sensors in the test's hands.
$(BUILD)/lib/librhinofw.so: $(CORE_SRC) $(CORE_HDR) tests/hal_test.c
	@mkdir -p $(dir $@)
	$(CC) $(CSTD) $(CFLAGS_NATIVE) -DRH_CAP_FULL -fPIC -shared -o $@ $(CORE_SRC) tests/hal_test.c

check-core: $(CORE_SRC) $(CORE_HDR)
	@mkdir -p $(BUILD)/check
	for f in $(CORE_SRC); do $(CC) $(CSTD) -O2 -c $$f -o $(BUILD)/check/$$(basename $$f .c).o || exit 1; done
	@echo "core: compiles cleanly with $(CSTD)"

# The interpreter for the emulator budget (it imports the host package): the project venv where there is one.
FW_PYTHON ?= $(if $(wildcard $(CURDIR)/../.venv/bin/python),$(CURDIR)/../.venv/bin/python,python3)

ifeq ($(AVR_GCC),)
avr sim size:
	@echo "firmware: skipped '$@': avr-gcc not found (Debian: apt-get install gcc-avr avr-libc simavr libsimavr-dev libsimavrparts1 libelf-dev)"
else
avr:
	@if [ -f avr/Makefile ]; then $(MAKE) -C avr; else echo "firmware: skipped 'avr': firmware/avr/Makefile not there yet"; fi
sim: avr
	@if [ -f sim/Makefile ]; then $(MAKE) -C sim; else echo "firmware: skipped 'sim': firmware/sim/Makefile not there yet"; fi
size: avr sim
	$(MAKE) -C avr size
	$(MAKE) -C sim budget PYTHON=$(FW_PYTHON)
endif

clean:
	rm -rf $(BUILD)/native $(BUILD)/lib $(BUILD)/check
	@if [ -f avr/Makefile ]; then $(MAKE) -C avr clean; fi
	@if [ -f sim/Makefile ]; then $(MAKE) -C sim clean; fi
