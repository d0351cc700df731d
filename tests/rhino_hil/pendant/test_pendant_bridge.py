"""The pendant's command thread: ordering, stop jumping the queue, failures, close."""

from __future__ import annotations

import threading
from typing import Any

from rhino_hil.pendant.bridge import CommandResult, CommandRunner


class SlowClient:
    """Records calls; ``command`` blocks until released, like a loop busy with a cycle."""

    def __init__(self) -> None:
        self.calls: list[str] = []
        self.release = threading.Event()
        self.entered = threading.Event()

    def command(self, name: str, /, **args: Any) -> Any:
        self.entered.set()
        self.release.wait(5.0)
        if name == "boom":
            raise RuntimeError("handler refused")
        self.calls.append(name)
        return {"echo": args}

    def stop(self) -> str:
        self.calls.append("stop")
        return "stopped"

    def enable(self) -> None:
        self.calls.append("enable")


def test_stop_jumps_the_queue_and_results_come_back() -> None:
    client = SlowClient()
    results: list[CommandResult] = []
    done = threading.Event()

    def on_result(r: CommandResult) -> None:
        results.append(r)
        if r.name == "stop":
            done.set()

    with CommandRunner(client, on_result) as runner:  # type: ignore[arg-type]
        runner.submit("jog", {"axis": "r"})
        assert client.entered.wait(5.0)  # the runner is inside the first command
        for i in range(5):
            runner.submit("jog", {"axis": f"q{i}"})
        runner.stop_now()
        client.release.set()
        assert done.wait(5.0)
    assert client.calls == ["jog", "stop"]
    dropped = [r for r in results if r.error == "dropped by stop"]
    assert len(dropped) == 5
    first = next(r for r in results if r.ok and r.name == "jog")
    assert first.value == {"echo": {"axis": "r"}}


def test_failures_are_reported_and_the_thread_survives() -> None:
    client = SlowClient()
    client.release.set()
    results: list[CommandResult] = []
    runner = CommandRunner(client, results.append)  # type: ignore[arg-type]
    runner.submit("boom")
    runner.submit("enable")
    runner.close()
    runner.close()  # idempotent
    runner.submit("enable")  # ignored after close
    assert [r.ok for r in results] == [False, True]
    assert "handler refused" in results[0].error
    assert client.calls == ["enable"]
