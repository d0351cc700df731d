"""ctypes mirror of the firmware core's structs (``firmware/core/*.h``) and the test HAL.

``firmware/build/lib/librhinofw.so`` (``make -C firmware lib``) is the portable core linked
with ``firmware/tests/hal_test.c``, a HAL made of variables: the tests set the clock, the
received bytes and the sensors, run the core, and read what it sent and drove.  The layout
checks in :func:`load` compare every struct size with the C compiler's.
"""

from __future__ import annotations

import ctypes as C
from pathlib import Path
from typing import Any

FIRMWARE_DIR = Path(__file__).resolve().parents[2] / "firmware"
LIB_PATH = FIRMWARE_DIR / "build" / "lib" / "librhinofw.so"

MAX_MOTORS = 8  # CFG_MAX_MOTORS
MAX_CELLS = 8  # CFG_MAX_CELLS
MAX_RATES = 8  # CFG_MAX_RATES
CAP_SV, CAP_RATES, CAP_MOTORS, CAP_CELLS = 122, 16, 18, 18  # RH_CAP_* (the library is built with RH_CAP_FULL)
REJ_NAMES = ("empty", "oversize", "cobs", "short", "crc", "version", "unknown", "direction", "length",
             "duplicate", "stale", "range", "layout")  # fmt: skip
"""RH_REJ_* in order (SPEC 6.6), the names of protocol.decoder.REJECT_REASONS (1.1 adds range, layout)."""
REF_NAMES = ("version", "length", "bad_state", "bad_value", "stale_command", "throttled")
"""CORE_REF_*: the device's own refusals (SPEC 1.1, 6.6)."""
ACCEPT = {"device": 0, "host": 1, "any": 2}
RX_NONE, RX_FRAME, RX_REJECTED = 0, 1, 2


class MotorDesc(C.Structure):
    _fields_ = [("name", C.c_char * 8), ("counts_per_rad_milli", C.c_uint32)]


class CellDesc(C.Structure):
    _fields_ = [("name", C.c_char * 6), ("counts_per_gram_milli", C.c_uint32), ("range_g", C.c_uint16)]


class Board(C.Structure):
    _fields_ = [
        ("device_kind", C.c_uint8), ("lockstep", C.c_uint8), ("serial", C.c_char * 12),
        ("voltage_limit_mv", C.c_uint16), ("watchdog_default_ms", C.c_uint16),
        ("initial_watchdog_ms", C.c_uint16), ("initial_rate_hz", C.c_uint16),
        ("n_rates", C.c_uint8), ("rates_hz", C.c_uint16 * MAX_RATES),
        ("n_motors", C.c_uint8), ("motors", MotorDesc * MAX_MOTORS),
        ("n_cells", C.c_uint8), ("cells", CellDesc * MAX_CELLS),
    ]  # fmt: skip


class Sense(C.Structure):
    _fields_ = [
        ("encoder_counts", C.c_int32 * MAX_MOTORS), ("cell_raw", C.c_int16 * MAX_CELLS),
        ("cell_fresh", C.c_uint16), ("cell_saturated", C.c_uint16), ("limits", C.c_uint16),
    ]  # fmt: skip


class Hello(C.Structure):
    _fields_ = [("proto_major", C.c_uint8), ("proto_minor", C.c_uint8)]


class Configure(C.Structure):
    _fields_ = [("telemetry_rate_hz", C.c_uint16), ("watchdog_ms", C.c_uint16)]


class SetVoltages(C.Structure):
    _fields_ = [("telemetry_seq", C.c_uint32), ("n", C.c_uint8), ("voltages_mv", C.c_int16 * CAP_SV)]


class Ping(C.Structure):
    _fields_ = [("token", C.c_uint32)]


class Motor(C.Structure):
    _fields_ = [("name", C.c_char * 8), ("counts_per_rad_milli", C.c_uint32)]


class Cell(C.Structure):
    _fields_ = [("name", C.c_char * 6), ("counts_per_gram_milli", C.c_uint32), ("range_g", C.c_uint16)]


class InfoS(C.Structure):
    _fields_ = [
        ("proto_major", C.c_uint8), ("proto_minor", C.c_uint8), ("device_kind", C.c_uint8), ("flags", C.c_uint8),
        ("firmware", C.c_uint8 * 3), ("reserved", C.c_uint8), ("serial", C.c_char * 12),
        ("voltage_limit_mv", C.c_uint16), ("watchdog_default_ms", C.c_uint16),
        ("n_rates", C.c_uint8), ("rates_hz", C.c_uint16 * CAP_RATES),
        ("n_motors", C.c_uint8), ("motors", Motor * CAP_MOTORS),
        ("n_cells", C.c_uint8), ("cells", Cell * CAP_CELLS),
    ]  # fmt: skip


class Pong(C.Structure):
    _fields_ = [("token", C.c_uint32), ("device_time_us", C.c_uint32)]


class TelemetryS(C.Structure):
    _fields_ = [
        ("device_time_us", C.c_uint32), ("telemetry_seq", C.c_uint32), ("applied_seq", C.c_uint32),
        ("turnaround_us", C.c_uint32), ("status", C.c_uint16), ("rx_errors", C.c_uint16), ("limits", C.c_uint16),
        ("state", C.c_uint8), ("fault", C.c_uint8), ("n_motors", C.c_uint8), ("n_cells", C.c_uint8),
        ("encoder_counts", C.c_int32 * CAP_MOTORS), ("applied_mv", C.c_int16 * CAP_MOTORS),
        ("cell_raw", C.c_int16 * CAP_CELLS),
    ]  # fmt: skip


class Ack(C.Structure):
    _fields_ = [("acked_type", C.c_uint8), ("acked_seq", C.c_uint16)]


class Nak(C.Structure):
    _fields_ = [("rejected_type", C.c_uint8), ("rejected_seq", C.c_uint16), ("code", C.c_uint8)]


class EventS(C.Structure):
    _fields_ = [
        ("code", C.c_uint8), ("severity", C.c_uint8), ("state", C.c_uint8), ("arg", C.c_uint8),
        ("device_time_us", C.c_uint32), ("value", C.c_uint32),
    ]  # fmt: skip


class MsgUnion(C.Union):
    _fields_ = [
        ("hello", Hello), ("configure", Configure), ("set_voltages", SetVoltages), ("ping", Ping),
        ("info", InfoS), ("pong", Pong), ("telemetry", TelemetryS), ("ack", Ack), ("nak", Nak), ("event", EventS),
    ]  # fmt: skip


class Msg(C.Structure):
    _fields_ = [("type", C.c_uint8), ("u", MsgUnion)]


class Rx(C.Structure):
    _fields_ = [
        ("accept", C.c_uint8), ("track_seq", C.c_uint8), ("discarding", C.c_uint8), ("has_last", C.c_uint8),
        ("len", C.c_uint16), ("last_seq", C.c_uint16), ("stale_run", C.c_uint8), ("reason", C.c_uint8),
        ("type", C.c_uint8), ("expect_motors", C.c_uint8), ("expect_cells", C.c_uint8), ("seq", C.c_uint16),
        ("rejected", C.c_uint32 * len(REJ_NAMES)), ("accepted", C.c_uint32), ("valid", C.c_uint32),
        ("lost", C.c_uint32), ("buf", C.c_uint8 * 255),
        ("msg", Msg),
    ]  # fmt: skip


class Stats(C.Structure):
    _fields_ = [
        ("rejects", C.c_uint32 * len(REJ_NAMES)),
        ("naks_sent", C.c_uint32),
        ("refused", C.c_uint32),
        ("refusals", C.c_uint32 * len(REF_NAMES)),
        ("frames_accepted", C.c_uint32),
        ("lost", C.c_uint32),
        ("telemetry_sent", C.c_uint32),
        ("tx_dropped", C.c_uint32),
        ("ticks", C.c_uint32),
        ("late_cycles", C.c_uint32),
        ("bytes_in", C.c_uint32),
        ("bytes_out", C.c_uint32),
    ]


_SIGS: dict[str, tuple[Any, list[Any]]] = {
    "rh_crc16": (C.c_uint16, [C.c_char_p, C.c_uint16]),
    "rh_cobs_encode": (C.c_uint16, [C.c_char_p, C.c_uint16, C.c_void_p]),
    "rh_cobs_decode": (C.c_int16, [C.c_char_p, C.c_uint16, C.c_void_p]),
    "rh_cobs_decode_crc": (C.c_int16, [C.c_void_p, C.c_uint16, C.POINTER(C.c_uint8)]),
    "rh_payload_pack": (C.c_int16, [C.POINTER(Msg), C.c_void_p]),
    "rh_payload_unpack": (C.c_uint8, [C.c_uint8, C.c_char_p, C.c_uint16, C.POINTER(Msg)]),
    "rh_encode": (C.c_uint16, [C.POINTER(Msg), C.c_uint16, C.c_void_p]),
    "rh_rx_init": (None, [C.POINTER(Rx), C.c_uint8, C.c_uint8]),
    "rh_rx_push": (C.c_uint8, [C.POINTER(Rx), C.c_uint8]),
    "rh_rx_expect_counts": (None, [C.POINTER(Rx), C.c_uint8, C.c_uint8]),
    "core_command_is_current": (C.c_uint8, [C.c_uint32, C.c_uint32, C.c_uint32, C.c_uint32]),
    "core_init": (None, []),
    "core_run": (None, [C.c_uint32]),
    "core_next_deadline_us": (C.c_uint32, [C.POINTER(C.c_uint8)]),
    "core_state": (C.c_uint8, []),
    "core_fault": (C.c_uint8, []),
    "core_telemetry_seq": (C.c_uint32, []),
    "core_rx_errors": (C.c_uint16, []),
    "core_stats": (C.POINTER(Stats), []),
    "hal_test_board": (C.POINTER(Board), []),
    "hal_test_set_time": (None, [C.c_uint32]),
    "hal_test_set_sense": (None, [C.POINTER(Sense)]),
    "hal_test_set_tx_free": (None, [C.c_uint16]),
    "hal_test_feed": (C.c_uint32, [C.c_char_p, C.c_uint32]),
    "hal_test_take": (C.c_uint32, [C.c_void_p, C.c_uint32]),
    "hal_test_motors": (C.POINTER(C.c_int16), []),
    "hal_test_motors_calls": (C.c_uint32, []),
    "hal_test_sense_calls": (C.c_uint32, []),
    "hal_test_reset": (None, []),
    "hal_test_sizeof_board": (C.c_uint32, []),
    "hal_test_sizeof_sense": (C.c_uint32, []),
    "hal_test_sizeof_msg": (C.c_uint32, []),
    "hal_test_sizeof_rx": (C.c_uint32, []),
    "hal_test_sizeof_stats": (C.c_uint32, []),
}


def load(path: Path = LIB_PATH) -> C.CDLL:
    """Load the library, declare the signatures and check the struct layouts against C's."""
    lib = C.CDLL(str(path))
    for name, (res, args) in _SIGS.items():
        fn = getattr(lib, name)
        fn.restype = res
        fn.argtypes = args
    for struct, fn in ((Board, "board"), (Sense, "sense"), (Msg, "msg"), (Rx, "rx"), (Stats, "stats")):
        c_size = getattr(lib, f"hal_test_sizeof_{fn}")()
        assert C.sizeof(struct) == c_size, f"ctypes {struct.__name__} is {C.sizeof(struct)} bytes, C says {c_size}"
    return lib
