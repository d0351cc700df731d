"""The app's log row waits for the cycle's command: SET_VOLTAGES goes out first (CycleHandler.after_send)."""

from __future__ import annotations

from pathlib import Path

from protocol import Enable
from rhino_hil.headless.inprocess import InProcessLoop
from rhino_hil.teach.application import ImpedanceApp

CYCLES = 300


def _run(log: Path, *, call_after_send: bool) -> list[str]:
    """Cycle an enabled app in process; the order of the cycle's writes: "send" (a frame out) and "row"."""
    order: list[str] = []
    with InProcessLoop("table", 1, handler_args={"log_path": str(log), "preset": "writing"}) as loop:
        app = loop.handler
        assert isinstance(app, ImpedanceApp) and app.log is not None
        if not call_after_send:
            loop._after_send = None  # a caller that only calls step(), as a test or a benchmark does
        transport_write, append_text = loop.transport.write, app.log.append_text
        loop.transport.write = lambda data: (order.append("send"), transport_write(data))[1]  # type: ignore[method-assign]
        app.log.append_text = lambda line: (order.append("row"), append_text(line))[1]  # type: ignore[method-assign]
        loop.session.send(Enable())
        for _ in range(CYCLES):
            loop.cycle()
        app.close_log()
    return order


def test_the_row_is_written_after_the_command_and_the_log_is_the_same(tmp_path: Path) -> None:
    early = _run(tmp_path / "after_send.csv", call_after_send=True)
    inline = _run(tmp_path / "inline.csv", call_after_send=False)
    # ENABLE first; the first cycle's row is written inside step (the loop has not called
    # after_send yet); from then on every cycle sends its command, then writes its row
    assert early == ["send", "row", "send"] + ["send", "row"] * (CYCLES - 1)
    assert inline == ["send"] + ["row", "send"] * CYCLES  # step() alone: the row, then the command
    assert inline.count("row") == early.count("row") == CYCLES
    assert (tmp_path / "after_send.csv").read_bytes() == (tmp_path / "inline.csv").read_bytes()


def test_a_caller_that_stops_calling_after_send_loses_no_row(tmp_path: Path) -> None:
    log = tmp_path / "mixed.csv"
    with InProcessLoop("table", 1, handler_args={"log_path": str(log)}) as loop:
        app = loop.handler
        assert isinstance(app, ImpedanceApp) and app.log is not None
        for _ in range(10):
            loop.cycle()  # the loop calls after_send: the rows wait for it
        loop._after_send = None
        for _ in range(10):
            loop.cycle()  # each pending row is written by the next step, the last one by close
        rows_before_close = app.log.rows
        app.close_log()
    assert rows_before_close == 19
    assert len(log.read_text().splitlines()) == 1 + 20  # the header and every cycle's row
