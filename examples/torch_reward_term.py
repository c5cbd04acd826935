"""A batched PyTorch reward term over 4096 environments, Isaac Lab style.

`slc_safety_term(state)` takes the environments' state as `[num_envs]` tensors and returns the
logical constraint reward LCR of `models/slc.mx` (Def. 3, Configuration 1) as a `[num_envs]`
tensor on the same device, from the module `dlreward` compiles for PyTorch. Run from the
repository root (on a GPU if there is one):

    python examples/torch_reward_term.py
"""

from __future__ import annotations

import time
from pathlib import Path

import torch

import dlreward

ROOT = Path(__file__).resolve().parents[1]
reward = dlreward.load(ROOT / "models" / "slc.mx", target="torch")
DEVICE = "cuda" if torch.cuda.is_available() else "cpu"
NUM_ENVS = 4096


def slc_safety_term(state: dict, goal_reward: torch.Tensor) -> torch.Tensor:
    """Def. 3 for every environment: R_G where the monitor accepts (s0, s1), else R_G + R_S."""
    return reward.LCR(
        state["position"],
        state["speed"],
        state["limit"],
        state["next_limit"],
        state["position"] + state["next_distance"],
        state["acceleration"],
        goal_reward,
        check=False,
    )  # no device sync: slc_defined() gives the mask


if __name__ == "__main__":
    generator = torch.Generator(device="cpu").manual_seed(0)

    def uniform(low, high):
        return (
            low + (high - low) * torch.rand(NUM_ENVS, generator=generator, dtype=torch.float64)
        ).to(DEVICE)

    state = {
        "position": uniform(0, 900),
        "speed": uniform(0, 25),
        "limit": uniform(8, 25),
        "next_limit": uniform(8, 25),
        "next_distance": uniform(0, 250),
        "acceleration": uniform(-3, 3),
    }
    goal = -torch.abs(state["speed"] - state["limit"]) / state["limit"]
    slc_safety_term(state, goal)  # warm-up
    started = time.perf_counter()
    for _ in range(100):
        value = slc_safety_term(state, goal)
    if DEVICE == "cuda":
        torch.cuda.synchronize()
    elapsed = (time.perf_counter() - started) / 100
    accepted = reward.slc_verdict(
        state["position"],
        state["speed"],
        state["limit"],
        state["next_limit"],
        state["position"] + state["next_distance"],
        state["acceleration"],
    )
    print(
        f"{NUM_ENVS} environments on {DEVICE}: {elapsed * 1e3:.2f} ms per reward term "
        f"({elapsed / NUM_ENVS * 1e9:.0f} ns per environment)"
    )
    print(
        f"mean LCR {float(value.mean()):.3f}; monitor accepts {int(accepted.sum())} of "
        f"{NUM_ENVS} transitions; shape {tuple(value.shape)}, dtype {value.dtype}"
    )
