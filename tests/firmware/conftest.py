"""Fixtures of the firmware tests: build ``firmware/`` once per session, or skip saying how to get gcc."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
from fwcore import FIRMWARE_DIR, LIB_PATH, load

NATIVE_BINARY = FIRMWARE_DIR / "build" / "native" / "rhino-fw"
_INSTALL_HINT = "apt-get install gcc make"


@pytest.fixture(scope="session")
def firmware_build() -> Path:
    """Run ``make -C firmware native lib`` once; skip the firmware tests where gcc or make is missing."""
    missing = [tool for tool in ("gcc", "make") if shutil.which(tool) is None]
    if missing:
        pytest.skip(f"firmware tests need {' and '.join(missing)} (Debian: {_INSTALL_HINT})")
    proc = subprocess.run(
        ["nice", "-n", "10", "make", "-s", "-C", str(FIRMWARE_DIR), "native", "lib"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, f"make -C firmware native lib failed:\n{proc.stdout}\n{proc.stderr}"
    assert NATIVE_BINARY.exists() and LIB_PATH.exists()
    return NATIVE_BINARY


@pytest.fixture(scope="session")
def fwlib(firmware_build: Path) -> ctypes.CDLL:
    """The core and the test HAL (``librhinofw.so``) with its layouts checked."""
    return load()


@pytest.fixture
def core(fwlib: ctypes.CDLL) -> Iterator[ctypes.CDLL]:
    """``fwlib`` with the test HAL reset (one core per process: tests use it one at a time)."""
    fwlib.hal_test_reset()
    yield fwlib
    fwlib.hal_test_reset()
