"""Pass 5, scale: a safety expression -> its (scaled) robustness tree (Def. 4, Def. 5).

Entry point: `scale(expr, robustness_of)`, where `robustness_of(monitor)` gives Q(monitor).

* uniform scaling `C(R_S)` wraps the whole tree: C(R_S) (Def. 4);
* component-wise scaling `R_S with C on {x, y}` applies C to every leaf f with FV(f) ⊆ V and
  recurses through min and max (Def. 5); `C on (term)` applies C to the leaves equal to that
  term, which is how Example 4 puts C1 on `vdes − v` and C2 on `v − vdes` (paper-notes item 8).
  The rules are tried in order; the first that matches a leaf scales it.

A `Guard` (the equality rule) keeps its condition on the unscaled θ and scales both branches
(item 7). Since every scaling function satisfies Def. 4 (checked by `obligations`), each leaf
keeps its sign, min and max keep the sign of their arguments, and so the scaled tree has the
sign of the unscaled one: the sign-preservation statement after Def. 5.
"""

from __future__ import annotations

from typing import Callable

from . import ast
from .terms import variables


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
    """C↓V of Def. 5, for an ordered list of rules."""
    if isinstance(tree, (ast.Min, ast.Max)):
        return type(tree)(tuple(componentwise(a, rules) for a in tree.args))
    if isinstance(tree, ast.Guard):
        return ast.Guard(tree.theta, tree.atom_id, componentwise(tree.holds, rules),
                         componentwise(tree.violated, rules))
    if isinstance(tree, ast.Infinity):
        return tree  # ±∞ from true/false is no component of any variable set
    for rule in rules:
        if _matches(rule, tree):
            return ast.Scaled(rule.scaling, tree)
    return tree


def _matches(rule: ast.ScaleRule, leaf) -> bool:
    if rule.target is not None:
        return isinstance(leaf, ast.Leaf) and leaf.term == rule.target
    return leaf_variables(leaf) <= rule.variables


def leaf_variables(tree) -> frozenset:
    """FV of a leaf (or of an already scaled subtree), by argument name (`apost` for a+)."""
    if isinstance(tree, ast.Leaf):
        return frozenset(_argument_names(tree.term))
    if isinstance(tree, ast.Scaled):
        return leaf_variables(tree.operand)
    if isinstance(tree, (ast.Min, ast.Max)):
        return frozenset().union(*(leaf_variables(a) for a in tree.args))
    if isinstance(tree, ast.Guard):
        return (frozenset(_argument_names(tree.theta)) | leaf_variables(tree.holds)
                | leaf_variables(tree.violated))
    return frozenset()


def _argument_names(term) -> set:
    return {var.argument for var in variables(term)}
