"""Pass 6, rewards: safety rewards and the reward functions built on them.

Entry point: `build_rewards(model, robustness_of)`. A reward function is a scaled R_S, the
monitor whose verdict it reads, and its kind's options; what the kinds compute, and the paper
definitions they implement (Def. 3, Example 5), is their registry's, `reward_kinds`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from ..errors import MxError, error_at
from ..language import ast
from ..language.resolve import Model
from ..language.traversal import walk
from ..reward_kinds import reward_kind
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
    kind: str  # the keyword of its `reward_kinds.RewardKind`
    monitor: str
    safety: ast.Robustness
    options: tuple[tuple[str, float | None], ...] = ()  # (name, value), in the kind's order

    @property
    def settings(self) -> dict[str, float | None]:
        """The options by name: `settings["delta"]` of a logical constraint reward."""
        return dict(self.options)

    @property
    def formula(self) -> str:
        """The reward as math, for `dlreward show --stage reward` and docstrings."""
        return reward_kind(self.kind).formula(self.monitor, self.settings)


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
        options = tuple(
            (option, reward.options[option]) for option in reward_kind(reward.kind).option_names
        )
        rewards[name] = RewardFunction(name, reward.kind, reward.monitor, tree, options)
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
