"""Programs whose values binary floating point cannot hold (issue 27, items 3 and 4).

A decimal in a program is the rational it spells everywhere (the solver's states, the exact
reference, the model's semantics read `0.3` as 3/10) and a float state is the nearest double;
a root assigned by the program (`x := sqrt(y)`, `x := y^(1/2)`) stays an exact irrational in
the semantics, so a pair of states is decided against it instead of refused. Expected values
are derived by hand; each sign test is generated and run as a user runs it.
"""

from __future__ import annotations

import subprocess
import sys
from fractions import Fraction

import pytest

from dlreward.build import write_all
from dlreward.compiler import compile_text
from dlreward.compiler.backends.numba import module_source
from dlreward.compiler.checks import exact
from dlreward.compiler.checks.signtest import sign_test_files
from dlreward.compiler.language import ast
from dlreward.kyx import parse_archive, resolve_entry, synthesise
from dlreward.kyx.semantics import accepts


def archive(problem: str, name: str = "m") -> str:
    return (
        f'ArchiveEntry "{name}"\n Definitions import kyx.math.sqrt; End.\n'
        f" ProgramVariables Real x, y; End.\n Problem {problem} End.\nEnd.\n"
    )


def run_sign_tests(tmp_path, problems: dict) -> subprocess.CompletedProcess:
    """Each problem compiled with its sign test into `tmp_path`, then pytest on them all."""
    for stem, problem in problems.items():
        compiled = compile_text(archive(problem, stem), f"{stem}.kyx")
        module, test = tmp_path / f"{stem}_reward.py", tmp_path / f"test_{stem}_reward.py"
        write_all({module: module_source(compiled), **sign_test_files(compiled, module, test)})
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-n0",
            "-p",
            "no:cacheprovider",
            "-rs",
            str(tmp_path),
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )


DECIMALS = ("0.3", "0.1", "0.7", "1.1", "2.675")  # none of them is a double


def test_decimals_that_binary_cannot_hold_pass_their_sign_test(tmp_path):
    """`[x := 0.3;] x >= 0` is the monitor x+ = 3/10: z3's state holding it rounds to the
    double nearest 0.3, where exactly it does not hold. That was a false red ("no solver
    state holds"); the side is sampled, only not at a float that holds it exactly."""
    for decimal in DECIMALS:
        assert Fraction(float(decimal)) != Fraction(decimal)
    done = run_sign_tests(
        tmp_path, {f"d{k}": f"[x := {d};] x >= 0" for k, d in enumerate(DECIMALS)}
    )
    assert done.returncode == 0, done.stdout[-3000:]
    assert "no solver state holds" not in done.stdout


def test_a_decimal_is_its_rational_in_the_semantics_and_the_reference():
    synthesis = synthesise(resolve_entry(parse_archive(archive("[x := 0.3;] x >= 0"))[0]))
    program, bound = synthesis.controller, synthesis.bound
    assert accepts(program, {"x": 0.0, "y": 0.0}, {"x": Fraction(3, 10)}, bound, {}) is True
    # the double nearest 0.3 is not 3/10: exactly, no transition ends there
    assert accepts(program, {"x": 0.0, "y": 0.0}, {"x": 0.3}, bound, {}) is False
    literal = exact.evaluate(ast.Num(0.3, "0.3"), {})
    assert literal.exact == Fraction(3, 10) and literal.bound > 0


ROOTS = {
    "half_power": "y >= 2 -> [x := y^(1/2);] x >= 0",
    "sqrt": "y >= 2 -> [x := sqrt(y);] x >= 0",
    "three_halves": "y >= 0 -> [x := y^(3/2);] x >= 0",
}


def test_roots_in_assignments_get_sign_tests_that_decide_both_sides(tmp_path):
    """These were refused: "would decide no state against the model's semantics". Each sign
    test now compares the monitor with the model on transitions and non-transitions."""
    for stem, problem in ROOTS.items():
        compiled = compile_text(archive(problem, stem), f"{stem}.kyx")
        controller = compiled.controllers["ctrl"]
        states, verdicts, _ = compiled.oracle(
            controller, compiled.monitors["ctrl"], compiled.model, []
        )
        assert 1 in verdicts and 0 in verdicts, stem
    done = run_sign_tests(tmp_path, ROOTS)
    assert done.returncode == 0, done.stdout[-3000:]


@pytest.mark.parametrize("problem", [ROOTS["sqrt"], ROOTS["half_power"]])
def test_the_semantics_keeps_a_root_exact(problem):
    synthesis = synthesise(resolve_entry(parse_archive(archive(problem))[0]))
    program, bound = synthesis.controller, synthesis.bound
    # by hand: sqrt(9/4) = 3/2; sqrt(2) is irrational, so no double is it
    assert accepts(program, {"x": 0.0, "y": 2.25}, {"x": 1.5}, bound, {}) is True
    assert accepts(program, {"x": 0.0, "y": 2.0}, {"x": 2.0**0.5}, bound, {}) is False
    assert accepts(program, {"x": 0.0, "y": 2.0}, {"x": 1.4}, bound, {}) is False


def test_a_root_that_is_a_float_is_computed_exactly_by_the_reference():
    """IEEE 754 rounds sqrt correctly, and pow faithfully: where the exact root is a double
    the code returns it exactly, so its error bound is 0; otherwise it is not."""
    y = ast.Var("y")
    half = ast.BinOp("^", y, ast.BinOp("/", ast.Num(1.0, "1"), ast.Num(2.0, "2")))
    for term in (ast.Call("sqrt", (y,)), half):
        assert exact.evaluate(term, {"y": 2.25}).bound == 0.0
        assert exact.evaluate(term, {"y": 2.25}).exact == Fraction(3, 2)
        assert exact.evaluate(term, {"y": 2.0}).bound > 0.0
    third = ast.BinOp("^", y, ast.BinOp("/", ast.Num(1.0, "1"), ast.Num(3.0, "3")))
    assert exact.evaluate(third, {"y": 8.0}).bound > 0.0  # 1/3 is no double: pow is not exact
