"""The exact reference: verdict and Q straight from the AST, in exact arithmetic.

Entry points: `evaluate(term, state)`, `verdict(formula, state)`, `robustness(tree, state)`.
Tests and the generated sign tests use it as the oracle for the generated float code, so it
shares nothing with the code generator but the AST.

Values are exact: `Fraction`s for the rational operations (a state's floats are rationals,
literals are read as written, `0.1` is 1/10), sympy numbers for real roots, `exp` and other
irrational powers. Every value comes with a rigorous bound on how far the generated float64
code can be from it *at the same float state*, derived from the term: a running error analysis
(Higham, "Accuracy and Stability of Numerical Algorithms", ch. 3) with unit roundoff u = 2^-53
per operation, 2u for the library functions (pow, cbrt, exp), and the propagation of operand
errors through each operation. So `|code(t) - exact(t)| <= bound(t)` is a theorem about the
float code, not a tolerance someone guessed, and a test that compares against it fails only
when the code computes something else.

Decisions follow from the bounds: an atom is *decided* when its exact θ is farther from 0 than
its bound (or its bound is 0); the verdict is three-valued (None where an undecided atom
matters); Q is an interval that the code's value must lie in. `Undefined` is raised where the
exact value does not exist (a zero denominator, an even root of a negative number); a value whose
float computation may overflow or hit a zero denominator marks the result `may_fail`: there the
module may raise its ValueError.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from ..language import ast
from ..language.functions import spells_every_function
from ..language.parse import literal_fraction
from ..language.terms import rational_exponent
from ..language.traversal import Plan, Walker, fold

U = 2.0**-53  # unit roundoff of float64
# U bounds the relative error of a rounding only above the subnormal range; below it the error
# is absolute, up to half the subnormal spacing: every rounded result adds TINY (the spacing)
TINY = math.ulp(0.0)
LIBRARY = 2 * U  # pow, cbrt, exp: faithfully rounded (within one ulp)
FLOAT_MAX = Fraction(1.7976931348623157e308)
_SLACK = 1.0 + 2.0**-40  # rounds every bound computed in float64 upwards
_MAX_BITS = 1 << 16  # larger exact intermediates are beyond float64 anyway

# An exact number: a Fraction, a sympy number (roots, exp, π: sympy ships no types), or
# ±math.inf (Q of true/false)
Exact = Any
State = Mapping[str, Any]  # argument name -> float, Fraction or exact sympy number


class Undefined(ArithmeticError):
    """The exact value does not exist: the state is outside the term's domain."""


@dataclass(frozen=True)
class Value:
    """An exact value, a bound on the float code's distance from it, and whether the float
    code may fail (overflow, a zero denominator after rounding) on the way."""

    exact: Exact
    bound: float
    may_fail: bool = False

    def to_float(self) -> float:
        return to_float(self.exact)


def to_float(value: Exact) -> float:
    """The nearest float (±inf beyond float64's range)."""
    try:
        if isinstance(value, (Fraction, int, float)):
            return float(value)
        return float(value.evalf(30))  # a sympy number
    except OverflowError:
        return math.inf if value > 0 else -math.inf


def sign(value: Exact) -> int | None:
    """-1, 0 or 1; None when a sympy number is too close to 0 to tell and not provably 0."""
    if isinstance(value, (Fraction, int, float)):
        return (value > 0) - (value < 0)
    approximation = value.evalf(60)
    if abs(approximation) > 1e-45:
        return 1 if approximation > 0 else -1
    zero = value.equals(0)
    return 0 if zero else None


def magnitude(value: Exact) -> float:
    """|value| rounded up to a float (inf beyond float range; at least one subnormal spacing
    for a nonzero value: float() of 6e-326 is 0, and of a subnormal off by up to half a TINY)."""
    if isinstance(value, Fraction):
        if value.numerator.bit_length() - value.denominator.bit_length() > 1030:
            return math.inf
        try:
            return abs(float(value)) * _SLACK + (TINY if value else 0.0)
        except OverflowError:
            return math.inf
    if isinstance(value, float):
        return abs(value)
    return abs(to_float(value)) * _SLACK


# ---------------------------------------------------------------------- terms


def evaluate(term: ast.Term, state: State, parameters: Mapping[str, float] | None = None) -> Value:
    """Exact value and float error bound of `term`; variables by argument name, parameters and
    free constants by name (in `parameters`, else in `state`)."""
    return TermValue(state, parameters).walk(term)


@spells_every_function("_exact_")
class TermValue(Walker[Value]):
    """The exact value and float error bound of every term node at one state."""

    def __init__(self, state: State, parameters: Mapping[str, float] | None = None) -> None:
        self.state, self.parameters = state, parameters or {}

    def walk_Num(self, node: ast.Num, values: Sequence[Value]) -> Value:
        return _literal(node)

    def walk_Var(self, node: ast.Var, values: Sequence[Value]) -> Value:
        return Value(_exact_value(self.state[node.argument]), 0.0)

    def walk_Param(self, node: ast.Param, values: Sequence[Value]) -> Value:
        name = node.name
        return Value(
            Fraction(self.parameters[name] if name in self.parameters else self.state[name]), 0.0
        )

    def walk_Neg(self, node: ast.Neg, values: Sequence[Value]) -> Value:
        (a,) = values
        return Value(-a.exact, a.bound, a.may_fail)

    def walk_BinOp(self, node: ast.BinOp, values: Sequence[Value]) -> Value:
        return _binary(node, *values)

    def walk_Call(self, node: ast.Call, values: Sequence[Value]) -> Value:
        fail = any(v.may_fail for v in values)
        rule: Callable[[Sequence[Value], bool], Value] = getattr(self, "_exact_" + node.function)
        return rule(values, fail)

    # one method per built-in function (functions.py), each with its float error bound
    @staticmethod
    def _exact_min(values: Sequence[Value], fail: bool) -> Value:
        return _pick(min, values, fail)

    @staticmethod
    def _exact_max(values: Sequence[Value], fail: bool) -> Value:
        return _pick(max, values, fail)

    @staticmethod
    def _exact_abs(values: Sequence[Value], fail: bool) -> Value:
        (a,) = values
        return Value(
            abs(a.exact) if isinstance(a.exact, Fraction) else _sympy_abs(a.exact), a.bound, fail
        )

    @staticmethod
    def _exact_exp(values: Sequence[Value], fail: bool) -> Value:
        import sympy  # heavy (a quarter second): loaded only for exp and powers

        (a,) = values
        argument = to_float(a.exact)
        if argument + a.bound > 709.0:
            return Value(Fraction(0), math.inf, True)
        exact = sympy.exp(
            sympy.Rational(a.exact.numerator, a.exact.denominator)
            if isinstance(a.exact, Fraction)
            else a.exact
        )
        value = magnitude(exact)
        if a.bound < 700.0:
            # the float argument is within a.bound of the exact one: |e^(x+d) - e^x| <=
            # e^x (e^|d| - 1)
            bound = value * math.expm1(a.bound) * 2 + LIBRARY * value * 2
        else:
            # so far off that only the range helps: the float result lies in [0, e^(x + bound)]
            bound = (math.exp(argument + a.bound) * (1 + LIBRARY) + value) * 2
        return _checked(exact, bound, fail)

    @staticmethod
    def _exact_sin(values: Sequence[Value], fail: bool) -> Value:
        return _periodic("sin", values, fail)

    @staticmethod
    def _exact_cos(values: Sequence[Value], fail: bool) -> Value:
        return _periodic("cos", values, fail)

    @staticmethod
    def _exact_pi(values: Sequence[Value], fail: bool) -> Value:
        import sympy  # heavy (a quarter second): loaded only for the functions that need it

        # math.pi is the double nearest π: within half an ulp of it
        return Value(sympy.pi, math.ulp(math.pi) / 2 * _SLACK, fail)

    @staticmethod
    def _exact_sqrt(values: Sequence[Value], fail: bool) -> Value:
        # x^(1/2) (the same value, no real one below 0): math.sqrt is correctly rounded, within
        # the bound the power's library call is allowed
        (a,) = values
        if sign(a.exact) == -1:
            raise Undefined("sqrt of a negative number")
        half = Fraction(1, 2)
        root = _real_power(a, Value(half, 0.0), half, fail)
        # IEEE 754 rounds sqrt correctly: from an exact argument, a root that is a float is
        # computed exactly (bound 0), which decides `x+ = sqrt(y)` at y = 9/4, x+ = 3/2
        rational = _as_fraction(root.exact)
        if a.bound == 0 and rational is not None and _representable(rational):
            return Value(rational, 0.0, fail)
        return root


def _periodic(name: str, values: Sequence[Value], fail: bool) -> Value:
    """sin or cos of a value known to within its bound: the exact value is sympy's; the float
    code's result lies in mpmath's interval image of [x - bound, x + bound], plus the library's
    one ulp (glibc's sin and cos are faithfully rounded, `LIBRARY`)."""
    import mpmath
    import sympy  # heavy (a quarter second): loaded only for the functions that need it

    (a,) = values
    if not math.isfinite(a.bound):
        return Value(Fraction(0), math.inf, True)
    argument = (
        sympy.Rational(a.exact.numerator, a.exact.denominator)
        if isinstance(a.exact, Fraction)
        else a.exact
    )
    exact = getattr(sympy, name)(argument)
    precision = mpmath.iv.prec
    mpmath.iv.prec = 160  # the interval context has no workprec of its own
    try:
        with mpmath.workprec(160):
            centre = mpmath.mpf(str(sympy.N(argument, 50)))
            spread = mpmath.mpf(a.bound) + abs(centre) * mpmath.mpf(2) ** -150
            image = getattr(mpmath.iv, name)(mpmath.iv.mpf([centre - spread, centre + spread]))
            value = getattr(mpmath, name)(centre)
            reach = max(abs(mpmath.mpf(image.a) - value), abs(mpmath.mpf(image.b) - value))
    finally:
        mpmath.iv.prec = precision
    return _checked(exact, float(reach) * _SLACK + LIBRARY * abs(float(value)), fail)


def _float_exponent_is_exact(exponent: Exact, b: Value) -> bool:
    """Whether the code raises to exactly this exponent: a literal that is a float (1/2, not
    1/3), or a computed one without rounding error."""
    return isinstance(exponent, Fraction) and b.bound == 0 and _representable(exponent)


def _as_fraction(value: Exact) -> Fraction | None:
    """A rational value as a Fraction (sympy's Rational included); None for an irrational."""
    if isinstance(value, Fraction):
        return value
    if getattr(value, "is_Rational", False):
        return Fraction(int(value.p), int(value.q))
    return None


def _exact_value(value: Exact) -> Exact:
    """A state's value as an exact number: a float or rational as a Fraction; an exact
    irrational (sympy's sqrt(2), which a program's run may assign) as it is."""
    return Fraction(value) if isinstance(value, (int, float, Fraction)) else value


def _literal(node: ast.Num) -> Value:
    exact = literal_fraction(node.text) if node.text else None
    if exact is None:
        exact = Fraction(node.value)
    return Value(exact, magnitude(Fraction(node.value) - exact))


def _checked(exact: Exact, bound: float, may_fail: bool) -> Value:
    """A result, flagged `may_fail` when its float computation may leave float64's range."""
    size = magnitude(exact)
    may_fail = may_fail or not math.isfinite(bound) or size + bound > float(FLOAT_MAX)
    return Value(exact, (bound + TINY) * _SLACK, may_fail)


def _representable(value: Exact) -> bool:
    """Whether a rational is a finite float64 exactly."""
    if not isinstance(value, Fraction):
        return False
    try:
        as_float = float(value)
    except OverflowError:
        return False
    return math.isfinite(as_float) and Fraction(as_float) == value


def _correctly_rounded(exact: Exact, a: Value, b: Value, fail: bool) -> Value | None:
    """IEEE 754 rounds + - * / correctly: from exact operands, a representable result is
    computed exactly (bound 0), which decides `x*x - y = 0` at x = 3, y = 9."""
    if a.bound == 0 and b.bound == 0 and _representable(exact):
        return Value(exact, 0.0, fail)
    return None


def _binary(node: ast.BinOp, a: Value, b: Value) -> Value:
    fail = a.may_fail or b.may_fail
    if node.op in "+-":
        exact = a.exact + b.exact if node.op == "+" else a.exact - b.exact
        spread = a.bound + b.bound
        return _correctly_rounded(exact, a, b, fail) or _checked(
            exact, spread + U * (magnitude(exact) + spread), fail
        )
    if node.op == "*":
        exact = a.exact * b.exact
        spread = magnitude(a.exact) * b.bound + magnitude(b.exact) * a.bound + a.bound * b.bound
        return _correctly_rounded(exact, a, b, fail) or _checked(
            exact, spread + U * (magnitude(exact) + spread), fail
        )
    if node.op == "/":
        return _divide(a, b, fail)
    return _power(node, a, b, fail)


def _divide(a: Value, b: Value, fail: bool) -> Value:
    if sign(b.exact) == 0:
        raise Undefined("a denominator is 0")
    size_b = magnitude(b.exact) / _SLACK / _SLACK  # a lower bound on |b|
    if b.bound >= size_b:  # the float denominator may be 0: no finite bound
        return Value(a.exact / b.exact, math.inf, True)
    exact = a.exact / b.exact
    exactly = _correctly_rounded(exact, a, b, fail)
    if exactly is not None:
        return exactly
    # |a/b - â/b̂| <= (|b| ea + |a| eb) / (|b| (|b| - eb)), written without the product of
    # two small numbers (1/1e-300 would underflow it to 0)
    try:
        spread = (a.bound + magnitude(a.exact) * (b.bound / size_b)) / (size_b - b.bound)
    except (ZeroDivisionError, OverflowError):
        spread = math.inf
    return _checked(exact, spread + U * (magnitude(exact) + spread), fail)


def _power(node: ast.BinOp, a: Value, b: Value, fail: bool) -> Value:
    rational = rational_exponent(node.right)
    if rational is not None and rational.denominator == 1:
        n = int(rational)
        if 0 <= n < 2**31:
            return _integer_power(a, n, fail)
        if -(2**31) < n < 0:  # printed as 1.0 / x ** k
            return _divide(Value(Fraction(1), 0.0), _integer_power(a, -n, fail), fail)
    return _real_power(a, b, rational, fail)


def _integer_power(a: Value, n: int, fail: bool) -> Value:
    """x ** n by repeated squaring: at most 2 log2(n) + 1 multiplications."""
    if n == 0:
        return Value(Fraction(1), 0.0, fail)
    size = magnitude(a.exact)
    top = size + a.bound
    if top > 1 and n * math.log2(top) > 1030:
        return Value(_capped_power(a.exact, n), math.inf, True)
    steps = 2 * n.bit_length()
    if not _small_power(a.exact, n):
        return Value(_capped_power(a.exact, n), math.inf, True)
    exact = a.exact**n
    if a.bound == 0 and n <= 64 and _representable(exact):
        # every partial product of the repeated squaring has a shorter significand and lies
        # between 1 and |x^n| (or |x^n| and 1): representable too, so computed exactly
        return Value(exact, 0.0, fail)
    try:
        bound = n * top ** (n - 1) * a.bound + (steps + 1) * (U * top**n + TINY)
    except OverflowError:
        bound = math.inf
    return _checked(exact, bound, fail)


def _small_power(value: Exact, n: int) -> bool:
    if not isinstance(value, Fraction):
        return n <= 64
    bits = max(value.numerator.bit_length(), value.denominator.bit_length())
    return bits * n <= _MAX_BITS


def _capped_power(value: Exact, n: int) -> Fraction:
    """A stand-in for a power too large to compute exactly: its float approximation (only
    used where the bound is already infinite or the value underflows)."""
    try:
        return Fraction(to_float(value) ** n)
    except OverflowError:
        return Fraction(FLOAT_MAX) * 2


def _real_power(a: Value, b: Value, rational: Fraction | None, fail: bool) -> Value:
    """x^e for a literal rational e (the real root for an odd denominator, `_real_root`) or a
    computed e (`math.pow`: real for a negative base only at an integer exponent)."""
    import sympy  # heavy (a quarter second): loaded only for exp and powers

    base_sign = sign(a.exact)
    if base_sign is None:
        raise Undefined("the sign of a power's base cannot be decided")
    exponent = rational if rational is not None else b.exact
    integral = isinstance(exponent, Fraction) and exponent.denominator == 1
    if rational is not None:
        real = rational.denominator % 2 == 1
    else:
        real = integral
        if base_sign < 0 and integral and b.bound > 0:
            # the float exponent may miss the integer: NaN in the code
            return Value(_approximate_power(a.exact, exponent), math.inf, True)
    if base_sign < 0 and not real:
        raise Undefined("a power of a negative number with a non-integer exponent")
    exponent_sign = sign(exponent)
    if base_sign == 0 and (exponent_sign is None or exponent_sign < 0):
        raise Undefined("0 to a negative power")
    e = to_float(exponent)
    if magnitude(a.exact) > 1e300 or abs(e) > 1e6:
        return Value(_approximate_power(a.exact, exponent), math.inf, True)
    numeric = (
        not integral
        and isinstance(exponent, Fraction)
        and base_sign != 0
        and max(exponent.numerator.bit_length(), exponent.denominator.bit_length()) > 32
    )
    if integral and _small_power(a.exact, abs(int(exponent))):
        exact = a.exact ** int(exponent) if base_sign != 0 or exponent > 0 else Fraction(1)
    elif numeric:
        # a computed exponent (a double, p / 2^k with p ~ 2^52): sympy would try to simplify
        # the exact power for minutes; 320 bits of it are exact enough, and their error is added
        exact = _numeric_power(a.exact, exponent)
        exact = -exact if (base_sign < 0 and exponent.numerator % 2 == 1) else exact
    else:
        base = (
            sympy.Rational(a.exact.numerator, a.exact.denominator)
            if isinstance(a.exact, Fraction)
            else a.exact
        )
        power = (
            exponent
            if not isinstance(exponent, Fraction)
            else sympy.Rational(exponent.numerator, exponent.denominator)
        )
        root = sympy.Abs(base) ** power
        odd_numerator = isinstance(exponent, Fraction) and exponent.numerator % 2 == 1
        exact = -root if (base_sign < 0 and odd_numerator) else root
    if a.bound == 0 and not integral and _float_exponent_is_exact(exponent, b):
        # pow is faithfully rounded (LIBRARY): a result that is a float is returned exactly,
        # which decides `x+ = y^(1/2)` at y = 4, x+ = 2
        result = _as_fraction(exact)
        if result is not None and _representable(result):
            return Value(result, 0.0, fail)
    size_a, value = magnitude(a.exact), magnitude(exact)
    lowest = size_a - a.bound
    try:
        if lowest <= 0:  # the rounded base may be 0 or change sign: a coarse bound
            bound = 2 * (size_a + a.bound) ** e if e > 0 else math.inf
        else:
            slope = abs(e) * max(lowest ** (e - 1), (size_a + a.bound) ** (e - 1))
            bound = slope * a.bound
        # the exponent is rounded to a float (1/3 is not a double), and b.bound for a computed
        exponent_error = abs(Fraction(e) - _order_key(exponent)) + Fraction(b.bound)
        if size_a > 0:
            bound += value * abs(math.log(size_a)) * float(exponent_error) * 2
        bound += LIBRARY * value * 2
        if numeric:
            bound += value * NUMERIC_POWER_ERROR
    except (OverflowError, ZeroDivisionError):
        bound = math.inf
    return _checked(exact, bound, fail)


NUMERIC_POWER_ERROR = 2.0**-300  # relative error of `_numeric_power` (320 working bits)


def _numeric_power(base: Exact, exponent: Fraction) -> Fraction:
    """|base|^exponent to 320 bits, as a Fraction."""
    import mpmath  # loaded only for a power with a computed exponent

    with mpmath.workprec(320):
        if isinstance(base, Fraction):
            magnitude_ = mpmath.mpf(abs(base.numerator)) / base.denominator
        else:
            magnitude_ = abs(mpmath.mpf(str(base.evalf(110))))
        result = mpmath.power(magnitude_, mpmath.mpf(exponent.numerator) / exponent.denominator)
        mantissa, exponent2 = result.man_exp
    return Fraction(int(mantissa)) * Fraction(2) ** int(exponent2)


def _approximate_power(value: Exact, exponent: Exact) -> Fraction:
    """A float stand-in for a power whose bound is infinite anyway."""
    try:
        return Fraction(abs(to_float(value)) ** to_float(exponent))
    except (OverflowError, ZeroDivisionError, ValueError):
        return Fraction(0)


def _pick(choose: Callable[..., Exact], values: Sequence[Value], fail: bool) -> Value:
    """min or max of exact values: one of the arguments, off by at most the largest bound."""
    exact = choose((v.exact for v in values), key=_order_key)
    return Value(exact, max(v.bound for v in values) * _SLACK, fail)


def _sympy_abs(value: Exact) -> Exact:
    import sympy  # heavy: deferred like the others (a sympy value has loaded it already)

    return sympy.Abs(value)


def _order_key(value: Exact) -> Fraction:
    """A Fraction that orders as `value` does: itself, or a 60-digit approximation of a sympy
    number (a float would be ±inf beyond 1.8e308, where exact powers easily go)."""
    if isinstance(value, Fraction):
        return value
    return Fraction(str(value.evalf(60)))


# ------------------------------------------------------------------- formulas


def verdict(
    formula: ast.Formula,
    state: State,
    parameters: Mapping[str, float] | None = None,
    tolerance: float | None = None,
) -> bool | None:
    """The monitor's truth value at the float state; None where the float code may decide an
    atom either way (its exact θ lies within its error bound of the boundary)."""
    reference = MonitorReference(formula, ast.Infinity(True), parameters, tolerance)
    return reference.evaluate(state)[0]


def atom_holds(atom: ast.Atom, theta: Value, tolerance: float | None = None) -> bool | None:
    """`θ op 0` at the state: True, False, or None when the float code may go either way."""
    if theta.may_fail and not math.isfinite(theta.bound):
        return None
    if atom.op in ("=", "!=") and tolerance:
        distance = abs(theta.exact) - Fraction(tolerance)
        margin = sign(distance)
        decided = theta.bound == 0 or (margin is not None and magnitude(distance) > theta.bound)
        if not decided or margin is None:
            return None
        holds = margin <= 0
        return holds if atom.op == "=" else not holds
    s = sign(theta.exact)
    if s is None:
        return None
    if theta.bound > 0 and (s == 0 or magnitude(theta.exact) <= theta.bound):
        return None
    return bool(ast.COMPARE[atom.op](s, 0))


@dataclass(frozen=True)
class Interval:
    """Where the float code's Q must lie: [low, high], floats rounded outwards."""

    low: float
    high: float
    may_fail: bool = False

    def contains(self, value: float) -> bool:
        return self.low <= value <= self.high


def robustness(
    tree: ast.Robustness,
    state: State,
    parameters: Mapping[str, float] | None = None,
    tolerance: float | None = None,
) -> Interval:
    """Q (Def. 2) at the state, as the interval the float code's result must lie in."""
    reference = MonitorReference(ast.Truth(True), tree, parameters, tolerance)
    return reference.evaluate(state)[1]


def _interval(value: Value) -> Interval:
    centre = value.to_float()
    if not math.isfinite(value.bound):
        return Interval(-math.inf, math.inf, True)
    spread = value.bound + abs(centre) * U * 2  # converting the exact value to a float
    return Interval(
        math.nextafter(centre - spread, -math.inf),
        math.nextafter(centre + spread, math.inf),
        value.may_fail,
    )


# --------------------------------------------------------------- a monitor, fast


class MonitorReference:
    """Verdict and Q of one monitor at many states: the distinct nodes of its terms, formula and
    robustness tree are put in post-order once (`Plan`), so that each state costs one pass of
    rules over them (and θ is evaluated once for the verdict and for Q)."""

    def __init__(
        self,
        normal: ast.Formula,
        tree: ast.Robustness,
        parameters: Mapping[str, float] | None = None,
        tolerance: float | None = None,
    ) -> None:
        self.normal, self.tree = normal, tree
        self.parameters = parameters or {}
        self.tolerance = tolerance
        self.terms = Plan(_terms_of(normal, tree))
        self.formula = Plan([normal], leaves=ast.TERM_TYPES)
        self.robustness = Plan([tree], leaves=(ast.Leaf,) + ast.TERM_TYPES)

    def values(self, state: State) -> list[Value]:
        return self.terms.run(TermValue(state, self.parameters))

    def evaluate(self, state: State) -> tuple[bool | None, Interval]:
        """(verdict or None, Interval) at the state; raises `Undefined` outside the domain."""
        values = self.values(state)
        value_of = {node: values[i] for node, i in self.terms.position.items()}
        truth = self.formula.run(_Truth(value_of, self.tolerance))
        intervals = self.robustness.run(_Intervals(value_of, self.tolerance))
        result = intervals[self.robustness.position[self.tree]]
        # the generated code computes every atom, chosen by Q or not: if any may fail, it may
        if not result.may_fail and any(v.may_fail for v in values):
            result = Interval(result.low, result.high, True)
        return truth[self.formula.position[self.normal]], result


class _Truth(Walker[bool | None]):
    """The three-valued truth of a normalised formula, from its atoms' θ values."""

    LEAVES = ast.TERM_TYPES

    def __init__(self, value_of: dict[ast.Node, Value], tolerance: float | None) -> None:
        self.value_of, self.tolerance = value_of, tolerance

    def walk_Atom(self, node: ast.Atom, results: Sequence[bool | None]) -> bool | None:
        return atom_holds(node, self.value_of[node.theta], self.tolerance)

    def walk_Truth(self, node: ast.Truth, results: Sequence[bool | None]) -> bool | None:
        return node.value

    def walk_Not(self, node: ast.Not, results: Sequence[bool | None]) -> bool | None:
        (inner,) = results
        return None if inner is None else not inner

    def walk_And(self, node: ast.And, results: Sequence[bool | None]) -> bool | None:
        return _three_valued(results, decisive=False)

    def walk_Or(self, node: ast.Or, results: Sequence[bool | None]) -> bool | None:
        return _three_valued(results, decisive=True)


def _three_valued(parts: Sequence[bool | None], decisive: bool) -> bool | None:
    """∧ (decisive False) or ∨ (decisive True) of True, False and None (undecided)."""
    if any(p is decisive for p in parts):
        return decisive
    return (not decisive) if all(p is (not decisive) for p in parts) else None


class _Intervals(Walker[Interval]):
    """The interval of every robustness node (Def. 2) from the θ values of its leaves."""

    LEAVES = (ast.Leaf,) + ast.TERM_TYPES

    def __init__(self, value_of: dict[ast.Node, Value], tolerance: float | None) -> None:
        self.value_of, self.tolerance = value_of, tolerance

    def walk_Leaf(self, node: ast.Leaf, results: Sequence[Interval]) -> Interval:
        return _interval(self.value_of[node.term])

    def walk_Infinity(self, node: ast.Infinity, results: Sequence[Interval]) -> Interval:
        edge = math.inf if node.positive else -math.inf
        return Interval(edge, edge)

    def walk_Min(self, node: ast.Min, results: Sequence[Interval]) -> Interval:
        return Interval(
            min(r.low for r in results),
            min(r.high for r in results),
            any(r.may_fail for r in results),
        )

    def walk_Max(self, node: ast.Max, results: Sequence[Interval]) -> Interval:
        return Interval(
            max(r.low for r in results),
            max(r.high for r in results),
            any(r.may_fail for r in results),
        )

    def walk_Guard(self, node: ast.Guard, results: Sequence[Interval]) -> Interval:
        _, holds, violated = results  # the children: θ (a term, not evaluated here), then both
        theta = self.value_of[node.theta]
        decision = atom_holds(ast.Atom(node.op, node.theta, node.atom_id), theta, self.tolerance)
        if decision is True:
            return holds
        if decision is False:
            return violated
        return Interval(
            min(holds.low, violated.low),
            max(holds.high, violated.high),
            holds.may_fail or violated.may_fail or theta.may_fail,
        )

    def walk_Scaled(self, node: ast.Scaled, results: Sequence[Interval]) -> Interval:
        raise TypeError("the exact reference does not scale")


def _terms_of(normal: ast.Formula, tree: ast.Robustness) -> list[ast.Term]:
    found: list[ast.Term] = []
    for node in _post_order(normal, ast.TERM_TYPES):
        if isinstance(node, ast.Atom):
            found.append(node.theta)
    for node in _post_order(tree, (ast.Leaf,) + ast.TERM_TYPES):
        if isinstance(node, ast.Leaf):
            found.append(node.term)
        elif isinstance(node, ast.Guard):
            found.append(node.theta)
    return found


def _post_order(root: ast.Node, leaves: tuple[type, ...]) -> list[ast.Node]:
    """Distinct nodes (by identity) of a tree, children first; nodes of `leaves` not entered."""
    order: list[ast.Node] = []
    fold(root, lambda node, kids: order.append(node), leaves=leaves)
    return order
