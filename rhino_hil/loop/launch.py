"""Starting the loop process: ``python -m rhino_hil.loop`` with its pipes and snapshot slot passed in.

:class:`LoopProcess` is what :class:`rhino_hil.loop.client.LoopClient` starts.  It runs
``sys.executable -m rhino_hil.loop`` (:mod:`rhino_hil.loop.__main__`) with ``subprocess`` rather than a
``multiprocessing`` spawn: a spawned child re-imports the parent's ``__main__``, so the
README's examples pasted into ``script.py`` and run as ``python script.py`` failed
("An attempt has been made to start a new process before the current process has
finished its bootstrapping phase") unless wrapped in ``if __name__ == "__main__"``.
Here nothing of the parent's script is imported.  The child gets, by ``pass_fds``:

- the command pipe, a socket pair wrapped in :class:`multiprocessing.connection.Connection`
  on both ends (what ``multiprocessing.Pipe(duplex=True)`` builds);
- the event pipe, an ``os.pipe`` written by the child only;
- the snapshot slot, a shared memory file (``memfd_create``, else an unlinked file in
  ``/dev/shm``) that both ends ``mmap``.

The first two messages on the command pipe are the parent's ``sys.path`` and the
:class:`~rhino_hil.loop.ipc.LoopConfig`: the child puts the parent's path entries first, as a
spawn would, so a handler defined beside the user's script is found.  The child dies with
its parent: it reads EOF on the command pipe when the parent is gone, and (on Linux, when
started from the main thread) gets SIGTERM by ``PR_SET_PDEATHSIG`` as the virtual device
does (:mod:`rhino_hil.link.virtual_process`); on SIGTERM the loop disables the device and closes in order.
"""

from __future__ import annotations

import contextlib
import mmap
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
from multiprocessing.connection import Connection
from pathlib import Path

from rhino_hil.errors import LinkError
from rhino_hil.loop.ipc import LoopConfig, SnapshotSlot

__all__ = ["LoopProcess", "main"]

_PR_SET_PDEATHSIG = 1
"""prctl option (linux/prctl.h): the signal the kernel sends when the parent thread exits."""
_SHM_DIR = "/dev/shm"


def _set_pdeathsig() -> None:  # runs in the child between fork and exec
    import ctypes

    with contextlib.suppress(Exception):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM))


def _shared_file(size: int) -> int:
    """A file descriptor of ``size`` zeroed bytes of shared memory that has no name left on disk."""
    memfd_create = getattr(os, "memfd_create", None)
    if memfd_create is not None:
        fd: int = memfd_create("rhino-hil-snapshot", getattr(os, "MFD_CLOEXEC", 0))
    else:
        fd, path = tempfile.mkstemp(prefix="rhino-hil-snapshot-", dir=_SHM_DIR if os.path.isdir(_SHM_DIR) else None)
        os.unlink(path)  # the descriptors keep it alive; nothing to clean up if either end dies
    os.ftruncate(fd, size)
    return fd


class LoopProcess:
    """The loop process and the parent's ends of its pipes and snapshot slot.

    Parameters
    ----------
    cfg
        What the loop runs (sent as the first message).
    snapshot_bytes
        Capacity of each of the slot's two buffers.

    Raises
    ------
    LinkError
        When the process cannot be started.
    """

    def __init__(self, cfg: LoopConfig, snapshot_bytes: int) -> None:
        size = SnapshotSlot._HEAD + 2 * snapshot_bytes
        parent_sock, child_sock = socket.socketpair()
        evt_r, evt_w = os.pipe()
        slot_fd = _shared_file(size)
        child_fds = (child_sock.fileno(), evt_w, slot_fd)
        # PR_SET_PDEATHSIG fires when the *thread* that forked exits: only the main thread lives as long
        # as the process. From another thread the loop relies on EOF of its command pipe alone.
        die_with_parent = sys.platform.startswith("linux") and threading.current_thread() is threading.main_thread()
        root = str(Path(__file__).resolve().parents[2])  # the directory holding this rhino_hil package
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH", "")) if p)
        try:
            self.popen = subprocess.Popen(
                [sys.executable, "-m", "rhino_hil.loop", *(str(fd) for fd in child_fds), str(size)],
                stdin=subprocess.DEVNULL,
                pass_fds=child_fds,
                env=env,
                start_new_session=True,  # Ctrl-C belongs to the client, which closes the loop in order
                preexec_fn=_set_pdeathsig if die_with_parent else None,
            )
        except OSError as exc:
            for fd in (parent_sock.detach(), evt_r, slot_fd):
                os.close(fd)
            raise LinkError(f"cannot start the loop process: {exc}") from exc
        finally:
            child_sock.close()  # only the child holds these ends now: its death is our EOF
            os.close(evt_w)
        self.conn = Connection(parent_sock.detach())
        """Commands in, replies out."""
        self.events = Connection(evt_r, writable=False)
        """Events from the loop."""
        self._map = mmap.mmap(slot_fd, size)
        os.close(slot_fd)
        self.slot = SnapshotSlot(self._map)
        """The shared snapshot slot."""
        self._closed = False
        self.conn.send(list(sys.path))  # first, so that the child can import what unpickling cfg needs
        self.conn.send(cfg)

    @property
    def pid(self) -> int:
        """Process id of the loop process."""
        return self.popen.pid

    @property
    def exitcode(self) -> int | None:
        """Exit code, or None while it runs (negative: killed by that signal)."""
        return self.popen.poll()

    def is_alive(self) -> bool:
        """Whether the process runs."""
        return self.popen.poll() is None

    def join(self, timeout_s: float) -> None:
        """Wait up to ``timeout_s`` for the process to end."""
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.popen.wait(timeout_s)

    def terminate(self) -> None:
        """SIGTERM: the loop disables the device and closes in order."""
        with contextlib.suppress(ProcessLookupError):
            self.popen.terminate()

    def kill(self) -> None:
        """SIGKILL."""
        with contextlib.suppress(ProcessLookupError):
            self.popen.kill()

    def close(self) -> None:
        """Close the parent's ends of the pipes (idempotent).

        The slot's mapping stays readable (a last :meth:`LoopClient.snapshot` after close still
        works) and is unmapped with this object.
        """
        if self._closed:
            return
        self._closed = True
        self.conn.close()
        self.events.close()


def main(argv: list[str] | None = None) -> int:
    """The loop process: ``python -m rhino_hil.loop CMD_FD EVENT_FD SLOT_FD SLOT_BYTES``."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 4:
        print("usage: python -m rhino_hil.loop CMD_FD EVENT_FD SLOT_FD SLOT_BYTES (started by LoopClient)",
              file=sys.stderr)
        return 2
    cmd_fd, evt_fd, slot_fd, size = (int(a) for a in args)
    conn = Connection(cmd_fd)
    events = Connection(evt_fd, readable=False)
    raw = mmap.mmap(slot_fd, size)
    os.close(slot_fd)
    try:
        parent_path = conn.recv()
        sys.path[:0] = [p for p in parent_path if p not in sys.path]  # as a spawn would: the client's path first
        cfg = conn.recv()
    except (EOFError, OSError):
        return 1  # the client went away before saying what to run
    from rhino_hil.loop.process import run_loop

    run_loop(cfg, conn, events, raw)
    return 0

