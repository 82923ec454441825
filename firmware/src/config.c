/* Board configuration block: see config.h. */
#include "config.h"

static uint16_t get16(const uint8_t *p) { return (uint16_t)(p[0] | (uint16_t)p[1] << 8); }

int config_parse(const uint8_t *block, uint16_t size, uint16_t hw_limit,
                 board_config_t *cfg, config_analog_t *analog)
{
    uint8_t n = size >= 4 ? block[3] : 0;
    int ok = size >= 14 && block[0] == 'S' && block[1] == 'M' && block[2] == CONFIG_LAYOUT
        && n >= 1 && n <= BOARD_MAX_CHANNELS && size >= CONFIG_SIZE(n)
        && crc16(block, CONFIG_SIZE(n) - 2u) == get16(block + CONFIG_SIZE(n) - 2u);
    if (ok) {
        uint16_t wd = get16(block + 6);
        ok = block[4] >= 1 && wd >= PROTO_WATCHDOG_MIN_MS && wd <= PROTO_WATCHDOG_MAX_MS
            && get16(block + 8) > 0 && get16(block + 10) > 0;
    }
    analog->valid = (uint8_t)ok;
    if (!ok) {
        cfg->channels = BOARD_MAX_CHANNELS;
        cfg->max_on = BOARD_MAX_CHANNELS;
        cfg->default_watchdog_ms = 200;
        analog->current_full_scale = 1;
        analog->voltage_full_scale = 1;
        for (uint8_t k = 0; k < BOARD_MAX_CHANNELS; k++) {
            cfg->limit[k] = 0;
            analog->ki[k] = 0;
        }
        return 0;
    }
    cfg->channels = n;
    cfg->max_on = block[4] < n ? block[4] : n;
    cfg->default_watchdog_ms = get16(block + 6);
    analog->current_full_scale = get16(block + 8);
    analog->voltage_full_scale = get16(block + 10);
    for (uint8_t k = 0; k < n; k++) {
        uint16_t limit = get16(block + 12 + 4 * k);
        cfg->limit[k] = limit < hw_limit ? limit : hw_limit;
        analog->ki[k] = get16(block + 14 + 4 * k);
    }
    return 1;
}
