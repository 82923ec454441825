/*
 * SMA current-source board firmware for the ATmega2560 and ATmega328P (avr-libc, no Arduino
 * core): protocol version 1 over the UART at 1 Mbit/s, one PWM-driven buck current source per
 * channel with its current regulator, current and voltage sensing, and the board watchdog.
 *
 * Interrupts: USART receive (bytes into a ring buffer), USART data register empty (reply
 * bytes out), ADC conversion complete (the conversion sequence: the current of every channel,
 * each followed by that channel's regulator update, and one channel's wire voltage), the
 * board clock's overflow (4 us resolution). The main loop runs the receiver, the protocol
 * and the watchdog, and resets the AVR watchdog timer (60 ms: a hung firmware resets the chip,
 * whose pins then float and the gate pull-downs switch every channel off).
 */
#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#include <util/atomic.h>

#include "board_pins.h"
#include "config.h"
#include "proto.h"
#include "regulator.h"

#if BOARD_MAX_CHANNELS != BOARD_CHANNELS
#error "build with -DBOARD_MAX_CHANNELS equal to the MCU's channel count"
#endif

#ifndef HW_LIMIT_UNITS
#define HW_LIMIT_UNITS 20000u       /* 2 A: the rating of the reference channel (README) */
#endif
#define UART_UBRR 1u                /* 1 Mbit/s at 16 MHz with U2X */
#define RX_RING 256u

static board_t board;
static proto_rx_t rx;
static regulator_t reg[BOARD_CHANNELS];
static config_analog_t analog;

static volatile uint8_t rx_ring[RX_RING];
static volatile uint8_t rx_head, rx_tail;
static const uint8_t *volatile tx_ptr;
static volatile uint16_t tx_left;
static volatile uint32_t clock_overflows;

/* A round of n + 1 conversions: every channel's current, and one channel's wire voltage just
 * before that channel's current (so the two are taken 1 conversion apart, with no duty
 * change in between: the resistance pairs them); the voltage channel rotates every round. */
static uint8_t adc_slot;            /* 0 .. n */
static uint8_t adc_voltage_channel;

/* The channel converted in slot s; returns 1 for its voltage, 0 for its current. */
static inline uint8_t slot_channel(uint8_t s, uint8_t *ch)
{
    uint8_t v = adc_voltage_channel;
    *ch = s <= v ? s : (uint8_t)(s - 1);
    return s == v;
}

void early_init(void) __attribute__((naked, used, section(".init3")));
void early_init(void)
{
    MCUSR = 0;                      /* a watchdog reset must not leave the watchdog running */
    wdt_disable();
}

ISR(CLOCK_VECT)
{
    clock_overflows++;
}

static uint64_t now_us(void)
{
    uint32_t ovf;
    uint16_t count;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        ovf = clock_overflows;
        count = clock_count();
        if (clock_overflowed() && count < (1u << (CLOCK_BITS - 1)))
            ovf++;                  /* the overflow interrupt is pending: count it */
    }
    return (((uint64_t)ovf << CLOCK_BITS) | count) << 2;
}

ISR(UART_RX_VECT)
{
    uint8_t byte = UDR0;
    uint8_t next = (uint8_t)(rx_head + 1);
    if (next != rx_tail) {          /* a full ring drops the byte: the frame fails its CRC */
        rx_ring[rx_head] = byte;
        rx_head = next;
    }
}

ISR(UART_UDRE_VECT)
{
    if (tx_left) {
        UDR0 = *tx_ptr++;
        tx_left--;
    } else {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
    }
}

static void pwm_write(uint8_t k, uint8_t pwm)
{
    const pwm_pin_t *p = &pwm_pins[k];
    if (pwm == 0) {                 /* fast PWM at OCR 0 still pulses: disconnect the pin */
        *p->tccra &= (uint8_t)~p->com1;
        *p->port &= (uint8_t)~p->mask;
        return;
    }
    if (p->wide)
        *(volatile uint16_t *)p->ocr = (uint16_t)(pwm - 1u);
    else
        *(volatile uint8_t *)p->ocr = (uint8_t)(pwm - 1u);
    *p->tccra |= p->com1;           /* duty = pwm / 256 */
}

/* Interruptible: at 1 Mbit/s a byte arrives every 160 cycles, so the USART interrupts must
 * not wait for the regulator (the next conversion starts only at the end of this handler, so
 * it never nests with itself). */
ISR(ADC_vect, ISR_NOBLOCK)
{
    uint16_t counts = ADC;
    uint8_t n = board.cfg.channels, ch;
    if (slot_channel(adc_slot, &ch))
        regulator_voltage(&reg[ch], adc_to_units(counts, analog.voltage_full_scale));
    else
        pwm_write(ch, regulator_current(&reg[ch], adc_to_units(counts,
                                                               analog.current_full_scale)));
    if (++adc_slot > n) {
        adc_slot = 0;
        if (++adc_voltage_channel >= n)
            adc_voltage_channel = 0;
    }
    uint8_t voltage = slot_channel(adc_slot, &ch);
    adc_select(voltage, ch);
    ADCSRA |= _BV(ADSC);
}

/* V/I takes a float division (~2000 cycles with the conversions): it is refreshed for one
 * channel every RESISTANCE_REFRESH_US in the main loop, so a SAMPLE reply only copies it
 * (12 channels: each resistance at most 3 ms old, against wire time constants of ~0.5 s). */
#define RESISTANCE_REFRESH_US 250u
static uint32_t resistance[BOARD_CHANNELS];
static uint8_t refresh_channel;
static uint32_t refreshed_us;

static void refresh_resistance(uint32_t now)
{
    if ((uint32_t)(now - refreshed_us) < RESISTANCE_REFRESH_US)
        return;
    refreshed_us = now;
    uint8_t k = refresh_channel;
    regulator_t copy;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        copy = reg[k];
    }
    resistance[k] = regulator_resistance(&copy);
    if (++refresh_channel >= board.cfg.channels)
        refresh_channel = 0;
}

static void measure(void *ctx, uint8_t k, proto_reading_t *out)
{
    (void)ctx;
    regulator_t copy;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        copy.current_f = reg[k].current_f;
        copy.voltage_f = reg[k].voltage_f;
        copy.open = reg[k].open;
    }
    out->current = regulator_mean_current(&copy);
    out->voltage = regulator_mean_voltage(&copy);
    out->resistance = resistance[k];
    out->open = copy.open;
}

static void apply_setpoints(void)
{
    for (uint8_t k = 0; k < board.cfg.channels; k++)
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {     /* one channel at a time: short locks */
            regulator_set(&reg[k], board.setpoint[k]);
        }
}

static void send(const uint8_t *data, uint16_t n)
{
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        tx_ptr = data;
        tx_left = n;
        UCSR0B |= _BV(UDRIE0);
    }
}

static void load_config(void)
{
    uint8_t block[CONFIG_MAX_SIZE];
    board_config_t cfg = {0};
    eeprom_read_block(block, (const void *)0, sizeof(block));
    uint16_t hw = HW_LIMIT_UNITS;
    config_parse(block, sizeof(block), hw, &cfg, &analog);
    /* a limit also stays within 90 % of the current-sense full scale */
    uint32_t sense = (uint32_t)analog.current_full_scale * 9u / 10u;
    for (uint8_t k = 0; k < cfg.channels; k++)
        if (cfg.limit[k] > sense)
            cfg.limit[k] = (uint16_t)sense;
    cfg.adc_bits = 10;
    for (uint8_t i = 0; i < PROTO_FIRMWARE_ID && BOARD_FIRMWARE[i]; i++)
        cfg.firmware[i] = BOARD_FIRMWARE[i];
    cfg.measure = measure;
    board_init(&board, &cfg);
    proto_rx_reset(&rx);
    for (uint8_t k = 0; k < cfg.channels; k++) {
        regulator_init(&reg[k], analog.ki[k], cfg.limit[k]);
        resistance[k] = PROTO_RESISTANCE_INVALID;
    }
}

static void hardware_init(void)
{
    for (uint8_t k = 0; k < BOARD_CHANNELS; k++) {
        *pwm_pins[k].port &= (uint8_t)~pwm_pins[k].mask;
        *pwm_pins[k].ddr |= pwm_pins[k].mask;
    }
    pwm_timers_init();
    clock_init();
    UCSR0A = _BV(U2X0);                         /* before the rate: simavr derives its */
    UBRR0 = UART_UBRR;                          /* byte time when UBRR0 is written */
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);         /* 8N1 */
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
    adc_slot = 0;
    adc_voltage_channel = 0;
    adc_select(1, 0);
    ADCSRA = _BV(ADEN) | _BV(ADIE) | ADC_PRESCALER | _BV(ADSC);
}

int main(void)
{
    load_config();
    hardware_init();
    wdt_enable(WDTO_60MS);
    set_sleep_mode(SLEEP_MODE_IDLE);
    sei();
    for (;;) {
        wdt_reset();
        uint64_t now = now_us();
        if (board_tick(&board, now))
            apply_setpoints();
        refresh_resistance((uint32_t)now);
        if (!(tx_left || (UCSR0B & _BV(UDRIE0)))) {
            cli();
            if (rx_tail == rx_head) {
                /* idle until the next interrupt (a byte, a conversion, the 1 ms clock tick);
                 * sei's next instruction runs first, so a byte cannot slip in between */
                sleep_enable();
                sei();
                sleep_cpu();
                sleep_disable();
                continue;
            }
            sei();
        }
        if (tx_left || (UCSR0B & _BV(UDRIE0)))
            continue;                           /* the reply is still going out */
        while (rx_tail != rx_head) {
            uint8_t byte = rx_ring[rx_tail];
            rx_tail = (uint8_t)(rx_tail + 1);
            proto_event_t ev;
            if (proto_rx_byte(&rx, byte, &ev)) {
                uint16_t n = board_handle(&board, &ev, now_us());
                apply_setpoints();
                send(board.reply, n);
                break;
            }
        }
    }
}
