"""Pass 6, rewards: safety rewards and the reward functions built on them.

Entry point: `build_rewards(model, robustness_of)`.

* `logical_constraint` (Def. 3): `R = R_G` when the monitor holds on (s0, s1) and
  `R = R_G + R_S` otherwise. With `delta`, R_S is the offset form `min(R_S, 0) − |δ|` of
  Sect. 4.3 (the evaluation uses δ = 1). The branch is decided by the Boolean monitor, not by
  the sign of Q, because Q = 0 is inconclusive (docs/semantics.md, "Logical constraint reward").
* `potential_shaping` (Example 5): the potential of a learning state is the safety reward of
  the transition that led into it, Φ(s) = R_S(s0, s1) of the previous step and Φ(s') = R_S(s0', s1')
  of the current one, and `R' = R + γΦ(s') − Φ(s)` (docs/semantics.md, "Potential-based shaping").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from ..errors import MxError, error_at
from ..language import ast
from ..language.resolve import Model
from ..language.traversal import walk
from .scaling import scale


@dataclass(frozen=True)
class SafetyReward:
    """A named safety reward R_S: a (scaled) robustness tree of one monitor."""

    name: str
    monitor: str
    tree: ast.Robustness


@dataclass(frozen=True)
class RewardFunction:
    name: str
    kind: str  # "logical_constraint" | "potential_shaping"
    monitor: str
    safety: ast.Robustness
    delta: float | None = None  # logical_constraint: offset form when set
    gamma: float = 1.0  # potential_shaping: discount of the potential difference

    @property
    def formula(self) -> str:
        """The reward as math, for `dlreward show --stage reward` and docstrings."""
        if self.kind == "logical_constraint":
            penalty = f"min(R_S, 0) - {abs(self.delta):g}" if self.delta is not None else "R_S"
            return f"R_G if {self.monitor}(s0, s1) else R_G + {penalty}"
        return f"R + {self.gamma:g}*Φ(s') - Φ(s),  Φ = R_S of the transition into the state"


def build_rewards(
    model: Model, robustness_of: Callable[[str], ast.Robustness]
) -> tuple[dict[str, SafetyReward], dict[str, RewardFunction]]:
    """(safety rewards by name, reward functions by name) of a resolved model."""

    def error(
        message: str, span: ast.Span | None
    ) -> MxError:  # positioned in the file that wrote the rule
        return error_at(
            message, span, model.sources.get(span.file, model.source) if span is not None else ""
        )

    safeties = {
        name: SafetyReward(name, _monitor(expr), scale(expr, robustness_of, error))
        for name, expr in model.safeties.items()
    }
    rewards: dict[str, RewardFunction] = {}
    for name, reward in model.rewards.items():
        tree = scale(reward.safety, robustness_of, error)
        if reward.kind == "logical_constraint":
            delta = reward.options.get("delta")
            rewards[name] = RewardFunction(name, reward.kind, reward.monitor, tree, delta=delta)
        else:
            gamma = reward.options["gamma"]
            assert gamma is not None  # resolve fills in the default
            rewards[name] = RewardFunction(name, reward.kind, reward.monitor, tree, gamma=gamma)
    return safeties, rewards


def _monitor(expr: ast.SafetyExpr) -> str:
    while not isinstance(expr, ast.QOf):
        assert not isinstance(expr, ast.SafetyRef)  # resolved: no references left
        expr = expr.operand
    return expr.monitor


def scalings_used(tree: ast.Node) -> list[str]:
    """Names of the scaling functions in a tree, in first-use order."""
    found: list[str] = []
    for node in walk(tree, leaves=ast.TERM_TYPES):
        if isinstance(node, ast.Scaled) and node.scaling not in found:
            found.append(node.scaling)
    return found
