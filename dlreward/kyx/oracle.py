"""The states on which a generated sign test compares a synthesised monitor with the
executable semantics of its model (`semantics.accepts`).

Entry point: `oracle_states(synthesis, compiled_monitor, model, solver_values)`, the KeYmaera
X front end's oracle (`dlreward.kyx.FRONT_END`): a compiled model carries it, and the sign test
(`compiler/checks/signtest.py`) calls it at compile time. The candidates are the solver's states,
transitions of the monitored program (a random branch run from a random pre-state, random
choices for `x := *`), each such transition with one post-state value moved, and random
states. A state is kept only where

* the model's assumptions on its constants hold (they hold in every state of a run; the
  monitor is not asked to agree with the model where the model itself does not apply),
* the exact reference decides the monitor's verdict (no rounding can flip it), and
* the semantics decides whether the pair is a transition (or says it cannot, -1).

Each kept state carries a note for the test's failure message: the branch that makes it a
transition, or why no branch does. A model on which the semantics decides no state at all is
an error at compile time (`MxError`), not a red test. The work is bounded (`MAX_CANDIDATES`
states, the branches enumerated once), so a sign test is compiled in seconds.
"""

from __future__ import annotations

import random
from fractions import Fraction

from ..compiler.checks import exact
from ..compiler.errors import MxError
from ..compiler.language import ast
from . import evolution
from .semantics import (
    MAX_BRANCHES,
    TooManyBranches,
    Undecided,
    accepts,
    branches,
    explain,
    holds,
    run_path,
)
from .synthesis import CONTROLLER, SPECIFICATION, constant_assumptions, constant_renames

MAX_CANDIDATES = 400
GRID = [Fraction(v) for v in (0, 0, 1, -1, 2, -2, 3, 5, 10)] + [Fraction(1, 2), Fraction(-1, 2)]


def oracle_states(synthesis, cm, model, solver_values: list) -> tuple:
    """(states, verdicts, notes): the float states, 1 / 0 / -1 (a transition, none, not
    decided) and a note per state. Empty where no semantics applies (a specification whose
    postcondition is not `xpost = x & ...`)."""
    if synthesis.kind == SPECIFICATION and not synthesis.bound and not _is_true(synthesis.post):
        return [], [], []
    monitor = cm.monitor
    arguments = monitor.arguments
    try:
        paths = branches(synthesis.controller)
    except (TooManyBranches, ValueError):
        paths = None
    parameters = dict(model.parameters)
    # the program reads a renamed constant (`a()`, printed `a_c()` beside a variable a) by
    # its own name
    original = {
        new: old for old, new in constant_renames(synthesis.monitor, synthesis.resolved).items()
    }
    assumptions = constant_assumptions(synthesis.assumptions)
    reference = exact.MonitorReference(cm.normal, cm.robustness, model.parameters, model.tolerance)
    # a model monitor's plant evolves (evolution.py); with a tolerance, a state where it
    # decides the verdict is no question for the exact semantics
    evolving = synthesis.monitor_kind != CONTROLLER
    untolerant = (
        exact.MonitorReference(cm.normal, cm.robustness, model.parameters)
        if model.tolerance
        else None
    )
    rng = random.Random(0)
    candidates = [tuple(v) for v in solver_values]
    candidates += _transitions(monitor, paths, parameters, original, rng, evolving)
    while len(candidates) < MAX_CANDIDATES:
        candidates.append(
            tuple(
                float(rng.choice(GRID)) if rng.random() < 0.7 else round(rng.uniform(-20, 20), 1)
                for _ in arguments
            )
        )
    chosen, verdicts, notes, seen = [], [], [], set()
    for values in candidates[: 2 * MAX_CANDIDATES]:
        if values in seen or len(values) != len(arguments):
            continue
        seen.add(values)
        state = dict(zip(arguments, values, strict=True))
        constants = {original.get(c, c): state[c] for c in monitor.constants}
        if not _inside(assumptions, {**parameters, **constants}):
            continue
        try:
            verdict = reference.evaluate(state)[0]
        except exact.Undefined:
            continue
        if verdict is None:
            continue
        pre = {x: state[x] for x in monitor.pre}
        post = {x: state[x + "post"] for x in monitor.post}
        values_of = {**parameters, **constants}
        note = "the semantics cannot decide this pair"
        if untolerant is not None and _tolerance_decides(untolerant, state, verdict):
            outcome, note = None, "the tolerance decides this pair's verdict"
        elif paths is None:
            outcome = None
        elif evolving:
            outcome, note = evolution.decide(
                synthesis.controller, pre, post, synthesis.bound, values_of, paths
            )
        else:
            outcome = accepts(synthesis.controller, pre, post, synthesis.bound, values_of, paths)
            if outcome is not None:
                note = explain(synthesis.controller, pre, post, synthesis.bound, values_of, paths)
        chosen.append(values)
        verdicts.append(-1 if outcome is None else int(outcome))
        notes.append(note)
        if len(chosen) >= MAX_CANDIDATES:
            break
    if chosen and all(v == -1 for v in verdicts):
        why = (
            f"its program has more than {MAX_BRANCHES} branches"
            if paths is None
            else "no state's transition could be decided exactly"
        )
        raise MxError(
            f"{synthesis.resolved.entry.file}: the sign test of monitor "
            f"'{monitor.name}' would decide no state against the model's "
            f"semantics ({why}, {len(chosen)} states tried)"
        )
    return chosen, verdicts, notes


def _tolerance_decides(untolerant, state: dict, verdict) -> bool:
    """Whether the verdict with the tolerance differs from the one with exact equalities (or
    the latter is not decided): there the model's exact semantics is not the monitor's."""
    try:
        return untolerant.evaluate(state)[0] != verdict
    except exact.Undefined:
        return True


def _is_true(formula) -> bool:
    return isinstance(formula, ast.Truth) and formula.value


def _inside(assumptions: list, values: dict) -> bool:
    """Whether the assumptions hold; one over a constant the monitor does not read (so no
    value here) constrains nothing the test samples."""
    for assumption in assumptions:
        try:
            if not holds(assumption, {}, values):
                return False
        except KeyError:
            continue
        except Undecided:
            return False
    return True


def _transitions(
    monitor, paths, parameters: dict, original: dict, rng, evolving: bool = False
) -> list:
    """Transitions of the program from random pre-states, and each with one post-state value
    moved (most of those are no transition). `original` maps a renamed constant of the
    monitor to the program's name of it; `evolving`: each ODE runs for a random duration
    (a model monitor's program)."""
    if not paths:
        return []
    found: list = []
    for attempt in range(4 * MAX_CANDIDATES):
        if len(found) >= MAX_CANDIDATES // 2:
            break
        pre = {x: rng.choice(GRID) for x in monitor.pre}
        constants = {c: rng.choice(GRID) for c in monitor.constants}
        # every other run ignores the tests: the frame holds, the tests decide
        program_constants = {original.get(c, c): v for c, v in constants.items()}
        path, values, tests = (
            rng.choice(paths),
            {**parameters, **program_constants},
            attempt % 2 == 0,
        )
        state = (
            evolution.run_for(path, {**pre}, values, rng, GRID, tests)
            if evolving
            else run_path(path, {**pre}, values, lambda: rng.choice(GRID), tests, bound=10**6)
        )
        if state is None:
            continue
        post = {x: state.get(x, pre.get(x, rng.choice(GRID))) for x in monitor.post}
        values = {**pre, **constants, **{x + "post": v for x, v in post.items()}}
        found.append(tuple(float(values[a]) for a in monitor.arguments))
        if monitor.post:
            moved = dict(values)
            moved[rng.choice(monitor.post) + "post"] = rng.choice(GRID)
            found.append(tuple(float(moved[a]) for a in monitor.arguments))
    return found
