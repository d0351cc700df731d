"""Issue 12 part 1 through the real loop: an idle host on a real-time device keeps its link.

Before SPEC 1.1 the loop sent nothing outside ENABLED, the device paused its stream 1 s after
the HELLO, and the loop reported ``link_lost`` once a second.  2.5 s disabled would have given
two losses; the deterministic version of this test is
``tests/virtual_rhino/test_device_idle_stream.py`` (in the default suite).  This one reads the wall
clock of a real-time device, so it lives behind the soak marker with ``rhino-hil bench idle`` (about one
run in ten on this 2-core machine still saw a single 20 ms gap, not yet explained: see the closing note).
"""

from __future__ import annotations

import time

import pytest

from rhino_hil.loop import LoopClient
from rhino_hil.loop.contract import LoopEvent


def _word(e: LoopEvent) -> str:
    """The event's kind, with its text for a link loss (how long it waited, for the failure message)."""
    kind = str(e.data.get("kind"))
    return f"{kind} ({e.text})" if kind == "link_lost" else kind


def _kinds(client: LoopClient, seconds: float) -> list[str]:
    out: list[str] = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        time.sleep(0.1)
        out += [_word(e) for e in client.events()]
    return out + [str(e.data.get("kind")) for e in client.events()]


@pytest.mark.soak
def test_idle_disabled_then_enabled_the_link_never_drops() -> None:
    with LoopClient("spawn:?scene=free", handler="rhino_hil.handlers:HoldHandler", rate_hz=500) as c:
        disabled = _kinds(c, 2.5)
        c.enable()
        enabled = _kinds(c, 1.2)
        stats = c.stats()
    assert not any(k.startswith(("link_lost", "reconnected")) for k in disabled), disabled
    assert not any(k.startswith("link_lost") for k in enabled), enabled
    assert stats["link_losses"] == 0 and stats["reconnects"] == 0
    assert stats["naks"] == {}  # no SET_VOLTAGES outside ENABLED, so no BAD_STATE either
