# The reference firmware (ATmega328P, 16 MHz) and its simavr harness. `make firmware` at the top
# level runs this; docs/firmware.md says how to flash build/fjedr_board.hex.
MCU := atmega328p
F_CPU := 16000000UL
AVR_CC := avr-gcc
AVR_OBJCOPY := avr-objcopy
AVR_SIZE := avr-size
# -Werror: the firmware builds without a warning (a test checks it, from a clean build)
AVR_CFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -std=c11 -Wall -Wextra -Werror -ffunction-sections -fdata-sections
AVR_LDFLAGS := -mmcu=$(MCU) -Wl,--gc-sections
HOST_CFLAGS := -O2 -std=gnu11 -Wall -Wextra -Werror $(shell pkg-config --cflags simavr)
HOST_LIBS := $(shell pkg-config --libs simavr) -lelf -lm

BUILD := build
SOURCES := src/board.c src/frames.c
HEADERS := src/frames.h

.PHONY: all clean size

all: $(BUILD)/fjedr_board.elf $(BUILD)/fjedr_board.hex $(BUILD)/fjedr-simavr

$(BUILD)/fjedr_board.elf: $(SOURCES) $(HEADERS) Makefile
	@mkdir -p $(BUILD)
	$(AVR_CC) $(AVR_CFLAGS) $(AVR_LDFLAGS) -o $@ $(SOURCES)

$(BUILD)/fjedr_board.hex: $(BUILD)/fjedr_board.elf
	$(AVR_OBJCOPY) -O ihex -R .eeprom $< $@

$(BUILD)/fjedr-simavr: sim/fjedr_simavr.c Makefile
	@mkdir -p $(BUILD)
	$(CC) $(HOST_CFLAGS) -o $@ $< $(HOST_LIBS)

size: $(BUILD)/fjedr_board.elf
	$(AVR_SIZE) -C --mcu=$(MCU) $<

clean:
	rm -rf $(BUILD)
