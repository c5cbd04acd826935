"""The proof obligation of every scaling function: Def. 4 of the paper (paper-notes item 6).

A scaling function C : R -> R must keep the sign of the verdict it scales:

    C(0) = 0    and    C(r) * r > 0  for every real r != 0.

Entry point: `discharge(function, parameters, source)`. It returns an `Obligation` saying how the
property was established, or raises `MxError` with a concrete, numerically checked counterexample.

1. **Proof with sympy.** The cases of a piecewise function are tried in order, so case i applies
   on its *region*: where its condition holds and no earlier one does. Each region is split at 0.
   On the positive part we ask sympy for {r : C_i(r) <= 0}, on the negative part for
   {r : C_i(r) >= 0} (after substituting r = -s with a positive symbol s, which lets sympy
   simplify `sign` and `Abs`); both must be empty, and if 0 lies in the region, C_i(0) must be 0.
   Points where the numeric semantics and sympy's part ways (a zero denominator, an even root of
   a negative number) are collected as *hazards*: finitely many of them are checked numerically.
2. **Sampling.** If sympy raises, runs out of time (`PROOF_SECONDS`) or answers with a set it
   cannot resolve, C is evaluated on a dense grid, at every case boundary +- small offsets, and at
   large and tiny magnitudes. A violation refutes; otherwise the status is "tested".

A counterexample is reported only after `terms.evaluate` confirms it. Where floating point alone
breaks the property (exp(-r^2) underflows to 0 for large r), a 100-digit re-evaluation decides,
because Def. 4 is a statement about the reals.

Parameters are replaced by their given values: the obligation is checked for those values.
"""

from __future__ import annotations

import math
import operator
import signal
import threading
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import singledispatch
from typing import Optional

import mpmath
import sympy
from sympy import S

from . import ast
from .errors import error_at
from .terms import evaluate, rational_exponent

PROOF_SECONDS = 2.0  # the time sympy gets per scaling function before we fall back to sampling


@dataclass(frozen=True)
class Obligation:
    """Def. 4 for one scaling function, discharged: `status` is "proved" or "tested"."""

    scaling: str
    status: str  # "proved" | "tested"
    detail: str  # how, e.g. "sympy: C(0)=0; r*C(r)>0 on (0, oo), (-oo, 0)"


def discharge(function: ast.ScalingFunction, parameters: dict, source: str = "") -> Obligation:
    """Prove Def. 4 for `function` (or test it by sampling); raise `MxError` if it is refuted."""
    judge = _Judge(function, parameters)
    analysis = _Analysis()  # filled in as far as sympy gets, so that no suspect is lost
    reason = None
    try:
        with _time_limit(PROOF_SECONDS):
            _prove(function, parameters, analysis)
    except _OutOfTime:
        reason = f"timed out after {PROOF_SECONDS:g} s"
    except _Undecidable as undecided:
        reason = _shorten(str(undecided))
    except Exception as failure:  # sympy fails in many ways on inputs it does not support
        reason = _shorten(f"{type(failure).__name__}: {failure}")
    for r in sorted(analysis.suspects, key=_simplicity) + analysis.singular:
        judge.refute_at(r, source)
    if reason is None and not analysis.suspects:
        return Obligation(function.name, "proved", analysis.detail())
    if reason is None:
        reason = "sympy found violations that numeric evaluation does not confirm"
    points = _sample_points(function, parameters)
    for r in points:
        judge.refute_at(r, source)
    return Obligation(function.name, "tested", f"sampled {len(points)} points incl. case "
                      f"boundaries; sympy could not decide: {reason}")


def apply_scaling(function: ast.ScalingFunction, r: float, parameters: dict) -> float:
    """C(r): the value of the first case whose condition holds (NaN if none does)."""
    piece = _case_at(function, r, parameters)
    if piece is None:
        return math.nan
    return evaluate(piece.value, parameters, {function.variable: r})


# ------------------------------------------------------------ numeric semantics


def _case_at(function: ast.ScalingFunction, r: float, parameters: dict) -> Optional[ast.Piece]:
    state = {function.variable: r}
    for piece in function.pieces:
        if piece.condition is None or _holds(piece.condition, parameters, state):
            return piece
    return None


_COMPARISONS = {"=": operator.eq, "!=": operator.ne, "<": operator.lt, "<=": operator.le,
                ">": operator.gt, ">=": operator.ge}


@singledispatch
def _holds(formula, parameters: dict, state: dict) -> bool:
    """Whether a case condition holds, in the float semantics of the generated code."""
    raise TypeError(f"not a formula: {formula!r}")


@_holds.register
def _(formula: ast.Compare, parameters, state):
    left = evaluate(formula.left, parameters, state)
    return _COMPARISONS[formula.op](left, evaluate(formula.right, parameters, state))


@_holds.register
def _(formula: ast.Atom, parameters, state):
    return _COMPARISONS[formula.op](evaluate(formula.theta, parameters, state), 0.0)


@_holds.register
def _(formula: ast.Truth, parameters, state):
    return formula.value


@_holds.register
def _(formula: ast.Not, parameters, state):
    return not _holds(formula.operand, parameters, state)


@_holds.register
def _(formula: ast.And, parameters, state):
    return all(_holds(part, parameters, state) for part in formula.parts)


@_holds.register
def _(formula: ast.Or, parameters, state):
    return any(_holds(part, parameters, state) for part in formula.parts)


@_holds.register
def _(formula: ast.Implies, parameters, state):
    return not _holds(formula.left, parameters, state) or _holds(formula.right, parameters, state)


@_holds.register
def _(formula: ast.Iff, parameters, state):
    return _holds(formula.left, parameters, state) == _holds(formula.right, parameters, state)


def _keeps_sign(r, value) -> bool:
    """Def. 4 at one point; compares signs, so that a tiny product cannot underflow to 0."""
    if r == 0:
        return value == 0
    return value > 0 if r > 0 else value < 0


class _Judge:
    """Decides whether a point is a real counterexample to Def. 4, and reports it."""

    def __init__(self, function: ast.ScalingFunction, parameters: dict):
        self.function = function
        self.parameters = parameters
        self.precise = {}  # id(piece) -> 50-digit evaluator of its value, or None

    def refute_at(self, r: float, source: str) -> None:
        """Raise the Def. 4 error if `r` is a counterexample; return quietly otherwise."""
        value = apply_scaling(self.function, r, self.parameters)
        if not _keeps_sign(r, value) and not self._float_artefact(r):
            raise error_at(self._message(r, value), self.function.span, source)

    def _float_artefact(self, r: float) -> bool:
        """Whether the exact value at `r` keeps the sign that the float value lost."""
        piece = _case_at(self.function, r, self.parameters)
        evaluator = self._precise(piece) if piece is not None else None
        if evaluator is None:
            return False
        try:
            with mpmath.workdps(100):  # enough for r + exp(-r^2) - 1 at r = 1e-30
                exact = mpmath.mpmathify(evaluator(mpmath.mpf(r)))
                return isinstance(exact, mpmath.mpf) and _keeps_sign(r, exact)
        except (ArithmeticError, TypeError, ValueError):
            return False

    def _precise(self, piece: ast.Piece):
        if id(piece) not in self.precise:
            try:
                context = _Sympy(self.function.variable, self.parameters)
                expression, _ = context.term(piece.value)
                self.precise[id(piece)] = sympy.lambdify(context.r, expression, "mpmath")
            except Exception:  # no exact evaluator: trust the float semantics
                self.precise[id(piece)] = None
        return self.precise[id(piece)]

    def _message(self, r: float, value: float) -> str:
        name = self.function.name
        shown = f"{name}({_show(r)}) = {_show(value)}"
        if math.isnan(value):
            shown += " (no real value)"
        if r == 0:
            return f"scaling function {name} breaks Def. 4: {shown}, but {name}(0) must be 0"
        return (f"scaling function {name} breaks Def. 4: {shown}, "
                f"but {name}(r)*r must be > 0 for r != 0")


def _simplicity(r: float) -> tuple:
    """Sort key for candidate counterexamples: 0 first, then small integers, then the rest."""
    return (r != round(r), abs(r))


def _shorten(reason: str, limit: int = 200) -> str:
    return reason if len(reason) <= limit else reason[:limit - 3] + "..."


def _show(x: float) -> str:
    if math.isnan(x) or math.isinf(x):
        return str(x)
    if x == int(x) and abs(x) < 1e15:
        return str(int(x))
    return f"{x:.6g}"


# ------------------------------------------------------------- the sympy proof


class _Undecidable(Exception):
    """sympy gave no usable answer; the message says where."""


@dataclass
class _Analysis:
    """What the case-by-case sympy analysis found.

    `suspects`: points where sympy says Def. 4 fails; the proof stands only if there are none.
    `singular`: the finitely many hazard points, to check numerically.
    `parts`: the sets on which sympy showed r*C(r) > 0, for the report.
    """

    suspects: list = field(default_factory=list)
    singular: list = field(default_factory=list)
    parts: list = field(default_factory=list)

    def detail(self) -> str:
        text = "sympy: C(0)=0; r*C(r)>0 on " + ", ".join(_show_set(p) for p in self.parts)
        if self.singular:
            points = ", ".join(_show(r) for r in sorted(set(self.singular)))
            text += f"; checked numerically at the singular points r = {points}"
        return text


def _prove(function: ast.ScalingFunction, parameters: dict, analysis: _Analysis) -> None:
    """Case by case: the region where case i decides, then Def. 4 on that region."""
    context = _Sympy(function.variable, parameters)
    remaining = S.Reals  # where no earlier condition holds
    for piece in function.pieces:
        if piece.condition is None:
            region = remaining
        else:
            condition, hazards = context.region(piece.condition)
            _note_hazards(hazards, remaining, context, analysis)  # the condition is read there
            region = _plain(sympy.Intersection(condition, remaining), "a case region")
        value, hazards = context.term(piece.value)
        singular = _note_hazards(hazards, region, context, analysis)
        _check_case(value, region, singular, context, analysis)
        remaining = _plain(sympy.Complement(remaining, region), "the uncovered region")
    analysis.suspects += _suspects(remaining)  # no case applies there: C(r) is undefined


def _check_case(value, region, singular, context, analysis: _Analysis) -> None:
    """Def. 4 for one case's value on its region, the singular points excepted."""
    s = sympy.Symbol("s", positive=True)
    positive = _plain(sympy.Intersection(region, sympy.Interval.open(0, S.Infinity)), "a region")
    negative = _plain(sympy.Intersection(region, sympy.Interval.open(S.NegativeInfinity, 0)),
                      "a region")
    if positive != S.EmptySet:
        wrong = _solve(value.subs(context.r, s) <= 0, s, positive)
        analysis.suspects += _suspects(sympy.Complement(wrong, singular))
        analysis.parts.append(positive)
    if negative != S.EmptySet:
        # r = -s with s > 0: sympy simplifies sign(-s) and Abs(-s) that it could not for r < 0
        wrong = _mirror(_solve(value.subs(context.r, -s) >= 0, s, _mirror(negative)))
        analysis.suspects += _suspects(sympy.Complement(wrong, singular))
        analysis.parts.append(negative)
    _check_zero(value, region, singular, context, analysis)


def _check_zero(value, region, singular, context, analysis: _Analysis) -> None:
    contains = region.contains(0)
    if contains not in (S.true, S.false):
        raise _Undecidable(f"whether 0 lies in {_show_set(region)}")
    if contains is S.false or singular.contains(0) is S.true:
        return
    at_zero = value.subs(context.r, 0)
    is_zero = at_zero.is_zero if at_zero.is_zero is not None else sympy.simplify(at_zero).is_zero
    if is_zero is None:
        raise _Undecidable(f"whether C(0) = {at_zero} is 0")
    if not is_zero:
        analysis.suspects.append(0.0)


def _note_hazards(hazards, region, context, analysis: _Analysis):
    """The points of `region` where a hazard occurs; finitely many are checked numerically."""
    points = S.EmptySet
    for hazard in hazards:
        where = _solve(hazard, context.r, region)
        if isinstance(where, sympy.FiniteSet):
            analysis.singular += [float(p) for p in where]
        else:  # a whole interval without a real value: its points are suspects
            analysis.suspects += _suspects(where)
        points = sympy.Union(points, where)
    return points


def _solve(relation, symbol, domain):
    """{symbol in domain : relation}, as a set of intervals and points, or `_Undecidable`."""
    if relation is S.true:
        return domain
    if relation is S.false:
        return S.EmptySet
    return _plain(sympy.solveset(relation, symbol, domain), f"{relation}")


def _plain(found, what: str):
    """`found` if it is made of intervals and real points only: what we can reason about."""
    if isinstance(found, sympy.Union):
        for part in found.args:
            _plain(part, what)
        return found
    if found == S.Reals or isinstance(found, (sympy.Interval, type(S.EmptySet))):
        return found
    if isinstance(found, sympy.FiniteSet) and all(p.is_real for p in found):
        return found
    raise _Undecidable(f"sympy left {found} for {what}")


def _mirror(region):
    """{-x : x in region} for a set of intervals and points."""
    if isinstance(region, sympy.Interval):
        return sympy.Interval(-region.end, -region.start, region.right_open, region.left_open)
    if isinstance(region, sympy.FiniteSet):
        return sympy.FiniteSet(*(-p for p in region))
    if isinstance(region, sympy.Union):
        return sympy.Union(*(_mirror(part) for part in region.args))
    return region  # the empty set and the reals are symmetric


def _suspects(region) -> list:
    """Witnesses of a set where Def. 4 fails; an empty list only if the set is empty."""
    region = _plain(region, "a set of violations")
    found = _witnesses(region)
    if region != S.EmptySet and not found:  # never let a violation go unreported
        raise _Undecidable(f"no simple point in {_show_set(region)}")
    return found


def _witnesses(region) -> list:
    """A few simple points of `region` (small integers first) as counterexample candidates."""
    if isinstance(region, sympy.FiniteSet):
        return [float(p) for p in region if p.is_real]
    if isinstance(region, sympy.Union):
        return [p for part in region.args for p in _witnesses(part)]
    if not isinstance(region, sympy.Interval):
        return []
    start, end = region.start, region.end
    if end <= 0:  # the integers nearest to 0 first
        candidates = [sympy.floor(end), sympy.ceiling(end) - 1]
    elif start >= 0:
        candidates = [sympy.ceiling(start), sympy.floor(start) + 1]
    else:
        candidates = [S.Zero]
    if start.is_finite and end.is_finite:
        candidates.append((start + end) / 2)
    else:
        candidates += [start + 1, end - 1, start, end]
    return [float(p) for p in candidates if p.is_finite and region.contains(p) is S.true]


def _show_set(region) -> str:
    """`(0, oo)`, `(-oo, -1]`, `{5}`: intervals as a mathematician writes them."""
    if isinstance(region, sympy.Union):
        return ", ".join(_show_set(part) for part in region.args)
    if isinstance(region, sympy.Interval):
        left = "(" if region.left_open or region.start.is_infinite else "["
        right = ")" if region.right_open or region.end.is_infinite else "]"
        return f"{left}{region.start}, {region.end}{right}"
    if isinstance(region, sympy.FiniteSet):
        return "{" + ", ".join(str(p) for p in region) + "}"
    return str(region)


# ---------------------------------------------------------- terms into sympy


class _Sympy:
    """Translates terms and conditions of one scaling function into sympy.

    The bound variable becomes the real symbol `r`, parameters become their (exact, decimal)
    values. Each translation also returns its *hazards*: relations in r under which the float
    semantics of `terms.evaluate` leaves sympy's (a zero denominator: inf or NaN; a non-odd
    root of a negative number: NaN).
    """

    def __init__(self, variable: str, parameters: dict):
        self.variable = variable
        self.parameters = parameters
        self.r = sympy.Symbol(variable, real=True)
        self.hazards = []

    def term(self, term: ast.Term):
        self.hazards = []
        return _expression(term, self), self.hazards

    def region(self, formula: ast.Formula):
        """The set of reals where `formula` holds, and its hazards."""
        self.hazards = []
        return _region(formula, self), self.hazards


def _exact(value: float):
    """A float as the rational its shortest spelling denotes (0.1 -> 1/10)."""
    if math.isnan(value) or math.isinf(value):
        raise _Undecidable(f"the constant {value}")
    return sympy.Rational(repr(float(value)))


@singledispatch
def _expression(term, context: _Sympy):
    raise _Undecidable(f"cannot translate {term!r}")


@_expression.register
def _(term: ast.Num, context):
    try:
        return sympy.Rational(term.text) if term.text else _exact(term.value)
    except (TypeError, ValueError):
        return _exact(term.value)


@_expression.register
def _(term: ast.Var, context):
    if term.name != context.variable or term.post:
        raise _Undecidable(f"the variable {term.argument} is not the argument of the function")
    return context.r


@_expression.register
def _(term: ast.Param, context):
    return _exact(context.parameters[term.name])


@_expression.register
def _(term: ast.Neg, context):
    return -_expression(term.operand, context)


@_expression.register
def _(term: ast.Call, context):
    args = [_expression(a, context) for a in term.args]
    functions = {"min": sympy.Min, "max": sympy.Max, "abs": sympy.Abs, "exp": sympy.exp}
    return functions[term.function](*args)


@_expression.register
def _(term: ast.BinOp, context):
    left = _expression(term.left, context)
    if term.op == "^":
        return _power(left, term.right, context)
    right = _expression(term.right, context)
    if term.op == "/":
        context.hazards.append(sympy.Eq(right, 0))
        return left / right
    return {"+": operator.add, "-": operator.sub, "*": operator.mul}[term.op](left, right)


def _power(base, exponent_term: ast.Term, context: _Sympy):
    """`base ^ exponent` with the real roots of `terms.real_power` (paper-notes item 8)."""
    rational = rational_exponent(exponent_term)
    exponent = sympy.Rational(rational.numerator, rational.denominator) if rational is not None \
        else _expression(exponent_term, context)
    if exponent.has(context.r):
        raise _Undecidable("an exponent that depends on the argument")
    if exponent.is_negative:
        context.hazards.append(sympy.Eq(base, 0))  # 0 ^ negative: inf in the float semantics
    if exponent.is_integer:
        return base ** exponent
    if rational is not None and rational.denominator % 2 == 1:
        # the real root: sign(x)^p |x|^(p/q), negative for negative x when p is odd
        return sympy.sign(base) ** (rational.numerator % 2) * sympy.Abs(base) ** exponent
    context.hazards.append(base < 0)  # an even root of a negative number: NaN
    return base ** exponent


_RELATIONS = {"=": sympy.Eq, "!=": sympy.Ne, "<": sympy.Lt, "<=": sympy.Le, ">": sympy.Gt,
              ">=": sympy.Ge}


@singledispatch
def _region(formula, context: _Sympy):
    """The set of reals r where `formula` holds."""
    raise _Undecidable(f"cannot translate {formula!r}")


@_region.register
def _(formula: ast.Compare, context):
    left, right = _expression(formula.left, context), _expression(formula.right, context)
    return _solve(_RELATIONS[formula.op](left, right), context.r, S.Reals)


@_region.register
def _(formula: ast.Atom, context):
    theta = _expression(formula.theta, context)
    return _solve(_RELATIONS[formula.op](theta, 0), context.r, S.Reals)


@_region.register
def _(formula: ast.Truth, context):
    return S.Reals if formula.value else S.EmptySet


@_region.register
def _(formula: ast.Not, context):
    return sympy.Complement(S.Reals, _region(formula.operand, context))


@_region.register
def _(formula: ast.And, context):
    return sympy.Intersection(*(_region(part, context) for part in formula.parts))


@_region.register
def _(formula: ast.Or, context):
    return sympy.Union(*(_region(part, context) for part in formula.parts))


@_region.register
def _(formula: ast.Implies, context):
    left = _region(formula.left, context)
    return sympy.Union(sympy.Complement(S.Reals, left), _region(formula.right, context))


@_region.register
def _(formula: ast.Iff, context):
    left, right = _region(formula.left, context), _region(formula.right, context)
    return sympy.Union(sympy.Intersection(left, right),
                       sympy.Complement(S.Reals, sympy.Union(left, right)))


# --------------------------------------------------------------------- sampling


def _sample_points(function: ast.ScalingFunction, parameters: dict) -> list:
    """About 28000 points: a dense grid, case boundaries +- offsets, large and tiny magnitudes.

    Magnitudes stay above 1e-30, so that r^3 does not underflow. Integers come first, then
    the rest by magnitude, so that the counterexample reported is a simple one.
    """
    points = {0.0}
    points.update(x / 1000 for x in range(-10000, 10001))  # [-10, 10], step 0.001
    points.update(float(x) for x in range(-1000, 1001))  # [-1000, 1000], step 1
    magnitudes = [10.0 ** (k / 50) for k in range(-1500, 1501)]  # 1e-30 .. 1e30
    points.update(m for m in magnitudes)
    points.update(-m for m in magnitudes)
    for boundary in _boundaries(function, parameters):
        points.add(boundary)
        points.update((math.nextafter(boundary, math.inf), math.nextafter(boundary, -math.inf)))
        scale = max(1.0, abs(boundary))
        for offset in (1e-12, 1e-9, 1e-6, 1e-3, 1e-1):
            points.update((boundary + offset * scale, boundary - offset * scale))
    points = {x for x in points if x == 0 or abs(x) >= 1e-30}
    return sorted(points, key=_simplicity)


def _boundaries(function: ast.ScalingFunction, parameters: dict) -> set:
    """Where a case condition may change its truth value, as far as we can tell cheaply.

    The constants in the comparisons (`r > -1` gives -1), and, where sympy answers within a
    second, the roots of `left - right` of every comparison.
    """
    comparisons = [c for piece in function.pieces if piece.condition is not None
                   for c in _comparisons(piece.condition)]
    found = {v for c in comparisons for side in (c.left, c.right)
             for v in _constants(side, parameters)}
    context = _Sympy(function.variable, parameters)
    try:
        with _time_limit(1.0):
            for c in comparisons:
                left, _ = context.term(c.left)
                right, _ = context.term(c.right)
                roots = sympy.solveset(sympy.Eq(left, right), context.r, S.Reals)
                if isinstance(roots, sympy.FiniteSet):
                    found.update(float(root) for root in roots if root.is_real)
    except (_OutOfTime, Exception):  # the constants alone still give a useful grid
        pass
    return {b for b in found if math.isfinite(b)}


def _comparisons(formula) -> list:
    if isinstance(formula, ast.Compare):
        return [formula]
    if isinstance(formula, ast.Not):
        return _comparisons(formula.operand)
    if isinstance(formula, (ast.And, ast.Or)):
        return [c for part in formula.parts for c in _comparisons(part)]
    if isinstance(formula, (ast.Implies, ast.Iff)):
        return _comparisons(formula.left) + _comparisons(formula.right)
    return []


def _constants(term, parameters: dict) -> list:
    """The values of the largest subterms of `term` that do not mention the argument."""
    try:
        return [float(evaluate(term, parameters, {}))]
    except KeyError:  # the argument occurs: look inside
        pass
    children = {ast.Neg: lambda t: [t.operand], ast.BinOp: lambda t: [t.left, t.right],
                ast.Call: lambda t: list(t.args)}.get(type(term), lambda t: [])(term)
    return [v for child in children for v in _constants(child, parameters)]


# ------------------------------------------------------------------- time guard


class _OutOfTime(BaseException):
    """Raised by the alarm; a BaseException, so that sympy's `except Exception` cannot hide it."""


@contextmanager
def _time_limit(seconds: float):
    """Interrupt the block after `seconds`, where a SIGALRM timer is ours to use.

    Off the main thread, or while another timer runs (e.g. a test runner's), the block runs
    unguarded rather than disturbing someone else's alarm.
    """
    usable = (hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
              and signal.getitimer(signal.ITIMER_REAL)[0] == 0)
    if not usable:
        yield
        return

    armed = [True]

    def on_alarm(signum, frame):
        if armed[0]:  # an alarm that arrives while we clean up is ignored
            raise _OutOfTime()

    previous = signal.signal(signal.SIGALRM, on_alarm)
    try:  # the timer starts inside `try`, so that an early alarm still restores the handler
        signal.setitimer(signal.ITIMER_REAL, seconds)
        yield
    finally:
        armed[0] = False
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
