"""The local process pool of the studies: its workers end with the process that started them."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

PROC = Path("/proc")


def _stat_fields(pid: int) -> list[str] | None:
    """The fields of ``/proc/PID/stat`` after the command name (state first), or None."""
    try:
        stat = (PROC / str(pid) / "stat").read_text()
    except OSError:
        return None
    return stat[stat.rindex(")") + 2:].split()


def _workers(parent: int) -> list[int]:
    """The pool workers (spawned multiprocessing children) of ``parent``."""
    found = []
    for entry in PROC.iterdir():
        fields = _stat_fields(int(entry.name)) if entry.name.isdigit() else None
        if fields is None or int(fields[1]) != parent:
            continue
        with contextlib.suppress(OSError):
            if b"--multiprocessing-fork" in (entry / "cmdline").read_bytes():
                found.append(int(entry.name))
    return found


def _running(pid: int) -> bool:
    """Whether ``pid`` is a process that has not exited (a zombie has)."""
    fields = _stat_fields(pid)
    return fields is not None and fields[0] != "Z"


@pytest.mark.skipif(not (PROC / "self" / "stat").exists(),
                    reason="reads the process table in /proc (Linux)")
def test_the_workers_end_when_reproduce_is_killed(tmp_path: Path) -> None:
    """`kill -9` of `hrc-asp reproduce` alone: its workers stop at once, mid-trial, and
    write nothing more into the run folder."""
    out = tmp_path / "run"
    command = [sys.executable, "-m", "hrc_asp.cli", "reproduce", "--algorithms", "random",
               "--settings", "deterministic", "--seeds", "4", "--episodes", "3000",
               "--jobs", "2", "--out", str(out)]
    parent = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 300
        # Two trials done: both workers have started and are in the last two trials now.
        while len(list(out.glob("trials/*.json"))) < 2:
            assert parent.poll() is None, "the study ended before the test could kill it"
            assert time.monotonic() < deadline
            time.sleep(0.05)
        workers = _workers(parent.pid)
        assert len(workers) == 2
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(timeout=30)
        files = sorted(out.rglob("*"))
        deadline = time.monotonic() + 10
        while any(map(_running, workers)) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not any(map(_running, workers)), "the workers outlived their parent"
        time.sleep(0.5)
        assert sorted(out.rglob("*")) == files
        assert len(list(out.glob("trials/*.json"))) == 2
    finally:
        for pid in workers:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        if parent.poll() is None:
            parent.kill()
            parent.wait()
