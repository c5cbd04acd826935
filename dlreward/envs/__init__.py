"""Gymnasium environments of dlreward: LongiControl rebuilt from its published figures.

`register_envs()` registers

- `dlreward/LongiControl-v0`: the deterministic track (50/80/40/50 km/h), and
- `dlreward/LongiControlStochastic-v0`: a new random track at every reset, drawn from the
  environment's seeded `np_random`,

both truncated after 1800 steps (180 s) by gymnasium's `TimeLimit`. Importing this package calls
it, so `gymnasium.make("dlreward/LongiControl-v0")` works after `import dlreward.envs`, and
`gymnasium.make("dlreward.envs:dlreward/LongiControl-v0")` works with no import at all.
See `docs/longicontrol.md`; its section "Published figures" holds the published numbers.
"""

from __future__ import annotations

import gymnasium

LONGICONTROL_ID = "dlreward/LongiControl-v0"
LONGICONTROL_STOCHASTIC_ID = "dlreward/LongiControlStochastic-v0"
# docs/longicontrol.md, "Published figures / Track": 180 s at 0.1 s per step
MAX_EPISODE_STEPS = 1800
_ENTRY_POINT = "dlreward.envs.longicontrol:LongiControlEnv"
_TRACK_OF_ID = {LONGICONTROL_ID: "deterministic", LONGICONTROL_STOCHASTIC_ID: "stochastic"}


def register_envs() -> None:
    """Register both LongiControl ids with gymnasium; calling it again changes nothing."""
    for env_id, track in _TRACK_OF_ID.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point=_ENTRY_POINT,
            kwargs={"track": track},
            max_episode_steps=MAX_EPISODE_STEPS,
        )


register_envs()

__all__ = [
    "LONGICONTROL_ID",
    "LONGICONTROL_STOCHASTIC_ID",
    "MAX_EPISODE_STEPS",
    "register_envs",
]
