"""Work the generated code does once instead of several times, without a change of value:
guards that every disjunct opens with, arguments whose NaN a checked subterm already carries,
and public functions that compute the same thing.

Expected values are worked out by hand (Def. 2 and docs/semantics.md "Equalities first").
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import dlreward
from dlreward.compiler import ast, compile_text
from dlreward.compiler.emit import module_context

FRAME = """state x, y, z;
monitor m = x = 0 & y >= 1 | x = 0 & z - 2 >= 0 | x = 0 & y = 0 & z >= 5;
"""


def test_a_guard_every_disjunct_opens_with_is_evaluated_once():
    q = compile_text(FRAME, "frame.mx").monitors["m"].robustness
    assert isinstance(q, ast.Guard) and q.op == "=" and q.atom_id == 0
    assert isinstance(q.holds, ast.Max) and len(q.holds.args) == 3


# atoms in source order: 0 x = 0, 1 y >= 1, 2 x = 0, 3 z - 2 >= 0, 4 x = 0, 5 y = 0, 6 z >= 5
@pytest.mark.parametrize("x, y, z, q, atom", [
    (0.0, 3.0, 0.0, 2.0, 1),    # x = 0 holds: max(y - 1, z - 2, -|y|) = max(2, -2, -3)
    (0.0, 0.0, 6.0, 4.0, 3),    # max(-1, 4, Q(z >= 5) = 1 since y = 0 holds)
    (2.0, 9.0, 9.0, -2.0, 0),   # x = 0 fails in every disjunct: -|x|, the first one's atom
    (-0.5, 9.0, 9.0, -0.5, 0),
])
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
    module = dlreward.compile_source("state x, y, d;\nmonitor m = x - y >= 0 & 1 / d > 0;\n",
                                     "c.mx")
    values = [np.ones(5), np.zeros(5), np.full(5, 2.0)]
    for bad in (math.nan, math.inf, -math.inf):
        values[column][3] = bad
        with pytest.raises(ValueError, match=r"^m_robustness_batch: row 3: m: argument "
                                             rf"{'xyd'[column]} is NaN"):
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
