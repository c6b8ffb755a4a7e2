"""A campaign stopped by a signal leaves no worker process behind.

Session 7: SIGTERM to `mlicut evaluate --workers 2` ended the parent, and its two spawn
workers, orphaned, ran on for an hour, finishing trials into the output folder.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not Path("/proc/self/task").is_dir(),
                                reason="finds the workers through /proc (Linux)")


def _workers(pid: int) -> set[int]:
    """The pool workers among `pid`'s children (spawned interpreters)."""
    found = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            children = (task / "children").read_text().split()
        except OSError:
            continue
        for c in map(int, children):
            try:
                if b"spawn_main" in Path(f"/proc/{c}/cmdline").read_bytes():
                    found.add(c)
            except OSError:
                pass
    return found


def _running(pid: int) -> bool:
    """Whether `pid` exists and is not a zombie."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def test_sigterm_to_a_campaign_ends_its_workers(tmp_path: Path) -> None:
    cmd = [sys.executable, "-c", "import sys; from mlicut.cli import main; sys.exit(main())",
           "evaluate", "--trials", "4", "--workers", "2", "--no-compare", "--estimator",
           "robust", "--no-progress", "--out", str(tmp_path / "campaign")]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers: set[int] = set()
    try:
        deadline = time.monotonic() + 120.0
        while len(workers) < 2 and time.monotonic() < deadline and proc.poll() is None:
            workers |= _workers(proc.pid)
            time.sleep(0.1)
        assert len(workers) == 2, "the campaign did not start its two workers"
        time.sleep(3.0)  # the workers import and start their first trials
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 15.0
        while any(map(_running, workers)) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [w for w in workers if _running(w)]
    finally:
        if proc.poll() is None:
            proc.kill()
        for w in workers:
            if _running(w):
                os.kill(w, signal.SIGKILL)
