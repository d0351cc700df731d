"""The README's LoopClient examples work pasted into a file and run as ``python file.py``.

With a ``multiprocessing`` spawn the loop process re-imported the script's ``__main__`` and
failed ("... before the current process has finished its bootstrapping phase"); the loop
is now started as ``python -m rhino_hil.loop`` and imports nothing of the script.  Each
snippet runs against a lockstep virtual Rhino, so it takes seconds.
"""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
SCRIPT_TIMEOUT_S = 120.0
"""Wall-clock bound for one script (it needs a few seconds; the machine may be loaded)."""


def readme_loop_snippets() -> list[str]:
    """The README's Python code blocks that use LoopClient."""
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(encoding="utf-8"), re.S)
    return [b for b in blocks if "LoopClient" in b]


def run_script(path: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p))
    return subprocess.run(
        [sys.executable, str(path)], cwd=path.parent, env=env, capture_output=True, text=True,
        timeout=SCRIPT_TIMEOUT_S, check=False,
    )  # fmt: skip


def test_the_readme_has_a_loop_client_example() -> None:
    assert readme_loop_snippets(), "the README lost its LoopClient example"


@pytest.mark.parametrize("index", range(len(readme_loop_snippets())))
def test_readme_loop_snippet_runs_as_a_plain_script(tmp_path: Path, index: int) -> None:
    script = tmp_path / f"readme_{index}.py"
    script.write_text(readme_loop_snippets()[index], encoding="utf-8")
    done = run_script(script)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "bootstrapping phase" not in done.stderr
    joint_rad = ast.literal_eval(done.stdout.split(")", 1)[0] + ")")  # it prints loop.snapshot().loop.joint_rad
    assert isinstance(joint_rad, tuple) and len(joint_rad) == 6 and all(isinstance(q, float) for q in joint_rad)


def test_a_handler_beside_the_script_is_found(tmp_path: Path) -> None:
    """The loop process sees the script's directory on its path, as a spawned one did."""
    (tmp_path / "my_handler.py").write_text(
        "from rhino_hil.testing.handlers import ZeroHandler\n\n\nclass Mine(ZeroHandler):\n    pass\n",
        encoding="utf-8",
    )
    script = tmp_path / "use_it.py"
    script.write_text(
        "from rhino_hil.loop.client import LoopClient\n"
        "with LoopClient('spawn:?lockstep=1', handler='my_handler:Mine', rate_hz=500) as loop:\n"
        "    print(loop.command('info').handler)\n",
        encoding="utf-8",
    )
    done = run_script(script)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.strip() == "Mine"
