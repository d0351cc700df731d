"""``python -m virtual_rhino.plant_link``: the records the native firmware exchanges with the Python physics."""

from __future__ import annotations

import io
import struct

import pytest

from virtual_rhino.physics import Plant
from virtual_rhino.plant_link import DESCRIPTION, OP_QUIT, OP_SAMPLE, OP_STEP, REQUEST, SAMPLE, serve


def test_records_step_the_plant_exactly_as_the_python_device_does() -> None:
    volts_mv = (1500, -800, 300, 0, 0, 0)
    reqs = [
        REQUEST.pack(OP_SAMPLE, 0, *(0,) * 8),
        REQUEST.pack(OP_STEP, 400, *volts_mv, 0, 0),
        REQUEST.pack(OP_SAMPLE, 600, *volts_mv, 0, 0),
    ]
    reqs += [REQUEST.pack(OP_SAMPLE, 1000, *volts_mv, 0, 0) for _ in range(50)]
    reqs.append(REQUEST.pack(OP_QUIT, 0, *(0,) * 8))
    out = io.BytesIO()
    steps = serve(Plant("table", 7), io.BytesIO(b"".join(reqs)), out)
    assert steps == 52
    data = out.getvalue()
    desc = DESCRIPTION.unpack_from(data)
    assert desc[:3] == (b"RHPL", 6, 6) and desc[3].rstrip(b"\0") == b"elbow"
    samples = [SAMPLE.unpack_from(data, DESCRIPTION.size + i * SAMPLE.size) for i in range(52)]
    assert len(data) == DESCRIPTION.size + 52 * SAMPLE.size
    # the reference: the same Plant.step calls DeviceModel makes (volts in V as mV * 1e-3, dt in s as us * 1e-6)
    ref = Plant("table", 7)
    v = tuple([x * 1e-3 for x in volts_mv])
    expect = [(ref.encoder_counts(), ref.cell_raw(), ref.limit_bits())]
    ref.step(v, 400 * 1e-6)
    ref.step(v, 600 * 1e-6)
    expect.append((ref.encoder_counts(), ref.cell_raw(), ref.limit_bits()))
    for _ in range(50):
        ref.step(v, 1000 * 1e-6)
        expect.append((ref.encoder_counts(), ref.cell_raw(), ref.limit_bits()))
    got = [(s[0:6], s[8:14], s[16]) for s in samples]
    assert got == expect
    assert expect[-1][0] != expect[0][0]  # it moved
    assert struct.calcsize("<3d") == 24 and samples[-1][18:21] == ref.tool_force_n()


def test_end_of_input_ends_the_link() -> None:
    out = io.BytesIO()
    assert serve(Plant("free", 0), io.BytesIO(b""), out) == 0
    assert len(out.getvalue()) == DESCRIPTION.size


def test_the_plant_process_freezes_its_start_up_heap_before_serving(monkeypatch: pytest.MonkeyPatch) -> None:
    import virtual_rhino.server as server

    calls: list[str] = []
    monkeypatch.setattr(server, "freeze_startup_heap", lambda: calls.append("frozen"))
    assert serve(Plant("free", 0), io.BytesIO(b""), io.BytesIO()) == 0
    assert calls == ["frozen"]
