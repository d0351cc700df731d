# firmware/sim/Makefile - the simavr harness that runs the AVR .elf unmodified.
#
#   make -C firmware/sim          -> firmware/build/sim/rhino-simavr (and the AVR .elf it runs)
#   make -C firmware/sim budget   -> tick cycles and UART bytes per period, measured in the emulator
#
# Needs Debian's simavr, libsimavr-dev, libsimavrparts1, libelf-dev (and gcc-avr, avr-libc for the .elf).

HERE    := $(dir $(abspath $(lastword $(MAKEFILE_LIST))))
FW      := $(abspath $(HERE)..)
ROOT    := $(abspath $(FW)/..)
BUILD   := $(FW)/build/sim
BIN     := $(BUILD)/rhino-simavr
ELF     := $(FW)/build/avr/rhino-fw.elf
CC      ?= cc
PYTHON  ?= $(if $(wildcard $(ROOT)/.venv/bin/python),$(ROOT)/.venv/bin/python,python3)

SIM_CFLAGS := $(shell pkg-config --cflags simavr simavrparts 2>/dev/null) -I/usr/include/simavr
SIM_LIBS   := $(shell pkg-config --libs simavr simavrparts 2>/dev/null || echo -lsimavr) -lelf -lpthread -lm
CFLAGS  ?= -O2 -g
CFLAGS  += -std=c99 -Wall -Wextra -Wno-unused-parameter

# Budget run: the top rate of INFO, every TELEMETRY answered, six encoders at BUDGET_EDGE_HZ edges/s each
# (2000: more than twice the fastest XR-1 encoder, the wrist at 1.2 rad/s x 724.6 counts/rad = 870/s).
BUDGET_SECONDS  ?= 3
BUDGET_EDGE_HZ  ?= 2000
BUDGET_JSON     := $(BUILD)/budget.json

.PHONY: all budget clean
all: $(BIN) $(ELF)

$(BIN): $(HERE)rhino_simavr.c
	@mkdir -p $(BUILD)
	$(CC) $(CFLAGS) $(SIM_CFLAGS) -o $@ $< $(SIM_LIBS)

$(ELF):
	$(MAKE) -C $(FW)/avr

budget: $(BIN) $(ELF)
	cd $(ROOT) && PYTHONPATH=$(ROOT) $(PYTHON) $(HERE)budget.py --harness $(BIN) --firmware $(ELF) \
	  --seconds $(BUDGET_SECONDS) --edge-hz $(BUDGET_EDGE_HZ) --json $(BUDGET_JSON)

clean:
	rm -rf $(BUILD)
