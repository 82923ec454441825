/* Serial board protocol, version 1: see proto.h and src/sma_hardware_interface/PROTOCOL.md. */
#include "proto.h"

#include <string.h>

#ifdef __AVR__
#include <util/crc16.h>
#endif

/* Polynomial 0x1021, not reflected, a byte at a time without a table: the bitwise
 * reference of PROTOCOL.md folded into shifts (the host tests check both agree). */
uint16_t crc16_update(uint16_t crc, uint8_t byte)
{
#ifdef __AVR__
    return _crc_xmodem_update(crc, byte);  /* avr-libc's assembly of the same polynomial */
#endif
    uint8_t x = (uint8_t)((crc >> 8) ^ byte);
    x ^= (uint8_t)(x >> 4);
    return (uint16_t)((crc << 8) ^ ((uint16_t)x << 12) ^ ((uint16_t)x << 5) ^ x);
}

uint16_t crc16(const uint8_t *data, size_t n)
{
    uint16_t crc = 0xFFFFu;
    while (n--)
        crc = crc16_update(crc, *data++);
    return crc;
}

size_t cobs_encode(const uint8_t *in, size_t n, uint8_t *out)
{
    size_t code_at = 0, o = 1;
    uint8_t code = 1;
    for (size_t i = 0; i < n; i++) {
        if (in[i] == 0) {
            out[code_at] = code;
            code_at = o++;
            code = 1;
        } else {
            out[o++] = in[i];
            if (++code == 0xFF) {
                out[code_at] = code;
                code_at = o++;
                code = 1;
            }
        }
    }
    out[code_at] = code;
    return o;
}

long cobs_decode(const uint8_t *in, size_t n, uint8_t *out)
{
    size_t i = 0, o = 0;
    while (i < n) {
        uint8_t code = in[i];
        if (code == 0 || i + code > n)
            return -1;
        for (size_t k = 1; k < code; k++) {
            if (in[i + k] == 0)
                return -1;
            out[o++] = in[i + k];
        }
        i += code;
        if (code != 0xFF && i < n)
            out[o++] = 0;
    }
    return (long)o;
}

/* -- streaming receiver ------------------------------------------------------------------- */

void proto_rx_reset(proto_rx_t *rx)
{
    rx->encoded = 0;
    rx->decoded = 0;
    rx->remaining = 0;
    rx->zero_pending = 0;
    rx->overflow = 0;
    rx->crc = 0xFFFFu;
}

static void rx_emit(proto_rx_t *rx, uint8_t byte)
{
    uint16_t pos = rx->decoded;
    if (pos < PROTO_HEADER)
        rx->head[pos] = byte;
    else if (pos - PROTO_HEADER < PROTO_RX_BODY)
        rx->body[pos - PROTO_HEADER] = byte;
    if (pos >= 2) {
        rx->crc = crc16_update(rx->crc, rx->tail[0]);
        rx->tail[0] = rx->tail[1];
        rx->tail[1] = byte;
    } else {
        rx->tail[pos] = byte;
    }
    rx->decoded = (uint16_t)(pos + 1);
}

static int rx_finish(proto_rx_t *rx, proto_event_t *ev)
{
    ev->type = 0;
    ev->seq = PROTO_SEQ_UNKNOWN;
    ev->body_len = 0;
    ev->body = rx->body;
    if (rx->overflow || rx->remaining)
        ev->error = CODE_BAD_FRAMING;
    else if (rx->decoded < PROTO_HEADER + PROTO_CRC)
        ev->error = CODE_BAD_LENGTH;
    else if (rx->crc != (uint16_t)(rx->tail[0] | (uint16_t)rx->tail[1] << 8))
        ev->error = CODE_BAD_CRC;
    else {
        uint16_t len = (uint16_t)(rx->head[3] | (uint16_t)rx->head[4] << 8);
        ev->type = rx->head[0];
        ev->seq = (uint16_t)(rx->head[1] | (uint16_t)rx->head[2] << 8);
        ev->body_len = (uint16_t)(rx->decoded - PROTO_HEADER - PROTO_CRC);
        ev->error = len == ev->body_len ? CODE_OK : CODE_BAD_LENGTH;
    }
    proto_rx_reset(rx);
    return 1;
}

int proto_rx_byte(proto_rx_t *rx, uint8_t byte, proto_event_t *ev)
{
    if (byte == 0) {
        if (rx->encoded == 0 && !rx->overflow)
            return 0;                       /* empty chunk: two adjacent delimiters */
        return rx_finish(rx, ev);
    }
    if (rx->overflow)
        return 0;
    if (++rx->encoded > PROTO_MAX_ENCODED) {
        rx->overflow = 1;
        return 0;
    }
    if (rx->remaining == 0) {               /* a code byte */
        if (rx->zero_pending)
            rx_emit(rx, 0);
        rx->remaining = (uint8_t)(byte - 1);
        rx->zero_pending = byte != 0xFF;
    } else {
        rx_emit(rx, byte);
        rx->remaining--;
    }
    return 0;
}

/* -- replies ------------------------------------------------------------------------------ */

typedef struct {
    uint8_t buf[PROTO_TX_PAYLOAD];
    uint16_t n;
} payload_t;

static void put8(payload_t *p, uint8_t v) { p->buf[p->n++] = v; }
static void put16(payload_t *p, uint16_t v) { put8(p, (uint8_t)v); put8(p, (uint8_t)(v >> 8)); }
static void put32(payload_t *p, uint32_t v) { put16(p, (uint16_t)v); put16(p, (uint16_t)(v >> 16)); }
static void put64(payload_t *p, uint64_t v) { put32(p, (uint32_t)v); put32(p, (uint32_t)(v >> 32)); }

static void begin(payload_t *p, uint8_t type, uint16_t seq)
{
    p->n = 0;
    put8(p, type);
    put16(p, seq);
    put16(p, 0);                            /* len, filled by finish() */
}

static uint16_t finish(board_t *b, payload_t *p)
{
    uint16_t len = (uint16_t)(p->n - PROTO_HEADER);
    p->buf[3] = (uint8_t)len;
    p->buf[4] = (uint8_t)(len >> 8);
    put16(p, crc16(p->buf, p->n));
    b->reply[0] = 0;
    size_t n = cobs_encode(p->buf, p->n, b->reply + 1);
    b->reply[n + 1] = 0;
    b->reply_len = (uint16_t)(n + 2);
    return b->reply_len;
}

static uint16_t reply_error(board_t *b, uint8_t code, uint8_t type, uint16_t seq,
                            uint16_t detail)
{
    payload_t p;
    begin(&p, MSG_ERROR, seq);
    put8(&p, code);
    put8(&p, type);
    put16(&p, detail);
    return finish(b, &p);
}

/* -- board -------------------------------------------------------------------------------- */

void board_init(board_t *b, const board_config_t *cfg)
{
    memset(b, 0, sizeof(*b));
    b->cfg = *cfg;
    board_reset(b, 0, 0);
}

void board_reset(board_t *b, uint64_t now_us, int keep_counters)
{
    b->ready = 0;
    b->tripped = 0;
    b->clamped_mask = 0;
    b->watchdog_ms = b->cfg.default_watchdog_ms;
    b->last_feed_us = (uint32_t)now_us;
    memset(b->setpoint, 0, sizeof(b->setpoint));
    b->cache_valid = 0;
    if (!keep_counters)
        memset(b->counters, 0, sizeof(b->counters));
}

uint8_t board_flags(const board_t *b)
{
    uint8_t f = 0;
    if (b->ready)
        f |= BOARD_READY;
    if (b->tripped)
        f |= BOARD_TRIPPED;
    if (b->clamped_mask)
        f |= BOARD_CLAMPED;
    return f;
}

int board_tick(board_t *b, uint64_t now_us)
{
    if (!b->ready || b->tripped)
        return 0;
    if ((uint32_t)((uint32_t)now_us - b->last_feed_us) <= (uint32_t)b->watchdog_ms * 1000ul)
        return 0;
    b->tripped = 1;
    memset(b->setpoint, 0, sizeof(b->setpoint));
    b->counters[CNT_WATCHDOG_TRIPS]++;
    return 1;
}

static uint8_t channel_flags(const board_t *b, uint8_t k, const proto_reading_t *r)
{
    uint8_t f = 0;
    if (b->clamped_mask & ((uint32_t)1 << k))
        f |= CHAN_CLAMPED;
    if (r->open && b->setpoint[k] > PROTO_OPEN_MIN_UNITS)
        f |= CHAN_OPEN;
    if (r->resistance == PROTO_RESISTANCE_INVALID)
        f |= CHAN_NO_SENSE;
    return f;
}

static void read_channel(const board_t *b, uint8_t k, proto_reading_t *r)
{
    r->current = 0;
    r->voltage = PROTO_VOLTAGE_INVALID;
    r->resistance = PROTO_RESISTANCE_INVALID;
    r->open = 0;
    if (b->cfg.measure)
        b->cfg.measure(b->cfg.measure_ctx, k, r);
}

static uint16_t handle_hello(board_t *b, const proto_event_t *ev, uint64_t now_us)
{
    uint8_t version = ev->body[0];
    uint16_t wd = (uint16_t)(ev->body[1] | (uint16_t)ev->body[2] << 8);
    uint8_t result = CODE_OK;
    if (version != PROTO_VERSION)
        result = CODE_BAD_VERSION;
    else if (wd && (wd < PROTO_WATCHDOG_MIN_MS || wd > PROTO_WATCHDOG_MAX_MS))
        result = CODE_BAD_VALUE;
    if (result == CODE_OK) {
        board_reset(b, now_us, 1);
        b->ready = 1;
        b->watchdog_ms = wd ? wd : b->cfg.default_watchdog_ms;
    }
    payload_t p;
    begin(&p, MSG_HELLO | MSG_REPLY, ev->seq);
    put8(&p, result);
    put8(&p, PROTO_VERSION);
    put8(&p, b->cfg.channels);
    put8(&p, b->cfg.adc_bits);
    put16(&p, b->watchdog_ms);
    for (uint8_t i = 0; i < PROTO_FIRMWARE_ID; i++)
        put8(&p, (uint8_t)b->cfg.firmware[i]);
    for (uint8_t k = 0; k < b->cfg.channels; k++)
        put16(&p, b->cfg.limit[k]);
    return finish(b, &p);
}

static uint16_t handle_set(board_t *b, const proto_event_t *ev, uint64_t now_us)
{
    uint16_t n = (uint16_t)(ev->body_len / 2u);
    if (!b->ready)
        return reply_error(b, CODE_NOT_READY, MSG_SET_CURRENTS, ev->seq, 0);
    if (n != b->cfg.channels) {
        b->counters[CNT_BAD_LENGTH]++;
        return reply_error(b, CODE_BAD_LENGTH, MSG_SET_CURRENTS, ev->seq, n);
    }
    uint32_t mask = 0;
    uint8_t on = 0;
    for (uint8_t k = 0; k < n; k++) {
        uint16_t want = (uint16_t)(ev->body[2 * k] | (uint16_t)ev->body[2 * k + 1] << 8);
        uint16_t lim = b->cfg.limit[k];
        if (want > lim) {
            want = lim;
            mask |= (uint32_t)1 << k;
        }
        if (want) {
            /* relay topology: the channels after the first max_on carrying current get 0 */
            if (on >= b->cfg.max_on) {
                want = 0;
                mask |= (uint32_t)1 << k;
            } else {
                on++;
            }
        }
        b->setpoint[k] = want;
    }
    b->clamped_mask = mask;
    if (mask)
        b->counters[CNT_CLAMPS]++;
    b->last_feed_us = (uint32_t)now_us;
    b->tripped = 0;
    payload_t p;
    begin(&p, MSG_SET_CURRENTS | MSG_REPLY, ev->seq);
    put8(&p, mask ? CODE_OVER_LIMIT : CODE_OK);
    put32(&p, mask);
    for (uint8_t k = 0; k < n; k++)
        put16(&p, b->setpoint[k]);
    return finish(b, &p);
}

static uint16_t handle_sample(board_t *b, const proto_event_t *ev, uint64_t now_us)
{
    payload_t p;
    begin(&p, MSG_SAMPLE | MSG_REPLY, ev->seq);
    put64(&p, now_us);
    put8(&p, board_flags(b));
    for (uint8_t k = 0; k < b->cfg.channels; k++) {
        proto_reading_t r;
        read_channel(b, k, &r);
        put16(&p, r.current);
        put16(&p, r.voltage);
        put32(&p, r.resistance);
        put8(&p, channel_flags(b, k, &r));
    }
    return finish(b, &p);
}

static uint16_t handle_status(board_t *b, const proto_event_t *ev, uint64_t now_us)
{
    payload_t p;
    begin(&p, MSG_STATUS | MSG_REPLY, ev->seq);
    put8(&p, board_flags(b));
    put16(&p, b->watchdog_ms);
    put64(&p, now_us);
    for (uint8_t i = 0; i < CNT_COUNT; i++)
        put32(&p, b->counters[i]);
    for (uint8_t k = 0; k < b->cfg.channels; k++) {
        proto_reading_t r;
        read_channel(b, k, &r);
        put8(&p, channel_flags(b, k, &r));
    }
    return finish(b, &p);
}

static uint16_t handle_request(board_t *b, const proto_event_t *ev, uint64_t now_us)
{
    uint8_t type = ev->type;
    uint16_t len = ev->body_len;
    if (type < MSG_HELLO || type > MSG_STATUS) {
        b->counters[CNT_UNKNOWN_TYPE]++;
        return reply_error(b, CODE_UNKNOWN_TYPE, type, ev->seq, 0);
    }
    int size_ok;
    if (type == MSG_HELLO)
        size_ok = len == 3;
    else if (type == MSG_SET_CURRENTS)
        size_ok = len >= 2 && len % 2 == 0 && len <= PROTO_RX_BODY;
    else
        size_ok = len == 0;
    if (!size_ok) {
        b->counters[CNT_BAD_LENGTH]++;
        return reply_error(b, CODE_BAD_LENGTH, type, ev->seq, 0);
    }
    switch (type) {
    case MSG_HELLO:
        return handle_hello(b, ev, now_us);
    case MSG_SET_CURRENTS:
        return handle_set(b, ev, now_us);
    case MSG_SAMPLE:
        return handle_sample(b, ev, now_us);
    case MSG_KEEPALIVE: {
        payload_t p;
        begin(&p, MSG_KEEPALIVE | MSG_REPLY, ev->seq);
        if (b->ready)
            b->last_feed_us = (uint32_t)now_us;
        put8(&p, b->ready ? CODE_OK : CODE_NOT_READY);
        return finish(b, &p);
    }
    default:
        return handle_status(b, ev, now_us);
    }
}

uint16_t board_handle(board_t *b, const proto_event_t *ev, uint64_t now_us)
{
    if (ev->error != CODE_OK) {
        static const uint8_t counter[] = {
            [CODE_BAD_CRC] = CNT_BAD_CRC, [CODE_BAD_LENGTH] = CNT_BAD_LENGTH,
            [CODE_BAD_FRAMING] = CNT_BAD_FRAMING};
        if (ev->error < sizeof(counter))
            b->counters[counter[ev->error]]++;
        return reply_error(b, ev->error, ev->type, ev->seq, 0);
    }
    b->counters[CNT_RX_FRAMES]++;
    uint16_t kept = ev->body_len < PROTO_RX_BODY ? ev->body_len : PROTO_RX_BODY;
    if (b->cache_valid && b->cache_type == ev->type && b->cache_seq == ev->seq
            && b->cache_len == ev->body_len && memcmp(b->cache_body, ev->body, kept) == 0) {
        b->counters[CNT_DUPLICATES]++;
        return b->reply_len;
    }
    uint16_t n = handle_request(b, ev, now_us);
    b->cache_valid = 1;
    b->cache_type = ev->type;
    b->cache_seq = ev->seq;
    b->cache_len = ev->body_len;
    memcpy(b->cache_body, ev->body, kept);
    return n;
}
