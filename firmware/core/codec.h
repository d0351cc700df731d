/*
 * codec.h - framing and message codec of protocol/SPEC.md (sections 2, 3, 4).
 *
 * Pure functions on caller buffers: CRC-16/CCITT-FALSE (2.3), COBS (2.5),
 * frame assembly (2.1), and pack/unpack of every message payload of section 4
 * in both directions (a device packs device-to-host messages and unpacks
 * host-to-device ones; the test suite drives both through ctypes).
 *
 * Capacities: SET_VOLTAGES always holds up to 122 voltages (the largest frame,
 * so that a count other than the board's is refused after the sequence check,
 * as SPEC 6.5 orders it).  INFO and TELEMETRY hold CFG_MAX_* entries in a device
 * build; with -DRH_CAP_FULL (the host side, the tests) up to 16 rates and 18
 * motors and cells.  A frame beyond a capacity is refused as `length`.
 */
#ifndef RHINO_FW_CODEC_H
#define RHINO_FW_CODEC_H

#include <stdint.h>
#include "config.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- message types (SPEC 4.0) ------------------------------------------- */
enum {
    RH_T_HELLO = 0x01,
    RH_T_CONFIGURE = 0x02,
    RH_T_ENABLE = 0x03,
    RH_T_DISABLE = 0x04,
    RH_T_SET_VOLTAGES = 0x05,
    RH_T_STOP = 0x06,
    RH_T_CLEAR = 0x07,
    RH_T_PING = 0x08,
    RH_T_INFO = 0x81,
    RH_T_PONG = 0x88,
    RH_T_TELEMETRY = 0x90,
    RH_T_ACK = 0xA0,
    RH_T_NAK = 0xA1,
    RH_T_EVENT = 0xB0
};

/* ---- NAK codes (SPEC 4.12, 6.2) ------------------------------------------ */
enum {
    RH_NAK_UNKNOWN_TYPE = 1,
    RH_NAK_BAD_LENGTH = 2,
    RH_NAK_BAD_VERSION = 3,
    RH_NAK_BAD_STATE = 4,
    RH_NAK_BAD_VALUE = 5,
    RH_NAK_STALE = 6
};

/* ---- EVENT codes and severities (SPEC 4.13) ------------------------------ */
enum {
    RH_EV_BOOT = 1,
    RH_EV_STATE_CHANGED = 2,
    RH_EV_WATCHDOG_TRIPPED = 3,
    RH_EV_STOP_LATCHED = 4,
    RH_EV_CLEARED = 5,
    RH_EV_LIMIT_HIT = 6,
    RH_EV_CELL_SATURATED = 7,
    RH_EV_STALL = 8,
    RH_EV_LINK_RESET = 9
};
enum { RH_SEV_INFO = 0, RH_SEV_WARNING = 1, RH_SEV_FAULT = 2 };

/* ---- TELEMETRY status bits (SPEC 4.10) ----------------------------------- */
#define RH_ST_ENABLED 0x0001u
#define RH_ST_STOP_LATCHED 0x0002u
#define RH_ST_FAULT_LATCHED 0x0004u
#define RH_ST_CMD_LATE 0x0008u
#define RH_ST_CLAMPED 0x0010u
#define RH_ST_LIMIT_ACTIVE 0x0020u
#define RH_ST_CELL_SATURATED 0x0040u
#define RH_ST_LOCKSTEP 0x0080u

/* ---- capacities ----------------------------------------------------------- */
#define RH_CAP_SV 122u       /* SET_VOLTAGES voltages: (248 - 4) / 2, the largest frame [4.6] */
#ifdef RH_CAP_FULL           /* a host or the tests: decode any INFO / TELEMETRY a device may send */
#define RH_CAP_RATES 16u     /* INFO rates */
#define RH_CAP_MOTORS 18u    /* INFO / TELEMETRY motors: (248 - 27 - 2) / 12 */
#define RH_CAP_CELLS 18u     /* INFO / TELEMETRY cells */
#else                        /* a device packs only its own INFO and TELEMETRY (saves SRAM) */
#define RH_CAP_RATES CFG_MAX_RATES
#define RH_CAP_MOTORS CFG_MAX_MOTORS
#define RH_CAP_CELLS CFG_MAX_CELLS
#endif

/* ---- payload structs (field names as in the SPEC layout tables) ---------- */
typedef struct { uint8_t proto_major, proto_minor; } rh_hello_t;
typedef struct { uint16_t telemetry_rate_hz, watchdog_ms; } rh_configure_t;
typedef struct {
    uint32_t telemetry_seq;
    uint8_t n;                      /* number of voltages in the frame, 1..RH_CAP_SV */
    int16_t voltages_mv[RH_CAP_SV];
} rh_set_voltages_t;
typedef struct { uint32_t token; } rh_ping_t;
typedef struct { char name[8]; uint32_t counts_per_rad_milli; } rh_motor_t;
typedef struct { char name[6]; uint32_t counts_per_gram_milli; uint16_t range_g; } rh_cell_t;
typedef struct {
    uint8_t proto_major, proto_minor, device_kind, flags;
    uint8_t firmware[3];
    uint8_t reserved;
    char serial[12];
    uint16_t voltage_limit_mv, watchdog_default_ms;
    uint8_t n_rates;
    uint16_t rates_hz[RH_CAP_RATES];
    uint8_t n_motors;
    rh_motor_t motors[RH_CAP_MOTORS];
    uint8_t n_cells;
    rh_cell_t cells[RH_CAP_CELLS];
} rh_info_t;
typedef struct { uint32_t token, device_time_us; } rh_pong_t;
typedef struct {
    uint32_t device_time_us, telemetry_seq, applied_seq, turnaround_us;
    uint16_t status, rx_errors, limits;
    uint8_t state, fault, n_motors, n_cells;
    int32_t encoder_counts[RH_CAP_MOTORS];
    int16_t applied_mv[RH_CAP_MOTORS];
    int16_t cell_raw[RH_CAP_CELLS];
} rh_telemetry_t;
typedef struct { uint8_t acked_type; uint16_t acked_seq; } rh_ack_t;
typedef struct { uint8_t rejected_type; uint16_t rejected_seq; uint8_t code; } rh_nak_t;
typedef struct {
    uint8_t code, severity, state, arg;
    uint32_t device_time_us, value;
} rh_event_t;

/** One message: its type code and the payload of that type
 *  (ENABLE, DISABLE, STOP and CLEAR have none). */
typedef struct {
    uint8_t type;
    union {
        rh_hello_t hello;
        rh_configure_t configure;
        rh_set_voltages_t set_voltages;
        rh_ping_t ping;
        rh_info_t info;
        rh_pong_t pong;
        rh_telemetry_t telemetry;
        rh_ack_t ack;
        rh_nak_t nak;
        rh_event_t event;
    } u;
} rh_msg_t;

/* ---- CRC and COBS ------------------------------------------------------- */

/** CRC-16/CCITT-FALSE of n bytes (SPEC 2.3, 2.7); rh_crc16("123456789", 9) == 0x29B1.
 *  Byte-wise shift formulation: no table (saves 512 bytes of SRAM on AVR). */
uint16_t rh_crc16(const uint8_t *p, uint16_t n);

/** Continue a CRC over more bytes (start with 0xFFFF). */
uint16_t rh_crc16_update(uint16_t crc, const uint8_t *p, uint16_t n);

/** COBS-encode n <= CFG_MAX_RAW bytes into dst (room for n + 1); returns the
 *  body length (exactly n + 1 for every legal frame, SPEC 2.5).  No delimiter. */
uint16_t rh_cobs_encode(const uint8_t *src, uint16_t n, uint8_t *dst);

/** COBS-decode a body of n bytes (no 0x00 inside) into dst (room for n);
 *  returns the decoded length, or -1 if a code byte points past the end.
 *  dst may be src: decoding in place is safe (the output never overtakes the input). */
int16_t rh_cobs_decode(const uint8_t *src, uint16_t n, uint8_t *dst);

/** rh_cobs_decode in place, checking the CRC of SPEC 2.3 in the same pass: *crc_ok is 1 when the
 *  last two decoded bytes are the CRC (little-endian) of the ones before them.  Returns the
 *  decoded length, or -1 for bad COBS. */
int16_t rh_cobs_decode_crc(uint8_t *buf, uint16_t n, uint8_t *crc_ok);

/* ---- messages ------------------------------------------------------------ */

/** 1 if `type` is in the catalogue of SPEC 4.0, else 0. */
uint8_t rh_type_known(uint8_t type);

/** 1 if `type` travels host to device (< 0x80 and known). */
uint8_t rh_type_host_to_device(uint8_t type);

/** Pack the payload of `m` into out (room for CFG_MAX_PAYLOAD); returns the
 *  payload length, or -1 if the message cannot be packed (unknown type,
 *  counts beyond the capacities or the 248-byte payload limit). */
int16_t rh_payload_pack(const rh_msg_t *m, uint8_t *out);

/** Unpack a payload of n bytes of type `type` into m.  Returns RH_UNPACK_OK,
 *  RH_UNPACK_UNKNOWN (type not in the catalogue), RH_UNPACK_LENGTH (size
 *  wrong for the type, including counts that disagree with the size, 4.0) or
 *  RH_UNPACK_RANGE (an INFO whose size fits its counts but whose counts exceed
 *  the capacities: more than 8 motors is out of range in SPEC 1.1, 6.7). */
uint8_t rh_payload_unpack(uint8_t type, const uint8_t *p, uint16_t n, rh_msg_t *m);
enum { RH_UNPACK_OK = 0, RH_UNPACK_UNKNOWN = 1, RH_UNPACK_LENGTH = 2, RH_UNPACK_RANGE = 3 };

/** Complete a frame in place: raw[0..3] get the header (version 1, type, seq),
 *  the payload must already be at raw + 4 (payload_len bytes); appends the CRC
 *  and COBS-encodes header | payload | crc into wire followed by the 0x00
 *  delimiter.  Returns the wire length (<= CFG_MAX_WIRE), or 0 if payload_len
 *  exceeds CFG_MAX_PAYLOAD.  raw needs CFG_MAX_RAW bytes, wire CFG_MAX_WIRE. */
uint16_t rh_frame_finish(uint8_t *raw, uint8_t type, uint16_t seq, uint16_t payload_len, uint8_t *wire);

/** Encode a whole message with header seq `seq` into wire (CFG_MAX_WIRE bytes);
 *  returns the wire length, or 0 if it cannot be packed.  Uses a static
 *  scratch buffer (not reentrant). */
uint16_t rh_encode(const rh_msg_t *m, uint16_t seq, uint8_t *wire);

/* little-endian helpers */
static inline void rh_put16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static inline void rh_put32(uint8_t *p, uint32_t v) {
    p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); p[2] = (uint8_t)(v >> 16); p[3] = (uint8_t)(v >> 24);
}
static inline uint16_t rh_get16(const uint8_t *p) { return (uint16_t)(p[0] | ((uint16_t)p[1] << 8)); }
static inline uint32_t rh_get32(const uint8_t *p) {
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

#ifdef __cplusplus
}
#endif

#endif /* RHINO_FW_CODEC_H */
