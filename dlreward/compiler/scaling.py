"""Pass 5, scale: a safety expression -> its (scaled) robustness tree (Def. 4, Def. 5).

Entry point: `scale(expr, robustness_of)`, where `robustness_of(monitor)` gives Q(monitor).

* uniform scaling `C(R_S)` wraps the whole tree: C(R_S) (Def. 4);
* component-wise scaling `R_S with C on {x, y}` applies C to every leaf f with FV(f) ⊆ V and
  recurses through min and max (Def. 5); `C on (term)` applies C to the leaves equal to that
  term, which is how Example 4 puts C1 on `vdes − v` and C2 on `v − vdes` (docs/semantics.md,
  "Example 4").
  The rules are tried in order; the first that matches a leaf scales it.

A `Guard` (the equality rule) keeps its condition on the unscaled θ and scales both branches
(docs/semantics.md, "Equalities first"). Since every scaling function satisfies Def. 4
(checked by `obligations`), each leaf keeps its sign, min and max keep the sign of their
arguments, and so the scaled tree has the sign of the unscaled one: the sign-preservation
statement after Def. 5.
"""

from __future__ import annotations

from typing import Callable

from . import ast
from .traversal import Walker, state_arguments


def scale(expr: ast.SafetyExpr, robustness_of: Callable[[str], ast.Robustness]):
    """The robustness tree of a resolved safety expression."""
    if isinstance(expr, ast.QOf):
        return robustness_of(expr.monitor)
    if isinstance(expr, ast.Uniform):
        return ast.Scaled(expr.scaling, scale(expr.operand, robustness_of))
    if isinstance(expr, ast.Componentwise):
        return componentwise(scale(expr.operand, robustness_of), expr.rules)
    raise TypeError(f"not a resolved safety expression: {expr!r}")


def componentwise(tree: ast.Robustness, rules: tuple) -> ast.Robustness:
    """C↓V of Def. 5, for an ordered list of rules: one bottom-up walk over min, max and
    guards; leaves (and subtrees already scaled uniformly) are matched against the rules."""

    return _Componentwise(rules).walk(tree)


class _Componentwise(Walker):
    LEAVES = (ast.Leaf, ast.Scaled) + ast.TERM_TYPES  # a guard's θ is a term: kept as it is

    def __init__(self, rules: tuple):
        self.rules = rules

    def leaf(self, node):
        return node

    def walk_Min(self, node, results):
        return ast.Min(tuple(results))

    def walk_Max(self, node, results):
        return ast.Max(tuple(results))

    def walk_Guard(self, node, results):
        return ast.Guard(node.theta, node.atom_id, results[1], results[2], node.op)

    def walk_Infinity(self, node, results):
        return node  # ±∞ from true/false is no component of any variable set

    def walk_Leaf(self, node, results):
        for rule in self.rules:
            if _matches(rule, node):
                return ast.Scaled(rule.scaling, node)
        return node

    walk_Scaled = walk_Leaf


def _matches(rule: ast.ScaleRule, leaf) -> bool:
    if rule.target is not None:
        return isinstance(leaf, ast.Leaf) and leaf.term == rule.target
    return state_arguments(leaf) <= rule.variables
