/*
 * Serial board protocol, version 1 (src/sma_hardware_interface/PROTOCOL.md): CRC, COBS, a streaming frame
 * receiver and the board's request handling (handshake, limits, watchdog, reply cache).
 *
 * Portable C99 with no hardware access: the AVR main and the host unit tests both link it.
 * Currents are in 0.1 mA units, voltages in mV, resistances in micro-ohm, time in microseconds.
 */
#ifndef SMA_PROTO_H
#define SMA_PROTO_H

#include <stddef.h>
#include <stdint.h>

#ifndef BOARD_MAX_CHANNELS
#define BOARD_MAX_CHANNELS 12
#endif

#define PROTO_VERSION 1
#define PROTO_MAX_PAYLOAD 1024u          /* payload bytes a receiver accepts */
#define PROTO_MAX_ENCODED 1030u          /* the same, COBS-encoded */
#define PROTO_HEADER 5u
#define PROTO_CRC 2u
#define PROTO_RX_BODY 64u                /* largest request body: SET_CURRENTS of 32 channels */
#define PROTO_FIRMWARE_ID 16u
#define PROTO_SEQ_UNKNOWN 0xFFFFu
#define PROTO_VOLTAGE_INVALID 0xFFFFu
#define PROTO_RESISTANCE_INVALID 0xFFFFFFFFul
#define PROTO_WATCHDOG_MIN_MS 10u
#define PROTO_WATCHDOG_MAX_MS 60000u
#define PROTO_OPEN_MIN_UNITS 10u         /* 1 mA: below it a channel is never flagged open */

/* A bound on every reply payload: SAMPLE_REPLY has a 9 + 9 n body, STATUS_REPLY 43 + n,
 * HELLO_ACK 22 + 2 n; the wire size adds COBS and the delimiters. */
#define PROTO_TX_PAYLOAD (PROTO_HEADER + 43u + 9u * BOARD_MAX_CHANNELS + PROTO_CRC)
#define PROTO_TX_WIRE (PROTO_TX_PAYLOAD + PROTO_TX_PAYLOAD / 254u + 3u)

enum proto_type {
    MSG_HELLO = 0x01, MSG_SET_CURRENTS = 0x02, MSG_SAMPLE = 0x03, MSG_KEEPALIVE = 0x04,
    MSG_STATUS = 0x05, MSG_REPLY = 0x80, MSG_ERROR = 0xFF
};

enum proto_code {
    CODE_OK = 0, CODE_BAD_CRC = 1, CODE_BAD_LENGTH = 2, CODE_UNKNOWN_TYPE = 3,
    CODE_OVER_LIMIT = 4, CODE_NOT_READY = 5, CODE_BAD_VERSION = 6, CODE_BAD_VALUE = 7,
    CODE_BAD_FRAMING = 8
};

enum { BOARD_READY = 0x01, BOARD_TRIPPED = 0x02, BOARD_CLAMPED = 0x04 };
enum { CHAN_OPEN = 0x01, CHAN_CLAMPED = 0x02, CHAN_NO_SENSE = 0x04 };

/* STATUS_REPLY counters, in wire order. */
enum {
    CNT_RX_FRAMES, CNT_BAD_CRC, CNT_BAD_LENGTH, CNT_UNKNOWN_TYPE, CNT_BAD_FRAMING, CNT_CLAMPS,
    CNT_WATCHDOG_TRIPS, CNT_DUPLICATES, CNT_COUNT
};

uint16_t crc16_update(uint16_t crc, uint8_t byte);
uint16_t crc16(const uint8_t *data, size_t n);

/* COBS of n bytes into out (no delimiters); returns the encoded length (<= n + n/254 + 1). */
size_t cobs_encode(const uint8_t *in, size_t n, uint8_t *out);
/* Inverse of cobs_encode; returns the decoded length, or -1 on invalid input. */
long cobs_decode(const uint8_t *in, size_t n, uint8_t *out);

/* One received chunk, as the streaming receiver reports it. */
typedef struct {
    uint8_t error;          /* CODE_OK for a frame, else the error code */
    uint8_t type;           /* 0 when it cannot be trusted */
    uint16_t seq;           /* PROTO_SEQ_UNKNOWN when it cannot be trusted */
    uint16_t body_len;      /* body bytes in the frame (only the first PROTO_RX_BODY kept) */
    const uint8_t *body;
} proto_event_t;

/* Streaming receiver: decodes COBS and checks the CRC byte by byte, keeping only the header
 * and the first PROTO_RX_BODY body bytes, so a board with little RAM accepts every chunk of
 * up to PROTO_MAX_ENCODED bytes as the protocol requires. */
typedef struct {
    uint16_t encoded;       /* encoded bytes of the chunk so far */
    uint16_t decoded;       /* decoded bytes so far */
    uint8_t remaining;      /* data bytes left in the current COBS block */
    uint8_t zero_pending;   /* the block ended with an implied zero not yet emitted */
    uint8_t overflow;
    uint8_t tail[2];        /* the last two decoded bytes (the CRC once the chunk ends) */
    uint16_t crc;           /* CRC of the decoded bytes before the last two */
    uint8_t head[PROTO_HEADER];
    uint8_t body[PROTO_RX_BODY];
} proto_rx_t;

void proto_rx_reset(proto_rx_t *rx);
/* Feed one byte; returns 1 and fills ev when it completed a non-empty chunk. */
int proto_rx_byte(proto_rx_t *rx, uint8_t byte, proto_event_t *ev);

/* What the board's hardware reports for one channel. */
typedef struct {
    uint16_t current;       /* measured, 0.1 mA */
    uint16_t voltage;       /* measured across the wire, mV (PROTO_VOLTAGE_INVALID: none) */
    uint32_t resistance;    /* micro-ohm (PROTO_RESISTANCE_INVALID: not measurable) */
    uint8_t open;           /* the source cannot drive the commanded current */
} proto_reading_t;

typedef void (*proto_measure_fn)(void *ctx, uint8_t channel, proto_reading_t *out);

/* Fixed board configuration (from the EEPROM on the AVR). */
typedef struct {
    uint8_t channels;                       /* 1 .. BOARD_MAX_CHANNELS */
    uint8_t max_on;                         /* channels that may carry current at once */
    uint8_t adc_bits;
    uint16_t default_watchdog_ms;
    uint16_t limit[BOARD_MAX_CHANNELS];     /* 0.1 mA; commands above are clamped */
    char firmware[PROTO_FIRMWARE_ID];       /* NUL-padded id */
    proto_measure_fn measure;
    void *measure_ctx;
} board_config_t;

typedef struct {
    board_config_t cfg;
    uint8_t ready;
    uint8_t tripped;
    uint32_t clamped_mask;
    uint16_t watchdog_ms;
    uint32_t last_feed_us;                  /* low 32 bits of the time of the last feed */
    uint16_t setpoint[BOARD_MAX_CHANNELS];  /* applied currents after the limits, 0.1 mA */
    uint32_t counters[CNT_COUNT];
    /* last request and its reply (retransmissions are answered from here) */
    uint8_t cache_valid;
    uint8_t cache_type;
    uint16_t cache_seq;
    uint16_t cache_len;
    uint8_t cache_body[PROTO_RX_BODY];
    uint16_t reply_len;
    uint8_t reply[PROTO_TX_WIRE];           /* wire bytes of the last reply */
} board_t;

/* Power-on state: not ready, every channel at zero, the default watchdog. Counters are kept
 * when keep_counters is set (a HELLO), cleared otherwise (power-up). */
void board_init(board_t *b, const board_config_t *cfg);
void board_reset(board_t *b, uint64_t now_us, int keep_counters);

/* Handle one receiver event at board time now_us; returns the number of wire bytes of the
 * reply in b->reply (every event gets exactly one reply). */
uint16_t board_handle(board_t *b, const proto_event_t *ev, uint64_t now_us);

/* Run the watchdog at board time now_us; returns 1 when it tripped now (channels zeroed). */
int board_tick(board_t *b, uint64_t now_us);

uint8_t board_flags(const board_t *b);

#endif
