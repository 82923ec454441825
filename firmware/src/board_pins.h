/*
 * Pin map of the two builds (see firmware/README.md for the wiring).
 *
 * ATmega328P (Arduino Uno/Nano), 3 channels:
 *   channel  PWM gate            current sense   wire voltage
 *   0        OC1A  PB1  D9       ADC0  A0        ADC3  A3
 *   1        OC1B  PB2  D10      ADC1  A1        ADC4  A4
 *   2        OC2A  PB3  D11      ADC2  A2        ADC5  A5
 *
 * ATmega2560 (Arduino Mega 2560), 12 channels: the 24 analog signals through four 74HC4051
 * 8:1 multiplexers on one select bus S0..S2 = PA0..PA2 (D22..D24): currents of channels 0..7
 * on ADC0 (A0), 8..11 on ADC1 (A1); wire voltages of channels 0..7 on ADC2 (A2), 8..11 on ADC3
 * (A3). (Only ADC0..ADC7 are used: simavr 1.6 models no inputs above ADC7.)
 *   channel  PWM gate             channel  PWM gate
 *   0        OC1A  PB5  D11       6        OC5A  PL3  D46
 *   1        OC1B  PB6  D12       7        OC5B  PL4  D45
 *   2        OC1C  PB7  D13       8        OC5C  PL5  D44
 *   3        OC4A  PH3  D6        9        OC2A  PB4  D10
 *   4        OC4B  PH4  D7        10       OC2B  PH6  D9
 *   5        OC4C  PH5  D8        11       OC0B  PG5  D4
 * Timer3 is the board clock (its pins stay free).
 *
 * Every PWM timer runs in 8-bit fast PWM at F_CPU / 8 / 256 = 7.8 kHz (with the 4.7 mH buck
 * inductor of the reference channel the ripple stays below 85 mA peak to peak at 12 V). The
 * board clock ticks every 4 us (F_CPU / 64): Timer0 on the 328P, Timer3 on the 2560.
 */
#ifndef SMA_BOARD_PINS_H
#define SMA_BOARD_PINS_H

#include <avr/io.h>

typedef struct {
    volatile uint8_t *tccra;    /* timer control register A (compare output mode bits) */
    uint8_t com1;               /* COMnx1: non-inverting PWM on the pin */
    volatile void *ocr;         /* compare register */
    uint8_t wide;               /* 16-bit timer: the compare register is written as a word */
    volatile uint8_t *ddr;
    volatile uint8_t *port;
    uint8_t mask;               /* the pin's bit in its port */
} pwm_pin_t;

#if defined(__AVR_ATmega2560__)
#define BOARD_CHANNELS 12
#define BOARD_FIRMWARE "sma-avr2560-1.0"
#define UART_RX_VECT USART0_RX_vect
#define UART_UDRE_VECT USART0_UDRE_vect
#define PWM(t, x, com, p, b) {&TCCR##t##A, _BV(com), &OCR##t##x, 1, &DDR##p, &PORT##p, _BV(b)}
static const pwm_pin_t pwm_pins[BOARD_CHANNELS] = {
    PWM(1, A, COM1A1, B, 5), PWM(1, B, COM1B1, B, 6), PWM(1, C, COM1C1, B, 7),
    PWM(4, A, COM4A1, H, 3), PWM(4, B, COM4B1, H, 4), PWM(4, C, COM4C1, H, 5),
    PWM(5, A, COM5A1, L, 3), PWM(5, B, COM5B1, L, 4), PWM(5, C, COM5C1, L, 5),
    {&TCCR2A, _BV(COM2A1), &OCR2A, 0, &DDRB, &PORTB, _BV(4)},
    {&TCCR2A, _BV(COM2B1), &OCR2B, 0, &DDRH, &PORTH, _BV(6)},
    {&TCCR0A, _BV(COM0B1), &OCR0B, 0, &DDRG, &PORTG, _BV(5)}};
#define VOLTAGE_MUX_BITS 0x07   /* PA0..PA2: the multiplexers' select bus */
/* ADC clock F_CPU / 64 = 250 kHz: 52 us a conversion, 13 per round of 12 channels: each
 * channel's regulator runs at 1.5 kHz */
#define ADC_PRESCALER (_BV(ADPS2) | _BV(ADPS1))

static inline void pwm_timers_init(void)
{
    /* WGMn2:0 = 5: fast PWM, 8 bit; CSn1: clk/8 */
    TCCR1A = _BV(WGM10); TCCR1B = _BV(WGM12) | _BV(CS11);
    TCCR4A = _BV(WGM40); TCCR4B = _BV(WGM42) | _BV(CS41);
    TCCR5A = _BV(WGM50); TCCR5B = _BV(WGM52) | _BV(CS51);
    TCCR2A = _BV(WGM21) | _BV(WGM20); TCCR2B = _BV(CS21);
    TCCR0A = _BV(WGM01) | _BV(WGM00); TCCR0B = _BV(CS01);
    DDRA |= VOLTAGE_MUX_BITS;
}

/* board clock: Timer3, normal mode, clk/64 */
#define CLOCK_VECT TIMER3_OVF_vect
#define CLOCK_BITS 16
static inline void clock_init(void) { TCCR3A = 0; TCCR3B = _BV(CS31) | _BV(CS30); TIMSK3 = _BV(TOIE3); }
static inline uint16_t clock_count(void) { return TCNT3; }
static inline uint8_t clock_overflowed(void) { return TIFR3 & _BV(TOV3); }

/* Select the analog input: the current (voltage 0) or the wire voltage of channel k. */
static inline void adc_select(uint8_t voltage, uint8_t k)
{
    PORTA = (uint8_t)((PORTA & ~VOLTAGE_MUX_BITS) | (k & 7));
    ADMUX = (uint8_t)(_BV(REFS0) | ((voltage ? 2 : 0) + (k >> 3)));
}

#elif defined(__AVR_ATmega328P__)
#define BOARD_CHANNELS 3
#define BOARD_FIRMWARE "sma-avr328p-1.0"
#define UART_RX_VECT USART_RX_vect
#define UART_UDRE_VECT USART_UDRE_vect
static const pwm_pin_t pwm_pins[BOARD_CHANNELS] = {
    {&TCCR1A, _BV(COM1A1), &OCR1A, 1, &DDRB, &PORTB, _BV(1)},
    {&TCCR1A, _BV(COM1B1), &OCR1B, 1, &DDRB, &PORTB, _BV(2)},
    {&TCCR2A, _BV(COM2A1), &OCR2A, 0, &DDRB, &PORTB, _BV(3)}};

static inline void pwm_timers_init(void)
{
    TCCR1A = _BV(WGM10); TCCR1B = _BV(WGM12) | _BV(CS11);     /* fast PWM 8 bit, clk/8 */
    TCCR2A = _BV(WGM21) | _BV(WGM20); TCCR2B = _BV(CS21);      /* fast PWM, clk/8 */
}

/* board clock: Timer0, normal mode, clk/64 */
#define CLOCK_VECT TIMER0_OVF_vect
#define CLOCK_BITS 8
static inline void clock_init(void) { TCCR0A = 0; TCCR0B = _BV(CS01) | _BV(CS00); TIMSK0 = _BV(TOIE0); }
static inline uint16_t clock_count(void) { return TCNT0; }
static inline uint8_t clock_overflowed(void) { return TIFR0 & _BV(TOV0); }

/* ADC clock F_CPU / 128 = 125 kHz: 104 us a conversion, 4 per round of 3 channels: each
 * channel's regulator runs at 2.4 kHz */
#define ADC_PRESCALER (_BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0))

static inline void adc_select(uint8_t voltage, uint8_t k)
{
    ADMUX = (uint8_t)(_BV(REFS0) | (voltage ? 3 + k : k));
}

#else
#error "unsupported MCU: build for atmega2560 or atmega328p"
#endif

#endif
