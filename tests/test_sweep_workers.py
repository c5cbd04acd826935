"""A sweep's workers end with the sweep (`sweep._start_worker`): a killed `dlreward sweep` used
to leave its workers training, and the next sweep over the same folder then resumed the same
runs in second processes beside them."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

# A "sweep" process: one pool worker started as `_sweep_local` starts it, training on (it prints
# its pid), while the sweep waits for it.
SWEEP = """
import multiprocessing, os, time
from concurrent.futures import ProcessPoolExecutor
from dlreward.experiments import sweep

def train():  # a run that trains on
    print(os.getpid(), flush=True)
    time.sleep(120)

if __name__ == "__main__":
    context = multiprocessing.get_context("spawn")
    free_cpus = context.Queue()
    free_cpus.put(None)
    with ProcessPoolExecutor(1, mp_context=context, initializer=sweep._start_worker,
                             initargs=(free_cpus, os.getpid())) as pool:
        pool.submit(train).result()
"""


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state not in ("Z", "X")  # a zombie has ended; only its parent's reaping is left


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc (Linux)")
@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_a_worker_ends_when_its_sweep_is_killed(tmp_path, how):
    script = tmp_path / "sweep.py"
    script.write_text(SWEEP, encoding="utf-8")
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        worker = int(parent.stdout.readline())
        time.sleep(3.0)  # the worker has started its watch, and is still running
        assert _running(worker)
        os.kill(parent.pid, how)
        parent.wait(timeout=30)
        deadline = time.monotonic() + 30
        while _running(worker) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not _running(worker), "the worker trains on after its sweep was killed"
    finally:
        parent.kill()
        parent.wait()
        try:
            os.kill(worker, signal.SIGKILL)
        except (ProcessLookupError, UnboundLocalError):
            pass
