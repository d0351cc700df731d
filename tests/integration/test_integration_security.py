"""Security properties of issue 9: no network listener, data-only parsing, private files."""

from __future__ import annotations

import ast
import os
import pathlib
import time

import psutil

from rhino_hil.loop import LoopClient

ROOT = pathlib.Path(__file__).resolve().parents[2]
PACKAGES = ("protocol", "rhino_hil", "virtual_rhino")


def _tree_processes(pid: int) -> list[psutil.Process]:
    proc = psutil.Process(pid)
    return [proc, *proc.children(recursive=True)]


def test_no_network_listener_by_default() -> None:
    """Host, loop process and spawned device open no inet socket and listen on nothing."""
    with LoopClient("spawn:?seed=1&lockstep=1", handler="rhino_hil.handlers:ZeroHandler", rate_hz=1000) as client:
        deadline = time.monotonic() + 10
        while client.snapshot() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        procs = _tree_processes(os.getpid())
        assert any("virtual_rhino" in " ".join(p.cmdline()) for p in procs), "the device process was not found"
        for p in procs:
            try:
                if p.status() == psutil.STATUS_ZOMBIE:
                    continue  # an exited child of an earlier test, not yet reaped: it holds no sockets
            except psutil.NoSuchProcess:
                continue
            inet = p.net_connections(kind="inet")
            assert not inet, f"{p.pid} {p.cmdline()[:3]} has inet sockets: {inet}"
            listening = [c for c in p.net_connections(kind="all") if c.status == psutil.CONN_LISTEN]
            assert not listening, f"{p.pid} {p.cmdline()[:3]} listens: {listening}"


_FORBIDDEN_CALLS = {"eval", "exec", "compile", "__import__"}
_FORBIDDEN_MODULES = {"pickle", "cPickle", "marshal", "shelve", "dill", "yaml"}
_PICKLE_ALLOWED = {
    # Snapshots and commands between the client and the loop process it started itself, over a private
    # pipe (multiprocessing pickles there anyway). Never applied to files, URLs or bytes from the device.
    "rhino_hil/loop/client.py",
    "rhino_hil/loop/process.py",
}


def test_configuration_and_programs_are_parsed_as_data_only() -> None:
    """No eval/exec and no pickle-like deserialiser anywhere in the shipped packages."""
    offenders: list[str] = []
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
            for node in ast.walk(tree):
                where = f"{path.relative_to(ROOT)}:{getattr(node, 'lineno', 0)}"
                if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in _FORBIDDEN_CALLS:
                    offenders.append(f"{where} calls {node.func.id}()")
                elif isinstance(node, ast.Import):
                    rel = str(path.relative_to(ROOT))
                    offenders += [
                        f"{where} imports {a.name}"
                        for a in node.names
                        if a.name in _FORBIDDEN_MODULES and not (a.name == "pickle" and rel in _PICKLE_ALLOWED)
                    ]
                elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in _FORBIDDEN_MODULES:
                    offenders.append(f"{where} imports from {node.module}")
    assert not offenders, "\n".join(offenders)
