"""The generated sign test: a pytest module checking the proof obligations on the compiled code.

Entry point: `test_source(compiled, module_path, test_path)`. Against the generated module it
checks Lemma 1 (Q > 0 ⇒ φ, Q < 0 ⇒ ¬φ), Corollary 1 where the monitor has only weak or only
strict comparisons and no negation, each scaling function's Def. 4 obligation, sign
preservation of every scaled safety reward against the unscaled Q (after Def. 5), the reward
identities of Def. 3 and Example 5, and that the module raises its ValueError outside the
monitor's domain.

States: random ones (filtered to the domain with `m_defined_batch`), and states found by z3
(`solver.py`) where the monitor holds, each disjunct holds, each atom is tight or just violated,
and where a denominator is 0. The solver's states are baked into the test as data together with
what the exact reference (`exact.py`) says of them at their float values: the verdict where it
is decided, and the interval Q must lie in. So the test needs numpy and pytest only, and a
module that computes anything else than the monitor fails it.

Every name in the test comes from data (the monitors are a parameter of each test), so no name
of the model reaches the test's code.

The checks themselves are the same for every model, so they are written once per folder, in
`_signtest_support.py` beside the sign tests (`support_source`), and each sign test holds only
its model's data and imports them. `sign_test_files` gives both files; the support file's
`REVISION` (a digest of its text) is recorded in every sign test written with it, and a sign
test refuses to run beside another revision, saying so.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import re
from collections.abc import Mapping, Sequence
from os import PathLike
from pathlib import Path
from typing import Any

from ..backends.names import monitor_functions, python_name, reward_functions
from ..driver import Compiled, CompiledMonitor
from ..language import ast
from ..language.terms import float_value
from ..language.traversal import state_arguments, walk
from ..rendering import docstring, template_environment
from ..reward_kinds import REGISTERED, RewardKind, reward_kind, tabled
from ..version import COMPILER_VERSION
from . import exact
from .solver import SolverState, classify, solver_states

progress = logging.getLogger(__name__)  # INFO: what the sign test's data are waiting for


# The fields of a sign test's data that z3's states (and the exact reference judging them)
# decide: another z3 may find other states, all of them as good (`dlreward.tools.check_generated`).
SOLVER_FIELDS = (
    "states",
    "expected",
    "claims",
    "low",
    "high",
    "may_fail",
    "purposes",
    "boundary",
    "outside",
    "notes",
    "oracle_states",
    "oracle",
    "oracle_notes",
)


# The file of the checks every sign test in a folder shares, beside them: a name pytest does not
# collect (not `test_*.py`); `compile` refuses a module or sign test of this name.
SUPPORT_NAME = "_signtest_support.py"


def support_source() -> str:
    """The text of `SUPPORT_NAME`: the same for every model, so one file serves a folder. Its
    `REVISION` is the sha256 of the text rendered with an empty one, so that any change of the
    checks (or of the compiler version in its header) is a new revision. The identity each
    reward kind owes is its `SignTest` (`reward_kinds`), so registering a kind is a revision
    too."""
    return _support_source(tuple(REGISTERED.values()))


@functools.lru_cache(maxsize=2)
def _support_source(kinds: tuple[RewardKind, ...]) -> str:
    template = template_environment().get_template("signtest_support.py.j2")
    context = dict(
        version=COMPILER_VERSION,
        identity_doc=";\n    ".join(kind.signtest.doc for kind in kinds),
        identity_checks=identity_checks(kinds),
    )
    unnamed = template.render(revision="", **context)
    revision = hashlib.sha256(unnamed.encode("utf-8")).hexdigest()[:16]
    return template.render(revision=revision, **context)


def identity_checks(kinds: tuple[RewardKind, ...]) -> str:
    """`test_reward_identity`'s branch on the reward's kind: each kind's `SignTest.check`
    under `if`/`elif spec["kind"] == ...`, the last one's under `else`."""
    lines = []
    for index, kind in enumerate(kinds):
        test = f'spec["kind"] == "{kind.keyword}"'
        head = (
            f"if {test}:"
            if index == 0
            else ("else:" if index == len(kinds) - 1 else f"elif {test}:")
        )
        lines.append("    " + head)
        lines += [(" " * 8 + line).rstrip() for line in kind.signtest.check.splitlines()]
    return "\n".join(lines)


# A support file's `REVISION = '...'`, a sign test's `_SUPPORT_REVISION = '...'  # ...`.
_REVISION_LINE = re.compile(r"^(?:_SUPPORT_)?REVISION = '(?P<revision>[0-9a-f]*)'", re.M)


def recorded_revision(text: str) -> str | None:
    """The revision a support file is, or a sign test was written for; None in any other
    text (a file dlreward did not write, or a sign test from before the support file)."""
    match = _REVISION_LINE.search(text)
    return match["revision"] if match else None


def sign_test_files(
    compiled: Compiled,
    module_path: str | PathLike[str],
    test_path: str | PathLike[str],
    summary: list[str] | None = None,
) -> dict[Path, str]:
    """{path: text} of a sign test: the test itself and, beside it, the support file it
    imports (`SUPPORT_NAME`)."""
    return {
        Path(test_path): test_source(compiled, module_path, test_path, summary),
        Path(test_path).parent / SUPPORT_NAME: support_source(),
    }


def _corollary(normal: ast.Formula) -> str:
    """ "weak", "strict" or "" (Corollary 1 needs ∧/∨ only and one kind of comparison)."""
    kinds: set[str] = set()
    plain = True
    for node in walk(normal, leaves=ast.TERM_TYPES):
        if isinstance(node, ast.Atom):
            kinds.add("weak" if node.op in (">=", "=") else "strict")
        elif isinstance(node, (ast.Not,)):
            plain = False
    return kinds.pop() if plain and len(kinds) == 1 else ""


def _boundaries(function: ast.ScalingFunction, parameters: Mapping[str, float]) -> list[float]:
    """Constants the case conditions compare r against (where the cases switch)."""
    found: set[float] = set()
    for piece in function.pieces:
        if piece.condition is None:
            continue
        for node in walk(piece.condition, leaves=ast.TERM_TYPES):
            if isinstance(node, ast.Compare):
                for side in (node.left, node.right):
                    if not state_arguments(side):
                        try:
                            found.add(float(float_value(side, parameters, {})))
                        except (KeyError, OverflowError, ValueError, ZeroDivisionError):
                            pass
    return sorted(b for b in found if b == b and abs(b) < 1e300)


def monitor_data(compiled: Compiled, name: str) -> dict[str, Any]:
    """What the sign test knows of one monitor: functions, solver states, exact verdicts, and
    for a monitor synthesised from a model, what the model's semantics says of them."""
    cm, model = compiled.monitors[name], compiled.model
    report = solver_states(cm, model.parameters, model.tolerance)
    if report.unsupported:  # no z3 states: the exact reference judges sampled ones instead
        report.states = reference_states(cm, model.parameters, model.tolerance)
    progress.info("sign test of %s: judging %d solver states exactly", name, len(report.states))
    judged = classify(report, cm, model.parameters, model.tolerance)
    states = judged["kept"] + judged["boundary"]
    expected = [
        (-1 if s["verdict"] is None else int(s["verdict"])) if s in judged["kept"] else -1
        for s in states
    ]
    functions = {role: python_name(f) for role, f in monitor_functions(name).items()}
    oracle_states, oracle, oracle_notes = controller_oracle(compiled, name, states)
    notes = list(report.unknown)
    if report.unsupported:
        notes.insert(
            0,
            f"z3 cannot encode this monitor ({report.unsupported}); "
            f"{len(report.states)} sampled states judged by the exact reference "
            "stand in for its states",
        )
    return dict(
        name=name,
        functions=functions,
        arguments=len(cm.monitor.arguments),
        argument_names=cm.monitor.arguments,
        corollary=_corollary(cm.normal),
        states=[s["values"] for s in states],
        expected=expected,
        claims=[int(s["claim"]) for s in states],
        low=[s["low"] for s in states],
        high=[s["high"] for s in states],
        may_fail=[bool(s["may_fail"]) for s in states],
        purposes=[s["purpose"] for s in states],
        boundary=len(judged["boundary"]),
        outside=[s["values"] for s in judged["outside"]],
        satisfiable=report.satisfiable,
        valid=report.valid,
        notes=notes,
        oracle_states=oracle_states,
        oracle=oracle,
        oracle_notes=oracle_notes,
    )


def reference_states(
    cm: CompiledMonitor,
    parameters: Mapping[str, float],
    tolerance: float | None,
    count: int = 48,
) -> list[SolverState]:
    """States for a monitor z3 cannot encode (`sin`, `cos`): drawn as the sign test draws its
    random ones (wide floats, small integers, tenths; a fixed seed, so the data are the same
    on every compile), and kept where the exact reference decides the verdict, up to
    `count / 2` where the monitor holds and as many where it does not. Their claim is the
    exact verdict, so the module is checked against an independent computation, not only
    against itself (a module that spells `sin` as `cos` fails on them)."""
    import numpy as np  # the sign test's own dependency; not needed by the rest of the compiler

    rng = np.random.default_rng(0)
    arguments = cm.monitor.arguments
    found: dict[bool, list[SolverState]] = {True: [], False: []}
    for _ in range(8):  # rounds of 64 candidates, until both sides have their share
        wide = rng.uniform(-50.0, 50.0, (64, len(arguments)))
        small = rng.integers(-3, 4, (64, len(arguments))).astype(float)
        pick = rng.integers(0, 3, (64, len(arguments)))
        rows = np.where(pick == 0, wide, np.where(pick == 1, small, wide / 10.0))
        for row in rows:
            values = tuple(float(v) for v in row)
            try:
                holds = exact.verdict(
                    cm.normal, dict(zip(arguments, values, strict=True)), parameters, tolerance
                )
            except exact.Undefined:
                continue
            if holds is not None and len(found[holds]) < count // 2:
                found[holds].append(
                    SolverState(
                        values,
                        holds,
                        f"a sampled state where the monitor {'holds' if holds else 'fails'}",
                    )
                )
        if all(len(side) == count // 2 for side in found.values()):
            break
    return found[True] + found[False]


def controller_oracle(
    compiled: Compiled, name: str, states: Sequence[dict[str, Any]]
) -> tuple[Any, Any, Any]:
    """For a monitor a front end synthesised from a model: states (the solver's, transitions
    of the model and random ones) with what the executable semantics of the model says, 1 (a
    transition), 0 (none) or -1 (undecided), and a note on each (the front end's oracle, which
    the compiled result carries: for KeYmaera X, `kyx/oracle.py`)."""
    controller = compiled.controllers.get(name)
    if controller is None or compiled.oracle is None:
        return [], [], []
    progress.info("sign test of %s: running the model's semantics", name)
    return compiled.oracle(
        controller, compiled.monitors[name], compiled.model, [s["values"] for s in states]
    )


def _summary(data: dict[str, Any], formula: ast.Formula) -> str:
    """What the sign test of one monitor has to go on: its solver states, then each note on a
    line of its own; a monitor that is `true` or `false` says that it tests nothing."""
    if isinstance(formula, ast.Truth):
        return (
            f"sign test of {data['name']}: the monitor is the constant "
            f"{str(formula.value).lower()} and reads no state: only Lemma 1 (and "
            "Corollary 1 where it applies) is checked, at its one value; every check over "
            "states has nothing to test, and says so when skipped"
        )
    kept = len(data["states"]) - data["boundary"]
    text = (
        f"sign test of {data['name']}: {kept} solver states kept, {data['boundary']} "
        "boundary (rounding flips or leaves open the solver's verdict), "
        f"{len(data['outside'])} outside the domain"
    )
    return "\n".join([text] + [f"  - {note}" for note in data["notes"]])


def test_source(
    compiled: Compiled,
    module_path: str | PathLike[str],
    test_path: str | PathLike[str],
    summary: list[str] | None = None,
) -> str:
    """The sign test's source; it imports the module at `module_path` relative to itself, and
    the checks from `SUPPORT_NAME` beside itself (`sign_test_files` gives both).

    `summary`, if given, receives one line per monitor on the solver's states."""
    model = compiled.model
    relative = os.path.relpath(Path(module_path).resolve(), Path(test_path).resolve().parent)
    monitors = [monitor_data(compiled, name) for name in compiled.monitors]
    if summary is not None:
        summary += [_summary(m, compiled.monitors[m["name"]].monitor.formula) for m in monitors]
    scalings = [
        dict(name=name, function=python_name(name), boundaries=_boundaries(f, model.parameters))
        for name, f in model.scalings.items()
    ]
    safeties = [
        dict(name=name, monitor=s.monitor, function=python_name(name))
        for name, s in compiled.safeties.items()
    ]
    rewards: list[dict[str, Any]] = []
    for name, r in compiled.rewards.items():
        functions = {role: python_name(f) for role, f in reward_functions(name, r.kind).items()}
        rewards.append(
            dict(
                name=name,
                kind=r.kind,
                monitor=r.monitor,
                **tabled(r.kind, r.settings),
                functions=functions,
            )
        )
        safeties.append(  # R_S keeps the sign of Q, as every safety reward
            dict(
                name=f"R_S of {name}",
                monitor=r.monitor,
                function=functions[reward_kind(r.kind).safety_role],
            )
        )
    doc = (
        f"Sign test of {compiled.source_name}: the paper's proof obligations, checked on the "
        "generated code.\n\nLemma 1 (Q > 0 => monitor holds, Q < 0 => it does not), "
        "Corollary 1 where the comparisons allow it, Def. 4 for every scaling function, sign "
        "preservation of every scaled safety reward (Def. 5), the reward identities of "
        "Def. 3 and Example 5, and the ValueError outside the monitor's domain; on random "
        "states and on states z3 found, judged by dlreward's exact reference. The checks are "
        f"in {SUPPORT_NAME} beside this file; this file holds the model's data. Needs numpy "
        "and pytest only."
    )
    return (
        template_environment()
        .get_template("signtest.py.j2")
        .render(
            version=COMPILER_VERSION,
            source_name=compiled.source_name,
            doc=doc,
            sha256=compiled.source_sha256,
            module_path=Path(relative).as_posix(),
            monitors=monitors,
            scalings=scalings,
            safeties=safeties,
            rewards=rewards,
            docstring=docstring,
            support_module=Path(SUPPORT_NAME).stem,
            support_revision=recorded_revision(support_source()),
        )
    )
