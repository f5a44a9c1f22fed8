"""One writer per run directory: an exclusive advisory lock held while a training writes into it.

The lock is ``fcntl.flock`` on ``RUN/.lock``, which the operating system releases when its holder
exits however it exits (a crash or ``kill -9`` leaves no stale lock). The file records who holds it
(pid, host, start time), so a second writer's one-line error names the holder.
"""

from __future__ import annotations

import fcntl
import os
import socket
import time
from pathlib import Path

LOCK_FILE = ".lock"


class RunDirInUseError(ValueError):
    """Another process is training into the run directory."""


class RunLock:
    """``RunLock(run_dir).acquire()`` or a :class:`RunDirInUseError` naming the holder; ``release()``."""

    def __init__(self, run_dir: str | Path) -> None:
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / LOCK_FILE
        self._fd: int | None = None

    def acquire(self) -> RunLock:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 200).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise RunDirInUseError(
                f"{self.run_dir} is in use by another training ({holder}); wait for it to finish, "
                "stop it, or choose another --run-dir"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} on {socket.gethostname()} since {time.strftime('%Y-%m-%d %H:%M:%S')}".encode())
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor releases the flock
            self._fd = None

    @property
    def held(self) -> bool:
        return self._fd is not None


def check_not_in_use(run_dir: str | Path) -> None:
    """A :class:`RunDirInUseError` if a training holds ``run_dir``'s lock now (the lock is not kept)."""
    if (Path(run_dir) / LOCK_FILE).exists():
        RunLock(run_dir).acquire().release()
