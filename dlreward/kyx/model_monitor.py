"""Model monitors: ModelPlex's `<ctrl; plant>(x = xpost)`, the plant evolving by its ODE's solution.

Entry point: `model_monitor(resolved, controller=None, reduced=False, kind=MODEL) -> Synthesis`,
also reached as `synthesis.synthesise(resolved, kind="model")` (this module registers the kinds
MODEL and PLANT there when `dlreward.kyx` is imported). A controller monitor asks "did the agent
choose an action the model allows?"; a model monitor asks "did the world then move as the model
says it can?". Its input is the state before the control choice and the state one control cycle
later (docs/semantics.md, "Model monitors").

1. **What is monitored**: the program a controller monitor follows (`find_controller`): the
   loop body of `A -> [{ctrl; plant}*]S` (also after an initialisation), a specification
   `A -> <ctrl; plant>(xpost = x & ...)` (KeYmaera X's `-mx.key` files), an HP definition; the
   frame `x = xpost` over the variables the body binds. With kind PLANT the controller before
   the plant (the loop body up to the resets right before its closing ODE) is replaced by
   `x := *` for each variable it binds: only the plant is checked, whatever the control chose.
2. **An ODE evolves**: `<x' = θ & Q>P ≡ ∃t_ (t_ >= 0 ∧ ∀s∈[0, t_] Q(x(s)) ∧ P(x(t_)))`, where x(s)
   is the solution (`solve`). Solved: systems whose variables integrate one after another
   (`x' = v, v' = a, t' = 1`: each rate a polynomial in time once the variables it reads are
   replaced by their solutions; constants, polynomials of time, triangular/nilpotent
   dependencies). Any other ODE (`x' = x`, `x' = y, y' = -x`, `x' = 1/v` with v evolving) is
   refused at its position, naming it.
3. **The domain along the solution** (`along`): ∀ distributes over ∧; an atom whose polynomial
   in s has degree <= 2 takes its extremes over [0, t_] at the ends or at the vertex, so
   `∀s∈[0, t_] p(s) >= 0` is `p(0) >= 0 ∧ p(t_) >= 0 ∧ (c2 <= 0 ∨ c1 >= 0 ∨ c1 + 2·c2·t_ <= 0 ∨
   4·c0·c2 - c1² >= 0)` exactly (and likewise for >, <=, <, =, !=); anything else (a
   disjunction, degree 3 and more) stays `∀s (0 <= s & s <= t_ -> Q)` for z3.
4. **The duration**: a clock pins it: an equation affine in t_ with a numeric coefficient in
   every branch (`tpost = t + t_`) gives `t_ = tpost - t`, added as a conjunct, so that
   ModelPlex's instantiation replaces t_ by it, as it replaces a chosen value by its post-state.
5. Then the controller monitor's steps (`synthesis.monitor_from`): the rest of ModelPlex's
   instantiation, z3's quantifier elimination for what remains, simplification and pruning
   within the same deterministic work limits; atoms that are identities once t_ is replaced
   (the clock's own equation) are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from fractions import Fraction

from ..compiler.errors import MxError, error_at
from ..compiler.language import ast
from ..compiler.language.show import show
from ..compiler.language.terms import number
from ..compiler.language.traversal import Descend, Descent, transform, walk
from . import dl
from .elaborate import Resolved
from .polynomial import expanded, normal_compare, term_of
from .synthesis import (
    MODEL,
    MONITOR_KINDS,
    PLANT,
    REDUCED,
    Synthesis,
    bound_variables,
    constant_assumptions,
    factor_common,
    find_controller,
    flat_parts,
    monitor_from,
    ordered,
    readable,
    simplify,
    substitute,
)
from .z3_terms import from_z3, to_z3

ZERO = number(Fraction(0))


def model_monitor(
    resolved: Resolved, controller: str | None = None, reduced: bool = False, kind: str = MODEL
) -> Synthesis:
    """The model monitor (kind MODEL) or plant monitor (kind PLANT) of a resolved entry (module
    docstring, steps 1 to 5)."""
    entry = resolved.entry
    if reduced:
        raise MxError(
            f"{entry.file}: --reduced is a controller monitor's option (the controller "
            "without its plant); a model monitor checks the plant too"
        )
    found = find_controller(resolved, controller, False, kind)
    if found.kind == REDUCED:  # not reached: reduced is refused above
        raise MxError(f"{entry.file}: no model monitor of a reduced controller")
    _no_evolution_inside_tests(found.program, entry)
    if kind == PLANT:
        found = _plant_only(found, resolved)
    evolution = _Evolution(resolved, found.program, constant_assumptions(found.assumptions))
    synthesis = monitor_from(resolved, found, evolution, kind)
    monitor = simplify(
        drop_identities(without_zero_products(synthesis.monitor)), resolved.parameters
    )
    return replace(
        synthesis,
        monitor=_without_repeats(factor_common(monitor)),
        eliminated_by_z3=synthesis.eliminated_by_z3 + evolution.eliminated,
    )


def _without_repeats(monitor):
    """`C & (A & C | B)` as `C & (A | B)`: a branch's conjunct that the conjunction around the
    branches has already (the domain at the flow's end, `0 * tpost + v >= 0`, is `v >= 0`,
    its start, once `a := 0` is folded)."""
    if not isinstance(monitor, ast.And):
        return monitor
    outer = {p for p in monitor.parts if not isinstance(p, ast.Or)}
    parts = []
    for part in monitor.parts:
        if isinstance(part, ast.Or):
            part = ast.Or(
                tuple(
                    _all([c for c in flat_parts(ast.And, d) if c not in outer]) for d in part.parts
                )
            )
            part = simplify(part)
        parts.append(part)
    return _all(parts)


MONITOR_KINDS[MODEL] = lambda resolved, controller, reduced: model_monitor(
    resolved, controller, reduced, MODEL
)
MONITOR_KINDS[PLANT] = lambda resolved, controller, reduced: model_monitor(
    resolved, controller, reduced, PLANT
)


# ------------------------------------------------------------------ what is monitored


def _no_evolution_inside_tests(program, entry) -> None:
    """A modality inside a test whose program has an ODE (`?<{x' = v}>x > 0;`) would need its
    own reading of time: refused, as a box over an ODE inside a test is for controllers."""
    for node in walk(program):
        if not isinstance(node, dl.Test):
            continue
        for inner in walk(node.condition):
            if isinstance(inner, dl.Modality) and any(
                isinstance(n, dl.ODE) for n in walk(inner.program)
            ):
                raise error_at(
                    "a modality over an ODE inside a test: a model monitor lets the "
                    "plant of the monitored program evolve, not one inside a test "
                    "(write the test without the ODE)",
                    inner.span,
                    entry.source,
                )


def _plant_only(found, resolved: Resolved):
    """`found` with its controller replaced by `x := *` for each variable the controller binds:
    the plant is the closing ODE of the program and the assignments right before it of
    variables the ODE evolves (the clock reset `t := 0`)."""
    statements = dl.statements(found.program)
    last = statements[-1]
    if not isinstance(last, dl.ODE):
        raise error_at(
            "--kind plant needs a program that ends with its plant (an ODE "
            "{x' = ...}); --kind model checks the whole program",
            last.span,
            resolved.entry.source,
        )
    start = len(statements) - 1
    while (
        start > 0
        and isinstance(statements[start - 1], dl.Assign)
        and statements[start - 1].variable in last.variables
    ):
        start -= 1
    chosen = ordered(bound_variables(_sequence(statements[:start])), resolved) if start else ()
    program = _sequence([dl.AssignAny(x, last.span) for x in chosen] + statements[start:])
    freed = ", ".join(chosen) or "nothing"
    return replace(
        found,
        program=program,
        origin=found.origin + f", its plant only (the controller's {freed} free)",
    )


def _sequence(statements: list):
    program = statements[-1]
    for statement in reversed(statements[:-1]):
        program = dl.Compose(statement, program, statement.span)
    return program


# ------------------------------------------------------------------------ polynomials


def by_power(term, time: str) -> dict | None:
    """{k: c_k} with term = Σ c_k · time^k, each c_k a polynomial free of `time` (a dict of
    `polynomial.polynomial`), only the nonzero ones; None if `term` is no polynomial in time
    (time inside a root, a denominator, a function)."""
    poly = expanded(term)
    if poly is None:
        return None
    powers: dict = {}
    for monomial, coefficient in poly.items():
        k, rest = 0, []
        for text, factor, power in monomial:
            if _is_time(factor, time):
                k += power
            elif any(_is_time(n, time) for n in walk(factor)):
                return None
            else:
                rest.append((text, factor, power))
        powers.setdefault(k, {})[tuple(rest)] = coefficient
    return powers


def _is_time(node, time: str) -> bool:
    return isinstance(node, ast.Var) and node.name == time and not node.post


def _power_sum(powers: dict, time) -> ast.Term:
    """Σ c_k · time^k as a term (time a term), highest power first."""
    total: dict = {}
    for k, coefficient in powers.items():
        factor = ast.BinOp("^", time, number(Fraction(k))) if k > 1 else time
        term = term_of(coefficient) if k == 0 else ast.BinOp("*", term_of(coefficient), factor)
        for monomial, value in (expanded(term) or {}).items():
            total[monomial] = total.get(monomial, 0) + value
    return term_of({m: c for m, c in total.items() if c})


# ------------------------------------------------------------------------- the ODE


@dataclass(frozen=True)
class Solution:
    """The solution of an ODE: `order`, its variables in the order they were integrated (each
    rate reads only those before it), and `terms`, each variable's value after `time` (a
    term over the values when the ODE starts and the variable `time`)."""

    order: tuple
    terms: dict
    time: str

    def at(self, formula, duration):
        """`formula` (over the state after the ODE) over the state when it starts, after
        `duration`: each variable replaced by its solution, in integration order (a solution
        reads only variables integrated before it, which are replaced already)."""
        for variable in self.order:
            term = self.terms[variable]
            if duration != ast.Var(self.time):
                term = transform(
                    term, lambda node, children: duration if _is_time(node, self.time) else None
                )
            formula = substitute(formula, variable, term)
        return formula


def ode_text(ode) -> str:
    """`{x' = v, v' = a & v >= 0}` for messages."""
    rates = ", ".join(
        f"{x}' = {show(rate)}" for x, rate in zip(ode.variables, ode.rates, strict=True)
    )
    domain = (
        "" if isinstance(ode.domain, ast.Truth) and ode.domain.value else f" & {show(ode.domain)}"
    )
    return "{" + rates + domain + "}"


def solve(ode, time: str, error) -> Solution:
    """The solution of `ode` by integrating its variables one after another (module docstring,
    step 2); raises `error(message, span)` at the ODE for one that has no such solution."""
    evolving = ode.variables
    if len(set(evolving)) != len(evolving):
        raise error(f"the ODE {ode_text(ode)} gives a variable two rates", ode.span)
    rates = dict(zip(evolving, ode.rates, strict=True))
    reads = {
        x: {
            n.name
            for n in walk(rates[x])
            if isinstance(n, ast.Var) and not n.post and n.name in evolving
        }
        for x in evolving
    }
    solved: dict = {}
    order: list[str] = []
    while len(order) < len(evolving):
        ready = [x for x in evolving if x not in solved and reads[x] <= set(solved)]
        if not ready:
            raise error(_unsolvable(ode, reads, solved), ode.span)
        for x in ready:
            rate = transform(
                rates[x],
                lambda node, children: (
                    solved.get(node.name) if isinstance(node, ast.Var) and not node.post else None
                ),
            )
            powers = by_power(rate, time)
            if powers is None:
                raise error(
                    f"the ODE {ode_text(ode)} has no polynomial solution dlreward "
                    f"derives: the rate of {x}, {show(rates[x])}, is no polynomial in "
                    "time once the variables it reads are replaced by their solutions "
                    "(a model monitor solves ODEs whose variables integrate one after "
                    "another, such as x' = v, v' = a, t' = 1)",
                    ode.span,
                )
            integral = {
                k + 1: {m: c / (k + 1) for m, c in coefficient.items()}
                for k, coefficient in powers.items()
            }
            integral[0] = {((x, ast.Var(x), 1),): Fraction(1)}
            solved[x] = _power_sum(integral, ast.Var(time))
            order.append(x)
    return Solution(tuple(order), solved, time)


def _unsolvable(ode, reads: dict, solved: dict) -> str:
    left = [x for x in ode.variables if x not in solved]
    selfish = [x for x in left if x in reads[x]]
    if selfish:
        why = f"the rate of {selfish[0]} reads {selfish[0]} itself (its solution is an exponential)"
    else:
        why = (
            f"the rates of {', '.join(left)} read each other (their solution is an "
            "exponential or a rotation, sin/cos)"
        )
    return (
        f"the ODE {ode_text(ode)} has no polynomial solution: {why}; a model monitor solves "
        "ODEs whose variables integrate one after another, such as x' = v, v' = a, t' = 1 "
        "(KeYmaera X's ModelPlex needs the solution too)"
    )


# ----------------------------------------------------------- the domain along the solution


def along(domain, at_time, time: str, duration, eliminate=None):
    """∀s∈[0, duration] domain(x(s)) without the quantifier where the closed form applies
    (module docstring, step 3): `at_time` is the domain over the solution at the variable
    `time` (s). Where it does not, `∀s (0 <= s & s <= duration -> ...)`, which
    `eliminate(formula)` (z3's, `_Evolution.eliminate`) replaces if given."""
    parts = flat_parts(ast.And, at_time)
    closed = []
    for part in parts:
        if not any(_is_time(n, time) for n in walk(part)):
            closed.append(part)
        elif isinstance(part, ast.Compare):
            closed.append(_atom_along(part, time, duration))
        else:
            closed.append(_for_all(part, time, duration))
    if eliminate is not None:
        closed = [eliminate(c) if isinstance(c, dl.Quantifier) else c for c in closed]
    return _all(closed)


def _for_all(formula, time: str, duration):
    """∀s (0 <= s & s <= duration -> formula), for z3."""
    s = ast.Var(time)
    inside = ast.And((ast.Compare("<=", ZERO, s), ast.Compare("<=", s, duration)))
    return dl.Quantifier("forall", time, ast.Implies(inside, formula))


def _atom_along(atom: ast.Compare, time: str, duration):
    """∀s∈[0, duration] θ(s) ~ 0 for an atom whose θ is a polynomial in s: by the ends (and the
    vertex of a parabola); `_for_all` for anything else."""
    powers = by_power(ast.BinOp("-", atom.left, atom.right), time)
    if powers is None:
        return _for_all(atom, time, duration)
    degree = max(powers) if powers else 0
    if degree == 0:
        return _compared(atom.op, powers, duration, 0)
    if atom.op == "=":  # zero on an interval: every coefficient 0, or the interval a point
        moving = _all([_normal(ast.Compare("=", term_of(c), ZERO)) for k, c in powers.items() if k])
        return _all(
            [
                _compared("=", powers, duration, 0),
                ast.Or((ast.Compare("=", duration, ZERO), moving)),
            ]
        )
    if degree > 2:
        return _for_all(atom, time, duration)
    if atom.op == "!=":  # continuous and never 0: positive throughout or negative throughout
        return ast.Or((_sign_along(powers, ">", duration), _sign_along(powers, "<", duration)))
    return _sign_along(powers, atom.op, duration)


def _sign_along(powers: dict, op: str, duration):
    """∀s∈[0, duration] p(s) op 0, op one of > >= < <=, p of degree <= 2."""
    if op in ("<", "<="):
        powers = {k: {m: -c for m, c in coefficient.items()} for k, coefficient in powers.items()}
        op = ">" if op == "<" else ">="
    ends = [_compared(op, powers, duration, 0), _compared(op, powers, duration, 1)]
    if max(powers) < 2:
        return _all(ends)
    c0, c1, c2 = (term_of(powers.get(k, {})) for k in (0, 1, 2))
    two, four = number(Fraction(2)), number(Fraction(4))
    vertex = [  # the minimum is at an end unless the parabola opens upwards with its vertex
        ast.Compare("<=", c2, ZERO),  # strictly inside [0, duration] and below 0 there
        ast.Compare(">=", c1, ZERO),
        ast.Compare(
            "<=", ast.BinOp("+", c1, ast.BinOp("*", ast.BinOp("*", two, c2), duration)), ZERO
        ),
        ast.Compare(
            op,
            ast.BinOp("-", ast.BinOp("*", ast.BinOp("*", four, c0), c2), ast.BinOp("^", c1, two)),
            ZERO,
        ),
    ]
    return _all(ends + [ast.Or(tuple(_normal(v) for v in vertex))])


def _compared(op: str, powers: dict, duration, end: int):
    """p(0) op 0 (end 0) or p(duration) op 0 (end 1), in normal form."""
    value = term_of(powers.get(0, {})) if end == 0 else _power_sum(powers, duration)
    return _normal(ast.Compare(op, value, ZERO))


def _normal(atom: ast.Compare):
    normal = normal_compare(atom)
    if normal is None:
        return atom
    return simplify(normal)


def _all(parts: list):
    parts = [
        q
        for p in parts
        for q in flat_parts(ast.And, p)
        if not (isinstance(q, ast.Truth) and q.value)
    ]
    if any(isinstance(p, ast.Truth) for p in parts):
        return ast.Truth(False)
    if not parts:
        return ast.Truth(True)
    return parts[0] if len(parts) == 1 else ast.And(tuple(parts))


# ------------------------------------------------------------------------ the duration


class _Evolution:
    """The reading of `<x' = θ & Q>P` for `synthesis.diamond` (module docstring, steps 2 to
    4), with fresh names for each ODE's duration and the time along it."""

    def __init__(self, resolved: Resolved, program, assumptions: list):
        self.resolved, self.assumptions = resolved, assumptions
        self.eliminated = 0  # quantifiers ∀s z3 eliminated
        self.taken = (
            set(resolved.variables)
            | set(resolved.definitions)
            | {n.name for n in walk(program) if isinstance(n, (ast.Var, ast.Param))}
        )

    def fresh(self, stem: str) -> str:
        name, k = stem, 2
        while name in self.taken:
            name, k = f"{stem}{k}", k + 1
        self.taken.add(name)
        return name

    def __call__(self, ode, post, error):
        if any(isinstance(n, dl.Modality) for n in walk(ode.domain)):
            raise error("a modality in an evolution domain has no model monitor", ode.span)
        duration_name = self.fresh("t_")
        duration = ast.Var(duration_name)
        solution = solve(ode, duration_name, error)
        after = solution.at(post, duration)
        time = self.fresh("s_")
        domain = along(
            ode.domain,
            solution.at(ode.domain, ast.Var(time)),
            time,
            duration,
            lambda formula: self.eliminate(formula, ode, error),
        )
        parts = [ast.Compare(">=", duration, ZERO), domain, after]
        pinned = duration_pin(after, duration_name)
        if pinned is not None:
            parts.insert(0, ast.Compare("=", duration, pinned))
        return dl.Quantifier("exists", duration_name, _all(parts), ode.span)

    def eliminate(self, quantified, ode, error):
        """∀s (0 <= s <= t_ -> Q) by z3's quantifier elimination for nonlinear real
        arithmetic (the atoms are polynomials in s whose coefficients are terms), made
        readable; an error at the ODE where z3 leaves a quantifier."""
        import z3  # a native library: loaded only where a query is made

        names: dict = {}
        ctx = z3.Context()
        goal = z3.Goal(ctx=ctx)
        try:
            goal.add(to_z3(quantified, self.resolved.parameters, names, None, ctx))
        except ValueError as reason:
            raise error(
                f"the domain along the solution of {ode_text(ode)} has no closed form "
                f"and z3 cannot take it ({reason})",
                ode.span,
            ) from None
        tactic = z3.Then(
            z3.With(z3.Tactic("qe", ctx), qe_nonlinear=True),
            z3.Tactic("simplify", ctx),
            z3.Tactic("propagate-values", ctx),
            ctx=ctx,
        )
        result = tactic(goal)
        disjuncts = []
        for subgoal in result:
            conjuncts = list(subgoal)
            if any(z3.is_quantifier(c) for c in conjuncts):
                raise error(
                    f"the domain along the solution of {ode_text(ode)} has no closed "
                    "form dlreward derives (a disjunction or negation of atoms, or "
                    "an atom of degree 3 or more in time) and z3's quantifier "
                    "elimination leaves a quantifier",
                    ode.span,
                )
            disjuncts.append(_all([from_z3(c, names) for c in conjuncts]))
        self.eliminated += 1
        formula = disjuncts[0] if len(disjuncts) == 1 else ast.Or(tuple(disjuncts))
        return readable(formula, self.resolved.parameters, self.assumptions)


def duration_pin(formula, duration: str):
    """θ (free of the duration) with `formula` implying duration = θ in every branch, from an
    equation affine in the duration with a numeric coefficient (`tpost = t + t_` gives
    `tpost - t`); None if there is none."""
    values = _DurationPins().walk(formula, duration)
    return values[0] if values else None


class _DurationPins(Descent):
    """The values `formula` pins the duration (the context) to, in every branch: a
    conjunction pins what any conjunct pins, a disjunction what each of its disjuncts pins;
    nothing below a negation or a quantifier."""

    def walk_Compare(self, node, duration):
        value = _solved_for(node, duration)
        return [] if value is None else [value]

    def walk_And(self, node, duration):
        return Descend(
            [(p, duration) for p in node.parts],
            lambda values: [v for found in values for v in found],
        )

    def walk_Or(self, node, duration):
        def common(values):
            kept = values[0]
            for found in values[1:]:
                kept = [v for v in kept if v in found]
            return kept

        return Descend([(p, duration) for p in node.parts], common)

    def _nothing(self, node, duration):
        return []

    walk_Truth = walk_Not = walk_Implies = walk_Iff = walk_Quantifier = walk_Modality = _nothing


def _solved_for(atom, duration: str):
    """θ where `atom` is c·duration + d = 0 with c a nonzero number and d free of the duration:
    θ = -d/c (no division by a term that may be 0)."""
    if not isinstance(atom, ast.Compare) or atom.op != "=":
        return None
    powers = by_power(ast.BinOp("-", atom.left, atom.right), duration)
    if powers is None or set(powers) - {0, 1} or 1 not in powers:
        return None
    slope = powers[1]
    if list(slope) != [()]:
        return None
    c = slope[()]
    return term_of({m: -value / c for m, value in powers.get(0, {}).items()})


def without_zero_products(formula):
    """`0 * θ` and `θ * 0` as 0 (and the sums around them folded by `simplify`): the solution
    of `x' = v, v' = a` after `a := 0` is `x + v*t_`, not `x + 0.5*0*t_^2 + v*t_`."""

    def zero(term) -> bool:
        return (
            isinstance(term, ast.Num)
            and term.value == 0
            or isinstance(term, ast.Neg)
            and zero(term.operand)
        )

    def rewrite(node, children):  # bottom-up: `0.5 * 0 * t_^2` folds from the inside
        if isinstance(node, ast.BinOp) and node.op == "*" and (zero(node.left) or zero(node.right)):
            return ZERO
        return None

    return transform(formula, rewrite)


def drop_identities(formula):
    """Each atom whose two sides are the same polynomial (`tpost = t + (tpost - t)`, the
    clock's own equation once the duration is replaced) as true (false for <, >, !=)."""

    def rewrite(node, children):
        if isinstance(node, ast.Compare):
            difference = expanded(ast.BinOp("-", node.left, node.right))
            if difference == {}:
                return ast.Truth(node.op in ("=", "<=", ">="))
        return None

    return transform(formula, rewrite)


__all__ = [
    "model_monitor",
    "solve",
    "along",
    "Solution",
    "by_power",
    "duration_pin",
    "drop_identities",
    "ode_text",
    "MODEL",
    "PLANT",
]
