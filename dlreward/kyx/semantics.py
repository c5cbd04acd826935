"""An executable semantics of discrete hybrid programs, independent of the synthesis.

Entry point: `accepts(program, pre, post, bound, parameters)`: whether the pair of states
(pre, post) is a transition of the controller `program`. Every nondeterministic branch is run
on `pre` in exact arithmetic (rationals; `exact.py`'s values): assignments update the state,
tests must hold, and `x := *` takes the value the post-state has for x. The pair is a
transition if some branch ends in a state that agrees with `post` on the bound variables.

It shares nothing with `synthesis.py` but the AST: no axioms, no substitution, no quantifier
elimination, so the sign test of a model compiled from `.kyx` can compare the synthesised
monitor's verdict with it. A branch that assigns `x := *` and overwrites x later cannot take the
value from the post-state: that branch is run symbolically, the value a z3 real, and z3
decides whether some value makes the branch end in the post-state (a satisfiability question
about one concrete pair of states, not the synthesis's quantifier elimination).
"""

from __future__ import annotations

from fractions import Fraction
from typing import Optional

from ..compiler import ast, exact
from ..compiler.normalise import normalise
from ..compiler.traversal import fold
from . import dl

MAX_BRANCHES = 4096


class TooManyBranches(Exception):
    """The controller has more than MAX_BRANCHES paths: the semantics does not decide."""


def branches(program) -> list:
    """Every path through the choices: lists of assignments and tests, in order. Raises
    TooManyBranches beyond MAX_BRANCHES paths rather than dropping any."""
    kind = type(program)
    if kind is dl.Compose:
        paths = [[]]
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
    if kind in (dl.Assign, dl.AssignAny, dl.Test):
        return [[program]]
    raise ValueError(f"not a discrete program: {kind.__name__}")


def _within_limit(paths: list) -> None:
    if len(paths) > MAX_BRANCHES:
        raise TooManyBranches


def accepts(program, pre: dict, post: dict, bound: tuple, parameters: dict) -> Optional[bool]:
    """True if (pre, post) is a transition of `program`, False if not, None where this cannot
    be decided (more than MAX_BRANCHES paths, a test exact arithmetic leaves open, z3 unsure)."""
    try:
        paths = branches(program)
    except TooManyBranches:
        return None
    undecided = False
    for path in paths:
        outcome = _run(path, pre, post, parameters)
        if outcome is None:
            symbolic = _run_symbolic(path, pre, post, bound, parameters)
            if symbolic is True:
                return True
            undecided = undecided or symbolic is None
            continue
        if outcome is False:
            continue
        # a bound variable the monitor does not mention may take any post-state value
        if all(outcome.get(x) == Fraction(post[x]) for x in bound if x in post):
            return True
    return None if undecided else False


def _run(path: list, pre: dict, post: dict, parameters: dict):
    """The final state of one branch, False if a test fails, None if it cannot be decided."""
    state = {name: Fraction(value) for name, value in pre.items()}
    for index, statement in enumerate(path):
        if isinstance(statement, dl.AssignAny):
            later = any(isinstance(s, (dl.Assign, dl.AssignAny)) and s.variable ==
                        statement.variable for s in path[index + 1:])
            if later or statement.variable not in post:
                return None
            state[statement.variable] = Fraction(post[statement.variable])
        elif isinstance(statement, dl.Assign):
            try:
                value = exact.evaluate(statement.value, state, parameters).exact
            except (exact.Undefined, KeyError):
                return None
            if not isinstance(value, Fraction):
                return None  # an irrational value: outside what a float state can match
            state[statement.variable] = value
        else:
            holds = _holds(statement.condition, state, parameters)
            if holds is None:
                return None
            if not holds:
                return False
    return state


def _holds(condition, state: dict, parameters: dict) -> Optional[bool]:
    """The exact truth of a test at a state (no float error bounds: exact values only)."""

    def visit(node, parts):
        kind = type(node)
        if kind in ast.TERM_TYPES:
            return None
        if kind is ast.Atom:
            try:
                sign = exact.sign(exact.evaluate(node.theta, state, parameters).exact)
            except (exact.Undefined, KeyError):
                return "undefined"
            if sign is None:
                return "undefined"
            return ast.COMPARE[node.op](sign, 0)
        if kind is ast.Truth:
            return node.value
        if "undefined" in parts:
            return "undefined"
        if kind is ast.Not:
            return not parts[0]
        if kind is ast.And:
            return all(parts)
        return any(parts)

    result = fold(normalise(condition), visit, leaves=ast.TERM_TYPES)
    return None if result == "undefined" else result


def _run_symbolic(path: list, pre: dict, post: dict, bound: tuple,
                  parameters: dict) -> Optional[bool]:
    """The branch with its nondeterministic values as z3 unknowns: is there a choice that
    passes every test and ends in `post` on the bound variables?"""
    import z3

    from .z3_terms import to_z3

    ctx = z3.Context()
    state = {name: z3.RealVal(_text(Fraction(value)), ctx) for name, value in pre.items()}
    constraints = []
    unknowns = 0

    def encode(term):
        names: dict = {}
        expression = to_z3(term, parameters, names, ctx=ctx)
        substitutions = [(z3.Real(key, ctx), state[node.name]) for key, node in names.items()
                         if isinstance(node, ast.Var) and not node.post and node.name in state]
        return z3.substitute(expression, *substitutions) if substitutions else expression

    try:
        for statement in path:
            if isinstance(statement, dl.AssignAny):
                unknowns += 1
                state[statement.variable] = z3.Real(f"_choice{unknowns}", ctx)
            elif isinstance(statement, dl.Assign):
                state[statement.variable] = encode(statement.value)
            else:
                constraints.append(encode(statement.condition))
    except (ValueError, KeyError):
        return None
    for variable in bound:
        if variable not in post or variable not in state:
            return None
        constraints.append(state[variable] == z3.RealVal(_text(Fraction(post[variable])), ctx))
    solver = z3.Solver(ctx=ctx)
    solver.set("rlimit", 2_000_000)
    solver.add(*constraints)
    outcome = solver.check()
    return True if outcome == z3.sat else False if outcome == z3.unsat else None


def _text(value: Fraction) -> str:
    return f"{value.numerator}/{value.denominator}"
