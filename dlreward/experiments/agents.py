"""The five agents of the paper's evaluation (Sect. 5) and the environments they train on.

| agent | reward trained on | mapping | learning rate |
|---|---|---|---|
| baseline | reward (2) of LongiControl | (configuration1, recorded only) | 1e-4 |
| lcr1 | LCR: (2) with r_safe replaced by Def. 3, R_S = min(0, Q(slc)) - 1 | configuration1 | 1e-5 |
| lcr2 | LCR | configuration2 | 1e-5 |
| lcrs2 | LCRS: LCR with the component-wise scaling of Example 4 | configuration2 | 1e-5 |
| pbrs2 | PBRS: (2) + γΦ(s') - Φ(s), Φ = Q(slc) (Example 5) | configuration2 | 1e-5 |

`reward` names a reward of the compiled model (`models/slc.mx`: LCR, LCRS, PBRS); the wrapper
that applies it is chosen by the reward's kind (`REWARDS[reward]["kind"]`), so a model with other
rewards needs no code here, only a row in `AGENTS`. Every environment also records the monitor's
verdict, Q and deciding atom (`RecordMonitor`), the baseline agent's included, so that all agents
are scored alike.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import gymnasium as gym
from gymnasium.vector import SyncVectorEnv

import dlreward.envs  # noqa: F401  (registers the LongiControl ids that configs name)
from dlreward.compiler.reward_kinds import LOGICAL_CONSTRAINT, POTENTIAL_SHAPING, reward_kind
from dlreward.experiments.wrappers import (
    LogicalConstraintReward,
    PotentialShaping,
    RecordMonitor,
    VectorLogicalConstraintReward,
    VectorPotentialShaping,
    VectorRecordMonitor,
    load_reward_module,
)
from dlreward.mappings import load_mapping
from dlreward.safety import Shield

if TYPE_CHECKING:
    from dlreward.experiments.config import TrainConfig


@dataclass(frozen=True)
class Agent:
    name: str  # command-line name
    label: str  # as in the paper's figures
    reward: str | None  # reward of the compiled model; None: the baseline reward (2)
    mapping: str  # named variable mapping (dlreward/mappings/)
    learning_rate: float


AGENTS = {
    agent.name: agent
    for agent in (
        Agent("baseline", "Baseline", None, "configuration1", 1e-4),
        Agent("lcr1", "LCR(1)", "LCR", "configuration1", 1e-5),
        Agent("lcr2", "LCR(2)", "LCR", "configuration2", 1e-5),
        Agent("lcrs2", "LCRS(2)", "LCRS", "configuration2", 1e-5),
        Agent("pbrs2", "PBRS(2)", "PBRS", "configuration2", 1e-5),
    )
}

# The Gymnasium wrapper of each reward kind (`dlreward.compiler.reward_kinds`), by keyword.
REWARD_WRAPPERS = {
    LOGICAL_CONSTRAINT.keyword: LogicalConstraintReward,
    POTENTIAL_SHAPING.keyword: PotentialShaping,
}
VECTOR_REWARD_WRAPPERS = {
    LOGICAL_CONSTRAINT.keyword: VectorLogicalConstraintReward,
    POTENTIAL_SHAPING.keyword: VectorPotentialShaping,
}


def option_overrides(kind: str, config: TrainConfig) -> dict:
    """The options of a training run that replace the compiled ones of a reward of `kind`:
    `--pbrs-gamma` (`config.pbrs_gamma`, recorded in config.json) for γ, where the kind has a
    γ; None keeps the compiled value."""
    overrides = {"gamma": config.pbrs_gamma}
    return {name: overrides[name] for name in reward_kind(kind).option_names if name in overrides}


def _wrapper(table: dict, module, reward: str):
    kind = module.REWARDS[reward]["kind"]
    if kind not in table:
        raise ValueError(
            f"reward {reward} of {module.SOURCE} is {kind}, which the training harness has no "
            f"wrapper for (it has: {', '.join(table)})"
        )
    return kind, table[kind]


def _make_base_env(config: TrainConfig, module=None, mapping=None) -> gym.Env:
    """LongiControl (the config's id), behind the monitor's shield if `config.shield`."""
    options: dict[str, Any] = (
        {} if config.max_episode_steps is None else {"max_episode_steps": config.max_episode_steps}
    )
    env = gym.make(config.env_id, **options)
    if getattr(config, "shield", False):
        env = Shield(env, module, mapping)
    return env


def make_env(config: TrainConfig) -> gym.Env:
    """The agent's training environment: LongiControl, the monitor record, the agent's reward."""
    agent = AGENTS[config.agent]
    module = load_reward_module(config.model)
    assert config.mapping is not None  # a resolved config names the agent's mapping
    mapping = load_mapping(config.mapping)
    env = RecordMonitor(_make_base_env(config, module, mapping), module, mapping)
    if agent.reward is not None:
        kind, wrapper = _wrapper(REWARD_WRAPPERS, module, agent.reward)
        env = wrapper(env, module, agent.reward, mapping, **option_overrides(kind, config))
    return env


def make_vector_env(config: TrainConfig, num_envs: int):
    """`num_envs` copies of the training environment as one `gymnasium.vector` environment,
    wrapped by the vector wrappers (the generated `*_batch` functions)."""
    agent = AGENTS[config.agent]
    module = load_reward_module(config.model)
    assert config.mapping is not None  # a resolved config names the agent's mapping
    mapping = load_mapping(config.mapping)
    envs = VectorRecordMonitor(
        SyncVectorEnv([lambda: _make_base_env(config, module, mapping)] * num_envs), module, mapping
    )
    if agent.reward is not None:
        kind, wrapper = _wrapper(VECTOR_REWARD_WRAPPERS, module, agent.reward)
        envs = wrapper(envs, module, agent.reward, mapping, **option_overrides(kind, config))
    return envs
