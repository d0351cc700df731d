"""Fixtures of the host-link tests: a scripted pty device."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from linkpeer import PtyPeer


@pytest.fixture
def peer() -> Iterator[PtyPeer]:
    """A scripted device (INFO for HELLO, ACK for commands) on a fresh raw pty."""
    p = PtyPeer()
    yield p
    p.close()
