/*
 * The board made of the real firmware image: simavr runs the .elf, and this harness is the
 * rest of the board - the UART on a pseudo-terminal, the buck stage of every channel (PWM duty
 * from the timer's compare register and output mode, inductor current, current-sense and
 * wire-voltage ADC inputs with noise) and the link to the wires' physics.
 *
 * The physics (thermal, phase, resistance of the wires) runs in another process, which talks
 * to this one over two file descriptors (--physics-fds IN,OUT): it first writes the n wire
 * resistances [ohm, NaN = open circuit] as doubles, then for every physics step this harness
 * writes the step's end time [s] and the n mean channel currents [A] as doubles, and the
 * physics answers with the n resistances at the end of that step (read one step later).
 *
 * Usage: board_sim --elf FILE --mcu atmega2560|atmega328p --link PATH --channels N
 *            --physics-fds IN,OUT [--eeprom HEX] [--supply V] [--inductance H] [--shunt OHM]
 *            [--current-fs A] [--voltage-fs V] [--noise-lsb X] [--seed N] [--step-us N]
 *            [--disconnect AT_S:FOR_S]... [--reset-at S]... [--as-fast-as-possible]
 *            [--name TEXT]
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_adc.h"
#include "avr_eeprom.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_io.h"
#include "sim_irq.h"

#define MAX_CH 12
#define MAX_EVENTS 16
#define POLL_US 50.0            /* the pty is served every 50 us of board time */
#define AHEAD_S 0.002           /* board time may run this far ahead of the wall clock */

/* -- channel hardware (data-space addresses from the datasheets' register summaries) ------ */
typedef struct {
    uint16_t tccra, ocr, ddr, port;
    uint8_t com1, bit, wide;
} pwm_map_t;

static const pwm_map_t map_328p[3] = {
    {0x80, 0x88, 0x24, 0x25, 0x80, 1, 1},       /* OC1A PB1 */
    {0x80, 0x8A, 0x24, 0x25, 0x20, 2, 1},       /* OC1B PB2 */
    {0xB0, 0xB3, 0x24, 0x25, 0x80, 3, 0},       /* OC2A PB3 */
};
static const pwm_map_t map_2560[12] = {
    {0x80, 0x88, 0x24, 0x25, 0x80, 5, 1}, {0x80, 0x8A, 0x24, 0x25, 0x20, 6, 1},   /* OC1A/B */
    {0x80, 0x8C, 0x24, 0x25, 0x08, 7, 1},                                          /* OC1C */
    {0xA0, 0xA8, 0x101, 0x102, 0x80, 3, 1}, {0xA0, 0xAA, 0x101, 0x102, 0x20, 4, 1},
    {0xA0, 0xAC, 0x101, 0x102, 0x08, 5, 1},                                        /* OC4x */
    {0x120, 0x128, 0x10A, 0x10B, 0x80, 3, 1}, {0x120, 0x12A, 0x10A, 0x10B, 0x20, 4, 1},
    {0x120, 0x12C, 0x10A, 0x10B, 0x08, 5, 1},                                      /* OC5x */
    {0xB0, 0xB3, 0x24, 0x25, 0x80, 4, 0}, {0xB0, 0xB4, 0x101, 0x102, 0x20, 6, 0},  /* OC2A/B */
    {0x44, 0x48, 0x33, 0x34, 0x20, 5, 0},                                          /* OC0B */
};
#define PORTA_2560 0x22         /* the multiplexers' select bus PA0..PA2 */

static struct {
    const char *elf, *mcu, *link, *name, *eeprom_hex;
    int channels, fd_in, fd_out, realtime;
    double supply, inductance, shunt, current_fs, voltage_fs, noise_lsb, step;
    unsigned seed;
    double disconnect_at[MAX_EVENTS], disconnect_for[MAX_EVENTS], reset_at[MAX_EVENTS];
    int disconnects, resets;
} opt = {
    .name = "board_sim", .realtime = 1, .supply = 12.0, .inductance = 4.7e-3, .shunt = 0.05,
    .current_fs = 1.0, .voltage_fs = 5.0, .noise_lsb = 0.5, .step = 1e-3, .fd_in = -1,
    .fd_out = -1,
};

static avr_t *avr;
static const pwm_map_t *pwm_map;
static int is_2560;
static uint8_t eeprom[4096];
static size_t eeprom_len;
static avr_irq_t *adc_irq[8], *uart_in;

static double current[MAX_CH];          /* inductor (wire) current, A */
static double charge[MAX_CH];           /* integral of the current over this step, A s */
static double wire_ohm[MAX_CH];         /* from the physics; NaN: open circuit */
static double t_model;                  /* board time the channel model is at, s */
static uint64_t cycles_base;            /* cycles of earlier runs (before resets) */
static int powered = 1;                 /* the link is up (a USB board: powered) */

static uint8_t tx_buf[65536];
static size_t tx_len;
static uint8_t rx_buf[65536];
static size_t rx_len, rx_pos;
static int uart_xoff;

/* request end (its closing delimiter fed to the USART) to reply end (the reply's closing
 * delimiter sent), board time: the firmware's turnaround including the reply's bytes */
#define TURNAROUNDS 65536
static double request_end = -1.0, turnaround[TURNAROUNDS];
static size_t turnarounds;
static int rx_in_frame, tx_in_frame;

static int pty_master = -1, pty_slave = -1;
static char pty_name[256];
static volatile sig_atomic_t stop;

static void vsay(const char *kind, const char *fmt, va_list ap)
{
    fprintf(stderr, "%s: %s", opt.name, kind);
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
}

static void say(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsay("", fmt, ap);
    va_end(ap);
}

static void die(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsay("error: ", fmt, ap);
    va_end(ap);
    if (opt.link)
        unlink(opt.link);
    exit(1);
}

static double board_time(void)
{
    return (double)(cycles_base + avr->cycle) / avr->frequency;
}

/* Gaussian noise (Box-Muller) from a seeded generator. */
static double gauss(void)
{
    static unsigned state;
    static int init;
    if (!init) {
        state = opt.seed * 2654435761u + 1u;
        init = 1;
    }
    state = state * 1103515245u + 12345u;
    double u1 = ((state >> 8) + 1.0) / 16777217.0;
    state = state * 1103515245u + 12345u;
    double u2 = (state >> 8) / 16777216.0;
    return sqrt(-2.0 * log(u1)) * cos(2.0 * M_PI * u2);
}

/* Duty of channel k's gate as the pins drive it: the timer's output when the compare output
 * mode is non-inverting PWM, else the port bit; 0 when the pin is not an output. */
static double duty(int k)
{
    const pwm_map_t *m = &pwm_map[k];
    if (!powered || !(avr->data[m->ddr] & (1u << m->bit)))
        return 0.0;
    if (avr->data[m->tccra] & m->com1) {
        unsigned ocr = avr->data[m->ocr];
        if (m->wide)
            ocr |= (unsigned)avr->data[m->ocr + 1] << 8;
        if (ocr > 255)
            return 1.0;
        return (ocr + 1) / 256.0;
    }
    return (avr->data[m->port] & (1u << m->bit)) ? 1.0 : 0.0;
}

/* Advance every channel's inductor current to board time t (the duty since the last update
 * is the present one: updates come at every conversion, 52 us apart). */
static void model_to(double t)
{
    double dt = t - t_model;
    if (dt <= 0.0)
        return;
    for (int k = 0; k < opt.channels; k++) {
        double r = wire_ohm[k];
        if (!isfinite(r)) {
            current[k] = 0.0;
            continue;
        }
        double total = r + opt.shunt, tau = opt.inductance / total;
        double target = duty(k) * opt.supply / total;
        double e = exp(-dt / tau);
        charge[k] += target * dt + (current[k] - target) * tau * (1.0 - e);
        current[k] = target + (current[k] - target) * e;
    }
    t_model = t;
}

/* The pin voltage as simavr's ADC takes it: simavr converts floor(mV * 1023 / 5000), the
 * datasheet's converter floor(V * 1024 / V_ref), so the value is scaled by 1024/1023. */
static uint32_t to_mv(double volts)
{
    double mv = (volts * 1000.0 + gauss() * opt.noise_lsb * 5000.0 / 1024.0) * 1024.0 / 1023.0;
    if (mv < 0.0)
        mv = 0.0;
    if (mv > 5000.0 * 1024.0 / 1023.0)
        mv = 5000.0 * 1024.0 / 1023.0;
    return (uint32_t)lround(mv);
}

/* A conversion starts: put the analog value of the selected input on its pin. */
static void adc_trigger(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    union { avr_adc_mux_t mux; uint32_t v; } e = {.v = value};
    if (e.mux.kind != ADC_MUX_SINGLE)
        return;
    unsigned src = e.mux.src;
    model_to(board_time());
    int k = -1, voltage = 0;
    if (is_2560) {              /* four 8:1 multiplexers on the select bus PA0..PA2 */
        if (src < 4) {
            k = (int)((src & 1) * 8 + (avr->data[PORTA_2560] & 7));
            voltage = src >= 2;
        }
    } else if (src < 6) {
        k = (int)(src % 3);
        voltage = src >= 3;
    }
    double volts = 0.0;
    if (k >= 0 && k < opt.channels) {
        if (voltage)
            volts = isfinite(wire_ohm[k]) ? current[k] * wire_ohm[k] * 5.0 / opt.voltage_fs : 0.0;
        else
            volts = current[k] * 5.0 / opt.current_fs;
    }
    if (src < 8)                /* simavr 1.6 keeps values for ADC0..ADC7 only */
        avr_raise_irq(adc_irq[src], to_mv(volts));
}

static void uart_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    if (tx_len < sizeof(tx_buf))
        tx_buf[tx_len++] = (uint8_t)value;
    if (value != 0) {
        tx_in_frame = 1;
    } else if (tx_in_frame) {
        tx_in_frame = 0;
        if (request_end >= 0.0 && turnarounds < TURNAROUNDS)
            turnaround[turnarounds++] = board_time() - request_end;
        request_end = -1.0;
    }
}

static void uart_xon(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq; (void)value; (void)param;
    uart_xoff = 0;
}

static void uart_xoff_cb(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq; (void)value; (void)param;
    uart_xoff = 1;
}

/* -- pty ------------------------------------------------------------------------------ */
static void link_open(void)
{
    pty_master = posix_openpt(O_RDWR | O_NOCTTY);
    if (pty_master < 0 || grantpt(pty_master) || unlockpt(pty_master))
        die("cannot create a pty: %s", strerror(errno));
    snprintf(pty_name, sizeof(pty_name), "%s", ptsname(pty_master));
    pty_slave = open(pty_name, O_RDWR | O_NOCTTY);
    if (pty_slave < 0)
        die("cannot open %s: %s", pty_name, strerror(errno));
    struct termios tio;
    tcgetattr(pty_slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(pty_slave, TCSANOW, &tio);
    fcntl(pty_master, F_SETFL, fcntl(pty_master, F_GETFL) | O_NONBLOCK);
    unlink(opt.link);
    if (symlink(pty_name, opt.link))
        die("cannot create the link %s: %s", opt.link, strerror(errno));
}

static void link_close(void)
{
    char target[256];
    ssize_t n = readlink(opt.link, target, sizeof(target) - 1);
    if (n > 0) {
        target[n] = 0;
        if (strcmp(target, pty_name) == 0)
            unlink(opt.link);
    }
    if (pty_master >= 0)
        close(pty_master);
    if (pty_slave >= 0)
        close(pty_slave);
    pty_master = pty_slave = -1;
    rx_len = rx_pos = 0;
    tx_len = 0;
}

static void link_serve(void)
{
    if (pty_master < 0) {
        tx_len = 0;
        return;
    }
    if (tx_len) {
        ssize_t n = write(pty_master, tx_buf, tx_len);
        if (n > 0 && (size_t)n < tx_len)
            memmove(tx_buf, tx_buf + n, tx_len - (size_t)n);
        if (n > 0)
            tx_len -= (size_t)n;
    }
    if (rx_pos == rx_len) {
        ssize_t n = read(pty_master, rx_buf, sizeof(rx_buf));
        rx_pos = 0;
        rx_len = n > 0 ? (size_t)n : 0;
    }
}

/* Host bytes reach the USART at the line rate the firmware set up (10 bits a byte). */
static avr_cycle_count_t uart_feed(avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)param;
    unsigned ubrr = a->data[0xC4] | (unsigned)(a->data[0xC5] & 0x0F) << 8;  /* UBRR0 */
    unsigned per_bit = (a->data[0xC0] & 0x02) ? 8u : 16u;                  /* U2X0 */
    if (rx_pos < rx_len && !uart_xoff) {
        uint8_t byte = rx_buf[rx_pos++];
        if (byte != 0) {
            rx_in_frame = 1;
        } else if (rx_in_frame) {
            rx_in_frame = 0;
            request_end = board_time() + 10.0 * per_bit * (ubrr + 1u) / a->frequency;
        }
        avr_raise_irq(uart_in, byte);
    }
    return when + 10u * per_bit * (ubrr + 1u);
}

/* -- physics link --------------------------------------------------------------------- */
static void read_exact(void *buf, size_t n)
{
    uint8_t *p = buf;
    while (n) {
        ssize_t got = read(opt.fd_in, p, n);
        if (got == 0) {
            stop = 1;               /* the physics process ended: so does the board */
            memset(p, 0, n);
            return;
        }
        if (got < 0) {
            if (errno == EINTR)
                continue;
            die("physics link: %s", strerror(errno));
        }
        p += got;
        n -= (size_t)got;
    }
}

static void write_exact(const void *buf, size_t n)
{
    const uint8_t *p = buf;
    while (n) {
        ssize_t put = write(opt.fd_out, p, n);
        if (put < 0) {
            if (errno == EINTR)
                continue;
            stop = 1;
            return;
        }
        p += put;
        n -= (size_t)put;
    }
}

/* One physics step ends at t_end: send its mean currents, and take the resistances after the
 * step before (one step stays in flight, so the physics runs alongside the AVR instead of
 * stopping it every step; the wires' resistance lags by one 1 ms step, against thermal time
 * constants of a few hundred ms). */
static void physics_step(double t_end)
{
    static int in_flight;
    model_to(t_end);
    double msg[1 + MAX_CH];
    msg[0] = t_end;
    for (int k = 0; k < opt.channels; k++) {
        msg[1 + k] = charge[k] / opt.step;
        charge[k] = 0.0;
    }
    write_exact(msg, sizeof(double) * (size_t)(1 + opt.channels));
    if (in_flight)
        read_exact(wire_ohm, sizeof(double) * (size_t)opt.channels);
    in_flight = 1;
}

/* -- the MCU -------------------------------------------------------------------------- */
static void load_eeprom(void)
{
    if (!eeprom_len)
        return;
    avr_eeprom_desc_t d = {.ee = eeprom, .offset = 0, .size = (uint32_t)eeprom_len};
    avr_ioctl(avr, AVR_IOCTL_EEPROM_SET, &d);
}

static void mcu_reset(void)
{
    cycles_base += avr->cycle;
    avr_reset(avr);
    cycles_base -= avr->cycle;      /* in case the reset does not clear the cycle counter */
    load_eeprom();
    uart_xoff = 0;
    avr_cycle_timer_register(avr, 160, uart_feed, NULL);
}

/* simavr's messages below errors (the loader's section listing) are not shown. */
static void logger(avr_t *a, const int level, const char *fmt, va_list ap)
{
    (void)a;
    if (level > LOG_ERROR)
        return;
    fprintf(stderr, "%s: simavr: ", opt.name);
    vfprintf(stderr, fmt, ap);
}

/* The MCU sleeping costs no wall time here: the main loop holds board time to the wall
 * clock itself (and serves the pty while it waits). */
static void no_sleep(avr_t *a, avr_cycle_count_t how_long)
{
    (void)a;
    (void)how_long;
}

static void mcu_init(void)
{
    avr_global_logger_set(logger);
    elf_firmware_t fw;
    memset(&fw, 0, sizeof(fw));
    if (elf_read_firmware(opt.elf, &fw))
        die("cannot read the firmware %s", opt.elf);
    avr = avr_make_mcu_by_name(opt.mcu);
    if (!avr)
        die("simavr does not know the MCU %s", opt.mcu);
    avr_init(avr);
    avr->log = LOG_ERROR;
    avr->sleep = no_sleep;
    avr->frequency = 16000000;
    avr->vcc = avr->avcc = avr->aref = 5000;
    avr_load_firmware(avr, &fw);
    avr->frequency = 16000000;
    for (int i = 0; i < 8; i++)
        adc_irq[i] = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + i);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_OUT_TRIGGER),
                            adc_trigger, NULL);
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            uart_out, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                            uart_xon, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            uart_xoff_cb, NULL);
    avr_cycle_timer_register(avr, 160, uart_feed, NULL);
    load_eeprom();
}

/* -- main ----------------------------------------------------------------------------- */
static double wall(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static int compare_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static void on_signal(int sig)
{
    (void)sig;
    stop = 1;
}

static double number(const char *text, const char *option)
{
    char *end;
    double v = strtod(text, &end);
    if (end == text || *end || !isfinite(v))
        die("%s: not a number: '%s'", option, text);
    return v;
}

static void parse(int argc, char **argv)
{
    for (int i = 1; i < argc; i++) {
        const char *o = argv[i];
        if (strcmp(o, "--as-fast-as-possible") == 0) {
            opt.realtime = 0;
            continue;
        }
        if (i + 1 >= argc)
            die("%s needs a value (see the usage at the top of board_sim.c)", o);
        const char *v = argv[++i];
        if (!strcmp(o, "--elf")) opt.elf = v;
        else if (!strcmp(o, "--mcu")) opt.mcu = v;
        else if (!strcmp(o, "--link")) opt.link = v;
        else if (!strcmp(o, "--name")) opt.name = v;
        else if (!strcmp(o, "--eeprom")) opt.eeprom_hex = v;
        else if (!strcmp(o, "--channels")) opt.channels = (int)number(v, o);
        else if (!strcmp(o, "--supply")) opt.supply = number(v, o);
        else if (!strcmp(o, "--inductance")) opt.inductance = number(v, o);
        else if (!strcmp(o, "--shunt")) opt.shunt = number(v, o);
        else if (!strcmp(o, "--current-fs")) opt.current_fs = number(v, o);
        else if (!strcmp(o, "--voltage-fs")) opt.voltage_fs = number(v, o);
        else if (!strcmp(o, "--noise-lsb")) opt.noise_lsb = number(v, o);
        else if (!strcmp(o, "--seed")) opt.seed = (unsigned)number(v, o);
        else if (!strcmp(o, "--step-us")) opt.step = number(v, o) * 1e-6;
        else if (!strcmp(o, "--physics-fds")) {
            if (sscanf(v, "%d,%d", &opt.fd_in, &opt.fd_out) != 2)
                die("--physics-fds: expected IN,OUT, got '%s'", v);
        } else if (!strcmp(o, "--disconnect") && opt.disconnects < MAX_EVENTS) {
            if (sscanf(v, "%lf:%lf", &opt.disconnect_at[opt.disconnects],
                       &opt.disconnect_for[opt.disconnects]) != 2)
                die("--disconnect: expected AT_S:FOR_S, got '%s'", v);
            opt.disconnects++;
        } else if (!strcmp(o, "--reset-at") && opt.resets < MAX_EVENTS)
            opt.reset_at[opt.resets++] = number(v, o);
        else
            die("unknown option %s", o);
    }
    if (!opt.elf || !opt.mcu || !opt.link || opt.fd_in < 0 || opt.fd_out < 0)
        die("--elf, --mcu, --link and --physics-fds are required");
    if (opt.channels < 1 || opt.channels > MAX_CH)
        die("--channels must be 1..%d", MAX_CH);
    if (!(opt.supply > 0 && opt.inductance > 0 && opt.shunt >= 0 && opt.current_fs > 0
          && opt.voltage_fs > 0 && opt.noise_lsb >= 0 && opt.step > 0))
        die("analog parameters must be positive");
    is_2560 = strcmp(opt.mcu, "atmega2560") == 0;
    if (!is_2560 && strcmp(opt.mcu, "atmega328p") != 0)
        die("--mcu must be atmega2560 or atmega328p, got '%s'", opt.mcu);
    if (opt.channels > (is_2560 ? 12 : 3))
        die("the %s board has at most %d channels", opt.mcu, is_2560 ? 12 : 3);
    pwm_map = is_2560 ? map_2560 : map_328p;
    if (opt.eeprom_hex) {
        size_t n = strlen(opt.eeprom_hex) / 2;
        if (n > sizeof(eeprom))
            die("--eeprom: too long");
        for (size_t i = 0; i < n; i++) {
            unsigned b;
            if (sscanf(opt.eeprom_hex + 2 * i, "%2x", &b) != 1)
                die("--eeprom: not hex");
            eeprom[i] = (uint8_t)b;
        }
        eeprom_len = n;
    }
}

int main(int argc, char **argv)
{
    parse(argc, argv);
    prctl(PR_SET_PDEATHSIG, SIGTERM);   /* the physics process is the parent: end with it */
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    signal(SIGPIPE, SIG_IGN);
    mcu_init();
    read_exact(wire_ohm, sizeof(double) * (size_t)opt.channels);
    link_open();
    say("listening on %s -> %s (%s image %s)", opt.link, pty_name, opt.mcu, opt.elf);
    double next_step = opt.step, next_poll = POLL_US * 1e-6;
    double wall0 = wall(), next_report = 0.0;
    int disconnected = -1;
    uint64_t poll_cycles = (uint64_t)(POLL_US * 1e-6 * avr->frequency);
    while (!stop) {
        uint64_t target = avr->cycle + poll_cycles;
        while (avr->cycle < target) {
            int state = avr_run(avr);
            if (state == cpu_Done || state == cpu_Crashed) {
                say("the firmware stopped (state %d) at t=%.6f s: reset", state, board_time());
                mcu_reset();
                break;
            }
        }
        double t = board_time();
        if (t >= next_poll) {
            link_serve();
            next_poll = t + POLL_US * 1e-6;
        }
        while (t >= next_step && !stop) {
            physics_step(next_step);
            next_step += opt.step;
        }
        for (int i = 0; i < opt.resets; i++)
            if (opt.reset_at[i] >= 0 && t >= opt.reset_at[i]) {
                say("reset at t=%.3f s", t);
                opt.reset_at[i] = -1;
                mcu_reset();
            }
        for (int i = 0; i < opt.disconnects; i++) {
            double at = opt.disconnect_at[i], end = at + opt.disconnect_for[i];
            if (disconnected < 0 && at >= 0 && t >= at && t < end) {
                link_close();
                powered = 0;
                disconnected = i;
                say("disconnect: %s removed at t=%.3f s", opt.link, t);
            } else if (disconnected == i && t >= end) {
                powered = 1;
                mcu_reset();
                link_open();
                disconnected = -1;
                opt.disconnect_at[i] = -1;
                say("disconnect over: listening on %s -> %s at t=%.3f s", opt.link, pty_name, t);
            }
        }
        if (opt.realtime) {
            double ahead = t - (wall() - wall0);
            if (ahead > AHEAD_S) {     /* wait until it leads by half as much, or a byte */
                double wait = ahead - AHEAD_S / 2;
                struct timespec ts = {(time_t)wait, (long)((wait - (time_t)wait) * 1e9)};
                struct pollfd p = {.fd = pty_master, .events = POLLIN};
                ppoll(&p, pty_master >= 0 ? 1 : 0, &ts, NULL);
            }
        }
        if (t >= next_report && getenv("BOARD_SIM_REPORT")) {
            say("t=%.3f s board, %.3f s wall", t, wall() - wall0);
            next_report = t + 1.0;
        }
    }
    double t = board_time(), w = wall() - wall0;
    link_close();
    if (turnarounds) {
        qsort(turnaround, turnarounds, sizeof(double), compare_double);
        say("request end to reply end: p50 %.0f us, p99 %.0f us board time over %zu replies",
            turnaround[turnarounds / 2] * 1e6, turnaround[turnarounds * 99 / 100] * 1e6,
            turnarounds);
    }
    say("stopped at t=%.3f s board time after %.3f s wall (%.2f x real time)", t, w,
        w > 0 ? t / w : 0.0);
    return 0;
}
