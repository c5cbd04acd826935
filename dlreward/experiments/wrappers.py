"""Gymnasium wrappers that put a compiled monitor into an environment's reward (paper, Sect. 4).

Each wrapper does one thing:

- `RecordMonitor` evaluates the monitor on every transition (s0, s1) and records in `info` the
  verdict, Q (Def. 2) and the deciding atom; the reward is untouched.
- `LogicalConstraintReward` returns the logical constraint reward of Def. 3: the goal reward R_G
  while the monitor holds, `R_G + min(R_S, 0) - |δ|` otherwise. For LongiControl, R_G is the
  baseline reward (2) without its speeding term, i.e. the generated safety reward *replaces*
  r_safe (Sect. 5, "LCR", "LCRS").
- `PotentialShaping` adds γΦ(s') - Φ(s) to the environment's reward (Example 5, "PBRS"), with
  Φ(s') the potential of the current transition and Φ(s) that of the previous one.
- `RecordVerdict` records one monitor's verdict under a mapping of its own choosing in an `info`
  key of its own choosing (the evaluation's reference monitor: every agent's transitions judged
  by Configuration 2's slc, whatever mapping the agent trained with); nothing else.

The reward wrappers record the goal reward (LCR only), the safety reward (the part of the returned
reward that comes from the monitor) and, for PBRS, the potential; the environment itself already
records the baseline reward (2) in `info["baseline_reward"]`, so every agent can be scored by (2)
whatever it trained on.

`VectorRecordMonitor`, `VectorLogicalConstraintReward`, `VectorPotentialShaping` and
`VectorRecordVerdict` do the same for
a `gymnasium.vector` environment: they read the stacked `infos["s0"]` / `infos["s1"]` arrays and
call the generated `*_batch` functions once per step for all sub-environments.

Conventions of `PotentialShaping` (docs/experiments.md, "Potential at the first step and at
termination"):

- First step after `reset`: Φ(s) is the potential of the reset state, i.e. of the pair (s0, s1)
  that `reset` reports (the car standing, s1 = s0). It is a function of the state alone, as
  potential-based shaping requires (Ng, Harada, Russell 1999), and it has the scale of every other
  potential. Φ(s) = Φ(s') would make the first shaping term depend on the first action.
- Termination: Φ(s') = 0 at a terminal state, for every γ. The shaped return then telescopes to
  the unshaped return minus Φ(s_start), a constant of the start state, so the optimal policy is
  unchanged (docs/semantics.md, "Potential-based shaping", names the condition for γ < 1;
  with γ = 1 the same telescoping argument needs it too). Truncation by the time limit is not
  termination: there Φ(s') is the real potential, because the state is not terminal and SAC
  bootstraps from it.

Every wrapper works for any compiled monitor and reward: the argument names, the monitor of a
reward and its kind come from the generated module's `MONITORS` and `REWARDS`, the options (γ)
from `REWARDS` too, and what a kind computes from its definition in
`dlreward.compiler.reward_kinds` (or the generated function that is that definition).
"""

from __future__ import annotations

from collections.abc import Callable
from types import ModuleType

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorWrapper

from dlreward.binding import BoundMonitor, as_mapping, load_reward_module
from dlreward.compiler.reward_kinds import (
    LOGICAL_CONSTRAINT,
    POTENTIAL_SHAPING,
    PYTHON,
    ArrayOps,
)

NUMPY = ArrayOps(np)


def reward_description(module: ModuleType, reward: str, kind: str) -> dict:
    """`REWARDS[reward]` of the module, checked to be of `kind` (a reward kind's keyword)."""
    if reward not in module.REWARDS:
        raise ValueError(
            f"{module.SOURCE} has no reward {reward!r} "
            f"(it has {', '.join(module.REWARDS) or 'none'})"
        )
    description = module.REWARDS[reward]
    if description["kind"] != kind:
        raise ValueError(f"reward {reward} of {module.SOURCE} is {description['kind']}, not {kind}")
    return description


def longicontrol_goal_reward(env) -> Callable:
    """R_G of Sect. 5 for LongiControl: the baseline reward (2) without its speeding term,
    `baseline_reward + weight_safe * r_safe` (works on floats and on stacked arrays)."""
    try:
        if isinstance(env, (gym.vector.VectorEnv, VectorWrapper)):
            # the sync and async vector envs have get_attr; gymnasium's VectorEnv declares none
            weights = env.unwrapped.get_attr("weights")[0]  # type: ignore[attr-defined]
        else:
            weights = env.get_wrapper_attr("weights")
    except AttributeError:
        raise ValueError(
            "the environment has no reward weights: pass goal_reward=f(reward, "
            "info) that returns the goal-oriented reward R_G"
        ) from None
    weight_safe = float(weights["safe"])

    def goal_reward(reward, info):
        return info["baseline_reward"] + weight_safe * info["reward_safe"]

    return goal_reward


# --- wrappers of one environment ----------------------------------------------------------------
class RecordMonitor(gym.Wrapper):
    """Record the monitor's verdict, Q (Def. 2) and deciding atom of every step in `info`.

    Added keys: `monitor_verdict` (bool), `monitor_robustness` (Q), `monitor_atom` (id, -1 when a
    constant decides) and `monitor_atom_text` (the atom as written in the `.mx` source). If the
    environment does not report `baseline_reward`, its reward is recorded under that key.
    """

    def __init__(self, env: gym.Env, reward_module, mapping, monitor: str | None = None):
        super().__init__(env)
        self.monitor = BoundMonitor(load_reward_module(reward_module), as_mapping(mapping), monitor)

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        info.update(self.monitor.reading(info))
        info.setdefault("baseline_reward", float(reward))
        return observation, reward, terminated, truncated, info


class RecordVerdict(gym.Wrapper):
    """Record the verdict of one monitor under one mapping in `info[key]` (a bool); nothing else.

    Unlike `RecordMonitor`, whose mapping is the agent's, the mapping here is the caller's: the
    same monitor under the same mapping can judge agents that trained under different ones.
    """

    def __init__(self, env: gym.Env, reward_module, mapping, key: str, monitor: str | None = None):
        super().__init__(env)
        self.monitor = BoundMonitor(load_reward_module(reward_module), as_mapping(mapping), monitor)
        self.key = key
        self._verdict = self.monitor.role("verdict")

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        info[self.key] = bool(self._verdict(*self.monitor.argument_values(info)))
        return observation, reward, terminated, truncated, info


class LogicalConstraintReward(gym.Wrapper):
    """Def. 3: R = R_G(s0, s2) if (s0, s1) ⊨ P, else `R_G(s0, s2) + min(R_S(s0, s1), 0) - |δ|`.

    `reward` names a `logical_constraint` reward of the module (LCR, LCRS); its monitor, safety
    reward R_S (Q, or a scaled Q, Def. 4-5) and δ are compiled in. `goal_reward(reward, info)`
    gives R_G; by default the LongiControl one (`longicontrol_goal_reward`). Records
    `goal_reward` and `safety_reward` (what Def. 3 adds to R_G: 0 or `min(R_S, 0) - |δ|`) in
    `info`.
    """

    def __init__(
        self,
        env: gym.Env,
        reward_module,
        reward: str,
        mapping,
        goal_reward: Callable | None = None,
    ):
        super().__init__(env)
        module = load_reward_module(reward_module)
        description = reward_description(module, reward, LOGICAL_CONSTRAINT.keyword)
        self.monitor = BoundMonitor(module, as_mapping(mapping), description["monitor"])
        self.reward_name = reward
        self.goal_reward = goal_reward or longicontrol_goal_reward(env)
        functions = description["functions"]
        self._reward = getattr(module, functions["reward"])
        self._safety_reward = getattr(module, functions["safety_reward"])

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        values = self.monitor.argument_values(info)
        goal = float(self.goal_reward(reward, info))
        info["goal_reward"] = goal
        info["safety_reward"] = float(self._safety_reward(*values))
        return observation, float(self._reward(*values, goal)), terminated, truncated, info


class PotentialShaping(gym.Wrapper):
    """Example 5: R'(s, a, s') = R(s, a, s') + γΦ(s') - Φ(s) with Φ the reward's potential R_S.

    `reward` names a `potential_shaping` reward of the module (PBRS). Φ(s') = R_S(s'_0, s'_1) of
    the current transition, Φ(s) that of the previous one; after `reset`, Φ(s) is the potential
    of the reset state's (s0, s1), and Φ(s') = 0 when the step terminates (module docstring).
    γ is the compiled one (1 in the paper); `gamma`, if given, replaces it (checked as the
    compiler checks a written γ). The shaping term γΦ(s') - Φ(s) is the reward kind's
    (`reward_kinds.POTENTIAL_SHAPING.added`). Records `potential` (the Φ(s') used) and
    `safety_reward` (γΦ(s') - Φ(s)) in `info`.
    """

    def __init__(
        self, env: gym.Env, reward_module, reward: str, mapping, gamma: float | None = None
    ):
        super().__init__(env)
        module = load_reward_module(reward_module)
        description = reward_description(module, reward, POTENTIAL_SHAPING.keyword)
        self.monitor = BoundMonitor(module, as_mapping(mapping), description["monitor"])
        self.reward_name = reward
        self.options = POTENTIAL_SHAPING.options_of(description, gamma=gamma)
        self.gamma = self.options["gamma"]
        self._potential = getattr(module, description["functions"][POTENTIAL_SHAPING.safety_role])
        self.previous_potential: float | None = None

    def reset(self, *, seed=None, options=None):
        observation, info = self.env.reset(seed=seed, options=options)
        self.previous_potential = float(self._potential(*self.monitor.argument_values(info)))
        return observation, info

    def step(self, action):
        if self.previous_potential is None:
            raise RuntimeError("PotentialShaping.step() called before reset()")
        observation, reward, terminated, truncated, info = self.env.step(action)
        potential = (
            0.0 if terminated else float(self._potential(*self.monitor.argument_values(info)))
        )
        shaping = POTENTIAL_SHAPING.added(
            PYTHON, potential, self.previous_potential, None, self.options
        )
        self.previous_potential = potential
        info["potential"] = potential
        info["safety_reward"] = shaping
        return observation, float(reward) + shaping, terminated, truncated, info


# --- wrappers of a gymnasium.vector environment -------------------------------------------------
class _NextStepAutoreset(VectorWrapper):
    """Base of the vector wrappers: knows which sub-environments `step` just reset.

    In gymnasium's NEXT_STEP autoreset mode (the default), the step after an episode ends resets
    that sub-environment and returns its reset observation with reward 0; that row is no
    transition, so the wrappers leave its reward alone and mask its info entries.
    """

    def __init__(self, env):
        super().__init__(env)
        mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        if mode != AutoresetMode.NEXT_STEP:
            raise ValueError(
                f"{type(self).__name__} supports autoreset_mode NEXT_STEP only, got {mode}"
            )
        self._just_reset = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed=None, options=None):
        self._just_reset = np.zeros(self.num_envs, dtype=bool)
        return self.env.reset(seed=seed, options=options)

    def _step_rows(self, actions):
        """(step results, mask of rows that are real transitions)."""
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        transitions = ~self._just_reset
        self._just_reset = np.logical_or(terminations, truncations)
        return (
            observations,
            np.asarray(rewards, dtype=np.float64),
            terminations,
            truncations,
            infos,
        ), transitions

    @staticmethod
    def _record(infos: dict, values: dict, mask: np.ndarray) -> None:
        for key, array in values.items():
            infos[key] = array
            infos[f"_{key}"] = mask.copy()


class VectorRecordMonitor(_NextStepAutoreset):
    """`RecordMonitor` for a vector environment (one `*_batch` call per step and function)."""

    def __init__(self, env, reward_module, mapping, monitor: str | None = None):
        super().__init__(env)
        self.monitor = BoundMonitor(load_reward_module(reward_module), as_mapping(mapping), monitor)

    def step(self, actions):
        (observations, rewards, terminations, truncations, infos), transitions = self._step_rows(
            actions
        )
        self._record(infos, self.monitor.reading_batch(infos), transitions)
        return observations, rewards, terminations, truncations, infos


class VectorRecordVerdict(_NextStepAutoreset):
    """`RecordVerdict` for a vector environment: `infos[key]` (bools, one `*_batch` call per
    step), masked like every other entry on rows that a step has just reset."""

    def __init__(self, env, reward_module, mapping, key: str, monitor: str | None = None):
        super().__init__(env)
        self.monitor = BoundMonitor(load_reward_module(reward_module), as_mapping(mapping), monitor)
        self.key = key
        self._verdict = self.monitor.role("verdict", "_batch")

    def step(self, actions):
        (observations, rewards, terminations, truncations, infos), transitions = self._step_rows(
            actions
        )
        verdicts = self._verdict(*self.monitor.argument_values(infos)).astype(bool)
        self._record(infos, {self.key: verdicts}, transitions)
        return observations, rewards, terminations, truncations, infos


class VectorLogicalConstraintReward(_NextStepAutoreset):
    """`LogicalConstraintReward` (Def. 3) for a vector environment."""

    def __init__(
        self, env, reward_module, reward: str, mapping, goal_reward: Callable | None = None
    ):
        super().__init__(env)
        module = load_reward_module(reward_module)
        description = reward_description(module, reward, LOGICAL_CONSTRAINT.keyword)
        self.monitor = BoundMonitor(module, as_mapping(mapping), description["monitor"])
        self.reward_name = reward
        self.goal_reward = goal_reward or longicontrol_goal_reward(env)
        functions = description["functions"]
        self._reward = getattr(module, functions["reward"] + "_batch")
        self._safety_reward = getattr(module, functions["safety_reward"] + "_batch")

    def step(self, actions):
        (observations, rewards, terminations, truncations, infos), transitions = self._step_rows(
            actions
        )
        values = self.monitor.argument_values(infos)
        goal = np.asarray(self.goal_reward(rewards, infos), dtype=np.float64)
        shaped = self._reward(*values, goal)
        self._record(
            infos, {"goal_reward": goal, "safety_reward": self._safety_reward(*values)}, transitions
        )
        return (
            observations,
            np.where(transitions, shaped, rewards),
            terminations,
            truncations,
            infos,
        )


class VectorPotentialShaping(_NextStepAutoreset):
    """`PotentialShaping` (Example 5) for a vector environment, with the same conventions."""

    def __init__(self, env, reward_module, reward: str, mapping, gamma: float | None = None):
        super().__init__(env)
        module = load_reward_module(reward_module)
        description = reward_description(module, reward, POTENTIAL_SHAPING.keyword)
        self.monitor = BoundMonitor(module, as_mapping(mapping), description["monitor"])
        self.reward_name = reward
        self.options = POTENTIAL_SHAPING.options_of(description, gamma=gamma)
        self.gamma = self.options["gamma"]
        self._potential = getattr(
            module, description["functions"][POTENTIAL_SHAPING.safety_role] + "_batch"
        )
        self.previous_potential: np.ndarray | None = None

    def reset(self, *, seed=None, options=None):
        observations, infos = super().reset(seed=seed, options=options)
        self.previous_potential = self._potential(*self.monitor.argument_values(infos))
        return observations, infos

    def step(self, actions):
        if self.previous_potential is None:
            raise RuntimeError("VectorPotentialShaping.step() called before reset()")
        (observations, rewards, terminations, truncations, infos), transitions = self._step_rows(
            actions
        )
        # rows just reset report the reset state: their potential is Φ of the new start state
        potential = self._potential(*self.monitor.argument_values(infos))
        potential = np.where(terminations, 0.0, potential)
        shaping = POTENTIAL_SHAPING.added(
            NUMPY, potential, self.previous_potential, None, self.options
        )
        self.previous_potential = potential
        self._record(infos, {"potential": potential, "safety_reward": shaping}, transitions)
        return (
            observations,
            np.where(transitions, rewards + shaping, rewards),
            terminations,
            truncations,
            infos,
        )
