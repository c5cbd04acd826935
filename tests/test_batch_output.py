"""`out=` of the generated batch functions: an array the caller owns, filled in place.

Values are checked against Q(slc) at the first acceptance state of formula (1), worked out by
hand in tests/test_slc_acceptance.py (Q = 2, decided by the first disjunct's a+ <= A:
A - a+ = 3 - 1), and against the same call without `out`.
"""

from __future__ import annotations

import numpy as np
import pytest
from shipped import shipped_module

from dlreward import compile_source

ROW = (0.0, 10.0, 13.89, 22.22, 250.0, 1.0)  # p, v, vdes, d, e, a+: Q(slc) = 2


@pytest.fixture(scope="module")
def slc():
    return shipped_module("slc")


def columns(rows: int = 5):
    return [np.full(rows, value) for value in ROW]


def test_out_is_filled_and_returned(slc):
    out = np.full(5, np.nan)
    assert slc.slc_robustness_batch(*columns(), out=out) is out
    assert out.tolist() == [2.0] * 5
    verdicts = np.zeros(5, dtype=bool)
    assert slc.slc_verdict_batch(*columns(), out=verdicts) is verdicts
    assert verdicts.all()
    # the parameters still come as keywords beside it
    assert (
        slc.slc_robustness_batch(*columns(), A=1.0, out=out) is out
        and out.tolist() == slc.slc_robustness_batch(*columns(), A=1.0).tolist()
    )


BAD = [
    (np.zeros(4), "got a float64 array of shape \\(4,\\)"),
    (np.zeros(5, dtype=np.float32), "got a float32 array of shape \\(5,\\)"),
    (np.zeros(10)[::2], "got a non-contiguous float64 array"),
    ([0.0] * 5, "got list"),
]


@pytest.mark.parametrize("bad, shown", BAD)
def test_an_unfit_out_is_refused_before_anything_is_written(slc, bad, shown):
    before = np.array(bad, copy=True)
    with pytest.raises(
        ValueError,
        match="slc_robustness_batch: out must be a writeable "
        "C-contiguous float64 array of shape \\(5,\\), " + shown,
    ):
        slc.slc_robustness_batch(*columns(), out=bad)
    assert np.array_equal(np.asarray(bad), before)


def test_a_read_only_out_and_one_sharing_an_argument_are_refused(slc):
    frozen = np.zeros(5)
    frozen.flags.writeable = False
    with pytest.raises(ValueError, match="got a read-only float64 array"):
        slc.slc_robustness_batch(*columns(), out=frozen)
    state = columns()
    with pytest.raises(ValueError, match="out shares memory with an argument"):
        slc.slc_robustness_batch(*state, out=state[4])
    assert state[4].tolist() == [250.0] * 5  # the argument is left as it was


def test_a_state_variable_called_out_keeps_its_name():
    module = compile_source("state out, x;\nmonitor m = out >= x;\n", "named_out.mx")
    buffer = np.zeros(3)
    result = module.m_robustness_batch(np.array([3.0, 1.0, 2.0]), np.zeros(3), out_=buffer)
    assert result is buffer and buffer.tolist() == [3.0, 1.0, 2.0]  # Q(out >= x) = out - x
