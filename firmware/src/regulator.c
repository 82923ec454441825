/* Per-channel current regulator: see regulator.h. */
#include "regulator.h"

#include "proto.h"

void regulator_init(regulator_t *r, uint16_t ki, uint16_t limit)
{
    r->setpoint = 0;
    r->open_below = 0;
    r->ki = ki;
    /* an eighth above the limit plus 5 mA of measurement noise */
    uint32_t trip = (uint32_t)limit + limit / 8u + 50u;
    r->trip = trip > 0xFFFFu ? 0xFFFFu : (uint16_t)trip;
    r->duty = 0;
    r->current_f = 0;
    r->voltage_f = 0;
    r->current_v = 0;
    r->current_raw = 0;
    r->voltage_raw = 0;
    r->voltage_pending = 0;
    r->open = 0;
    r->trips = 0;
}

void regulator_set(regulator_t *r, uint16_t setpoint)
{
    if (setpoint == r->setpoint)
        return;                     /* every reply re-applies the setpoints: nothing to do */
    r->trips = 0;
    r->setpoint = setpoint;
    r->open_below = (uint16_t)((setpoint + 9u) / 10u);
    if (setpoint == 0) {
        r->duty = 0;
        r->open = 0;
    }
}

/* inlined with a constant shift: a variable one is a loop on the AVR, in every conversion */
static inline __attribute__((always_inline)) void filter(uint32_t *state, uint16_t value,
                                                         uint8_t shift)
{
    uint32_t scaled = (uint32_t)value << REG_FRACTION_BITS;
    if (scaled >= *state)
        *state += (scaled - *state) >> shift;
    else
        *state -= (*state - scaled) >> shift;
}

uint8_t regulator_current(regulator_t *r, uint16_t current)
{
    filter(&r->current_f, current, REG_FILTER_SHIFT);
    r->current_raw = current;
    if (r->voltage_pending) {
        r->voltage_pending = 0;
        filter(&r->voltage_f, r->voltage_raw, REG_VOLTAGE_SHIFT);
        filter(&r->current_v, current, REG_VOLTAGE_SHIFT);
    }
    if (r->setpoint == 0) {
        r->duty = 0;
        return 0;
    }
    if (current > r->trip) {
        r->duty = 0;
        if (r->trips < 255)
            r->trips++;
        return 0;
    }
    /* 16 x 16 bit product (fast on the AVR): the error is within +-3.2 A */
    int32_t err32 = (int32_t)r->setpoint - (int32_t)current;
    int16_t err = (int16_t)(err32 > 32767 ? 32767 : err32 < -32767 ? -32767 : err32);
    int32_t duty = r->duty + (int32_t)err * (int32_t)(int16_t)(r->ki > 32767 ? 32767 : r->ki);
    if (duty < 0)
        duty = 0;
    if (duty > REG_DUTY_FULL)
        duty = REG_DUTY_FULL;
    r->duty = duty;
    if (current >= r->open_below)
        r->open = 0;
    else if (duty == REG_DUTY_FULL)
        r->open = 1;
    return (uint8_t)((uint32_t)duty >> 16);
}

void regulator_voltage(regulator_t *r, uint16_t voltage)
{
    r->voltage_raw = voltage;
    r->voltage_pending = 1;
}

static uint16_t rounded(uint32_t fixed)
{
    uint32_t v = (fixed + (1u << (REG_FRACTION_BITS - 1))) >> REG_FRACTION_BITS;
    return v > 0xFFFEu ? 0xFFFEu : (uint16_t)v;
}

uint16_t regulator_mean_current(const regulator_t *r)
{
    return rounded(r->current_f);
}

uint16_t regulator_mean_voltage(const regulator_t *r)
{
    return rounded(r->voltage_f);
}

uint32_t regulator_resistance(const regulator_t *r)
{
    if (r->current_v < ((uint32_t)REG_SENSE_MIN_UNITS << REG_FRACTION_BITS))
        return PROTO_RESISTANCE_INVALID;
    /* V/I: mV / 0.1 mA = 10 ohm = 1e7 micro-ohm; both carry the same fractional bits */
    float ohm_e7 = (float)r->voltage_f / (float)r->current_v * 1.0e7f;
    if (!(ohm_e7 < 4294967294.0f))
        return PROTO_RESISTANCE_INVALID - 1u;
    return (uint32_t)(ohm_e7 + 0.5f);
}

uint16_t adc_to_units(uint16_t counts, uint16_t full_scale)
{
    /* The ADC truncates (counts = floor(V * 1024 / V_ref)): the value is the middle of its
     * step, (counts + 1/2) * full_scale / 1024, rounded; written as byte moves and a short
     * shift (-Os makes a 32-bit shift by 11 a loop, and this runs in every conversion) */
    uint32_t v = (2u * (uint32_t)counts + 1u) * full_scale + 1024u;
    uint32_t w = v >> 8;
    return (uint16_t)(w >> 3);
}
