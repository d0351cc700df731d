"""Hostile input gets a one-line error with its file, line or field, no traceback, nothing lost (issue 19)."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from protocol.errors import FileFormatError
from rhino_hil.cli import main
from rhino_hil.errors import HandshakeError, ProgramError, TransportError
from rhino_hil.link import virtual_process
from rhino_hil.link.transport import open_transport
from rhino_hil.loop.ipc import choose_rate
from rhino_hil.teach.program import load_program, loads_program
from virtual_rhino.scene import load_scene, loads_scene

DEEP = "a = " + "[" * 600 + "]" * 600 + "\n"


def test_toml_nested_hundreds_deep_is_refused_cleanly() -> None:
    with pytest.raises(ProgramError, match="nested too deeply"):
        loads_program(DEEP, "deep.toml")
    with pytest.raises(FileFormatError, match="nested too deeply"):
        loads_scene(DEEP, "deep.toml")


@pytest.mark.parametrize("loader", [load_program, load_scene], ids=["program", "scene"])
def test_fifos_and_devices_are_refused_before_reading(loader: object, tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    for path, words in ((str(fifo), "a FIFO"), ("/dev/zero", "a device")):
        with pytest.raises(FileFormatError, match=words):
            loader(path)  # type: ignore[operator]


def test_a_huge_scene_is_refused_by_its_size_not_after_reading_it(tmp_path: Path) -> None:
    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:
        fh.truncate(100 * 1024 * 1024)  # sparse: 100 MB that costs nothing to make
    with pytest.raises(FileFormatError, match="larger than the"):
        load_scene(str(big))


def test_virtual_rhino_on_dev_zero_exits_with_a_message() -> None:
    proc = subprocess.run([sys.executable, "-m", "virtual_rhino", "--scene", "/dev/zero"],
                          capture_output=True, text=True, timeout=30)  # fmt: skip
    assert proc.returncode != 0 and "not a regular file" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["run", "x.toml", "--speed", "0"], "--speed: 0 is outside [1, 100]"),
        (["run", "x.toml", "--timeout", "nan"], "--timeout: 'nan' is not a finite number"),
        (["bench", "soak", "--minutes", "nan"], "--minutes: 'nan' is not a finite number"),
        (["analyze", "robustness", "--k", "nan"], "--k: 'nan' is not a finite number"),
    ],
)
def test_numeric_options_are_validated_in_one_place(argv: list[str], words: str,
                                                    capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err


def test_spawn_log_in_a_missing_folder_is_a_transport_error() -> None:
    with pytest.raises(TransportError, match="cannot write the device log"):
        open_transport("spawn:?log=/nonexistent/x")


def test_a_failed_spawn_start_leaves_no_temporary_directory(monkeypatch: pytest.MonkeyPatch) -> None:
    made: list[str] = []
    real = tempfile.mkdtemp

    def spy(*args: object, **kwargs: object) -> str:
        path = real(*args, **kwargs)  # type: ignore[arg-type]
        made.append(path)
        return path

    monkeypatch.setattr(virtual_process.tempfile, "mkdtemp", spy)
    with pytest.raises(TransportError):
        open_transport("spawn:?scene=/nonexistent/scene.toml")
    assert made and not any(os.path.exists(p) for p in made)


def test_the_best_offered_rate_is_chosen_and_a_missing_one_refused() -> None:
    assert choose_rate(None, (100, 250, 500)) == 500  # a board that tops out at 500 Hz is usable
    assert choose_rate(None, (100, 1000, 2000)) == 1000
    assert choose_rate(None, (2000, 4000)) == 2000
    assert choose_rate(250, (100, 250, 500)) == 250
    with pytest.raises(HandshakeError, match="not a rate this device offers"):
        choose_rate(1000, (100, 250, 500))


def test_zero_stiffness_and_damping_is_refused_at_load_time() -> None:
    text = ('version = 1\nname = "t"\nframe = "cylindrical"\n[[waypoints]]\nname = "a"\nr_m = 0.28\nz_m = 0.08\n'
            'psi_rad = 0.0\nstiffness = [2000.0, 0.0, 180.0]\ndamping = [0.0, 0.0, 0.0]\n')  # fmt: skip
    with pytest.raises(ProgramError) as exc:
        loads_program(text, "k.toml")
    assert (exc.value.line, exc.value.field) == (9, "waypoints[0].stiffness")
    assert "axis 1" in str(exc.value)
