"""A run stopped at a checkpoint and resumed ends exactly where the run that was never stopped
ends (issue 28): the same `model.npz` and `best_model.npz` bytes, the same `metrics.csv` but for
its wall clock. The checkpoint holds the whole carry: networks, optimiser states, replay
buffer, random key, car. Resuming with the buffer or the key left out must change the run, and
does; that is what makes the first check able to fail.

The run is short but has every part of the paper's protocol: 74 warm-up steps, then epochs of
10 learning steps, an evaluation after each, a checkpoint every 20 epochs; it stops at the
checkpoint of step 274 and resumes to step 444.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import shutil

import pytest

pytest.importorskip("jax")
pytest.importorskip("optax")

from dlreward.experiments.config import TrainConfig  # noqa: E402

STEPS, STOP = 444, 274
CONFIG = TrainConfig(
    agent="lcr1",
    library="jax",
    steps=STEPS,
    learning_starts=74,
    epoch_steps=10,
    eval_every_epochs=1,
    eval_episodes=1,
    checkpoint_every_epochs=20,
    buffer_size=1000,
    batch_size=8,
    max_episode_steps=150,
    progress_bar=False,
)


def digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def rows_without_the_clock(path) -> list:
    with path.open(newline="") as handle:
        return [
            {k: v for k, v in row.items() if k != "wall_seconds"} for row in csv.DictReader(handle)
        ]


def resumed(stopped, folder, monkeypatch, damage=None):
    """A copy of the stopped run, resumed to the end; `damage(carry)` changes the carry read
    from the checkpoint, as a checkpoint without that part would leave it."""
    from dlreward.experiments import jax_train
    from dlreward.experiments.train import train

    shutil.copytree(stopped, folder)
    if damage is not None:
        load_state = jax_train.load_state
        monkeypatch.setattr(
            jax_train, "load_state", lambda template, path: damage(load_state(template, path))
        )
    train(CONFIG, folder, resume=True, log=lambda _: None)
    monkeypatch.undo()
    return folder


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    from dlreward.experiments.train import train

    root = tmp_path_factory.mktemp("resume")
    whole, stopped = root / "whole" / "lcr1-seed0", root / "stopped" / "lcr1-seed0"
    train(CONFIG, whole, log=lambda _: None)
    train(dataclasses.replace(CONFIG, steps=STOP), stopped, log=lambda _: None)
    return {"root": root, "whole": whole, "stopped": stopped}


def test_a_run_resumed_from_its_checkpoint_ends_bit_identical(runs, monkeypatch):
    whole = runs["whole"]
    again = resumed(runs["stopped"], runs["root"] / "again" / "lcr1-seed0", monkeypatch)
    assert len(rows_without_the_clock(whole / "metrics.csv")) == 37  # epochs 1-37
    assert rows_without_the_clock(again / "metrics.csv") == rows_without_the_clock(
        whole / "metrics.csv"
    )
    assert digest(again / "model.npz") == digest(whole / "model.npz")
    assert digest(again / "best_model.npz") == digest(whole / "best_model.npz")


@pytest.mark.parametrize("part", ["buffer", "key"])
def test_a_checkpoint_without_its_replay_buffer_or_random_key_would_change_the_run(
    runs, monkeypatch, part
):
    import jax.numpy as jnp

    def without(carry):
        if part == "buffer":
            return carry._replace(buffer={k: jnp.zeros_like(v) for k, v in carry.buffer.items()})
        return carry._replace(key=jnp.zeros_like(carry.key))

    broken = resumed(
        runs["stopped"], runs["root"] / f"no-{part}" / "lcr1-seed0", monkeypatch, without
    )
    assert digest(broken / "model.npz") != digest(runs["whole"] / "model.npz")
