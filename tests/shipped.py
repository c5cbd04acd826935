"""The committed module of a shipped model, `generated/<model>_reward.py`, for the tests that
need a model's numba module: `dlreward check` holds it to a fresh compile of `models/`, and
numba's on-disk cache of it is shared by every test that imports it (the sign tests beside it
too), so each of its functions compiles once per test run instead of once per test file."""

from __future__ import annotations

from pathlib import Path

from dlreward.build import import_path

ROOT = Path(__file__).resolve().parents[1]


def shipped_module(model: str):
    return import_path(ROOT / "generated" / f"{model}_reward.py")
