# Firmware images, host unit tests and the simavr harness. `make -C firmware` builds all into
# firmware/build/; `make -C firmware images` needs only avr-gcc and avr-libc.
BUILD   := build
SRC     := src
CORE    := $(SRC)/proto.c $(SRC)/regulator.c $(SRC)/config.c
HEADERS := $(wildcard $(SRC)/*.h)
AVR_CC  := avr-gcc
AVR_FLAGS := -std=gnu99 -Os -Wall -Wextra -Werror -DF_CPU=16000000UL \
             -ffunction-sections -fdata-sections -Wl,--gc-sections -I$(SRC)
HOST_FLAGS := -std=c99 -D_DEFAULT_SOURCE -O2 -Wall -Wextra -Werror -I$(SRC)
SIMAVR_INC ?= /usr/include/simavr

.PHONY: all images hex sizes clean

all: images hex $(BUILD)/test_firmware $(BUILD)/board_sim

images: $(BUILD)/board-2560.elf $(BUILD)/board-328p.elf

hex: $(BUILD)/board-2560.hex $(BUILD)/board-328p.hex

$(BUILD):
	mkdir -p $@

$(BUILD)/board-2560.elf: $(SRC)/main_avr.c $(CORE) $(HEADERS) | $(BUILD)
	$(AVR_CC) -mmcu=atmega2560 -DBOARD_MAX_CHANNELS=12 $(AVR_FLAGS) -o $@ $(SRC)/main_avr.c $(CORE)

$(BUILD)/board-328p.elf: $(SRC)/main_avr.c $(CORE) $(HEADERS) | $(BUILD)
	$(AVR_CC) -mmcu=atmega328p -DBOARD_MAX_CHANNELS=3 $(AVR_FLAGS) -o $@ $(SRC)/main_avr.c $(CORE)

$(BUILD)/%.hex: $(BUILD)/%.elf
	avr-objcopy -O ihex -R .eeprom $< $@

sizes: images
	avr-size -C --mcu=atmega2560 $(BUILD)/board-2560.elf
	avr-size -C --mcu=atmega328p $(BUILD)/board-328p.elf

# the portable modules with the host compiler, sized for the 2560 build (12 channels)
$(BUILD)/test_firmware: test/test_firmware.c $(CORE) $(HEADERS) | $(BUILD)
	gcc $(HOST_FLAGS) -DBOARD_MAX_CHANNELS=12 -o $@ test/test_firmware.c $(CORE) -lm

$(BUILD)/board_sim: sim/board_sim.c | $(BUILD)
	gcc -std=c11 -O2 -Wall -Wextra -Werror -I$(SIMAVR_INC) -o $@ $< -lsimavr -lm

clean:
	rm -rf $(BUILD)
