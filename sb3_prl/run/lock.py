"""The run folder's lock: one training run at a time in ``runs/<name>``.

:func:`run_lock` holds ``runs/<name>.lock`` (the holder's PID, host and start) while a
run trains. The lock lies beside the folder, not in it, so that ``--force``'s swap of
the folder and the clean-up of a failed start never move or delete it. Its own module
because taking over a dead run's lock safely is a job of its own, apart from checkpoints
and monitor logs; :mod:`sb3_prl.run.run_folder` re-exports its names.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = ["RunLockedError", "lock_path", "run_lock"]


class RunLockedError(FileExistsError):
    """Another training run holds the run folder: a second one would mix two runs' files."""


def lock_path(run_dir: Path) -> Path:
    """``runs/<name>.lock`` for ``runs/<name>``."""
    return run_dir.with_name(f"{run_dir.name}.lock")


@contextlib.contextmanager
def run_lock(run_dir: Path) -> Iterator[Path]:
    """Hold the run folder's lock for the ``with`` block; released on any exit.

    A lock whose PID no longer runs on this machine (a killed run) is taken over with a
    warning; a live one is refused, ``--force`` or not, because two runs in one folder
    leave one run's config beside the other's model.

    :raises RunLockedError: naming the holder's PID, when another run holds it.
    """
    lock = lock_path(run_dir)
    lock.parent.mkdir(parents=True, exist_ok=True)
    _acquire(lock, run_dir)
    try:
        yield lock
    finally:
        if _read_holder(lock, wait_s=0).get("pid") == os.getpid():  # never another's
            lock.unlink(missing_ok=True)


def _acquire(lock: Path, run_dir: Path) -> None:
    me = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.ctime()}
    for _ in range(3):
        try:  # O_EXCL: of two runs started together, exactly one creates the file
            handle = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            holder = _read_holder(lock)
            if _alive(holder):
                raise RunLockedError(_held_message(run_dir, lock, holder)) from None
            warnings.warn(
                f"{lock}: taking over the lock of PID {holder.get('pid', '?')}, which is no "
                "longer running (a killed run)",
                stacklevel=2,
            )
            _remove_stale(lock, run_dir, holder)
            continue
        try:
            with os.fdopen(handle, "w") as file:
                json.dump(me, file)
        except BaseException:
            lock.unlink(missing_ok=True)  # an empty lock would stall the next run a second
            raise
        return
    raise RunLockedError(_held_message(run_dir, lock, _read_holder(lock)))


def _read_holder(lock: Path, wait_s: float = 1.0) -> dict[str, Any]:
    """The lock's ``{"pid", "host", "started"}``; ``{}`` if it is gone or unreadable.
    A holder writes its PID just after creating the file: an empty one is waited for."""
    deadline = time.monotonic() + wait_s
    while True:
        try:
            holder = json.loads(lock.read_text())
            if isinstance(holder, dict) and isinstance(holder.get("pid"), int):
                return holder
        except (OSError, ValueError):
            pass
        if time.monotonic() >= deadline:
            return {}
        time.sleep(0.05)


def _alive(holder: dict[str, Any]) -> bool:
    """Whether the holder may still run. A lock from another host (a shared disk) or one
    that cannot be checked here counts as alive: only a provably dead PID is taken over."""
    pid = holder.get("pid")
    if pid is None:
        return False  # unreadable for a second: a holder killed as it started
    if holder.get("host") != socket.gethostname() or sys.platform == "win32":
        return True  # os.kill(pid, 0) would signal the process on Windows
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's live process
    return True


def _remove_stale(lock: Path, run_dir: Path, stale: dict[str, Any]) -> None:
    """Move the dead holder's lock aside, then delete it. Of two runs taking it over at
    once, the second moves the first's fresh lock: it sees so, puts it back and refuses."""
    aside = lock.with_name(f"{lock.name}.stale-{os.getpid()}")
    try:
        os.replace(lock, aside)
    except FileNotFoundError:
        return  # already moved by another run: race it for the O_EXCL create
    moved = _read_holder(aside, wait_s=0)
    if moved != stale and _alive(moved):
        os.replace(aside, lock)
        raise RunLockedError(_held_message(run_dir, lock, moved))
    aside.unlink(missing_ok=True)


def _held_message(run_dir: Path, lock: Path, holder: dict[str, Any]) -> str:
    who = f"PID {holder.get('pid', '?')} on {holder.get('host', '?')}"
    return (
        f"{run_dir} is in use by another training run ({who}, since "
        f"{holder.get('started', '?')}): wait for it to end, or train into another --name "
        f"(if that PID is no training run, delete {lock})"
    )
