"""Work the generated code does once instead of several times, without a change of value:
guards that every disjunct opens with, arguments whose NaN a checked subterm already carries,
public functions that compute the same thing, and the atoms' θ every family of a monitor reads.

Expected values are worked out by hand (Def. 2 and docs/semantics.md "Equalities first").
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import dlreward
from dlreward.compiler import compile_file, compile_text
from dlreward.compiler.backends.numba import module_source
from dlreward.compiler.backends.numba.emit import module_context
from dlreward.compiler.language import ast

ROOT = Path(__file__).resolve().parents[1]
FRAME = """state x, y, z;
monitor m = x = 0 & y >= 1 | x = 0 & z - 2 >= 0 | x = 0 & y = 0 & z >= 5;
"""


def test_a_guard_every_disjunct_opens_with_is_evaluated_once():
    q = compile_text(FRAME, "frame.mx").monitors["m"].robustness
    assert isinstance(q, ast.Guard) and q.op == "=" and q.atom_id == 0
    assert isinstance(q.holds, ast.Max) and len(q.holds.args) == 3


# atoms in source order: 0 x = 0, 1 y >= 1, 2 x = 0, 3 z - 2 >= 0, 4 x = 0, 5 y = 0, 6 z >= 5
@pytest.mark.parametrize(
    "x, y, z, q, atom",
    [
        (0.0, 3.0, 0.0, 2.0, 1),  # x = 0 holds: max(y - 1, z - 2, -|y|) = max(2, -2, -3)
        (0.0, 0.0, 6.0, 4.0, 3),  # max(-1, 4, Q(z >= 5) = 1 since y = 0 holds)
        (2.0, 9.0, 9.0, -2.0, 0),  # x = 0 fails in every disjunct: -|x|, the first one's atom
        (-0.5, 9.0, 9.0, -0.5, 0),
    ],
)
def test_its_value_and_deciding_atom_are_those_of_def_2(x, y, z, q, atom):
    module = dlreward.compile_source(FRAME, "frame.mx")
    assert module.m_robustness(x, y, z) == q
    assert module.m_deciding_atom(x, y, z) == atom
    assert module.m_verdict(x, y, z) == (q > 0)


def test_different_guards_are_left_alone():
    source = "state x, y;\nmonitor m = x = 0 & y >= 1 | y = 0 & x >= 1;\n"
    q = compile_text(source, "two.mx").monitors["m"].robustness
    assert isinstance(q, ast.Max) and all(isinstance(a, ast.Guard) for a in q.args)


def _checksum(source: str) -> str:
    context = module_context(compile_text(source, "c.mx"))
    return " ".join(context["families"][0].checksum_lines)


def test_an_argument_a_checked_subterm_carries_needs_no_term_of_its_own():
    text = _checksum("state x, y, d;\nmonitor m = x - y >= 0 & 1 / d > 0 & y^2 >= 1;\n")
    assert "(x - x)" not in text  # x - y is an atom's θ: it carries x and y
    assert "(d - d)" in text  # 1 / inf = 0 hides d: d is checked itself


def test_a_power_base_is_no_carrier():
    text = _checksum("state x, y;\nmonitor m = x^2 - y >= 0;\n")
    assert "(x - x)" in text and "(y - y)" not in text


@pytest.mark.parametrize("column", range(3))
def test_a_non_finite_argument_is_still_an_error_on_its_row(column):
    module = dlreward.compile_source(
        "state x, y, d;\nmonitor m = x - y >= 0 & 1 / d > 0;\n", "c.mx"
    )
    values = [np.ones(5), np.zeros(5), np.full(5, 2.0)]
    for bad in (math.nan, math.inf, -math.inf):
        values[column][3] = bad
        with pytest.raises(
            ValueError,
            match=r"^m_robustness_batch: row 3: m: argument "
            rf"{'xyd'[column]} is NaN",
        ):
            module.m_robustness_batch(*values)
        values[column][3] = 1.0 if column != 1 else 0.0


def test_functions_that_compute_the_same_are_one_function_under_both_names():
    module = dlreward.load("models/slc.mx")
    # R_S of LCR is Q of slc (no scaling): one function, as numpy's absolute is abs
    assert hasattr(module, "_slc_robustness_jit")
    assert not any(hasattr(module, f"_LCR_robustness_{part}") for part in ("jit", "kernel"))
    for form in ("", "_row", "_batch"):
        assert getattr(module, "LCR_robustness" + form) is getattr(module, "slc_robustness" + form)
        assert getattr(module, "PBRS_potential" + form) is getattr(module, "slc_robustness" + form)
        assert getattr(module, "LCRS_robustness" + form) is getattr(module, "speed_emphasis" + form)
    # LCRS scales its R_S (C1, C2), so it is not Q of slc
    assert module.LCRS_robustness is not module.slc_robustness
    row = (0.0, 10.0, 13.89, 22.22, 250.0, 1.0)
    assert module.LCR_robustness(*row) == module.slc_robustness(*row) == 2.0
    with pytest.raises(ValueError, match="^slc_robustness_batch: row 0"):
        module.LCR_robustness_batch(*[[math.nan]] * 6)


def test_the_atoms_of_a_monitor_are_computed_in_one_place():
    source = module_source(compile_file(ROOT / "models" / "slc.mx"))
    # atom 4's θ, e - p - S (the stopping distance S as _u2), is written once, in _slc_atoms
    assert source.count("_t4 = _u0 - _u2\n") == 1
    callers = [
        line.split("(")[0].removeprefix("def ")
        for line in source.splitlines()
        if line.startswith("def _")
    ]
    calling = {
        name
        for name in callers
        if "= _slc_atoms(" in source.split(f"def {name}(")[1].split("\ndef ")[0]
    }
    assert calling == {
        "_slc_family",
        "_slc_deciding",
        "_slc_components",
        "_slc_check",
        "_speed_emphasis_family",
        "_speed_emphasis_check",
    }


def test_a_scaled_family_names_its_own_culprit_through_the_shared_atoms():
    module = dlreward.load("models/slc.mx")
    row = [[0.0], [10.0], [13.89], [22.22], [250.0], [1.0]]
    # B = 0: 2 * B = 0 is finite, so the first bad value is atom 4's θ (its S divides by 2B)
    with pytest.raises(
        ValueError,
        match=r"^speed_emphasis_batch: row 0: speed_emphasis: atom 4 "
        r"\(e - p > S\) is NaN or infinite$",
    ):
        module.speed_emphasis_batch(*row, B=0.0)
    with pytest.raises(ValueError, match=r"^slc_robustness_batch: row 0: slc: atom 4 "):
        module.slc_robustness_batch(*row, B=0.0)


def test_a_family_of_more_than_30_arguments_keeps_its_own_statements():
    names = [f"x{i}" for i in range(31)]
    text = (
        f"state {', '.join(names)};\nmonitor m = "
        + " & ".join(f"{n} - 1 >= 0" for n in names)
        + ";\n"
    )
    context = module_context(compile_text(text, "wide31.mx"))
    (family,) = context["families"]
    assert not family.inline and family.block is None
    module = dlreward.compile_source(text, "wide31.mx")
    assert module.m_robustness(*[3.0] * 30, 1.5) == 0.5  # min over x - 1
