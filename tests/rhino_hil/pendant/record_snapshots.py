"""Record the loop snapshots the pendant's screenshot tests replay (tests/data/pendant/*.json).

Run ``.venv/bin/python tests/rhino_hil/pendant/record_snapshots.py`` after a change to what
:class:`rhino_hil.teach.application.ImpedanceApp` puts in its snapshot; ``test_pendant_pilot.py``
checks that the recorded fields still match a live snapshot.  The snapshot is stored as
:meth:`rhino_hil.loop.contract.Snapshot.to_dict` writes it and replayed with ``Snapshot.from_dict``.
The device is the lockstep virtual Rhino with seed 1 on the ``table`` scene; the script enables it, teaches two
waypoints with fixed jog increments, applies the writing preset and records:

- ``enabled.json``: the snapshot, the device description, the program and the events;
- ``stopped.json``: the same after a latching STOP.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

from rhino_hil.loop import LoopClient
from rhino_hil.pendant.bridge import spawn_url

OUT = Path(__file__).resolve().parents[2] / "data" / "pendant"
URL = spawn_url("table", seed=1, lockstep=True)


def _clean(value: Any) -> Any:
    """JSON-ready: NaN and inf as strings, tuples as lists."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


def _settle(client: LoopClient, quiet_s: float = 0.5) -> None:
    pose = None
    for _ in range(60):
        time.sleep(quiet_s)
        snap = client.snapshot()
        now = snap.handler.pose if snap is not None and snap.handler is not None else None
        if now == pose:
            return
        pose = now


def _record(client: LoopClient, events: list[Any], name: str) -> None:
    time.sleep(0.2)
    data = {
        "url": URL,
        "device": client.device.to_dict(),
        "device_kind": int(client.device.kind),
        "snapshot": client.snapshot().to_dict(),  # type: ignore[union-attr]
        "program": client.command("program_get"),
        "events": [
            {"t_s": e.t_s, "level": e.level, "source": e.source, "text": e.text, "kind": e.kind.value}
            for e in events
        ],
    }
    (OUT / name).write_text(json.dumps(_clean(data), indent=1, sort_keys=True) + "\n")
    print(f"wrote {OUT / name}")


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    with LoopClient(URL) as client:
        events: list[Any] = []
        client.enable()
        time.sleep(0.3)
        client.command("teach", name="start")
        jog = {"space": "cylindrical", "mode": "step", "step": "large"}
        client.command("jog", axis="r", direction=1, **jog)
        _settle(client)
        client.command("jog", axis="z", direction=-1, **jog)
        _settle(client)
        client.command("teach", name="pen-down")
        client.command("preset", name="writing")
        client.command("speed_override", percent=50)
        time.sleep(0.5)
        events += client.events()
        _record(client, events, "enabled.json")
        client.stop()
        time.sleep(0.5)
        events += client.events()
        _record(client, events, "stopped.json")


if __name__ == "__main__":
    main()
