"""An executable semantics of a model monitor's program, in which the plant evolves: the sign
test's independent check of `model_monitor.py`.

Entry point: `accepts(program, pre, post, frame, parameters, paths=None) -> True | False | None`:
whether some run of `program` from the state `pre` ends in `post` on every frame variable, each
ODE running for some duration t >= 0 with its evolution domain holding all along the way. The
controller monitor's semantics (`semantics.py`) runs the plant for duration 0; this one lets it
evolve.

It shares nothing with the synthesis of model monitors but the AST: no axioms, no solution by
integration one variable after another, no closed form of the domain along the solution. Per
pair of states:

* every branch of the program is run on `pre` in exact arithmetic (sympy's rationals):
  assignments update the state, `x := *` takes the post-state's value where nothing later
  changes x, else it is an unknown;
* an ODE `{x' = θ & Q}` from the state it starts in is its Taylor series in the duration t,
  `x(t) = Σ_k L^k(x) t^k / k!` with the Lie derivative `L(f) = Σ_i ∂f/∂x_i · θ_i` (`flow`),
  exact where the series ends (a polynomial solution, as every ODE a model monitor is
  synthesised for has) and "undecided" where it does not end within MAX_ORDER terms;
* the frame equations `x(t) = xpost` then pin t: the real roots of one that is not
  identically 0 are the only durations to try (exactly, where they are rational); at each,
  the tests must hold exactly and the domain along [0, t] is a z3 question about one concrete
  univariate polynomial system, `∃s (0 <= s <= t ∧ ¬Q(x(s)))`, decided by nlsat under a work
  limit;
* where that does not apply (no equation pins t, an irrational root, several ODEs in a branch,
  an unknown choice), z3 decides the concrete pair's sentence `∃t, choices (t >= 0 ∧ tests ∧
  ∀s (0 <= s <= t -> Q(x(s))) ∧ x(t) = xpost)` (quantifier elimination, then a bounded check);
  unknown is "undecided".
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from ..compiler.language import ast
from ..compiler.language.parse import literal_fraction
from ..compiler.language.show import show
from ..compiler.language.traversal import walk
from . import dl
from .semantics import TooManyBranches, Undecided, branches, holds
from .z3_terms import to_z3

MAX_ORDER = 16  # Lie derivatives tried before a solution is taken for no polynomial
RLIMIT = 2_000_000  # z3's work limit per question, as the controller semantics' queries
# durations of the sign test's random runs: binary fractions, so that the float post-states
# they give are the exact ones
DURATIONS = [Fraction(v) for v in (0, 1, 2, 3)] + [Fraction(1, 2), Fraction(1, 4), Fraction(3, 2)]


class NoPolynomialFlow(Exception):
    """An ODE whose Taylor series does not end: this semantics does not decide it."""


# --------------------------------------------------------------------------- the flow

_FLOWS: dict = {}


def _symbol(name: str):
    import sympy  # a third-party library: loaded only where an ODE is run

    return sympy.Symbol(name, real=True)


def _sympy(term, values: dict, parameters: dict):
    """`term` as a sympy expression: a variable by `values[name]`, a constant by its value in
    `parameters` (exactly) or else by `values[name + "()"]`. Raises Undecided for what has no
    exact sympy form here."""
    import sympy

    kind = type(term)
    if kind is ast.Num:
        value = literal_fraction(term.text) if term.text else None
        value = Fraction(term.value) if value is None else value
        return sympy.Rational(value.numerator, value.denominator)
    if kind is ast.Var:
        if term.name not in values:
            raise Undecided
        return values[term.name]
    if kind is ast.Param:
        if term.name in parameters:
            value = Fraction(parameters[term.name])
            return sympy.Rational(value.numerator, value.denominator)
        if term.name + "()" in values:
            return values[term.name + "()"]
        raise Undecided
    if kind is ast.Neg:
        return -_sympy(term.operand, values, parameters)
    if kind is ast.BinOp:
        left, right = _sympy(term.left, values, parameters), _sympy(term.right, values, parameters)
        if term.op == "+":
            return left + right
        if term.op == "-":
            return left - right
        if term.op == "*":
            return left * right
        if term.op == "/":
            if right == 0:
                raise Undecided
            return left / right
        if term.op == "^" and right.is_Rational:
            return left**right
        raise Undecided
    if kind is ast.Call and term.function in ("abs", "min", "max", "sqrt", "exp"):
        args = [_sympy(a, values, parameters) for a in term.args]
        function = {
            "abs": sympy.Abs,
            "min": sympy.Min,
            "max": sympy.Max,
            "sqrt": sympy.sqrt,
            "exp": sympy.exp,
        }[term.function]
        return function(*args)
    raise Undecided


def flow(ode) -> dict:
    """{x: [L^0 x, L^1 x, ...]} for each variable of `ode`, over sympy symbols named after the
    variables (and `A()` for a constant), up to the first Lie derivative that is 0; raises
    NoPolynomialFlow if a series does not end within MAX_ORDER terms."""
    import sympy

    if ode in _FLOWS:
        if _FLOWS[ode] is None:
            raise NoPolynomialFlow
        return _FLOWS[ode]
    names = {n.name for r in ode.rates for n in walk(r) if isinstance(n, ast.Var)}
    names |= set(ode.variables)
    values = {name: _symbol(name) for name in names}
    values.update(
        {
            n.name + "()": _symbol(n.name + "()")
            for r in ode.rates
            for n in walk(r)
            if isinstance(n, ast.Param)
        }
    )
    try:
        rates = {
            x: _sympy(rate, values, {}) for x, rate in zip(ode.variables, ode.rates, strict=True)
        }
    except Undecided:
        _FLOWS[ode] = None
        raise NoPolynomialFlow from None
    series = {}
    for x in ode.variables:
        terms = [values[x]]
        while terms[-1] != 0:
            if len(terms) > MAX_ORDER:
                _FLOWS[ode] = None
                raise NoPolynomialFlow
            current = terms[-1]
            terms.append(
                sympy.expand(sum(sympy.diff(current, values[y]) * rates[y] for y in ode.variables))
            )
        series[x] = terms[:-1]
    _FLOWS[ode] = series
    return series


def evolve(ode, state: dict, parameters: dict, duration) -> dict:
    """The state after `ode` ran for `duration` (a sympy number or symbol) from `state` (name ->
    sympy expression): each variable's Taylor series, evaluated."""
    import sympy

    series = flow(ode)
    substitution = {}
    for terms in series.values():
        for term in terms:
            for symbol in term.free_symbols:
                substitution[symbol] = _value_of(symbol.name, state, parameters)
    after = dict(state)
    for x, terms in series.items():
        after[x] = sympy.expand(
            sum(
                term.xreplace(substitution) * duration**k / sympy.factorial(k)
                for k, term in enumerate(terms)
            )
        )
    return after


def _value_of(name: str, state: dict, parameters: dict):
    import sympy

    if name.endswith("()"):
        constant = name[:-2]
        if constant in parameters:
            value = Fraction(parameters[constant])
            return sympy.Rational(value.numerator, value.denominator)
        raise Undecided
    if name not in state:
        raise Undecided
    return state[name]


# ---------------------------------------------------------------------------- one branch


@dataclass
class _Run:
    """A branch run symbolically: the final state (name -> sympy expression), the unknowns
    (durations, choices), the tests (condition, state snapshot) and the domains (ODE, its
    state at the start, its duration symbol)."""

    state: dict
    durations: list
    choices: list
    tests: list
    domains: list


def _run(path: list, pre: dict, post: dict, parameters: dict) -> _Run:
    import sympy

    state = {
        name: sympy.Rational(Fraction(v).numerator, Fraction(v).denominator)
        for name, v in pre.items()
    }
    run = _Run(state, [], [], [], [])
    for index, statement in enumerate(path):
        kind = type(statement)
        if kind is dl.AssignAny:
            later = any(
                isinstance(s, (dl.Assign, dl.AssignAny))
                and s.variable == statement.variable
                or isinstance(s, dl.ODE)
                and statement.variable in s.variables
                for s in path[index + 1 :]
            )
            if later or statement.variable not in post:
                symbol = _symbol(f"_choice{len(run.choices)}")
                run.choices.append(symbol)
                state[statement.variable] = symbol
            else:
                value = Fraction(post[statement.variable])
                state[statement.variable] = sympy.Rational(value.numerator, value.denominator)
        elif kind is dl.Assign:
            state[statement.variable] = sympy.expand(_sympy(statement.value, state, parameters))
        elif kind is dl.Test:
            run.tests.append((statement.condition, dict(state)))
        elif kind is dl.ODE:
            duration = _symbol(f"_duration{len(run.durations)}")
            run.durations.append(duration)
            run.domains.append((statement, dict(state), duration))
            state = evolve(statement, state, parameters, duration)
            run.state = state
        else:
            raise Undecided
    run.state = state
    return run


def _outcome(path: list, pre: dict, post: dict, frame: tuple, parameters: dict) -> tuple:
    """(True | False | None, why) for one branch."""
    try:
        run = _run(path, pre, post, parameters)
    except (Undecided, NoPolynomialFlow, ZeroDivisionError):
        return None, "undecided"
    equations = []
    for x in frame:
        if x not in post:
            continue
        if x not in run.state:
            return None, "undecided"
        value = Fraction(post[x])
        equations.append((x, run.state[x] - value))
    if len(run.durations) == 1 and not run.choices:
        decided = _pinned_duration(run, equations, parameters)
        if decided is not None:
            return decided
    return _z3_outcome(run, equations, parameters)


def _pinned_duration(run: _Run, equations: list, parameters: dict) -> tuple | None:
    """The usual case: one ODE, no unknown choice; a frame equation that is not identically 0
    gives the durations to try, each checked exactly. None where this does not apply."""
    import sympy

    duration = run.durations[0]
    candidates = None
    for x, difference in equations:
        polynomial = sympy.Poly(difference, duration)
        if not all(c.is_Rational for c in polynomial.all_coeffs()):
            return None
        if polynomial.is_zero:
            continue
        if polynomial.degree() == 0:
            return (
                False,
                f"it ends with {x} {_number(difference)} away from {x}post, whatever the duration",
            )
        roots = [r for r in polynomial.real_roots() if r >= 0]
        if not all(r.is_Rational for r in roots):
            return None
        candidates = sorted(set(roots))
        break
    if candidates is None:  # no equation pins the duration: 0 is the least demanding one
        if any(
            duration in expr.free_symbols for _, snapshot in run.tests for expr in snapshot.values()
        ):
            return None
        candidates = [sympy.Integer(0)]
    reasons = []
    for candidate in candidates:
        fixed = {duration: candidate}
        try:
            failed = _failed_test(run, fixed, parameters)
            if failed:
                reasons.append(
                    failed
                    if candidate == 0 and len(candidates) == 1
                    else f"after t = {candidate} {failed}"
                )
                continue
            wrong = [x for x, difference in equations if difference.xreplace(fixed) != 0]
            if wrong:
                reasons.append(f"after t = {candidate} {wrong[0]} ends elsewhere")
                continue
            domain = _domain_along(run.domains[0], candidate, parameters)
        except Undecided:
            return None
        if domain is None:
            return None
        if domain:
            return True, f"after t = {candidate}"
        reasons.append(f"the evolution domain fails on the way to t = {candidate}")
    return False, "; ".join(reasons) if reasons else "no duration t >= 0 reaches it"


def _failed_test(run: _Run, fixed: dict, parameters: dict) -> str:
    for condition, snapshot in run.tests:
        state = {name: _fraction(value.xreplace(fixed)) for name, value in snapshot.items()}
        if not holds(condition, state, parameters):
            text = show(condition)
            return f"its test {text if len(text) <= 60 else text[:57] + '...'} fails"
    return ""


def _fraction(value):
    if not value.is_Rational:
        raise Undecided
    return Fraction(int(value.p), int(value.q))


def _domain_along(domain, duration, parameters: dict) -> bool | None:
    """Whether the ODE's domain holds at every s in [0, duration] from its start state: z3 is
    asked for an s where it fails (one concrete univariate question)."""
    import z3  # a native library: loaded only where a query is made

    ode, start, _ = domain
    s = _symbol("_along")
    at = evolve(ode, start, parameters, s)
    ctx = z3.Context()
    along = z3.Real("_along", ctx)
    try:
        condition = _encode(ode.domain, at, parameters, ctx, {"_along": along})
    except (Undecided, ValueError, KeyError):
        return None
    solver = z3.Solver(ctx=ctx)
    solver.set("rlimit", RLIMIT)
    limit = _z3_number(duration, ctx)
    solver.add(0 <= along, along <= limit, z3.Not(condition, ctx))
    outcome = solver.check()
    return True if outcome == z3.unsat else False if outcome == z3.sat else None


def _encode(formula, state: dict, parameters: dict, ctx, symbols: dict):
    """`formula` as z3 with each variable replaced by the z3 form of its value in `state`."""
    import z3

    names: dict = {}
    expression = to_z3(formula, parameters, names, ctx=ctx)
    substitutions = []
    for key, node in names.items():
        if isinstance(node, ast.Var) and not node.post:
            if node.name not in state:
                raise Undecided
            substitutions.append((z3.Real(key, ctx), _to_z3(state[node.name], ctx, symbols)))
        elif isinstance(node, ast.Param) and node.name in parameters:
            value = Fraction(parameters[node.name])  # a free constant: the pair gives it
            substitutions.append(
                (z3.Real(key, ctx), z3.RealVal(f"{value.numerator}/{value.denominator}", ctx))
            )
        else:
            raise Undecided
    return z3.substitute(expression, *substitutions) if substitutions else expression


def _z3_number(value, ctx):
    import z3

    return z3.RealVal(f"{int(value.p)}/{int(value.q)}", ctx)


def _to_z3(expression, ctx, symbols: dict):
    """A sympy polynomial expression (rationals, symbols, +, *, natural powers) as z3."""
    import z3

    if expression.is_Rational:
        return _z3_number(expression, ctx)
    if expression.is_Symbol:
        if expression.name not in symbols:
            symbols[expression.name] = z3.Real(expression.name, ctx)
        return symbols[expression.name]
    if expression.is_Add:
        parts = [_to_z3(a, ctx, symbols) for a in expression.args]
        return z3.Sum(*parts) if len(parts) > 1 else parts[0]
    if expression.is_Mul:
        parts = [_to_z3(a, ctx, symbols) for a in expression.args]
        return z3.Product(*parts) if len(parts) > 1 else parts[0]
    if expression.is_Pow and expression.exp.is_Integer and expression.exp >= 0:
        base = _to_z3(expression.base, ctx, symbols)
        result = z3.RealVal(1, ctx)
        for _ in range(int(expression.exp)):
            result = result * base
        return result
    raise Undecided


def _z3_outcome(run: _Run, equations: list, parameters: dict) -> tuple:
    """The branch's sentence for z3: some durations and choices pass the tests, keep every
    domain along the way and end in the post-state."""
    import z3

    ctx = z3.Context()
    symbols: dict = {}
    try:
        constraints = [_to_z3(d, ctx, symbols) >= 0 for d in run.durations]
        for condition, snapshot in run.tests:
            constraints.append(_encode(condition, snapshot, parameters, ctx, symbols))
        for number, (ode, start, duration) in enumerate(run.domains):
            s = _symbol(f"_along{number}")
            at = evolve(ode, start, parameters, s)
            inner = dict(symbols)
            along = z3.Real(f"_along{number}", ctx)
            inner[f"_along{number}"] = along
            condition = _encode(ode.domain, at, parameters, ctx, inner)
            symbols.update({k: v for k, v in inner.items() if not k.startswith("_along")})
            limit = _to_z3(duration, ctx, symbols)
            constraints.append(
                z3.ForAll([along], z3.Implies(z3.And(0 <= along, along <= limit), condition))
            )
        for _, difference in equations:
            constraints.append(_to_z3(difference, ctx, symbols) == 0)
    except (Undecided, ValueError, KeyError, NoPolynomialFlow):
        return None, "undecided"
    goal = z3.Goal(ctx=ctx)
    goal.add(*constraints)
    try:
        eliminated = z3.Then(z3.Tactic("qe", ctx), z3.Tactic("simplify", ctx), ctx=ctx)(goal)
    except z3.Z3Exception:
        return None, "undecided"
    solver = z3.Solver(ctx=ctx)
    solver.set("rlimit", RLIMIT)
    solver.add(eliminated.as_expr())
    outcome = solver.check()
    if outcome == z3.sat:
        return True, "z3 found its durations and choices"
    if outcome == z3.unsat:
        return False, "no durations and choices reach it (z3)"
    return None, "undecided"


def _number(value) -> str:
    return f"{float(value):g}"


# -------------------------------------------------------------------------- the pair


def accepts(
    program, pre: dict, post: dict, frame: tuple, parameters: dict, paths: list | None = None
) -> bool | None:
    """True if (pre, post) is a transition of `program` with its plant evolving, False if not,
    None where this cannot be decided (too many branches, z3 unsure, no polynomial flow)."""
    return decide(program, pre, post, frame, parameters, paths)[0]


def explain(
    program, pre: dict, post: dict, frame: tuple, parameters: dict, paths: list | None = None
) -> str:
    """Why (pre, post) is a transition or not, in a line for a failure message."""
    return decide(program, pre, post, frame, parameters, paths)[1]


def decide(
    program, pre: dict, post: dict, frame: tuple, parameters: dict, paths: list | None = None
) -> tuple:
    """(accepts, why)."""
    if paths is None:
        try:
            paths = branches(program)
        except TooManyBranches:
            return None, "too many branches"
    undecided = False
    reasons: list[str] = []
    for number, path in enumerate(paths, 1):
        outcome, why = _outcome(path, pre, post, frame, parameters)
        if outcome is True:
            return True, f"branch {number} of {len(paths)} reaches it {why}"
        if outcome is None:
            undecided = True
        if len(reasons) < 3:
            reasons.append(f"branch {number}: {why}")
    if undecided:
        return None, "the semantics cannot decide this pair"
    more = f"; {len(paths) - 3} more" if len(paths) > 3 else ""
    return False, "no branch reaches it (" + "; ".join(reasons) + more + ")"


def run_for(path: list, state: dict, parameters: dict, rng, grid: list, tests: bool = True):
    """A random transition for the sign test's candidates: the branch from `state` (Fraction
    values), `x := *` from `grid`, each ODE for a random duration of DURATIONS; None if a
    test fails (without `tests`: the tests ignored) or a value is not rational."""
    import sympy

    current = {name: sympy.Rational(v.numerator, v.denominator) for name, v in state.items()}
    try:
        for statement in path:
            if isinstance(statement, dl.AssignAny):
                value = rng.choice(grid)
                current[statement.variable] = sympy.Rational(value.numerator, value.denominator)
            elif isinstance(statement, dl.Assign):
                current[statement.variable] = sympy.expand(
                    _sympy(statement.value, current, parameters)
                )
            elif isinstance(statement, dl.Test):
                if tests and not holds(statement.condition, _fractions(current), parameters):
                    return None
            elif isinstance(statement, dl.ODE):
                duration = rng.choice(DURATIONS)
                current = evolve(
                    statement,
                    current,
                    parameters,
                    sympy.Rational(duration.numerator, duration.denominator),
                )
    except (Undecided, NoPolynomialFlow, ZeroDivisionError):
        return None
    try:
        return _fractions(current)
    except Undecided:
        return None


def _fractions(state: dict) -> dict:
    return {name: _fraction(value) for name, value in state.items()}
