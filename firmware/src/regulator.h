/*
 * Per-channel current regulator and measurement filters (portable, no hardware access).
 *
 * The plant is a PWM-switched buck stage (MOSFET, inductor, freewheeling diode) feeding the
 * wire: its mean current is about duty * V_supply / R_wire. The regulator integrates the
 * current error into the duty (an I controller whose gain ki is set per channel from the
 * wiring: ki ~ 0.3 * 2^24 * R_wire / (V_supply * 1e4), see firmware/README.md), runs once per
 * current conversion (above 1 kHz per channel), never drives a channel whose setpoint is 0,
 * and cuts the duty to zero whenever the measured current exceeds the channel's trip level.
 */
#ifndef SMA_REGULATOR_H
#define SMA_REGULATOR_H

#include <stdint.h>

#define REG_DUTY_FULL 0x00FFFFFFl      /* duty accumulator at 100 % (Q24) */
#define REG_FILTER_SHIFT 3             /* current filter: exponential, 1/8 per conversion */
#define REG_VOLTAGE_SHIFT 2            /* voltage filter: 1/4 per conversion */
#define REG_FRACTION_BITS 4            /* filtered values keep 4 fractional bits */
#define REG_SENSE_MIN_UNITS 50u        /* 5 mA: below it the resistance is not measurable */

typedef struct {
    uint16_t setpoint;      /* 0.1 mA, already within the limit */
    uint16_t open_below;    /* a tenth of the setpoint: at full duty below it, the wire is open */
    uint16_t trip;          /* 0.1 mA: a measured current above it zeroes the duty at once */
    uint16_t ki;            /* duty (Q24) per 0.1 mA of error and conversion */
    int32_t duty;           /* Q24, 0 .. REG_DUTY_FULL */
    uint32_t current_f;     /* filtered current, 0.1 mA << REG_FRACTION_BITS */
    uint32_t voltage_f;     /* filtered voltage, mV << REG_FRACTION_BITS */
    uint32_t current_v;     /* the current at the voltage conversions, filtered like them */
    uint16_t current_raw;   /* the last current conversion, 0.1 mA */
    uint16_t voltage_raw;   /* a voltage conversion waiting for the next current one, mV */
    uint8_t voltage_pending;
    uint8_t open;           /* full duty and under a tenth of the setpoint */
    uint8_t trips;          /* over-current cuts since the last setpoint change (saturating) */
} regulator_t;

void regulator_init(regulator_t *r, uint16_t ki, uint16_t limit);
/* A new setpoint (0.1 mA; the caller has applied the limit). */
void regulator_set(regulator_t *r, uint16_t setpoint);
/* One current conversion (0.1 mA); returns the new duty as 0 .. 255 PWM counts of 256. */
uint8_t regulator_current(regulator_t *r, uint16_t current);
/* One voltage conversion (mV), taken just before a current conversion of the channel: the
 * pair goes through the same filter at that current conversion, so V/I stays right while the
 * current moves (and the regulator's duty steps cancel out of it). */
void regulator_voltage(regulator_t *r, uint16_t voltage);
/* Filtered values rounded to protocol units, and V/I in micro-ohm (or invalid). */
uint16_t regulator_mean_current(const regulator_t *r);
uint16_t regulator_mean_voltage(const regulator_t *r);
uint32_t regulator_resistance(const regulator_t *r);

/* ADC counts (0 .. 1023) to units, for a full scale that the counts 1024 would read: the
 * middle of the count's step. */
uint16_t adc_to_units(uint16_t counts, uint16_t full_scale);

#endif
