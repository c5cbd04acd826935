"""Trees as z3 expressions: the one translation behind the sign test's solver states
(`solver.py`) and the synthesis of monitors from models (`kyx/z3_terms.py`).

`Z3Printer.print(tree)` folds the tree once, post-order (shared subtrees once), and hands each
node with its children's z3 expressions to the method for its type, `_print_<Type>`, as sympy's
printers do. The arithmetic and the connectives are the same for both users; a subclass says
what differs: how a variable and a constant become z3 names or values (`_print_Var`,
`_print_Param`), what a division or a power admits (`_divide`, `_power`), and the node types
only it has (a normalised monitor's atoms; a dL formula's comparisons and quantifiers). Numbers
are exact rationals: `0.1` is 1/10, never the nearest double.

Each printer builds its expressions in its own z3 context (`ctx`), never z3's global one: z3's
answers depend on every term its context has seen, so in a shared context the states found for
one monitor would depend on what else the process solved before (compiling one model alone and
compiling all of `models/` gave different sign tests). Everything that meets these expressions
(a solver, a goal, a constant) must be made in `printer.ctx`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from fractions import Fraction
from typing import Any

from ..language import ast
from ..language.functions import spells_every_function
from ..language.parse import literal_fraction
from ..language.traversal import Walker

Z3 = Any  # a z3 expression or context (z3 ships no type information)


@spells_every_function("_call_")
class Z3Printer(Walker[Z3]):
    """Term and connective methods shared by every tree; see the module docstring. A node type
    without a `_print_<Type>` method is a compiler bug (`UnknownNode`, as in every walker); a
    construct the printer knows but z3's real arithmetic does not cover (a transcendental
    function) is `unsupported` (the sign test then samples, the synthesis refuses)."""

    PREFIX = "_print_"

    def __init__(self, ctx: Z3 = None) -> None:
        import z3  # a native library: loaded only where a query is made

        self.z3 = z3
        self.ctx = ctx if ctx is not None else z3.Context()
        self.memo: dict[int, Z3] = {}  # node id -> z3 expression, across the trees printed

    def real(self, value: Fraction) -> Z3:
        """The z3 rational `value`, exactly."""
        return self.z3.RealVal(f"{value.numerator}/{value.denominator}", self.ctx)

    def real_variable(self, name: str) -> Z3:
        return self.z3.Real(name, self.ctx)

    def print(self, node: ast.Node) -> Z3:
        return self.walk(node, memo=self.memo)

    def unsupported(self, what: str, node: ast.Node) -> Exception:
        """The exception for a construct z3's real arithmetic does not cover (to raise)."""
        return ValueError(f"z3 cannot take {what} here")

    # terms

    def _print_Num(self, node: ast.Num, values: Sequence[Z3]) -> Z3:
        exact = literal_fraction(node.text) if node.text else None
        return self.real(exact if exact is not None else Fraction(node.value))

    def _print_Neg(self, node: ast.Neg, values: Sequence[Z3]) -> Z3:
        return -values[0]

    def _print_BinOp(self, node: ast.BinOp, values: Sequence[Z3]) -> Z3:
        left, right = values
        if node.op in ast.RING:
            return ast.RING[node.op](left, right)
        if node.op == "/":
            return self._divide(node, left, right)
        return self._power(node, left)

    def _divide(self, node: ast.BinOp, left: Z3, right: Z3) -> Z3:
        return left / right

    def _power(self, node: ast.BinOp, base: Z3) -> Z3:
        raise NotImplementedError

    def _print_Call(self, node: ast.Call, values: Sequence[Z3]) -> Z3:
        return getattr(self, "_call_" + node.function)(node, values)

    # one method per built-in function (functions.py)
    def _call_min(self, node: ast.Call, values: Sequence[Z3]) -> Z3:
        return self._pick(values, lambda value, best: value < best)

    def _call_max(self, node: ast.Call, values: Sequence[Z3]) -> Z3:
        return self._pick(values, lambda value, best: value > best)

    def _pick(self, values: Sequence[Z3], better: Callable[[Z3, Z3], Z3]) -> Z3:
        result = values[0]
        for value in values[1:]:
            result = self.z3.If(better(value, result), value, result)
        return result

    def _call_abs(self, node: ast.Call, values: Sequence[Z3]) -> Z3:
        (x,) = values
        return self.z3.If(x >= 0, x, -x)

    def _call_exp(self, node: ast.Call, values: Sequence[Z3]) -> Z3:
        raise self.unsupported("exp (transcendental)", node)

    def _call_sqrt(self, node: ast.Call, values: Sequence[Z3]) -> Z3:
        return self.root(node, values[0], 1, 2)

    def _call_sin(self, node: ast.Call, values: Sequence[Z3]) -> Z3:
        raise self.unsupported("sin (transcendental)", node)

    def _call_cos(self, node: ast.Call, values: Sequence[Z3]) -> Z3:
        raise self.unsupported("cos (transcendental)", node)

    def _call_pi(self, node: ast.Call, values: Sequence[Z3]) -> Z3:
        raise self.unsupported("pi (transcendental)", node)

    def root(self, node: ast.Node, base: Z3, p: int, q: int) -> Z3:
        """base^(p/q) for q > 1 (a real root): only where the subclass can say when it has a
        value (a new variable and its defining equations, `solver._Encoder`)."""
        raise self.unsupported(f"a root (the power ^({p}/{q}))", node)

    # connectives

    def _print_Truth(self, node: ast.Truth, values: Sequence[Z3]) -> Z3:
        return self.z3.BoolVal(node.value, self.ctx)

    def _print_Not(self, node: ast.Not, values: Sequence[Z3]) -> Z3:
        return self.z3.Not(values[0], self.ctx)

    def _print_And(self, node: ast.And, values: Sequence[Z3]) -> Z3:
        return self.z3.And(*values, self.ctx)

    def _print_Or(self, node: ast.Or, values: Sequence[Z3]) -> Z3:
        return self.z3.Or(*values, self.ctx)
