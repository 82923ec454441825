/*
 * Host unit tests of the firmware's portable modules (proto, regulator, config), built with
 * the host gcc. Reads the shared protocol vectors (the files the Python codec tests read):
 *
 *     test_firmware VECTOR_DIR
 *
 * Prints one line per check group ("ok NAME count" or "FAIL NAME: why") and exits 1 on any
 * failure.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "config.h"
#include "proto.h"
#include "regulator.h"

static int failures;
static int checks;

#define CHECK(cond, ...) do { checks++; if (!(cond)) { failures++; \
    printf("FAIL %s:%d: ", __func__, __LINE__); printf(__VA_ARGS__); printf("\n"); } } while (0)

static size_t unhex(const char *s, uint8_t *out, size_t cap)
{
    if (strcmp(s, "-") == 0)
        return 0;
    size_t n = strlen(s) / 2;
    if (n > cap) {
        fprintf(stderr, "vector too long (%zu bytes)\n", n);
        exit(2);
    }
    for (size_t i = 0; i < n; i++) {
        unsigned v;
        sscanf(s + 2 * i, "%2x", &v);
        out[i] = (uint8_t)v;
    }
    return n;
}

static FILE *open_vectors(const char *dir, const char *name)
{
    char path[4096];
    snprintf(path, sizeof(path), "%s/%s", dir, name);
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "cannot open %s\n", path);
        exit(2);
    }
    return f;
}

/* "ok WHAT" when the group added no failure (the failures were printed already). */
static int failures_before;
#define report(...) do { if (failures == failures_before) { printf("ok "); printf(__VA_ARGS__); } \
    failures_before = failures; } while (0)

static char line[8192], a[4096], b[4096], c[4096], d[4096];
static uint8_t x[4096], y[4096], z[4096];

/* Feed bytes through a receiver and a board; returns the concatenated reply bytes. */
static size_t exchange(proto_rx_t *rx, board_t *board, const uint8_t *in, size_t n,
                       uint64_t now, uint8_t *out)
{
    size_t o = 0;
    for (size_t i = 0; i < n; i++) {
        proto_event_t ev;
        if (proto_rx_byte(rx, in[i], &ev)) {
            uint16_t len = board_handle(board, &ev, now);
            memcpy(out + o, board->reply, len);
            o += len;
        }
    }
    return o;
}

/* The bitwise reference of PROTOCOL.md, for random data against the byte-wise update. */
static uint16_t crc_reference(const uint8_t *p, size_t n)
{
    uint16_t crc = 0xFFFF;
    while (n--) {
        crc ^= (uint16_t)(*p++) << 8;
        for (int i = 0; i < 8; i++)
            crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
    }
    return crc;
}

static void test_crc_reference(void)
{
    srand(5);
    for (size_t n = 0; n < 600; n += 7) {
        for (size_t i = 0; i < n; i++)
            x[i] = (uint8_t)rand();
        CHECK(crc16(x, n) == crc_reference(x, n), "crc of %zu random bytes", n);
    }
    report("crc against the bitwise reference\n");
}

static void test_codec(const char *dir)
{
    FILE *f = open_vectors(dir, "codec.txt");
    int crcs = 0, cobs = 0, frames = 0;
    while (fgets(line, sizeof(line), f)) {
        if (line[0] == '#' || line[0] == '\n')
            continue;
        if (sscanf(line, "crc %4095s %4095s", a, b) == 2) {
            size_t n = unhex(a, x, sizeof(x));
            unsigned want = (unsigned)strtoul(b, NULL, 16);
            CHECK(crc16(x, n) == want, "crc of %zu bytes: %04x, want %04x", n, crc16(x, n), want);
            crcs++;
        } else if (sscanf(line, "cobs %4095s %4095s", a, b) == 2) {
            size_t n = unhex(a, x, sizeof(x)), m = unhex(b, y, sizeof(y));
            size_t got = cobs_encode(x, n, z);
            CHECK(got == m && memcmp(z, y, m) == 0, "cobs encode of %zu bytes", n);
            long back = cobs_decode(y, m, z);
            CHECK(back == (long)n && memcmp(z, x, n) == 0, "cobs decode of %zu bytes", m);
            cobs++;
        } else if (sscanf(line, "frame %4095s %4095s %4095s %4095s", a, b, c, d) == 4) {
            unsigned type = (unsigned)strtoul(a, NULL, 16);
            unsigned seq = (unsigned)strtoul(b, NULL, 10);
            size_t nb = unhex(c, x, sizeof(x)), nw = unhex(d, y, sizeof(y));
            /* the receiver accepts the frame and reports its fields */
            proto_rx_t rx;
            proto_rx_reset(&rx);
            proto_event_t ev;
            int events = 0;
            for (size_t i = 0; i < nw; i++)
                if (proto_rx_byte(&rx, y[i], &ev)) {
                    events++;
                    CHECK(ev.error == CODE_OK && ev.type == type && ev.seq == seq
                          && ev.body_len == nb && memcmp(ev.body, x, nb) == 0,
                          "frame %02x seq %u: error %u type %02x seq %u len %u",
                          type, seq, ev.error, ev.type, ev.seq, ev.body_len);
                }
            CHECK(events == 1, "frame %02x: %d events", type, events);
            frames++;
        }
    }
    fclose(f);
    CHECK(crcs >= 3 && cobs >= 5 && frames >= 5, "vectors missing");
    report("codec vectors: %d crc, %d cobs, %d frames\n", crcs, cobs, frames);
}

/* The session's wires carry no current and cannot be sensed: every channel reads 0 A, no
 * voltage, no resistance, and is open whenever it is commanded. */
static void quiet_measure(void *ctx, uint8_t k, proto_reading_t *r)
{
    (void)ctx;
    (void)k;
    r->current = 0;
    r->voltage = PROTO_VOLTAGE_INVALID;
    r->resistance = PROTO_RESISTANCE_INVALID;
    r->open = 1;
}

static void test_session(const char *dir)
{
    FILE *f = open_vectors(dir, "board_session.txt");
    board_config_t cfg;
    memset(&cfg, 0, sizeof(cfg));
    board_t board;
    proto_rx_t rx;
    proto_rx_reset(&rx);
    int steps = 0, configured = 0;
    while (fgets(line, sizeof(line), f)) {
        unsigned n, wd, bits;
        unsigned long long t;
        if (sscanf(line, "board %u %u %u %4095s %4095s", &n, &wd, &bits, a, b) == 5) {
            cfg.channels = (uint8_t)n;
            cfg.max_on = (uint8_t)n;
            cfg.default_watchdog_ms = (uint16_t)wd;
            cfg.adc_bits = (uint8_t)bits;
            memset(cfg.firmware, 0, sizeof(cfg.firmware));
            memcpy(cfg.firmware, a, strnlen(a, PROTO_FIRMWARE_ID));
            char *p = b;
            for (unsigned k = 0; k < n; k++) {
                cfg.limit[k] = (uint16_t)strtoul(p, &p, 10);
                p++;
            }
            cfg.measure = quiet_measure;
            board_init(&board, &cfg);
            configured = 1;
        } else if (sscanf(line, "at %llu %4095s %4095s", &t, a, b) == 3) {
            size_t nin = unhex(a, x, sizeof(x)), nwant = unhex(b, y, sizeof(y));
            board_tick(&board, t);
            size_t got = exchange(&rx, &board, x, nin, t, z);
            int same = got == nwant && memcmp(z, y, got) == 0;
            if (!same) {
                printf("   at %llu got ", t);
                for (size_t i = 0; i < got; i++)
                    printf("%02x", z[i]);
                printf("\n");
            }
            CHECK(same, "session step at %llu us: %zu reply bytes, want %zu", t, got, nwant);
            steps++;
        }
    }
    fclose(f);
    CHECK(configured && steps > 20, "session missing");
    report("board session: %d exchanges byte for byte\n", steps);
}

static size_t frame(uint8_t type, uint16_t seq, const uint8_t *body, size_t n, uint8_t *out)
{
    uint8_t p[128];
    p[0] = type;
    p[1] = (uint8_t)seq;
    p[2] = (uint8_t)(seq >> 8);
    p[3] = (uint8_t)n;
    p[4] = (uint8_t)(n >> 8);
    memcpy(p + 5, body, n);
    uint16_t crc = crc16(p, n + 5);
    p[n + 5] = (uint8_t)crc;
    p[n + 6] = (uint8_t)(crc >> 8);
    out[0] = 0;
    size_t m = cobs_encode(p, n + 7, out + 1);
    out[m + 1] = 0;
    return m + 2;
}

/* Decode the single reply in board.reply into its payload; returns the payload length. */
static long reply_payload(const board_t *board, uint8_t *out)
{
    return cobs_decode(board->reply + 1, board->reply_len - 2u, out);
}

static void test_relay_topology_and_limits(void)
{
    board_config_t cfg;
    memset(&cfg, 0, sizeof(cfg));
    cfg.channels = 4;
    cfg.max_on = 1;
    cfg.adc_bits = 10;
    cfg.default_watchdog_ms = 200;
    for (int k = 0; k < 4; k++)
        cfg.limit[k] = 10000;
    board_t board;
    board_init(&board, &cfg);
    proto_rx_t rx;
    proto_rx_reset(&rx);
    uint8_t hello[] = {1, 100, 0}, wire[64], out[256], p[256];
    exchange(&rx, &board, wire, frame(MSG_HELLO, 1, hello, 3, wire), 0, out);
    CHECK(board.ready, "HELLO did not make the board ready");
    /* two channels asked for: the second is cut (relay topology), the first over its limit */
    uint8_t set[] = {0x00, 0x00, 0x30, 0x75, 0x88, 0x13, 0x00, 0x00};   /* 0, 3 A, 0.5 A, 0 */
    exchange(&rx, &board, wire, frame(MSG_SET_CURRENTS, 2, set, 8, wire), 1000, out);
    CHECK(board.setpoint[1] == 10000 && board.setpoint[2] == 0 && board.setpoint[0] == 0,
          "setpoints %u %u %u", board.setpoint[0], board.setpoint[1], board.setpoint[2]);
    long n = reply_payload(&board, p);
    CHECK(n == 5 + 5 + 8 + 2 && p[0] == 0x82 && p[5] == CODE_OVER_LIMIT && p[6] == 0x06,
          "SET_ACK result %u mask %02x", p[5], p[6]);
    CHECK(board.counters[CNT_CLAMPS] == 1, "clamps %u", (unsigned)board.counters[CNT_CLAMPS]);
    /* the watchdog zeroes every channel 100 ms after the last feed, once */
    CHECK(board_tick(&board, 100999) == 0, "tripped early");
    CHECK(board_tick(&board, 101001) == 1 && board.setpoint[1] == 0, "did not trip");
    CHECK(board_tick(&board, 300000) == 0 && board.counters[CNT_WATCHDOG_TRIPS] == 1,
          "tripped twice");
    report("relay topology, limits, watchdog\n");
}

/* A buck-fed wire: mean current follows duty * V / R with the inductor's time constant. */
static double plant(double i, double duty, double volts, double ohms, double dt, double tau)
{
    double target = duty * volts / ohms;
    return target + (i - target) * exp(-dt / tau);
}

static void test_regulator(void)
{
    const double volts = 5.0, ohms = 5.6, dt = 1.0 / 4800.0, tau = 1e-3 / 5.6;
    uint16_t ki = (uint16_t)(0.3 * 16777216.0 * ohms / (volts * 1e4));
    regulator_t r;
    regulator_init(&r, ki, 6000);
    double i = 0.0;
    uint8_t pwm = 0;
    /* a step to 0.3 A settles within 1 % in 20 ms without overshooting by more than 5 % */
    regulator_set(&r, 3000);
    double peak = 0.0;
    for (int k = 0; k < 96; k++) {
        i = plant(i, pwm / 256.0, volts, ohms, dt, tau);
        pwm = regulator_current(&r, (uint16_t)lround(i * 1e4));
        if (i > peak)
            peak = i;
    }
    CHECK(fabs(i - 0.3) < 0.003, "0.3 A step reached %.4f A", i);
    CHECK(peak < 0.315, "overshoot to %.4f A", peak);
    CHECK(abs((int)regulator_mean_current(&r) - 3000) <= 30, "filtered current %u",
          regulator_mean_current(&r));
    /* resistance from the filtered values: 1.68 V / 0.3 A = 5.6 ohm */
    for (int k = 0; k < 40; k++) {          /* each voltage pairs with the next current */
        regulator_voltage(&r, 1680);
        regulator_current(&r, 3000);
    }
    uint32_t micro = regulator_resistance(&r);
    CHECK(fabs(micro * 1e-6 - 5.6) < 2e-3, "resistance %u micro-ohm", (unsigned)micro);
    CHECK(regulator_mean_voltage(&r) == 1680, "voltage %u", regulator_mean_voltage(&r));
    /* setpoint 0: no duty at all, at once */
    regulator_set(&r, 0);
    CHECK(regulator_current(&r, 3000) == 0 && r.duty == 0, "duty after setpoint 0");
    /* an over-current reading (a shorted wire) cuts the duty in the same conversion */
    regulator_set(&r, 6000);
    for (int k = 0; k < 50; k++)
        regulator_current(&r, 2000);
    CHECK(r.duty > 0, "no duty to cut");
    CHECK(regulator_current(&r, 6900) == 0 && r.duty == 0 && r.trips == 1, "over-current");
    /* an open wire: full duty, no current -> open */
    for (int k = 0; k < 2000; k++)
        regulator_current(&r, 0);
    CHECK(r.open == 1 && r.duty == REG_DUTY_FULL, "open %u duty %ld", r.open, (long)r.duty);
    regulator_current(&r, 5000);
    CHECK(r.open == 0, "open after the current came back");
    /* no sensing below 5 mA */
    regulator_init(&r, ki, 6000);
    for (int k = 0; k < 100; k++) {
        regulator_voltage(&r, 200);
        regulator_current(&r, 40);
    }
    CHECK(regulator_resistance(&r) == PROTO_RESISTANCE_INVALID, "resistance at 4 mA");
    /* the middle of each step: (counts + 1/2) * 10000 / 1024, rounded */
    CHECK(adc_to_units(1023, 10000) == 9995 && adc_to_units(512, 10000) == 5005
          && adc_to_units(0, 10000) == 5 && adc_to_units(1023, 65535) == 65503,
          "adc_to_units %u %u %u", adc_to_units(1023, 10000), adc_to_units(512, 10000),
          adc_to_units(0, 10000));
    report("regulator\n");
}

static void put16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }

static void test_config(void)
{
    uint8_t block[CONFIG_MAX_SIZE];
    memset(block, 0, sizeof(block));
    block[0] = 'S';
    block[1] = 'M';
    block[2] = CONFIG_LAYOUT;
    block[3] = 2;
    block[4] = 1;
    put16(block + 6, 150);
    put16(block + 8, 10000);
    put16(block + 10, 5000);
    put16(block + 12, 6000);
    put16(block + 14, 563);
    put16(block + 16, 30000);            /* above the hardware's 2 A: lowered to it */
    put16(block + 18, 400);
    put16(block + 20, crc16(block, 20));
    board_config_t cfg;
    config_analog_t an;
    CHECK(config_parse(block, CONFIG_SIZE(2), 20000, &cfg, &an) == 1, "valid block refused");
    CHECK(cfg.channels == 2 && cfg.max_on == 1 && cfg.default_watchdog_ms == 150
          && cfg.limit[0] == 6000 && cfg.limit[1] == 20000 && an.ki[0] == 563
          && an.current_full_scale == 10000 && an.voltage_full_scale == 5000, "fields");
    block[12] ^= 1;                      /* a flipped bit: every limit 0 */
    CHECK(config_parse(block, CONFIG_SIZE(2), 20000, &cfg, &an) == 0, "bad CRC accepted");
    CHECK(cfg.channels == BOARD_MAX_CHANNELS && cfg.limit[0] == 0 && cfg.limit[1] == 0
          && !an.valid, "fallback not safe");
    memset(block, 0xFF, sizeof(block));  /* an erased EEPROM */
    CHECK(config_parse(block, sizeof(block), 20000, &cfg, &an) == 0 && cfg.limit[0] == 0,
          "erased EEPROM accepted");
    report("config\n");
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: %s VECTOR_DIR\n", argv[0]);
        return 2;
    }
    test_crc_reference();
    test_codec(argv[1]);
    test_session(argv[1]);
    test_relay_topology_and_limits();
    test_regulator();
    test_config();
    printf("%d checks, %d failures\n", checks, failures);
    return failures ? 1 : 0;
}
