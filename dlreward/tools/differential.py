"""Differential check of dlreward's controller monitors against the ones KeYmaera X prints.

`python -m dlreward.tools.differential CHECKOUT [--projects PROJECTS]` (what
`scripts/keymaerax-monitors.sh` runs): for each model whose controller monitor KeYmaera X's own
test suite prints (`ModelplexTacticTests.scala`), read that monitor out of the checkout at run
time (the test's name locates it; nothing of KeYmaera X is stored here), synthesise ours from
the same model, and compare the two verdicts on at least `--states` states per model:

* transitions of the model's loop body (a random branch, random choices for `x := *`, the
  plant for duration 0), and each of them with one post-state value changed;
* random pre- and post-states over a grid of small values (0, ±1, ±2, halves...), where atoms
  are often tight;
* states z3 finds where each disjunct of either monitor holds and where each of its atoms is
  tight (θ = 0): the boundary states.

Both verdicts are exact (rational arithmetic, `semantics.holds`); a state where a term of
either formula has no value (a zero denominator) is counted apart. States that violate the
model's assumptions on its constants (`A >= 0 & ep > 0`, which KeYmaera X's Opt. 1 may assume)
are counted apart as well. KeYmaera X's witnesses `xpost_0` (its ignored tests print some) are
read as `xpost` when every disjunct that mentions one pins it (`xpost = xpost_0`).

`--kind model` compares model monitors instead (`MODEL_CASES`: the water tank and the three
PLDI'16 stop signs, whose model monitors the same test file prints, after ModelPlex's Opt. 1):
ours by `--kind model`, KeYmaera X's joined from the parts the test prints (`acc | coast |
brake`); the transitions then let the plant evolve for a random duration (`evolution.run_for`),
and KeYmaera X's `x^(-1)` is read as `1/x` for z3.
"""

from __future__ import annotations

import argparse
import random
import re
import sys
import time
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

from ..compiler.checks import exact
from ..compiler.errors import MxError
from ..compiler.language import ast
from ..compiler.language.functions import FUNCTIONS
from ..compiler.language.traversal import transform, walk
from ..kyx import dl
from ..kyx.elaborate import resolve_entry
from ..kyx.evolution import run_for
from ..kyx.reader import parse_file
from ..kyx.semantics import Undecided, branches, holds, run_path
from ..kyx.synthesis import (
    CONTROLLER,
    MODEL,
    constant_assumptions,
    flat_parts,
    post_state_name,
    simplify,
    synthesise,
)
from ..kyx.z3_terms import equivalent, to_z3

TESTS = "keymaerax-webui/src/test/scala/org/keymaerax/btactics/ModelplexTacticTests.scala"
RESOURCES = "keymaerax-webui/src/test/resources"
MAIN_RESOURCES = "keymaerax-webui/src/main/resources"
# z3's nlsat does not always stop at its rlimit (the waypoint monitor's abs and degree-4 terms
# kept one query running for over 10 minutes): a wall-clock bound as well. The states z3 finds
# are extra to the sampled ones, so a query that times out only leaves its states out.
SOLVER_MILLISECONDS = 20_000


def _bounded(solver, rlimit: int):
    """`solver` with z3's work limit `rlimit` and the wall-clock bound above."""
    solver.set("rlimit", rlimit)
    solver.set("timeout", SOLVER_MILLISECONDS)
    return solver


@dataclass(frozen=True)
class Case:
    """A model and where its expected controller monitor is printed: the test's subject
    (`"X" should ...`), the test's name, and the code right before the formula's literal."""

    label: str
    model: str  # path in the checkout, or `projects:` + path in the KeYmaeraX-projects one
    subject: str
    test: str
    anchor: str
    entry: str | None = None
    kind: str = CONTROLLER  # or MODEL: a model monitor
    more: tuple = ()  # anchors of further parts of the formula, joined with | (acc | brake)


_MP = f"{RESOURCES}/examples/casestudies/modelplex"
_OPT1 = r"opt1Result\.subgoals\.loneElement shouldBe"
_EXPECTED = r"val expected ="
_RESULT = r"result\.subgoals\.loneElement shouldBe"

CASES = [
    Case(
        "simple (x := 1; {x' = 2})",
        f"{_MP}/simple.key",
        "Simple modelplex",
        "chase: find correct controller monitor by updateCalculus implicationally",
        _RESULT,
    ),
    Case(
        "water tank",
        f"{_MP}/watertank/watertank.key",
        "Simple modelplex",
        "find correct controller monitor by updateCalculus implicationally",
        _OPT1,
    ),
    Case(
        "water tank (command line)",
        f"{_MP}/watertank/watertank.key",
        "Watertank modelplex in place",
        "work using the command line interface",
        r"val expectedFileContent =",
    ),
    Case(
        "water tank <ctrl> specification",
        f"{_MP}/watertank/watertank-ctrl.key",
        "Watertank modelplex in place",
        "find correct controller monitor condition with Optimization 1",
        _EXPECTED,
    ),
    Case(
        "local lane control",
        f"{_MP}/fm11/llc.key",
        "Local lane control modelplex in place",
        "find correct controller monitor by updateCalculus implicationally",
        _OPT1,
    ),
    Case(
        "local lane control <ctrl> specification",
        f"{_MP}/fm11/llc-ctrl.key",
        "Local lane control modelplex in place",
        "find correct controller monitor condition",
        _EXPECTED,
    ),
    Case(
        "fixed-wing aircraft",
        f"{_MP}/fixedwing_simple_nobound.key",
        "Fixedwing",
        "find correct controller monitor",
        _OPT1,
    ),
    Case(
        "ETCS safety lemma",
        f"{_MP}/icfem08/safetylemma.key",
        "ETCS safety lemma modelplex in place",
        "find correct controller monitor by updateCalculus implicationally",
        _OPT1,
    ),
    Case(
        "hybrid quadcopter",
        f"{RESOURCES}/examples/casestudies/quadcopter/hybridquadrotor.key",
        "Hybrid quadcopter",
        "extract the correct controller monitor by updateCalculus implicationally",
        _OPT1,
    ),
    Case(
        "VSL",
        f"{_MP}/iccps12/vsl.key",
        "VSL modelplex in place",
        "find correct controller monitor by updateCalculus implicationally",
        _EXPECTED,
    ),
    Case(
        "VSL <ctrl> specification",
        f"{_MP}/iccps12/vsl-ctrl.key",
        "VSL modelplex in place",
        "find correct controller monitor condition",
        _EXPECTED,
    ),
    Case(
        "stop sign",
        f"{MAIN_RESOURCES}/examples/casestudies/modelplex/pldi16/stopsign.kyx",
        "PLDI",
        "find correct controller monitor for stopsign",
        _RESULT,
    ),
    Case(
        "stop sign, direct v control",
        f"{MAIN_RESOURCES}/examples/casestudies/modelplex/pldi16/stopsignv.kyx",
        "PLDI",
        "find correct controller monitor for stopsign with direct v control",
        _RESULT,
    ),
    Case(
        "stop sign, v change and disturbance",
        f"{MAIN_RESOURCES}/examples/casestudies/modelplex/pldi16/stopsignvdistchange.kyx",
        "PLDI",
        "find correct controller monitor for stopsign with direct v change and disturbance",
        _RESULT,
    ),
    Case(
        "robix passive safety (IJRR17 Thm. 2)",
        "projects:ijrr/robix.kyx",
        "RSS passive safety modelplex in place",
        "find the correct controller monitor condition from the input model",
        _EXPECTED,
        "IJRR17/Theorem 2: Passive safety",
    ),
    Case(
        "robix passive orientation safety (IJRR17 Thm. 4)",
        "projects:ijrr/robix.kyx",
        "RSS passive orientation safety modelplex in place",
        "extract the correct controller monitor by updateCalculus implicationally",
        _OPT1,
        "IJRR17/Theorem 4: Passive orientation safety",
    ),
    Case(
        "waypoint navigation (RAL19)",
        "projects:ral/relative-full.kyx",
        "Waypoint navigation",
        "generate a controller monitor",
        r"ctrlMonitorFml shouldBe",
        "RAL19/Robot preserves loop invariant",
    ),
]


_PLDI = f"{MAIN_RESOURCES}/examples/casestudies/modelplex/pldi16"

# the model monitors the same tests print (after Opt. 1), each test's formula or its parts
MODEL_CASES = [
    Case(
        "water tank model monitor",
        f"{_MP}/watertank/watertank.key",
        "Simple modelplex",
        "find correct model monitor condition",
        _EXPECTED,
        kind=MODEL,
    ),
    Case(
        "stop sign model monitor",
        f"{_PLDI}/stopsign.kyx",
        "PLDI",
        "find correct model monitor for stopsign",
        r"acc shouldBe",
        kind=MODEL,
        more=(r"coast shouldBe", r"brake shouldBe"),
    ),
    Case(
        "stop sign, direct v control, model monitor",
        f"{_PLDI}/stopsignv.kyx",
        "PLDI",
        "find correct model monitor for stopsign with direct v control",
        r"acc shouldBe",
        kind=MODEL,
        more=(r"stop shouldBe",),
    ),
    Case(
        "stop sign, v change and disturbance, model monitor",
        f"{_PLDI}/stopsignvdistchange.kyx",
        "PLDI",
        "find correct model monitor for stopsign with direct v change and disturbance",
        r"acc shouldBe",
        kind=MODEL,
        more=(r"stop shouldBe",),
    ),
]


# ------------------------------------------------------------ KeYmaera X's printed monitor


_TEST_START = re.compile(
    r'^\s*(?:"((?:[^"\\]|\\.)*)"\s+should|it\s+should)\s+'
    r'"((?:[^"\\]|\\.)*)"',
    re.M,
)


def expected_text(tests: str, case: Case) -> str:
    """The formula the test `case` locates, as KeYmaera X prints it (`==> ` dropped); with
    `case.more`, its parts joined with `|`."""
    if case.more:
        parts = [
            expected_text(
                tests, Case(case.label, case.model, case.subject, case.test, anchor, case.entry)
            )
            for anchor in (case.anchor, *case.more)
        ]
        return " | ".join(f"({part})" for part in parts)
    starts = list(_TEST_START.finditer(tests))
    subject = None
    for k, start in enumerate(starts):
        if start.group(1) is not None:
            subject = start.group(1)
        if subject == case.subject and start.group(2) == case.test:
            end = starts[k + 1].start() if k + 1 < len(starts) else len(tests)
            block = tests[start.end() : end]
            found = re.search(case.anchor + r'\s*((?:"(?:[^"\\]|\\.)*"\s*)+)', block)
            if found is None:
                raise LookupError(
                    f"no formula after /{case.anchor}/ in the test {case.subject!r} / {case.test!r}"
                )
            pieces = re.findall(r'"((?:[^"\\]|\\.)*)"', found.group(1))
            text = "".join(pieces).encode().decode("unicode_escape")
            return text[3:].strip() if text.startswith("==>") else text.strip()
    raise LookupError(f"no test {case.subject!r} should {case.test!r} in {TESTS}")


def reference_formula(text: str, resolved, filename: str = "<expected>"):
    """KeYmaera X's printed monitor over the model's names: `x` a variable, `xpost`,
    `xpost()` its post-state, `A`, `A()` a constant, `xpost_0` a witness (read as xpost where
    it is pinned)."""
    variables = list(resolved.variables)
    constants = [
        n
        for n, d in resolved.definitions.items()
        if d.kind in ("constant", "function") and not d.parameters
    ]
    lines = ["Functions."] + [f"  R {c}()." for c in constants] + ["End.", "", "ProgramVariables."]
    names = set(re.findall(r"[A-Za-z][A-Za-z0-9_]*", text))
    declared = set(variables) | set(constants)
    keywords = {"true", "false", *FUNCTIONS}
    extra = sorted(n for n in names - declared - keywords if not n[0].isdigit())
    lines += [f"  R {v}." for v in variables + extra] + ["End.", "", "Problem.", text, "End."]
    archive = parse_file("\n".join(lines) + "\n", filename)
    entry = archive.entries[0]
    entry = dl.Entry(
        entry.name,
        entry.kind,
        entry.definitions,
        entry.variables,
        entry.problem,
        entry.span,
        filename,
        entry.source,
        entry.constants,
    )
    formula = resolve_entry(entry).problem
    model_variables = set(variables)

    def rewrite(node, children):
        if isinstance(node, (ast.Var, ast.Param)) and not getattr(node, "post", False):
            witness = re.fullmatch(r"(.*)post_(\d+)", node.name)
            if witness and witness.group(1) in model_variables:
                return ast.Var(witness.group(1), True, int(witness.group(2)), node.span)
            stem = post_state_name(node.name, model_variables)
            if stem is not None:
                return ast.Var(stem, True, None, node.span)
            if isinstance(node, ast.Var) and node.name in constants:
                return ast.Param(node.name, node.name not in resolved.parameters, node.span)
        if isinstance(node, ast.Param) and node.name in resolved.parameters:
            return ast.Param(node.name, False, node.span)
        return None

    formula = transform(formula, rewrite)
    return _inverse_powers(_without_witnesses(formula))


def _inverse_powers(formula):
    """`x^(-n)` as `1/x^n` (KeYmaera X's model monitors print `tpost^(-1)`), which z3 takes."""

    def rewrite(node, children):
        if isinstance(node, ast.BinOp) and node.op == "^" and isinstance(node.right, ast.Neg):
            return ast.BinOp("/", ast.Num(1.0, "1"), ast.BinOp("^", node.left, node.right.operand))
        return None

    return transform(formula, rewrite)


def _without_witnesses(formula):
    """`xpost_0` read as `xpost`, where every disjunct that mentions it also says
    `xpost = xpost_0` (then ∃xpost_0 is the substitution); LookupError otherwise."""
    witnesses = {
        (n.name, n.witness)
        for n in walk(formula)
        if isinstance(n, ast.Var) and n.witness is not None
    }
    if not witnesses:
        return formula
    for disjunct in _disjuncts(formula):
        mentioned = {
            (n.name, n.witness)
            for n in walk(disjunct)
            if isinstance(n, ast.Var) and n.witness is not None
        }
        conjuncts = set(flat_parts(ast.And, disjunct))
        for name, index in mentioned:
            pin = ast.Compare("=", ast.Var(name, True), ast.Var(name, True, index))
            pin_mirrored = ast.Compare("=", ast.Var(name, True, index), ast.Var(name, True))
            if pin not in conjuncts and pin_mirrored not in conjuncts:
                raise LookupError(f"the witness {name}post_{index} is not pinned")
    return simplify(
        transform(
            formula,
            lambda node, children: (
                ast.Var(node.name, True)
                if isinstance(node, ast.Var) and node.witness is not None
                else None
            ),
        )
    )


def _disjuncts(formula) -> list:
    """The disjuncts of the formula's disjunctive normal form over ∧/∨ (as far as ∨ goes)."""
    if isinstance(formula, ast.Or):
        return [d for p in formula.parts for d in _disjuncts(p)]
    if isinstance(formula, ast.And):
        result: list[list] = [[]]
        for part in formula.parts:
            result = [r + [d] for r in result for d in _disjuncts(part)]
            if len(result) > 4096:
                return [formula]
        return [ast.And(tuple(r)) if len(r) > 1 else r[0] for r in result]
    return [formula]


# ------------------------------------------------------------------------------- states

GRID = [Fraction(v) for v in (0, 0, 1, -1, 2, -2, 3, 5, 10)] + [
    Fraction(1, 2),
    Fraction(-1, 2),
    Fraction(3, 2),
]
# for the constants: also the legs of the rational points (3/5, 4/5), (5/13, 12/13) of the unit
# circle, which an assumption like dZ^2 + dXY^2 = 1 needs
CONSTANT_GRID = GRID + [Fraction(3, 5), Fraction(4, 5), Fraction(5, 13), Fraction(12, 13)]


@dataclass
class Outcome:
    label: str
    states: int = 0  # decided by both, inside the constant assumptions
    boundary: int = 0  # of those, with some atom exactly tight
    mismatches: int = 0
    outside: int = 0  # violating the constant assumptions (compared, reported apart)
    outside_mismatches: int = 0
    undefined: int = 0  # a term of either formula has no value
    accepted: int = 0  # of the compared states, how many both monitors accept
    examples: list = field(default_factory=list)
    solver_states: int = 0  # states z3 found (each with 20 neighbours)
    equivalent: str = ""  # what z3 says of `ours <-> expected` over the reals
    seconds: float = 0.0
    error: str = ""


def _names(formulas) -> tuple:
    pre: list[str] = []
    post: list[str] = []
    constants: list[str] = []
    for formula in formulas:
        for node in walk(formula):
            if isinstance(node, ast.Var):
                target = post if node.post else pre
                if node.name not in target:
                    target.append(node.name)
            elif isinstance(node, ast.Param) and node.free and node.name not in constants:
                constants.append(node.name)
    return pre, post, constants


def _atoms(formula) -> list:
    return [n for n in walk(formula) if isinstance(n, ast.Compare)]


def _tight(atoms, state, parameters) -> bool:
    for atom in atoms:
        try:
            value = exact.evaluate(ast.BinOp("-", atom.left, atom.right), state, parameters).exact
        except (exact.Undefined, KeyError):
            continue
        if value == 0:
            return True
    return False


def _z3_states(
    formulas, parameters: dict, assumptions: list, limit: int = 300, queries_left: int = 600
) -> list:
    """Rational states where each formula holds (up to ten each), then where each disjunct (of
    the disjunctive normal form, as far as it stays small) of each formula holds, and where
    each of its atoms is tight with the rest of its disjunct holding."""
    found = [
        state
        for formula in formulas
        for state in _satisfying_states(formula, parameters, assumptions)
    ]
    for formula in formulas:
        for disjunct in _disjuncts(formula)[:64]:
            for query in _tight_queries(disjunct)[:8]:
                if len(found) >= limit or queries_left <= 0:
                    return found
                queries_left -= 1
                state = _state_where(query + assumptions, parameters)
                if state is not None:
                    found.append(state)
    return found


def _satisfying_states(formula, parameters: dict, assumptions: list, count: int = 10) -> list:
    """Up to `count` distinct states where `formula` and the assumptions hold (nlsat, complete
    over the reals), those with a rational value for every name."""
    import z3  # a native library: loaded only where a query is made

    names: dict = {}
    ctx = z3.Context()
    try:
        solver = _bounded(z3.SolverFor("QF_NRA", ctx=ctx), 10_000_000)
        solver.add(*[to_z3(c, parameters, names, ctx=ctx) for c in [formula] + assumptions])
    except ValueError:
        return []
    found = []
    for _ in range(count):
        if solver.check() != z3.sat:
            break
        model = solver.model()
        state = _rational_state(model, names, ctx)
        if state is not None:
            found.append(state)
        block = [
            z3.Real(key, ctx) != model.eval(z3.Real(key, ctx), model_completion=True)
            for key in names
        ]  # the next model differs in some name
        solver.add(z3.Or(*block, ctx) if block else z3.BoolVal(False, ctx))
    return found


def _tight_queries(disjunct) -> list:
    """The conjuncts of `disjunct`, then the same with each inequality made an equality."""
    conjuncts = flat_parts(ast.And, disjunct)
    queries = [conjuncts]
    for k, atom in enumerate(conjuncts):
        if isinstance(atom, ast.Compare) and atom.op != "=":
            tight = ast.Compare("=", atom.left, atom.right)
            queries.append(conjuncts[:k] + [tight] + conjuncts[k + 1 :])
    return queries


def _state_where(conditions: list, parameters: dict):
    """A rational state where every condition holds, by a bounded z3 query; else None."""
    import z3

    names: dict = {}
    ctx = z3.Context()
    try:
        solver = _bounded(z3.Solver(ctx=ctx), 1_000_000)
        solver.add(*[to_z3(c, parameters, names, ctx=ctx) for c in conditions])
    except ValueError:
        return None
    if solver.check() != z3.sat:
        return None
    return _rational_state(solver.model(), names, ctx)


def _rational_state(model, names: dict, ctx):
    """The state of a z3 model over `names` (z3 name -> Var or constant node), or None where
    a value is not rational (an algebraic number)."""
    import z3

    state = {}
    for key, node in names.items():
        value = model.eval(z3.Real(key, ctx), model_completion=True)
        if not z3.is_rational_value(value):
            return None
        state[node.argument if isinstance(node, ast.Var) else node.name] = Fraction(
            value.as_fraction()
        )
    return state


def _constant_pool(
    constants: list, assumptions: list, parameters: dict, rng, size: int = 200
) -> list:
    """Values of the free constants, drawn from the grid, most of them inside the constant
    assumptions (where KeYmaera X's Opt. 1 may have simplified), a tenth anywhere."""
    inside: list = []
    outside: list = []
    derived = []  # (constant, term): an assumption `c = θ`, θ over the other constants
    for assumption in assumptions:
        if isinstance(assumption, ast.Compare) and assumption.op == "=":
            for side, other in (
                (assumption.left, assumption.right),
                (assumption.right, assumption.left),
            ):
                if (
                    isinstance(side, ast.Param)
                    and side.free
                    and not any(
                        isinstance(n, ast.Param) and n.name == side.name for n in walk(other)
                    )
                ):
                    derived.append((side.name, other))
                    break
    for _ in range(100 * size):
        values = {c: rng.choice(CONSTANT_GRID) for c in constants}
        for name, term in derived:
            try:
                value = exact.evaluate(term, values, {**parameters, **values}).exact
            except (exact.Undefined, KeyError):
                continue
            if isinstance(value, Fraction):
                values[name] = value
        try:
            ok = all(holds(a, values, {**parameters, **values}) for a in assumptions)
        except (Undecided, KeyError):
            ok = False
        (inside if ok else outside).append(values)
        if len(inside) >= size and len(outside) >= size // 10:
            break
    inside, outside = inside[:size], outside[: max(1, size // 10)]
    # nine in ten states inside the constant assumptions, where there are such values
    return (
        inside * max(1, 9 * len(outside) // max(1, len(inside))) + outside
        if inside
        else (outside or [{}])
    )


def _equivalence(ours, expected, parameters: dict, assumptions: list) -> str:
    """What z3 says of ours <-> expected: over all reals, else where the constant assumptions
    hold (KeYmaera X's Opt. 1 and dlreward's pruning of QE results may use them)."""
    import z3  # a native library: loaded only where a query is made

    try:
        verdict = equivalent(ours, expected, parameters, rlimit=50_000_000)
    except ValueError:
        return "not encodable"
    if verdict:
        return "equivalent"
    if not assumptions:
        return "NOT equivalent" if verdict is False else "unknown"
    names: dict = {}
    ctx = z3.Context()
    solver = _bounded(z3.Solver(ctx=ctx), 50_000_000)
    solver.add(*[to_z3(a, parameters, names, ctx=ctx) for a in assumptions])
    solver.add(
        z3.Not(
            to_z3(ours, parameters, names, ctx=ctx) == to_z3(expected, parameters, names, ctx=ctx),
            ctx,
        )
    )
    outcome = solver.check()
    if outcome == z3.unsat:
        return "equivalent under the constant assumptions"
    return "NOT equivalent" if outcome == z3.sat else "unknown"


def compare(
    case: Case,
    checkout: Path,
    projects: Path | None,
    tests: str,
    count: int = 10_000,
    seed: int = 0,
) -> Outcome:
    """Our monitor of `case` beside KeYmaera X's: what z3 says of their equivalence, then
    `count` states inside the constant assumptions judged by both, exactly. The states come
    first from z3 (states where the two differ or some atom is tight) and their neighbours,
    then from the controller's branches run on random pre-states, then from the grid."""
    started = time.perf_counter()
    try:
        resolved, synthesis, expected = _load(case, checkout, projects, tests)
    except (MxError, LookupError, OSError) as reason:
        return Outcome(case.label, examples=[], error=str(reason).split("\n")[0])
    return compare_monitors(
        case.label, synthesis.monitor, expected, synthesis, count, seed, started
    )


def compare_monitors(
    label: str,
    ours,
    expected,
    synthesis,
    count: int = 10_000,
    seed: int = 0,
    started: float | None = None,
) -> Outcome:
    """`compare`'s work on two formulas: `ours` (usually `synthesis.monitor`) and `expected`
    over the names of `synthesis`'s model; its program gives the transitions."""
    started = time.perf_counter() if started is None else started
    outcome = Outcome(label, examples=[])
    resolved = synthesis.resolved
    evolving = synthesis.monitor_kind != CONTROLLER
    parameters = dict(resolved.parameters)
    assumptions = constant_assumptions(synthesis.assumptions)
    outcome.equivalent = _equivalence(ours, expected, parameters, assumptions)
    pre, post, constants = _names([ours, expected] + assumptions)
    pre += [v for v in resolved.variables if v not in pre]
    pool = _constant_pool(constants, assumptions, parameters, random.Random(seed + 1))
    rng = random.Random(seed)
    try:
        paths = branches(synthesis.controller)
    except Exception:  # too many paths, or a program the runner does not take
        paths = []
    found = _z3_states([expected, ours], parameters, assumptions)
    outcome.solver_states = len(found)
    candidates = _with_neighbours(found, rng)
    judge = _Judge(
        outcome, ours, expected, assumptions, parameters, constants, _atoms(ours) + _atoms(expected)
    )
    attempts = 0
    while outcome.states < count and attempts < 40 * count:
        attempts += 1
        if candidates:
            state = _completed(candidates.pop(), pool, pre, post, rng)
        else:
            state = _drawn(pre, post, pool, paths, parameters, constants, rng, evolving)
        judge(state)
    outcome.seconds = time.perf_counter() - started
    return outcome


def _load(case: Case, checkout: Path, projects: Path | None, tests: str) -> tuple:
    """(the resolved entry, our synthesis of it, KeYmaera X's expected monitor) of `case`."""
    if case.model.startswith("projects:"):
        if projects is None:
            raise LookupError("needs the KeYmaeraX-projects checkout (--projects)")
        path = projects / case.model[len("projects:") :]
    else:
        path = checkout / case.model
    text = expected_text(tests, case)
    archive = parse_file(path.read_text(encoding="utf-8"), str(path))
    entries = [e for e in archive.entries if case.entry is None or e.name == case.entry]
    if not entries:
        raise LookupError(f"no entry {case.entry!r} in {path}")
    resolved = resolve_entry(entries[0])
    synthesis = synthesise(resolved, kind=case.kind)
    return resolved, synthesis, reference_formula(text, resolved)


def _with_neighbours(found: list, rng) -> list:
    """Each of z3's states and 20 neighbours of it with one value moved, shuffled."""
    candidates = []
    for state in found:
        candidates.append(dict(state))
        for _ in range(20):
            neighbour = dict(state)
            key = rng.choice(sorted(neighbour))
            neighbour[key] = rng.choice(
                [neighbour[key] + Fraction(1, 2), neighbour[key] - Fraction(1, 2), rng.choice(GRID)]
            )
            candidates.append(neighbour)
    rng.shuffle(candidates)
    return candidates


def _completed(state: dict, pool: list, pre: list, post: list, rng) -> dict:
    """A solver state with the values it lacks: constants from the pool, pre-state values from
    the grid, a post-state value as its pre-state value."""
    for name, value in rng.choice(pool).items():
        state.setdefault(name, value)
    for name in pre:
        state.setdefault(name, rng.choice(GRID))
    for name in post:
        state.setdefault(name + "post", state.get(name, rng.choice(GRID)))
    return state


def _drawn(
    pre: list,
    post: list,
    pool: list,
    paths: list,
    parameters: dict,
    constants: list,
    rng,
    evolving: bool = False,
) -> dict:
    """A random state: a pre-state from the grid and constants from the pool; its post-state
    by a branch of the controller (three times in four, with or without its tests; with
    `evolving`, each ODE for a random duration), else by "nothing moved" or the grid; one in
    three runs then has a post-state value moved."""
    state = {name: rng.choice(GRID) for name in pre}
    state.update(rng.choice(pool))
    mode = rng.random()
    values = {**parameters, **{c: state[c] for c in constants}}
    ran = None
    if paths and mode < 0.75:
        path = rng.choice(paths)
        ran = (
            run_for(path, {**state}, values, rng, GRID, tests=mode < 0.45)
            if evolving
            else run_path(path, {**state}, values, lambda: rng.choice(GRID), tests=mode < 0.45)
        )
    for name in post:
        if ran is not None and name in ran:
            state[name + "post"] = ran[name]
        elif rng.random() < 0.6 and name in state:
            state[name + "post"] = state[name]
        else:
            state[name + "post"] = rng.choice(GRID)
    if ran is not None and mode < 0.3 and post:  # perturb one post-state value
        name = rng.choice(post)
        state[name + "post"] = rng.choice(GRID)
    return state


class _Judge:
    """Both monitors' verdicts on a state, counted into the `Outcome`: undefined, outside the
    constant assumptions (compared apart), or compared (with up to 3 mismatches kept)."""

    def __init__(
        self,
        outcome: Outcome,
        ours,
        expected,
        assumptions: list,
        parameters: dict,
        constants: list,
        atoms: list,
    ):
        self.outcome, self.ours, self.expected = outcome, ours, expected
        self.assumptions, self.parameters = assumptions, parameters
        self.constants, self.atoms = constants, atoms

    def __call__(self, state: dict) -> None:
        outcome = self.outcome
        values = {**self.parameters, **{c: state[c] for c in self.constants if c in state}}
        try:
            inside = all(holds(a, state, values) for a in self.assumptions)
            verdict_ours = holds(self.ours, state, values)
            verdict_expected = holds(self.expected, state, values)
        except (Undecided, KeyError):
            outcome.undefined += 1
            return
        if not inside:
            outcome.outside += 1
            outcome.outside_mismatches += verdict_ours != verdict_expected
            return
        outcome.states += 1
        outcome.accepted += verdict_ours and verdict_expected
        outcome.boundary += _tight(self.atoms, state, values)
        if verdict_ours != verdict_expected:
            outcome.mismatches += 1
            if len(outcome.examples) < 3:
                outcome.examples.append({k: str(v) for k, v in sorted(state.items())})


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="keymaerax-monitors", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("checkout", type=Path, help="a checkout of LS-Lab/KeYmaeraX-release")
    parser.add_argument("--projects", type=Path, help="a checkout of LS-Lab/KeYmaeraX-projects")
    parser.add_argument("--states", type=int, default=10_000, help="states per model")
    parser.add_argument("--only", help="models whose label contains this text")
    parser.add_argument(
        "--kind",
        choices=("controller", "model", "all"),
        default="all",
        help="compare controller monitors (CASES), model monitors (MODEL_CASES), or both (default)",
    )
    args = parser.parse_args(argv)
    tests_path = args.checkout / TESTS
    try:
        tests = tests_path.read_text(encoding="utf-8")
    except OSError as reason:
        print(f"error: cannot read {tests_path}: {reason.strerror}", file=sys.stderr)
        return 2
    rows, failed = [], False
    print(
        "| model | states compared | with a tight atom | both accept | z3 states | mismatches "
        "| outside the constant assumptions (mismatches) | undefined | z3 on ours <-> "
        "KeYmaera X's | seconds |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    chosen = {"controller": CASES, "model": MODEL_CASES, "all": CASES + MODEL_CASES}[args.kind]
    for case in chosen:
        if args.only and args.only not in case.label:
            continue
        outcome = compare(case, args.checkout, args.projects, tests, args.states)
        rows.append(outcome)
        if outcome.error:
            print(f"| {outcome.label} | not compared: {outcome.error} | | | | | | | | |")
            continue
        failed = failed or outcome.mismatches > 0 or outcome.equivalent.startswith("NOT")
        print(
            f"| {outcome.label} | {outcome.states} | {outcome.boundary} | {outcome.accepted} | "
            f"{outcome.solver_states} | {outcome.mismatches} | {outcome.outside} "
            f"({outcome.outside_mismatches}) | "
            f"{outcome.undefined} | {outcome.equivalent} | {outcome.seconds:.1f} |",
            flush=True,
        )
    for outcome in rows:
        for example in outcome.examples or []:
            print(f"mismatch in {outcome.label}: {example}")
    compared = [o for o in rows if not o.error]
    print(
        f"\n{len(compared)} of {len(rows)} models compared, "
        f"{sum(o.states for o in compared)} states, "
        f"{sum(o.mismatches for o in compared)} mismatches inside the constant assumptions, "
        f"{sum(o.outside_mismatches for o in compared)} outside"
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
