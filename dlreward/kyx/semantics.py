"""An executable semantics of the monitored program, independent of the synthesis.

Entry point: `accepts(program, pre, post, frame, parameters)`: whether the pair of states
(pre, post) is a transition of `program` run once with its plant for duration 0, as
docs/semantics.md defines the controller monitor. Every nondeterministic branch is run on
`pre` in exact arithmetic (rationals; `exact.py`'s values): assignments update the state, tests
must hold, an ODE `{x' = θ & Q}` lets no time pass (its domain Q must hold in the current state,
nothing changes), and `x := *` takes the value the post-state has for x. The pair is a
transition if some branch ends in a state that agrees with `post` on every frame variable.

It shares nothing with `synthesis.py` but the AST: no axioms, no substitution, no quantifier
elimination, so the sign test of a model compiled from `.kyx` can compare the synthesised
monitor's verdict with it. A branch that assigns `x := *` and overwrites x later cannot take the
value from the post-state: that branch is run symbolically, the value a z3 real, and z3
decides whether some value makes the branch end in the post-state (a satisfiability question
about one concrete pair of states, not the synthesis's quantifier elimination). A modality
inside a test, `?[a := A;]a >= 0`, is decided by running its program's branches from the
current state.
"""

from __future__ import annotations

from fractions import Fraction

from ..compiler.checks import exact
from ..compiler.language import ast
from ..compiler.language.show import show
from . import dl
from .z3_terms import to_z3

MAX_BRANCHES = 4096


class TooManyBranches(Exception):
    """The program has more than MAX_BRANCHES paths: the semantics does not decide."""


class Undecided(Exception):
    """A test exact arithmetic cannot decide."""


def branches(program) -> list:
    """Every path through the choices: lists of assignments, tests and ODEs, in order. Raises
    TooManyBranches beyond MAX_BRANCHES paths rather than dropping any."""
    kind = type(program)
    if kind is dl.Compose:
        paths: list[list] = [[]]
        for statement in dl.statements(program):
            paths = [a + b for a in paths for b in branches(statement)]
            _within_limit(paths)
        return paths
    if kind is dl.Choice:
        paths = []
        for alternative in dl.alternatives(program):
            paths += branches(alternative)
            _within_limit(paths)
        return paths
    if kind in (dl.Assign, dl.AssignAny, dl.Test, dl.ODE):
        return [[program]]
    raise ValueError(f"not a program the semantics runs: {kind.__name__}")


def _within_limit(paths: list) -> None:
    if len(paths) > MAX_BRANCHES:
        raise TooManyBranches


def accepts(
    program, pre: dict, post: dict, frame: tuple, parameters: dict, paths: list | None = None
) -> bool | None:
    """True if (pre, post) is a transition of `program`, False if not, None where this cannot
    be decided (more than MAX_BRANCHES paths, a test exact arithmetic leaves open, z3 unsure).
    `paths` may pass `branches(program)` computed once for many pairs of states."""
    if paths is None:
        try:
            paths = branches(program)
        except TooManyBranches:
            return None
    undecided = False
    target = {x: Fraction(post[x]) for x in frame if x in post}
    for path in paths:
        try:
            outcome = _run(path, pre, post, parameters, target)
        except Undecided:
            undecided = True
            continue
        if outcome is None:
            symbolic = _run_symbolic(path, pre, post, frame, parameters)
            if symbolic is True:
                return True
            undecided = undecided or symbolic is None
            continue
        if outcome is False:
            continue
        # a frame variable the monitor does not mention may take any post-state value
        try:
            if all(_equal(outcome.get(x), value) for x, value in target.items()):
                return True
        except Undecided:
            undecided = True
    return None if undecided else False


def explain(
    program,
    pre: dict,
    post: dict,
    frame: tuple,
    parameters: dict,
    paths: list | None = None,
    limit: int = 3,
) -> str:
    """Why (pre, post) is a transition or not, in a line for a failure message: the branch
    that reaches it, or for the first branches the test that fails or the frame variable
    that ends elsewhere."""
    if paths is None:
        try:
            paths = branches(program)
        except TooManyBranches:
            return f"more than {MAX_BRANCHES} branches"
    target = {x: Fraction(post[x]) for x in frame if x in post}
    reasons: list[str] = []
    for number, path in enumerate(paths, 1):
        reason = None
        if _needs_symbolic(path, post):
            symbolic = _run_symbolic(path, pre, post, frame, parameters)
            if symbolic is True:
                return (
                    f"branch {number} of {len(paths)} reaches it (z3 found the values of "
                    "its x := *)"
                )
            reason = "no values of its x := * reach it" if symbolic is False else "undecided"
        else:
            state = {name: Fraction(value) for name, value in pre.items()}
            try:
                for statement in path:
                    kind = type(statement)
                    if kind is dl.AssignAny:
                        state[statement.variable] = Fraction(post[statement.variable])
                    elif kind is dl.Assign:
                        state[statement.variable] = _value(statement.value, state, parameters)
                    else:
                        condition = statement.condition if kind is dl.Test else statement.domain
                        if not holds(condition, state, parameters):
                            what = "test" if kind is dl.Test else "evolution domain"
                            reason = f"its {what} {_short(show(condition))} fails"
                            break
            except Undecided:
                reason = "undecided"
            if reason is None:
                try:
                    wrong = [x for x, value in target.items() if not _equal(state.get(x), value)]
                except Undecided:
                    wrong, reason = [], "undecided"
                if not wrong:
                    return f"branch {number} of {len(paths)} reaches it"
                x = wrong[0]
                reason = f"it ends with {x} = {_number(state.get(x))}, not {_number(target[x])}"
        if len(reasons) < limit:
            reasons.append(f"branch {number}: {reason}")
    more = f"; {len(paths) - limit} more" if len(paths) > limit else ""
    return "no branch reaches it (" + "; ".join(reasons) + more + ")"


def run_path(
    path: list, state: dict, parameters: dict, choose, tests: bool = True, bound=None
) -> dict | None:
    """One branch run forward from `state` (changed in place and returned), as the sign test's
    and the differential check's transitions are drawn: `choose()` gives each `x := *` its
    value; None where a test or a domain fails, cannot be decided, or an assigned value is not
    a rational (within `bound` in magnitude, if given). Without `tests` only the assignments
    run, so that the frame holds and the tests decide."""
    for statement in path:
        if isinstance(statement, dl.AssignAny):
            state[statement.variable] = choose()
        elif isinstance(statement, dl.Assign):
            try:
                value = exact.evaluate(statement.value, state, parameters).exact
            except (exact.Undefined, KeyError):
                return None
            if not isinstance(value, Fraction) or (bound is not None and abs(value) > bound):
                return None
            state[statement.variable] = value
        elif tests:
            condition = statement.condition if isinstance(statement, dl.Test) else statement.domain
            try:
                if not holds(condition, state, parameters):
                    return None
            except Undecided:
                return None
    return state


def _needs_symbolic(path: list, post: dict) -> bool:
    """A branch whose `x := *` cannot take its value from the post-state (x changes later,
    or the monitor does not mention x)."""
    for index, statement in enumerate(path):
        if isinstance(statement, dl.AssignAny) and (
            statement.variable not in post
            or any(
                isinstance(s, (dl.Assign, dl.AssignAny)) and s.variable == statement.variable
                for s in path[index + 1 :]
            )
        ):
            return True
    return False


def _short(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _number(value) -> str:
    if isinstance(value, Fraction) and value.denominator != 1:
        return f"{float(value):g}"
    return str(value)


def _run(path: list, pre: dict, post: dict, parameters: dict, target: dict):
    """The final state of one branch, False if a test fails (or the branch cannot reach the
    target), None if it needs the symbolic run. Raises Undecided."""
    state = {name: Fraction(value) for name, value in pre.items()}
    for index, statement in enumerate(path):
        kind = type(statement)
        if kind is dl.AssignAny:
            later = any(
                isinstance(s, (dl.Assign, dl.AssignAny)) and s.variable == statement.variable
                for s in path[index + 1 :]
            )
            if later or statement.variable not in post:
                return None
            state[statement.variable] = Fraction(post[statement.variable])
        elif kind is dl.Assign:  # an irrational value (sqrt(2)) stays exact, as sympy's
            state[statement.variable] = _value(statement.value, state, parameters)
        elif kind is dl.Test:
            if not holds(statement.condition, state, parameters):
                return False
        elif kind is dl.ODE:  # duration 0: the domain holds now, nothing changes
            if not holds(statement.domain, state, parameters):
                return False
    return state


def _equal(value, target: Fraction) -> bool:
    """Whether a branch's exact value is the post-state's: rationals compare as they are; an
    irrational value (sympy's, as sqrt(2)) is decided by the sign of the difference, which is
    never 0 against a rational, and Undecided where it cannot be told."""
    if value is None or isinstance(value, Fraction):
        return value == target
    difference = exact.sign(value - target)
    if difference is None:
        raise Undecided
    return difference == 0


def _value(term, state: dict, parameters: dict):
    try:
        return exact.evaluate(term, state, parameters).exact
    except (exact.Undefined, KeyError):
        raise Undecided from None


def holds(condition, state: dict, parameters: dict) -> bool:
    """The exact truth of a formula at a state; raises Undecided where exact arithmetic
    cannot tell (an undefined term, a sign too close to 0, a quantifier)."""
    kind = type(condition)
    if kind is ast.Truth:
        return condition.value
    if kind is ast.Compare:
        difference = _value(ast.BinOp("-", condition.left, condition.right), state, parameters)
        sign = exact.sign(difference)
        if sign is None:
            raise Undecided
        return ast.COMPARE[condition.op](sign, 0)
    if kind is ast.Not:
        return not holds(condition.operand, state, parameters)
    if kind is ast.And:
        return all(holds(p, state, parameters) for p in condition.parts)
    if kind is ast.Or:
        return any(holds(p, state, parameters) for p in condition.parts)
    if kind is ast.Implies:
        return not holds(condition.left, state, parameters) or holds(
            condition.right, state, parameters
        )
    if kind is ast.Iff:
        return holds(condition.left, state, parameters) == holds(condition.right, state, parameters)
    if kind is dl.Modality:
        return _modality(condition, state, parameters)
    raise Undecided


def _modality(modality, state: dict, parameters: dict) -> bool:
    """[α]P: P after every run of α from `state`; <α>P: after some run."""
    try:
        paths = branches(modality.program)
    except (TooManyBranches, ValueError):
        raise Undecided from None
    outcomes = []
    for path in paths:
        current = dict(state)
        passed = True
        for statement in path:
            kind = type(statement)
            if kind is dl.Assign:
                current[statement.variable] = _value(statement.value, current, parameters)
            elif kind is dl.Test:
                if not holds(statement.condition, current, parameters):
                    passed = False
                    break
            else:  # x := * or an ODE: infinitely many runs
                raise Undecided
        if passed:
            outcomes.append(holds(modality.post, current, parameters))
    return all(outcomes) if modality.kind == "box" else any(outcomes)


def _run_symbolic(path: list, pre: dict, post: dict, frame: tuple, parameters: dict) -> bool | None:
    """The branch with its nondeterministic values as z3 unknowns: is there a choice that
    passes every test and ends in `post` on the frame variables?"""
    import z3  # a native library: loaded only where a query is made

    ctx = z3.Context()
    state = {name: z3.RealVal(_text(Fraction(value)), ctx) for name, value in pre.items()}
    constraints = []
    unknowns = 0

    def encode(term):
        names: dict = {}
        expression = to_z3(term, parameters, names, ctx=ctx)
        substitutions = [
            (z3.Real(key, ctx), state[node.name])
            for key, node in names.items()
            if isinstance(node, ast.Var) and not node.post and node.name in state
        ]
        # a free constant has its value in `parameters` (the pair of states gives it)
        substitutions += [
            (z3.Real(key, ctx), z3.RealVal(_text(Fraction(parameters[node.name])), ctx))
            for key, node in names.items()
            if isinstance(node, ast.Param) and node.name in parameters
        ]
        return z3.substitute(expression, *substitutions) if substitutions else expression

    try:
        for statement in path:
            if isinstance(statement, dl.AssignAny):
                unknowns += 1
                state[statement.variable] = z3.Real(f"_choice{unknowns}", ctx)
            elif isinstance(statement, dl.Assign):
                state[statement.variable] = encode(statement.value)
            elif isinstance(statement, dl.Test):
                constraints.append(encode(statement.condition))
            else:
                constraints.append(encode(statement.domain))
    except (ValueError, KeyError):
        return None
    for variable in frame:
        if variable not in post:
            continue
        if variable not in state:
            return None
        constraints.append(state[variable] == z3.RealVal(_text(Fraction(post[variable])), ctx))
    solver = z3.Solver(ctx=ctx)
    solver.set("rlimit", 2_000_000)
    solver.add(*constraints)
    outcome = solver.check()
    return True if outcome == z3.sat else False if outcome == z3.unsat else None


def _text(value: Fraction) -> str:
    return f"{value.numerator}/{value.denominator}"
