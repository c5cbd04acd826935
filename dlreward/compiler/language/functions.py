"""The built-in functions of the formula language: one row each, read by every pass.

As sympy's printers read `known_functions`, the parser (names and arities), the float and
exact evaluators, the printers (generated Python, numpy/JAX/torch, KeYmaera X, sympy) and z3
all take a function's meaning from its row here. A target whose spelling needs more than a
name (the exact reference's error bound, z3's encoding) has one method per function, named
after the row (`_exact_sqrt`, `_call_sqrt`), and `spells_every_function` refuses, when the
class is defined, a target that lacks one: adding a function cannot be forgotten somewhere.

Adding a function: one `BuiltinFunction` row below (with its `llvm` intrinsic where LLVM has one),
then the methods `spells_every_function` asks for when the package is imported (a test imports
every target), and a line in docs/semantics.md ("Functions").
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from . import ast


@dataclass(frozen=True)
class BuiltinFunction:
    """One built-in function.

    `fewest`/`most`: how many arguments it takes (`most` None: any number from `fewest` on,
    as `min(a, b, c)`). `value`: its float64 value, the reference the generated code is held
    to (never raises: NaN where the function has no real value, ±inf on overflow). `python`:
    its spelling in a generated scalar module (a `_`-prefixed global there, see
    `python_printer.PythonPrinter`); `array`: the attribute of numpy, jax.numpy and torch, which
    spell these alike; `sympy`: the sympy function (the proof obligations and exact values).
    `keymaerax`: its arity in KeYmaera X's library `kyx.math`, where `min` and `max` are
    binary, so longer calls are printed nested (None: KeYmaera X has no such function).
    `hides_nonfinite`: the function can turn a NaN or an infinite argument into a finite
    value (`min(NaN, 1)` is 1 or NaN by argument order, `exp(-inf)` is 0), so the generated
    code checks its arguments itself (docs/semantics.md "No silent NaN"); `abs` and `sqrt`
    pass NaN and infinity on to their parent, which is checked. `defined`: where it has a
    real value, as a condition on its arguments that works on floats, sympy and z3 terms
    alike (None: everywhere). `llvm`: the LLVM intrinsic of the large monitors' back end
    (`emit_llvm`), the one numba calls (None: lowered otherwise, as `min` and `max` are, or
    not at all, and numba takes the family). `constant`: a function of no arguments that is
    a number (`pi()`): its spellings are values, not calls (`_math.pi`, `_jnp.pi`).
    """

    name: str
    fewest: int
    most: int | None
    value: Callable[..., float]
    python: str
    array: str
    sympy: str
    keymaerax: int | None
    hides_nonfinite: bool
    defined: Callable[..., Any] | None = None
    llvm: str | None = None
    constant: bool = False

    def takes(self, count: int) -> bool:
        return count >= self.fewest and (self.most is None or count <= self.most)

    def arity_text(self) -> str:
        """`1`, `at least 2`: for "takes ... argument(s)" messages."""
        return str(self.fewest) if self.fewest == self.most else f"at least {self.fewest}"


def _exp(x: float) -> float:
    try:
        return math.exp(x)
    except OverflowError:
        return math.inf


def _sqrt(x: float) -> float:
    return math.sqrt(x) if x >= 0 else math.nan  # NaN stays NaN: `NaN >= 0` is false


def _periodic(function: Callable[[float], float]) -> Callable[[float], float]:
    """`math.sin`/`math.cos` as the generated code computes them: NaN at ±inf, not an error."""
    return lambda x: function(x) if math.isfinite(x) else math.nan


FUNCTIONS = {
    f.name: f
    for f in (
        BuiltinFunction("min", 2, None, min, "_min", "minimum", "Min", 2, True),
        BuiltinFunction("max", 2, None, max, "_max", "maximum", "Max", 2, True),
        BuiltinFunction("abs", 1, 1, abs, "_abs", "abs", "Abs", 1, False, llvm="fabs"),
        BuiltinFunction("exp", 1, 1, _exp, "_math.exp", "exp", "exp", 1, True, llvm="exp"),
        BuiltinFunction(
            "sqrt",
            1,
            1,
            _sqrt,
            "_math.sqrt",
            "sqrt",
            "sqrt",
            1,
            False,
            defined=lambda x: x >= 0,
            llvm="sqrt",
        ),
        # KeYmaera X's kyx.math has them; sin(±inf) and cos(±inf) are NaN, which their parent
        # checks as for abs and sqrt
        BuiltinFunction(
            "sin", 1, 1, _periodic(math.sin), "_math.sin", "sin", "sin", 1, False, llvm="sin"
        ),
        BuiltinFunction(
            "cos", 1, 1, _periodic(math.cos), "_math.cos", "cos", "cos", 1, False, llvm="cos"
        ),
        BuiltinFunction(
            "pi", 0, 0, lambda: math.pi, "_math.pi", "pi", "pi", 0, False, constant=True
        ),
    )
}


def hidden_operands(node: ast.Node) -> tuple[int, ...]:
    """Positions, among `traversal.children(node)`, of the operands whose NaN or infinity
    `node` may turn into a finite value (docs/semantics.md "No silent NaN"): `1 / inf` is 0
    and `x ^ 0` is 1, so a quotient's denominator and both sides of a power, and every
    argument of a function whose row says so (`min`, `max`, `exp`). The one rule for which
    operands the generated code checks itself, and through which a non-finite value reaches
    its parent."""
    if isinstance(node, ast.Call):
        row = FUNCTIONS.get(node.function)
        return tuple(range(len(node.args))) if row is not None and row.hides_nonfinite else ()
    if isinstance(node, ast.BinOp):
        return {"/": (1,), "^": (0, 1)}.get(node.op, ())
    return ()


def spells_every_function(prefix: str) -> Callable[[type], type]:
    """A class decorator for a target that spells functions as methods: refuses the class, as
    it is defined, unless it has a method `prefix + name` for every function."""

    def checked(target: type) -> type:
        missing = [name for name in FUNCTIONS if not hasattr(target, prefix + name)]
        if missing:
            raise TypeError(
                f"{target.__name__} has no method {prefix}<name> for the built-in "
                f"function(s) {', '.join(missing)} (dlreward/compiler/language/functions.py)"
            )
        return target

    return checked
