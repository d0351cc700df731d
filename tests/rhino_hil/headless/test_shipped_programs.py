"""Every shipped program writes on every table the scene can draw (issue 19, item 5).

``letters.toml`` promises to write "wherever the paper really is": the table scene puts the
paper anywhere within +-1 in of its nominal height, by seed.  Before the approach fix, seed 2
tripped on tool force (956-1116 g, 0/7 waypoints): the joint-space approach overshot into it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest

from rhino_hil.teach.program import load_program

PROGRAMS = sorted((Path(__file__).resolve().parents[3] / "rhino_hil" / "programs").glob("*.toml"))
SEEDS = range(10)


def _run(program: Path, seed: int) -> dict[str, Any]:
    url = f"sim:?scene=table&seed={seed}&lockstep=1"
    proc = subprocess.run([sys.executable, "-m", "rhino_hil", "run", str(program), "--port", url, "--json"],
                          capture_output=True, text=True, timeout=240)  # fmt: skip
    out: dict[str, Any] = json.loads(proc.stdout) if proc.stdout.strip() else {"stderr": proc.stderr[-2000:]}
    out["rc"] = proc.returncode
    return out


def _check(program: Path, seeds: tuple[int, ...]) -> None:
    with ThreadPoolExecutor(max_workers=2) as pool:  # each run is its own processes
        results = dict(zip(seeds, pool.map(lambda s: _run(program, s), seeds), strict=True))
    bad = {s: (r.get("trip"), r.get("trip_detail"), r.get("stderr")) for s, r in results.items()
           if r["rc"] != 0 or not r.get("finished") or r.get("trip")}  # fmt: skip
    assert not bad, bad
    n = len(load_program(program))
    assert all(r["waypoints_reached"] == list(range(n)) and not r["waypoints_missed"] for r in results.values()), {
        s: (r["waypoints_reached"], r["waypoints_missed"]) for s, r in results.items()
    }
    assert all(r["peak_force_g"] < 200.0 for r in results.values()), {s: r["peak_force_g"] for s, r in results.items()}


@pytest.mark.soak
@pytest.mark.timeout(900)
@pytest.mark.parametrize("program", PROGRAMS, ids=lambda p: p.stem)
def test_shipped_program_finishes_on_every_seed(program: Path) -> None:
    """Seeds 0-9: every table height the scene draws (a minute of runs: behind the soak marker)."""
    _check(program, tuple(SEEDS))


@pytest.mark.timeout(600)
@pytest.mark.parametrize("program", PROGRAMS, ids=lambda p: p.stem)
def test_shipped_program_finishes_on_the_seed_that_collided(program: Path) -> None:
    """The default suite's share: seed 2 (the table the first approach ran into) and seed 1."""
    _check(program, (1, 2))
