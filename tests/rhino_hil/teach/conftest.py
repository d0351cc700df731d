"""Fixtures of the app tests: rigs (see :mod:`app_rig`)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest
from app_rig import Rig


@pytest.fixture
def rig() -> Iterator[Rig]:
    """A rig on the table scene (arm in free air above the table), not enabled."""
    r = Rig()
    yield r
    r.close()


@pytest.fixture
def make_rig() -> Iterator[Callable[..., Rig]]:
    """A factory of rigs with other scenes or app arguments."""
    made: list[Rig] = []

    def make(**kwargs: Any) -> Rig:
        r = Rig(**kwargs)
        made.append(r)
        return r

    yield make
    for r in made:
        r.close()
