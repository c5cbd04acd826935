"""The numeric meaning of terms in float64, shared by constant folding, `dlreward eval` and the
proof obligations' numeric checks.

Powers follow the reals, not Python: `x^(1/3)` is the real cube root (negative for negative x,
docs/semantics.md "Powers"), `x^(p/q)` with odd q is the real root, integer powers are exact
where float64 allows. Any other power of a negative base has no real value and yields NaN,
which the generated code reports.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from fractions import Fraction

from . import ast
from .functions import FUNCTIONS
from .parse import literal_fraction
from .traversal import Walker

# Exponents written as fractions p/q with q below this are read as rationals (real roots).
MAX_DENOMINATOR = 10**6


def rational_exponent(term: ast.Node) -> Fraction | None:
    """The exponent as a fraction when it is written as a literal `k`, `-k`, `p/q` or `-(p/q)`.

    Only those shapes (constant work: a tower `x^x^...^x` is not folded at every level)."""
    sign = 1
    if isinstance(term, ast.Neg):
        sign, term = -1, term.operand
    value: Fraction | None
    if isinstance(term, ast.BinOp) and term.op == "/":
        p, q = _signed_literal(term.left), _signed_literal(term.right)
        value = p / q if p is not None and q is not None and q != 0 else None
    else:
        value = _signed_literal(term)
    if value is None or value.denominator >= MAX_DENOMINATOR:
        return None
    return sign * value


def _signed_literal(term: ast.Node) -> Fraction | None:
    sign = 1
    if isinstance(term, ast.Neg):
        sign, term = -1, term.operand
    if not isinstance(term, ast.Num):
        return None

    value = literal_fraction(term.text) if term.text else Fraction(term.value)
    return None if value is None else sign * value


def real_power(base: float, exponent: float, rational: Fraction | None = None) -> float:
    """`base ^ exponent` over the reals (see the module docstring)."""
    if rational is not None and rational.denominator % 2 == 1 and base < 0:
        try:
            magnitude: float = abs(base) ** float(rational)
        except (OverflowError, ZeroDivisionError):
            magnitude = math.inf
        return -magnitude if rational.numerator % 2 else magnitude
    try:
        result = base**exponent
    except ZeroDivisionError:
        return math.inf
    except OverflowError:
        return math.inf
    return result if isinstance(result, float) else math.nan


def float_value(
    term: ast.Node, parameters: Mapping[str, float], state: Mapping[str, float]
) -> float:
    """Value of `term` in float64; state variables by argument name (`apost` for a+), free
    constants by name in `state` as well.

    Raises KeyError for a variable or free constant missing from `state`.
    """

    return FloatValue(parameters, state).walk(term)


class FloatValue(Walker[float]):
    """The float64 value of every term node (the module docstring's semantics)."""

    def __init__(self, parameters: Mapping[str, float], state: Mapping[str, float]) -> None:
        self.parameters, self.state = parameters, state

    def walk_Num(self, node: ast.Num, values: Sequence[float]) -> float:
        return node.value

    def walk_Param(self, node: ast.Param, values: Sequence[float]) -> float:
        return self.state[node.name] if node.free else self.parameters[node.name]

    def walk_Var(self, node: ast.Var, values: Sequence[float]) -> float:
        return self.state[node.argument]

    def walk_Neg(self, node: ast.Neg, values: Sequence[float]) -> float:
        return -values[0]

    def walk_BinOp(self, node: ast.BinOp, values: Sequence[float]) -> float:
        return _binary(node, *values)

    def walk_Call(self, node: ast.Call, values: Sequence[float]) -> float:
        return FUNCTIONS[node.function].value(*values)


def _binary(node: ast.BinOp, left: float, right: float) -> float:
    try:
        if node.op in ast.RING:
            value: float = ast.RING[node.op](left, right)
            return value
    except OverflowError:  # pragma: no cover - float arithmetic gives inf, not errors
        return math.inf
    if node.op == "/":
        if right == 0:
            return math.copysign(math.inf, left) if left != 0 else math.nan
        return left / right
    return real_power(left, right, rational_exponent(node.right))


def number(value: Fraction) -> ast.Num | ast.Neg | ast.BinOp:
    """A literal for an exact rational: `3`, `0.25`, or `1/3` (KeYmaera X has no `e`)."""
    if value < 0:
        return ast.Neg(number(-value))
    if value.denominator == 1:
        return ast.Num(float(value), str(value.numerator))
    decimal = _decimal_text(value)
    if decimal is not None:
        return ast.Num(float(value), decimal)
    return ast.BinOp("/", number(Fraction(value.numerator)), number(Fraction(value.denominator)))


def _decimal_text(value: Fraction) -> str | None:
    denominator, twos, fives = value.denominator, 0, 0
    while denominator % 2 == 0:
        denominator //= 2
        twos += 1
    while denominator % 5 == 0:
        denominator //= 5
        fives += 1
    if denominator != 1:
        return None
    digits = max(twos, fives)
    scaled = value.numerator * 10**digits // value.denominator
    text = str(scaled).rjust(digits + 1, "0")
    return f"{text[:-digits]}.{text[-digits:]}".rstrip("0").rstrip(".") if digits else text
