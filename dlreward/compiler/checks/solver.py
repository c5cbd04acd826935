"""States for the sign test from a solver: where the monitor holds, where each atom is tight.

Entry point: `solver_states(compiled_monitor, parameters, tolerance)`. Random states rarely
satisfy a real monitor (23 variables, a dozen equalities), so Lemma 1 would only ever be
checked where the monitor is false. z3 (nonlinear real arithmetic) finds states

* where the monitor holds, and where it does not, once anywhere and once with every atom at
  least 1/1000 from its boundary (a first model tends to lie on one, where rounding decides);
* where each top-level disjunct holds;
* where each atom is tight (θ = 0) while the rest of its conjunction holds, and, next to each,
  where the atom is just violated (-1/1000 < θ < 0, or 0 < |θ| < 1/1000 for an equality);
* outside the monitor's domain: a denominator 0, where the module must raise its ValueError.

Every query runs under a z3 *work* limit (`rlimit`), never a wall-clock limit, so that the
states, and the generated test that holds them, are the same bytes on a busy machine. A query
that ends in `unknown` is reported; a monitor that cannot be encoded (`exp`, a power with a
variable or large exponent) gets no solver states, and the sign test says it was tested on
random states only.

The solver's models are exact (rational or algebraic); the test needs floats. `classify` rounds
them and asks the exact reference (`exact.py`) what the float state's verdict and Q are: states
whose verdict is decided and equal to the solver's claim are *kept*; those that rounding flipped
or left undecided are *boundary* states, on which only Lemma 1 is checked.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import TYPE_CHECKING, Any, NamedTuple

from ..language import ast
from ..language.show import show
from ..language.terms import rational_exponent
from ..language.traversal import Walker, walk
from . import exact
from .z3_printer import Z3, Z3Printer

if TYPE_CHECKING:
    from ..driver import CompiledMonitor

RLIMIT = 4_000_000  # z3 resource units per query (deterministic, about 0.1-1 s of work)
# Progress of the queries (INFO), for a front end that shows it (`dlreward compile --test`).
progress = logging.getLogger(__name__)
MAX_QUERIES = 160  # per monitor, so that compile time stays bounded on wide monitors
BOUND = 10_000  # |x| <= BOUND for every variable: readable states, smaller models
NEAR = Fraction(1, 1000)  # "next to" a tight atom
MAX_DEGREE = 16  # integer powers up to this degree are encoded as they are


class Unsupported(Exception):
    """A construct z3's nonlinear real arithmetic does not cover."""


@dataclass
class SolverState:
    values: tuple[float, ...]  # in the monitor's argument order
    claim: bool  # the verdict z3 claims (on its exact model)
    purpose: str


@dataclass
class SolverReport:
    states: list[SolverState] = field(default_factory=list)
    # (values, purpose): the module must raise
    outside: list[tuple[tuple[float, ...], str]] = field(default_factory=list)
    unknown: list[str] = field(default_factory=list)  # purposes of queries z3 left open
    unsupported: str | None = None
    satisfiable: bool | None = None  # whether the monitor can hold at all (None: unknown)
    valid: bool | None = None  # whether it always holds (within the domain)


class _Encoder(Z3Printer):
    """A normalised monitor's terms and atoms as z3 expressions, with the conditions under
    which every term has a value (`domain`)."""

    def __init__(self, parameters: Mapping[str, float], tolerance: float | None) -> None:
        super().__init__()
        self.parameters = parameters
        self.tolerance = tolerance
        self.variables: dict[str, Z3] = {}  # argument -> z3 Real
        self.domain: list[Z3] = []  # z3 conditions under which every term has a value
        # (z3 expression, the term) of every denominator
        self.denominators: list[tuple[Z3, ast.Term]] = []
        self.auxiliary = 0

    def unsupported(self, what: str, node: ast.Node) -> Exception:
        return Unsupported(what)

    def variable(self, name: str) -> Z3:
        if name not in self.variables:
            self.variables[name] = self.real_variable(name)
        return self.variables[name]

    def _print_Var(self, node: ast.Var, values: Sequence[Z3]) -> Z3:
        return self.variable(node.argument)

    def _print_Param(self, node: ast.Param, values: Sequence[Z3]) -> Z3:
        if node.free:
            return self.variable(node.name)
        return self.real(Fraction(self.parameters[node.name]))

    def _divide(self, node: ast.BinOp, left: Z3, right: Z3) -> Z3:
        self.domain.append(right != 0)
        self.denominators.append((right, node.right))
        return left / right

    def _power(self, node: ast.BinOp, base: Z3) -> Z3:
        rational = rational_exponent(node.right)
        if rational is None:
            raise Unsupported("a power whose exponent is not a number")
        p, q = rational.numerator, rational.denominator
        if abs(p) > MAX_DEGREE or q > MAX_DEGREE:
            raise Unsupported(f"the power ^{rational} (degree above {MAX_DEGREE})")
        if q == 1:
            if p >= 0:
                return base**p if p > 1 else (base if p == 1 else self.real(Fraction(1)))
            self.domain.append(base != 0)
            self.denominators.append((base, node.left))
            return 1 / base ** (-p) if p < -1 else 1 / base
        return self.root(node, base, p, q)

    def root(self, node: ast.Node, base: Z3, p: int, q: int) -> Z3:
        """y = x^(p/q) as a new variable: the real root, y^q = x^p (odd q), or y >= 0, x >= 0
        (even q); `sqrt(x)` is x^(1/2)."""
        self.auxiliary += 1
        root = self.real_variable(f"_root{self.auxiliary}")
        powered = base ** abs(p) if abs(p) > 1 else base
        if q % 2 == 0:
            self.domain += [base >= 0, root >= 0]
        if p > 0:
            self.domain.append(root**q == powered)
        else:
            self.domain += [base != 0, root**q * powered == 1]
        return root

    def _print_Atom(self, atom: ast.Atom, values: Sequence[Z3]) -> Z3:
        (theta,) = values
        z3 = self.z3
        if atom.op in ("=", "!=") and self.tolerance:
            tau = self.real(Fraction(self.tolerance))
            holds = z3.And(theta <= tau, -theta <= tau)
            return holds if atom.op == "=" else z3.Not(holds, self.ctx)
        return ast.COMPARE[atom.op](theta, 0)


def solver_states(
    cm: CompiledMonitor, parameters: Mapping[str, float], tolerance: float | None = None
) -> SolverReport:
    """Solver-found states for one compiled monitor (see the module docstring)."""
    import z3  # a native library: loaded only where a query is made

    report = SolverReport()
    encoder = _Encoder(parameters, tolerance)
    arguments = cm.monitor.arguments
    try:
        formula = encoder.print(cm.normal)
        for argument in arguments:
            encoder.variable(argument)
        queries = _queries(cm.normal, encoder, z3)
    except Unsupported as reason:
        report.unsupported = str(reason)
        return report
    ctx = encoder.ctx
    domain = z3.And(*encoder.domain, ctx)
    box = z3.And(*[z3.And(v >= -BOUND, v <= BOUND) for v in encoder.variables.values()], ctx)
    inside = _Margin(encoder, NEAR).walk(cm.normal)
    planned = [
        ("the monitor holds", formula),
        ("the monitor does not hold", z3.Not(formula, ctx)),
        ("the monitor holds with a margin", inside.holds),
        ("the monitor fails with a margin", inside.fails),
    ] + queries
    if len(planned) > MAX_QUERIES:
        # One note for all of them: on a monitor of 10^3 atoms one per query made a note of
        # thousands of clauses that no one reads.
        report.unknown.append(
            f"{len(planned) - MAX_QUERIES:,} of {len(planned):,} solver queries not asked "
            f"(budget of {MAX_QUERIES} per monitor spent; the first skipped: "
            f"{planned[MAX_QUERIES][0]}): the sign test covers those atoms' boundaries with "
            "random states only"
        )
    asked = planned[:MAX_QUERIES]
    for number, (purpose, condition) in enumerate(asked, 1):
        progress.info(
            "sign test of %s: z3 query %d of %d (%s)", cm.monitor.name, number, len(asked), purpose
        )
        outcome, model = _solve(z3, ctx, [condition, domain, box])
        if purpose == "the monitor holds":
            report.satisfiable = {"sat": True, "unsat": False}.get(outcome)
        if purpose == "the monitor does not hold":
            report.valid = {"sat": False, "unsat": True}.get(outcome)
        if outcome == "unknown":
            report.unknown.append(purpose)
        if model is None:
            continue
        claim = z3.is_true(model.eval(formula, model_completion=True))
        report.states.append(SolverState(_values(z3, model, encoder, arguments), claim, purpose))
    for expression, shown in encoder.denominators[: MAX_QUERIES - len(asked)]:
        others = [d for d in encoder.domain if not d.eq(expression != 0)]
        outcome, model = _solve(z3, ctx, [expression == 0, box] + others)
        if model is not None:
            report.outside.append(
                (_values(z3, model, encoder, arguments), f"the denominator {_show(shown)} is 0")
            )
    return report


class Robust(NamedTuple):
    holds: Z3  # z3 condition: the formula holds, and would with every θ moved by < margin
    fails: Z3  # ... it fails, likewise


class _Margin(Walker[Robust]):
    """A normalised monitor held, or failed, with every atom at least `margin` from its
    boundary: z3's first model of "the monitor holds" tends to lie on a boundary (x = S,
    v+ = 0), where float rounding leaves the verdict open, so that a sign test would have no
    state on which the monitor is decided to hold. Equalities hold exactly (θ = 0)."""

    LEAVES = ast.TERM_TYPES

    def __init__(self, encoder: _Encoder, margin: Fraction) -> None:
        self.encoder, self.z3 = encoder, encoder.z3
        self.margin = encoder.real(margin)

    def walk_Atom(self, node: ast.Atom, results: Sequence[Robust]) -> Robust:
        theta, m, z3 = self.encoder.print(node.theta), self.margin, self.z3
        tau = self.encoder.real(Fraction(self.encoder.tolerance or 0))
        if node.op in (">=", ">"):
            return Robust(theta >= m, theta <= -m)
        equal = z3.And(theta <= tau, -theta <= tau) if self.encoder.tolerance else theta == 0
        apart = z3.Or(theta >= tau + m, theta <= -tau - m)
        return Robust(equal, apart) if node.op == "=" else Robust(apart, equal)

    def walk_Truth(self, node: ast.Truth, results: Sequence[Robust]) -> Robust:
        value = self.z3.BoolVal(node.value, self.encoder.ctx)
        return Robust(value, self.z3.Not(value))

    def walk_Not(self, node: ast.Not, results: Sequence[Robust]) -> Robust:
        (inner,) = results
        return Robust(inner.fails, inner.holds)

    def walk_And(self, node: ast.And, results: Sequence[Robust]) -> Robust:
        z3, ctx = self.z3, self.encoder.ctx
        return Robust(
            z3.And(*[r.holds for r in results], ctx), z3.Or(*[r.fails for r in results], ctx)
        )

    def walk_Or(self, node: ast.Or, results: Sequence[Robust]) -> Robust:
        z3, ctx = self.z3, self.encoder.ctx
        return Robust(
            z3.Or(*[r.holds for r in results], ctx), z3.And(*[r.fails for r in results], ctx)
        )


def _queries(normal: ast.Formula, encoder: _Encoder, z3: Any) -> list[tuple[str, Z3]]:
    """(purpose, z3 condition): each disjunct, each atom tight and just violated."""
    queries: list[tuple[str, Z3]] = []
    if isinstance(normal, ast.Or):
        for index, part in enumerate(normal.parts):
            queries.append((f"disjunct {index} holds", encoder.print(part)))
    seen: set[ast.Node] = set()
    for atom, siblings in _atoms_in_context(normal):
        if atom.theta in seen:
            continue
        seen.add(atom.theta)
        theta = encoder.print(atom.theta)
        rest = [encoder.print(s) for s in siblings]
        near = encoder.real(NEAR)
        if atom.op in ("=", "!="):
            violated = z3.And(theta != 0, theta < near, theta > -near)
        else:
            violated = z3.And(theta < 0, theta > -near)
        queries.append((f"atom {atom.atom_id} tight", z3.And(theta == 0, *rest)))
        queries.append((f"atom {atom.atom_id} just violated", z3.And(violated, *rest)))
    return queries


def _atoms_in_context(formula: ast.Formula) -> list[tuple[ast.Atom, tuple[ast.Formula, ...]]]:
    """(atom, the other parts of its innermost conjunction) for every atom, first occurrence."""
    found: list[tuple[ast.Atom, tuple[ast.Formula, ...]]] = []
    seen: set[int] = set()
    for node in walk(formula, leaves=ast.TERM_TYPES):
        if isinstance(node, ast.And):
            for part in node.parts:
                if isinstance(part, ast.Atom) and part.atom_id not in seen:
                    seen.add(part.atom_id)
                    found.append((part, tuple(p for p in node.parts if p is not part)))
    for node in walk(formula, leaves=ast.TERM_TYPES):
        if isinstance(node, ast.Atom) and node.atom_id not in seen:
            seen.add(node.atom_id)
            found.append((node, ()))
    return sorted(found, key=lambda pair: pair[0].atom_id)


def _solve(z3: Any, ctx: Z3, conditions: list[Z3]) -> tuple[str, Z3]:
    solver = z3.Solver(ctx=ctx)
    solver.set("rlimit", RLIMIT)
    solver.add(*conditions)
    outcome = solver.check()
    if outcome == z3.sat:
        return "sat", solver.model()
    return ("unsat" if outcome == z3.unsat else "unknown"), None


def _values(z3: Any, model: Z3, encoder: _Encoder, arguments: Sequence[str]) -> tuple[float, ...]:
    values: list[float] = []
    for argument in arguments:
        value = model.eval(encoder.variables[argument], model_completion=True)
        values.append(_to_float(z3, value))
    return tuple(values)


def _to_float(z3: Any, value: Z3) -> float:
    if z3.is_rational_value(value):
        return float(value.as_fraction())
    if z3.is_algebraic_value(value):
        return float(value.approx(30).as_fraction())
    return float(Fraction(str(value)))  # pragma: no cover - z3 returns one of the above


def _show(term: ast.Node) -> str:
    text = show(term)
    return text if len(text) <= 80 else text[:77] + "..."


def classify(
    report: SolverReport,
    cm: CompiledMonitor,
    parameters: Mapping[str, float],
    tolerance: float | None,
) -> dict[str, list[dict[str, Any]]]:
    """The solver's states at their float values, judged by the exact reference:
    kept (decided, verdict as claimed), boundary (rounding flipped or left it open), and the
    outside-domain states where the module must raise."""
    arguments = cm.monitor.arguments
    kept: list[dict[str, Any]] = []
    boundary: list[dict[str, Any]] = []
    outside: list[dict[str, Any]] = []
    seen: set[tuple[float, ...]] = set()
    for state in report.states:
        if state.values in seen:
            continue
        seen.add(state.values)
        named = dict(zip(arguments, state.values, strict=True))
        try:
            verdict = exact.verdict(cm.normal, named, parameters, tolerance)
            interval = exact.robustness(cm.robustness, named, parameters, tolerance)
        except exact.Undefined:
            continue  # rounding moved the state outside the domain
        entry = dict(
            values=state.values,
            purpose=state.purpose,
            claim=state.claim,
            verdict=verdict,
            low=interval.low,
            high=interval.high,
            may_fail=interval.may_fail,
        )
        (kept if verdict is not None and verdict == state.claim else boundary).append(entry)
    for values, purpose in report.outside:
        if values in seen:
            continue
        seen.add(values)
        if _certainly_undefined(cm, dict(zip(arguments, values, strict=True)), parameters):
            outside.append(dict(values=values, purpose=purpose))
    return dict(kept=kept, boundary=boundary, outside=outside)


def _certainly_undefined(
    cm: CompiledMonitor, values: dict[str, float], parameters: Mapping[str, float]
) -> bool:
    """A denominator is exactly 0 at the float state and computed without rounding, so the
    float code divides by exactly 0 too."""
    for node in walk(cm.normal, leaves=()):
        if isinstance(node, ast.BinOp) and node.op in ("/", "^"):
            operand = node.right if node.op == "/" else node.left
            try:
                value = exact.evaluate(operand, values, parameters)
            except exact.Undefined:
                continue
            if value.exact == 0 and value.bound == 0:
                if node.op == "/" or (rational_exponent(node.right) or 0) < 0:
                    return True
    return False


__all__ = ["solver_states", "classify", "SolverReport", "SolverState"]
