"""Suite-wide pytest hooks (at the repository root: a conftest in tests/ would put tests/ on sys.path, where
tests/virtual_rhino would shadow the package)."""

from __future__ import annotations

import pytest

LONGEST_FIRST = (
    "tests/rhino_hil/headless/test_scenarios.py",  # the writing demos through the pty: ~60 s
    "tests/rhino_hil/pendant/test_pendant_pilot.py",  # ~55 s
    "tests/rhino_hil/test_sweep.py",  # process pools and a Dask cluster: ~45 s
    "tests/rhino_hil/conformance/test_conformance_suite.py",  # the whole suite against each violation: ~35 s
    "tests/rhino_hil/headless/test_inprocess.py",  # ~25 s
    "tests/rhino_hil/conformance/test_conformance_plugin.py",  # pytest in subprocesses: ~25 s
    "tests/rhino_hil/pendant/test_pendant_signals.py",  # tmux sessions: ~25 s
    "tests/rhino_hil/pendant/test_pendant_serve.py",  # headless Chromium: ~25 s (90 s before the pagehide fix)
    "tests/rhino_hil/headless/test_shipped_programs.py",
    "tests/rhino_hil/report/test_report.py",
)
"""Test files run first, longest first (measured with ``--durations``, 17 Dec 2026).

``make test`` hands whole files to two xdist workers in collection order; a long file that starts last
leaves the other worker idle at the end.  Longest-first is the classic fix for that tail; the order
inside each file, and of every other file, is left as collected."""


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Move the files of :data:`LONGEST_FIRST` to the front, in that order (stable otherwise)."""
    rank = {path: i for i, path in enumerate(LONGEST_FIRST)}
    last = len(LONGEST_FIRST)

    def key(item: pytest.Item) -> int:
        return rank.get(item.nodeid.split("::", 1)[0], last)

    items.sort(key=key)
