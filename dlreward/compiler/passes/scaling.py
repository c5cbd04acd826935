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

from collections.abc import Callable, Sequence

from ..language import ast
from ..language.show import show
from ..language.traversal import Walker, state_arguments

# (message, span) -> the user error to raise, positioned in the file that wrote the rule
ErrorAt = Callable[[str, ast.Span | None], Exception]


def scale(
    expr: ast.SafetyExpr,
    robustness_of: Callable[[str], ast.Robustness],
    error: ErrorAt | None = None,
) -> ast.Robustness:
    """The robustness tree of a resolved safety expression. `error(message, span)` makes the
    user error of a component-wise rule that scales no leaf (`componentwise`)."""
    if isinstance(expr, ast.QOf):
        return robustness_of(expr.monitor)
    if isinstance(expr, ast.Uniform):
        return ast.Scaled(expr.scaling, scale(expr.operand, robustness_of, error))
    if isinstance(expr, ast.Componentwise):
        return componentwise(scale(expr.operand, robustness_of, error), expr.rules, error)
    raise TypeError(f"not a resolved safety expression: {expr!r}")


def componentwise(
    tree: ast.Robustness, rules: tuple[ast.ScaleRule, ...], error: ErrorAt | None = None
) -> ast.Robustness:
    """C↓V of Def. 5, for an ordered list of rules: one bottom-up walk over min, max and
    guards; leaves (and subtrees already scaled uniformly) are matched against the rules.
    A rule that scales no leaf would be a silent no-op (`C on {v}` where every leaf reads
    `v+`): it is an error, raised through `error(message, span)`."""
    walk = _Componentwise(rules)
    scaled = walk.walk(tree)
    for rule in rules:
        if rule not in walk.used and error is not None:
            raise error(_unmatched(rule, walk.leaves), rule.span)
    return scaled


def _unmatched(rule: ast.ScaleRule, leaves: list[ast.Leaf | ast.Scaled]) -> str:
    what = (
        f"{{{', '.join(_spelled(v) for v in sorted(rule.variables or ()))}}}"
        if rule.target is None
        else "(" + show(rule.target) + ")"
    )
    reads = sorted({_spelled(v) for leaf in leaves for v in state_arguments(leaf)})
    why = (
        "no leaf is that term"
        if rule.target is not None
        else "no leaf reads only variables of that set"
    )
    return (
        f"'{rule.scaling} on {what}' scales no leaf of the safety reward ({why}, or an "
        f"earlier rule took it; its leaves read {', '.join(reads) or 'no variable'}): "
        "the rule would change nothing"
    )


def _spelled(argument: str) -> str:
    """An argument as `.mx` writes it: `vpost` is `v+`."""
    return argument[:-4] + "+" if argument.endswith("post") else argument


class _Componentwise(Walker[ast.Robustness]):
    LEAVES = (ast.Leaf, ast.Scaled) + ast.TERM_TYPES  # a guard's θ is a term: kept as it is

    def __init__(self, rules: tuple[ast.ScaleRule, ...]) -> None:
        self.rules = rules
        self.used: set[ast.ScaleRule] = set()  # the rules that scaled a leaf
        self.leaves: list[ast.Leaf | ast.Scaled] = []

    def leaf(self, node: object) -> object:
        return node

    def walk_Min(self, node: ast.Min, results: Sequence[ast.Robustness]) -> ast.Robustness:
        return ast.Min(tuple(results))

    def walk_Max(self, node: ast.Max, results: Sequence[ast.Robustness]) -> ast.Robustness:
        return ast.Max(tuple(results))

    def walk_Guard(self, node: ast.Guard, results: Sequence[ast.Robustness]) -> ast.Robustness:
        return ast.Guard(node.theta, node.atom_id, results[1], results[2], node.op)

    def walk_Infinity(
        self, node: ast.Infinity, results: Sequence[ast.Robustness]
    ) -> ast.Robustness:
        return node  # ±∞ from true/false is no component of any variable set

    def walk_Leaf(
        self, node: ast.Leaf | ast.Scaled, results: Sequence[ast.Robustness]
    ) -> ast.Robustness:
        self.leaves.append(node)
        for rule in self.rules:
            if _matches(rule, node):
                self.used.add(rule)
                return ast.Scaled(rule.scaling, node)
        return node

    walk_Scaled = walk_Leaf


def _matches(rule: ast.ScaleRule, leaf: ast.Leaf | ast.Scaled) -> bool:
    if rule.target is not None:
        return isinstance(leaf, ast.Leaf) and leaf.term == rule.target
    assert rule.variables is not None  # a rule names a term or a set of variables
    return state_arguments(leaf) <= rule.variables
