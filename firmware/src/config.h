/*
 * Board configuration block, kept in the EEPROM (written with avrdude from the .eep file that
 * `python -m sma_sim_hw.avr_board --write-eeprom` makes for a robot), little-endian:
 *
 *   0  2  magic "SM"            8  2  current full scale (0.1 mA at 1024 ADC counts)
 *   2  1  layout version (1)   10  2  voltage full scale (mV at 1024 ADC counts)
 *   3  1  channels n           12  4n per channel: limit u16 (0.1 mA), ki u16 (regulator.h)
 *   4  1  max channels on      12+4n 2 CRC-16/CCITT-FALSE of bytes 0 .. 11+4n
 *   5  1  reserved (0)
 *   6  2  default watchdog (ms)
 *
 * A block that is missing or bad leaves the board with every limit at 0 A (nothing can be
 * driven, and the host refuses the board in the handshake); limits above the hardware's
 * rating (hw_limit) are lowered to it.
 */
#ifndef SMA_CONFIG_H
#define SMA_CONFIG_H

#include <stdint.h>

#include "proto.h"

#define CONFIG_LAYOUT 1
#define CONFIG_SIZE(n) (14u + 4u * (n))
#define CONFIG_MAX_SIZE CONFIG_SIZE(BOARD_MAX_CHANNELS)

typedef struct {
    uint8_t valid;
    uint16_t current_full_scale;
    uint16_t voltage_full_scale;
    uint16_t ki[BOARD_MAX_CHANNELS];
} config_analog_t;

/* Fill cfg (channels, max_on, watchdog, limits) and analog from the block; returns 1 when the
 * block is valid, 0 when the safe fallback was applied. */
int config_parse(const uint8_t *block, uint16_t size, uint16_t hw_limit,
                 board_config_t *cfg, config_analog_t *analog);

#endif
