"""The layer rules of DESIGN.md, checked by import-linter over the real import graph."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_layer_contracts_hold() -> None:
    exe = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))
    if not Path(exe).exists():
        pytest.fail("import-linter is not installed: it is part of the dev extra (pip install -e '.[dev]')")
    proc = subprocess.run([exe, "--no-cache"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert "0 broken" in proc.stdout


def test_one_joint_vocabulary() -> None:
    """The device keeps its own copy of the joint names (it imports nothing of the host's): they agree."""
    from rhino_hil.control import defaults
    from rhino_hil.vocabulary import JOINT_NAMES
    from virtual_rhino.physics.constants import JOINT_NAMES as DEVICE_JOINT_NAMES

    assert JOINT_NAMES == DEVICE_JOINT_NAMES == defaults.JOINT_NAMES


def test_rooms_have_no_flat_leftovers() -> None:
    """rhino_hil/ holds rooms plus the shared words; the flat modules of 0.1 survive only as named aliases."""
    top = sorted(p.name for p in (ROOT / "rhino_hil").glob("*.py"))
    assert top == [
        "__init__.py", "__main__.py", "app.py", "cli.py", "device.py", "errors.py", "handlers.py",
        "pytest_plugin.py", "vocabulary.py",
    ]  # fmt: skip


def test_old_handler_paths_still_load() -> None:
    """Handler strings that logs and scripts name keep working."""
    from rhino_hil.loop.ipc import load_handler
    from rhino_hil.teach.application import ImpedanceApp
    from rhino_hil.testing.handlers import HoldHandler

    assert isinstance(load_handler("rhino_hil.handlers:HoldHandler", {}), HoldHandler)
    assert type(load_handler("rhino_hil.app:ImpedanceApp", {})) is ImpedanceApp


def test_front_door_names_resolve() -> None:
    import rhino_hil

    for name in rhino_hil.__all__:
        assert getattr(rhino_hil, name) is not None, name
    from rhino_hil import LoopClient
    from rhino_hil.loop.client import LoopClient as Direct

    assert LoopClient is Direct
