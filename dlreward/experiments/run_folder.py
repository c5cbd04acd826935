"""A training run's folder: its evaluation rows (`metrics.csv`), its checkpoint and its clock.

Both training loops write through these, stable-baselines3's callbacks (`sb3_callbacks.py`) and
the harness (`train.py`, which hands `append_metrics_row` and `write_checkpoint` to the jitted JAX
loop), so the folder's layout is written down once. `train.py` documents the files."""

from __future__ import annotations

import csv
import json
import shutil
import time
from pathlib import Path

METRIC_COLUMNS = (
    "epoch",
    "step",
    "eval_return",
    "eval_return_std",
    "eval_baseline_return",
    "eval_speeding_steps",
    "eval_max_kmh_over",
    "eval_monitor_violations",
    "eval_mean_kmh_below_limit",
    "eval_episode_steps",
    "wall_seconds",
)
CHECKPOINT = "checkpoint"


class RunClock:
    """Wall time of a run, summed over its sessions (resumes)."""

    def __init__(self, earlier_seconds: float = 0.0):
        self.earlier = earlier_seconds
        self.started = time.perf_counter()

    def session(self) -> float:
        return time.perf_counter() - self.started

    def elapsed(self) -> float:
        return self.earlier + self.session()


def append_metrics_row(path: Path, row: dict) -> None:
    new = not path.is_file()
    with path.open("a", newline="", encoding="utf-8") as file:
        writer = csv.DictWriter(file, fieldnames=METRIC_COLUMNS)
        if new:
            writer.writeheader()
        writer.writerow(row)


def drop_metrics_after(path: Path, step: int) -> None:
    """Keep only the evaluation rows up to `step` (the checkpoint a resumed run continues from)."""
    if not path.is_file():
        return
    with path.open(newline="", encoding="utf-8") as file:
        rows = [row for row in csv.DictReader(file) if int(float(row["step"])) <= step]
    path.unlink()
    for row in rows:
        append_metrics_row(path, row)


def save_checkpoint(model, run: Path, clock: RunClock) -> None:
    """The SB3/SBX checkpoint: the model (networks, optimisers, step) and the replay buffer."""

    def write(folder: Path) -> None:
        model.save(folder / "model.zip")
        model.save_replay_buffer(folder / "replay_buffer.pkl")

    write_checkpoint(run, write, int(model.num_timesteps), clock)


def write_checkpoint(run: Path, write, step: int, clock: RunClock) -> None:
    """Write `checkpoint/` as a whole: `write(folder)` fills a temporary folder, `state.json`
    records the step and wall time, then the folders are swapped, so a crash leaves the
    previous checkpoint (or `checkpoint.old`) intact."""
    folder, temporary, old = run / CHECKPOINT, run / f"{CHECKPOINT}.tmp", run / f"{CHECKPOINT}.old"
    shutil.rmtree(temporary, ignore_errors=True)
    temporary.mkdir()
    write(temporary)
    state = {"step": step, "wall_seconds": round(clock.elapsed(), 3)}
    (temporary / "state.json").write_text(json.dumps(state) + "\n", encoding="utf-8")
    shutil.rmtree(old, ignore_errors=True)
    if folder.exists():
        folder.rename(old)
    temporary.rename(folder)
    shutil.rmtree(old, ignore_errors=True)


def checkpoint_folder(run: Path) -> Path | None:
    """The complete checkpoint of a run, if any (`checkpoint.old` after an interrupted swap)."""
    for name in (CHECKPOINT, f"{CHECKPOINT}.old"):
        if (run / name / "state.json").is_file():
            return run / name
    return None


def checkpoint_step(run: Path) -> int | None:
    folder = checkpoint_folder(run)
    return json.loads((folder / "state.json").read_text())["step"] if folder else None
