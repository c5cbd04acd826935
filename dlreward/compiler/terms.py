"""The numeric meaning of terms, shared by constant folding, `dlreward eval` and the printers.

Powers follow the reals, not Python: `x^(1/3)` is the real cube root (negative for negative x,
paper-notes item 8), `x^(p/q)` with odd q is the real root, integer powers are exact. Any other
power of a negative base has no real value and yields NaN, which the generated code reports.
"""

from __future__ import annotations

import math
from fractions import Fraction
from functools import singledispatch
from typing import Optional

from . import ast


def rational_exponent(term) -> Optional[Fraction]:
    """The exponent as a fraction when it is written as a literal `k`, `-k` or `p/q`."""
    if isinstance(term, ast.Num):
        fraction = Fraction(term.text or repr(term.value)) if term.value == term.value else None
        return fraction if fraction is not None and fraction.denominator < 10**6 else None
    if isinstance(term, ast.Neg):
        inner = rational_exponent(term.operand)
        return -inner if inner is not None else None
    if isinstance(term, ast.BinOp) and term.op == "/":
        p, q = rational_exponent(term.left), rational_exponent(term.right)
        if p is not None and q is not None and q != 0:
            return p / q
    return None


def real_power(base: float, exponent: float, rational: Optional[Fraction] = None) -> float:
    """`base ^ exponent` over the reals (see the module docstring)."""
    if rational is not None and rational.denominator % 2 == 1 and base < 0:
        magnitude = abs(base) ** float(rational)
        return -magnitude if rational.numerator % 2 else magnitude
    try:
        result = base ** exponent
    except ZeroDivisionError:
        return math.inf
    except OverflowError:
        return math.inf
    return result if isinstance(result, float) else math.nan


def variables(term):
    """The `Var` nodes of a term, in order, with repetitions."""
    if isinstance(term, ast.Var):
        yield term
    elif isinstance(term, ast.Neg):
        yield from variables(term.operand)
    elif isinstance(term, ast.BinOp):
        yield from variables(term.left)
        yield from variables(term.right)
    elif isinstance(term, ast.Call):
        for arg in term.args:
            yield from variables(arg)


@singledispatch
def evaluate(term, parameters: dict, state: dict) -> float:
    """Value of `term`; state variables are looked up by argument name (`apost` for a+).

    Raises KeyError for a variable missing from `state`.
    """
    raise TypeError(f"not a term: {term!r}")


@evaluate.register
def _(term: ast.Num, parameters, state):
    return term.value


@evaluate.register
def _(term: ast.Param, parameters, state):
    return parameters[term.name]


@evaluate.register
def _(term: ast.Var, parameters, state):
    return state[term.argument]


@evaluate.register
def _(term: ast.Neg, parameters, state):
    return -evaluate(term.operand, parameters, state)


@evaluate.register
def _(term: ast.BinOp, parameters, state):
    left = evaluate(term.left, parameters, state)
    right = evaluate(term.right, parameters, state)
    if term.op == "+":
        return left + right
    if term.op == "-":
        return left - right
    if term.op == "*":
        return left * right
    if term.op == "/":
        if right == 0:
            return math.copysign(math.inf, left) if left != 0 else math.nan
        return left / right
    return real_power(left, right, rational_exponent(term.right))


@evaluate.register
def _(term: ast.Call, parameters, state):
    values = [evaluate(a, parameters, state) for a in term.args]
    if term.function == "min":
        return min(values)
    if term.function == "max":
        return max(values)
    if term.function == "abs":
        return abs(values[0])
    try:
        return math.exp(values[0])
    except OverflowError:
        return math.inf
