/*
 * config.h - compile-time limits of the rhino-hil board firmware core.
 *
 * Every static buffer of the core is sized here, from the limits of
 * protocol/SPEC.md (section numbers in brackets).  No heap is used anywhere.
 * A board may override the CFG_MAX_* values with -D flags (smaller boards
 * save SRAM); the static assertions in core.c check that the result still
 * fits the frame limits of the spec.
 */
#ifndef RHINO_FW_CONFIG_H
#define RHINO_FW_CONFIG_H

/* ---- protocol constants (SPEC 2.2, 3.1) --------------------------------- */
#define CFG_PROTO_MAJOR 1u          /* header version byte / HELLO proto_major [3.1] */
#define CFG_PROTO_MINOR 1u          /* INFO proto_minor: the SPEC minor this core implements [4.2] */
#define CFG_HEADER_BYTES 4u         /* version u8, type u8, seq u16 [3.1] */
#define CFG_CRC_BYTES 2u            /* CRC-16/CCITT-FALSE, little-endian [2.3] */
#define CFG_MAX_PAYLOAD 248u        /* largest payload [2.2] */
#define CFG_MAX_RAW 254u            /* header + payload + CRC, unstuffed [2.2] */
#define CFG_MAX_BODY 255u           /* largest COBS body between delimiters [2.2] */
#define CFG_MAX_WIRE 256u           /* COBS body + the 0x00 delimiter */
#define CFG_MIN_RAW 6u              /* header + CRC: anything shorter is `short` [2.4] */

/* ---- board limits -------------------------------------------------------- */
/* TELEMETRY `limits` is a u16 with two bits per motor [4.10]: at most 8 motors. */
#ifndef CFG_MAX_MOTORS
#define CFG_MAX_MOTORS 8u
#endif
/* Load-cell channels; the saturation mask of hal_sense_t is a u16. */
#ifndef CFG_MAX_CELLS
#define CFG_MAX_CELLS 8u
#endif
/* Telemetry rates listed in INFO [4.2]. */
#ifndef CFG_MAX_RATES
#define CFG_MAX_RATES 8u
#endif

/* INFO payload: 27 + 2R + 12M + 12C must be <= 248 [4.2]. */
#define CFG_INFO_MAX_PAYLOAD (27u + 2u * CFG_MAX_RATES + 12u * CFG_MAX_MOTORS + 12u * CFG_MAX_CELLS)
/* TELEMETRY payload: 26 + 6M + 2C [4.10]. */
#define CFG_TLM_MAX_PAYLOAD (26u + 6u * CFG_MAX_MOTORS + 2u * CFG_MAX_CELLS)

/* ---- timing (SPEC 5.2, 5.5) --------------------------------------------- */
#define CFG_SILENCE_PAUSE_US 1000000ul  /* streaming stops after 1 s without a valid frame [5.2] */
#define CFG_RESEND_AFTER_US 200000ul    /* lockstep re-send of the latest TELEMETRY [5.5] */
#define CFG_STALE_REANCHOR 16u          /* consecutive stale frames before re-anchoring [3.2] */
#define CFG_WATCHDOG_MIN_MS 5u          /* CONFIGURE watchdog floor [4.3] */
#define CFG_WATCHDOG_MAX_MS 2000u       /* CONFIGURE watchdog ceiling [4.3] */

/* Send times of recent TELEMETRY frames kept for turnaround_us [4.10], by seq mod this (a power
 * of 2; 8 bytes each).  A command answering a TELEMETRY older than this many periods reports
 * turnaround 0.  32 periods = 32 ms at 1 kHz; the native build uses 256, as the Python device. */
#ifndef CFG_SENT_RING
#define CFG_SENT_RING 32u
#endif

/* Suggested UART buffer sizes for a HAL (bytes).  RX: one largest frame plus
 * slack for a poll interval; TX: the answers one command can cause (INFO, a
 * NAK, an EVENT) on top of one TELEMETRY.  A HAL may choose larger ones. */
#define CFG_UART_RX_SUGGESTED 512u
#define CFG_UART_TX_SUGGESTED 512u

/* Firmware version reported in INFO `firmware` [4.2]. */
#define CFG_FW_MAJOR 0u
#define CFG_FW_MINOR 1u
#define CFG_FW_PATCH 0u

#endif /* RHINO_FW_CONFIG_H */
