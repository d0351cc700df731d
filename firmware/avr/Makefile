# firmware/avr/Makefile - the ATmega2560 build: the portable core (../core) plus this HAL.
#
#   make -C firmware/avr            -> firmware/build/avr/rhino-fw.elf and rhino-fw.hex
#   make -C firmware/avr size       -> flash and SRAM use against the ATmega2560 (fails over budget)
#   make -C firmware/avr flash PORT=/dev/ttyACM0   -> avrdude through the Mega's bootloader
#   make -C firmware/avr BAUD=2000000 TOP_RATE_HZ=500   -> other link rate / highest INFO rate
#     (default 1 Mbaud, the host's default, and 250 Hz, the highest rate the CPU sustains
#     with margin: firmware/README.md, budgets)
#   make -C firmware/avr EXTRA_CPPFLAGS="-DMOTOR_INVERT_MASK=0x01 -DLIMIT_ACTIVE_LOW=0"   (pins.h options)
#
# Needs Debian's gcc-avr, avr-libc, binutils-avr (and avrdude to flash).  simavr's
# avr_mcu_section.h (libsimavr-dev) is used when present, for the emulator only.

MCU      := atmega2560
F_CPU    := 16000000UL
BAUD     ?= 1000000UL
TOP_RATE_HZ ?= 250
CC       := avr-gcc
OBJCOPY  := avr-objcopy
SIZE     := avr-size
AVRDUDE  ?= avrdude
PORT     ?= /dev/ttyACM0

HERE     := $(dir $(abspath $(lastword $(MAKEFILE_LIST))))
FW       := $(abspath $(HERE)..)
BUILD    := $(FW)/build/avr
CORE_SRC := $(sort $(wildcard $(FW)/core/*.c))
HAL_SRC  := $(sort $(wildcard $(HERE)*.c))
OBJ      := $(patsubst $(FW)/%.c,$(BUILD)/%.o,$(CORE_SRC) $(HAL_SRC))
ELF      := $(BUILD)/rhino-fw.elf
HEX      := $(BUILD)/rhino-fw.hex

SIMAVR_INC := $(wildcard /usr/include/simavr/avr/avr_mcu_section.h)
# avr-libc's _crc_xmodem_update is the MSB-first 0x1021 step, i.e. CRC-16/CCITT-FALSE from 0xFFFF (in assembly:
# ~2,800 cycles a cycle saved); IDLE_BATCH_US=0: the board ticks every period (it has nothing to gain by batching).
CPPFLAGS := -DF_CPU=$(F_CPU) -DBAUD=$(BAUD) -DTOP_RATE_HZ=$(TOP_RATE_HZ) -DCFG_MAX_MOTORS=6u -DCFG_MAX_CELLS=6u \
            -DRH_CRC16_BYTE=_crc_xmodem_update -include util/crc16.h -DIDLE_BATCH_US=0 \
            -I$(HERE) -I$(FW)/core $(if $(SIMAVR_INC),-I/usr/include/simavr) $(EXTRA_CPPFLAGS)
CFLAGS   := -mmcu=$(MCU) -std=c99 -Os -g -Wall -Wextra -Wshadow -Wstrict-prototypes \
            -ffunction-sections -fdata-sections -MMD -MP
LDFLAGS  := -mmcu=$(MCU) -Wl,--gc-sections -Wl,-Map,$(BUILD)/rhino-fw.map
# Keep simavr's .mmcu section (nothing references it) at the address simavr's docs use;
# it is not loaded into the part and objcopy leaves it out of the .hex.
ifneq ($(SIMAVR_INC),)
LDFLAGS  += -Wl,--undefined=_mmcu,--section-start=.mmcu=0x910000
endif

# ATmega2560: 256 KiB flash (the 8 KiB bootloader section included), 8 KiB SRAM.
FLASH_BYTES := 262144
SRAM_BYTES  := 8192
FLASH_MAX_PERCENT := 50
SRAM_MAX_PERCENT  := 60

.PHONY: all size flash clean
all: $(ELF) $(HEX)

# Rebuild everything when the flags change (BAUD=..., TOP_RATE_HZ=...).
FLAGS_STAMP := $(BUILD)/.flags
$(shell mkdir -p $(BUILD); echo '$(CPPFLAGS) $(CFLAGS)' | cmp -s - $(FLAGS_STAMP) || echo '$(CPPFLAGS) $(CFLAGS)' > $(FLAGS_STAMP))
$(OBJ): $(FLAGS_STAMP)

$(BUILD)/%.o: $(FW)/%.c
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) $(CFLAGS) -c -o $@ $<

$(ELF): $(OBJ)
	$(CC) $(LDFLAGS) -o $@ $(OBJ)

$(HEX): $(ELF)
	$(OBJCOPY) -O ihex -R .eeprom -R .fuse -R .lock -R .signature -R .mmcu $< $@

# Flash = .text + .data (initialised data is copied from flash); SRAM = .data + .bss
# (static; the stack is what is left: the core has no heap).
size: $(ELF)
	@$(SIZE) -A $(ELF) | awk -v fb=$(FLASH_BYTES) -v sb=$(SRAM_BYTES) \
	  -v fmax=$(FLASH_MAX_PERCENT) -v smax=$(SRAM_MAX_PERCENT) ' \
	  $$1==".text"{t=$$2} $$1==".data"{d=$$2} $$1==".bss"{b=$$2} $$1==".noinit"{n=$$2} \
	  END { f=t+d; s=d+b+n; fp=100*f/fb; sp=100*s/sb; \
	    printf "avr flash: %d of %d bytes (%.1f %%, budget < %d %%)\n", f, fb, fp, fmax; \
	    printf "avr sram:  %d of %d bytes static (%.1f %%, budget < %d %%; stack gets the rest)\n", s, sb, sp, smax; \
	    if (fp >= fmax || sp >= smax) { print "avr size: OVER BUDGET"; exit 1 } }'

flash: $(HEX)
	$(AVRDUDE) -p m2560 -c wiring -P $(PORT) -b 115200 -D -U flash:w:$(HEX):i

clean:
	rm -rf $(BUILD)

-include $(OBJ:.o=.d)
