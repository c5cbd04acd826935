"""Def. 4 obligations of scaling functions: proved, tested by sampling, or refuted."""

import math
import signal

import pytest

from dlreward.compiler.errors import MxError
from dlreward.compiler.language.parse import parse
from dlreward.compiler.language.resolve import resolve
from dlreward.compiler.passes import obligations
from dlreward.compiler.passes.obligations import Obligation, apply_scaling, discharge

SOURCE = """\
param target = 1.5;
param k = 2;
scaling strong(r) = r if r > 0, r^3 otherwise;
scaling boundary(r) = 1/r if r > 0, r otherwise;
scaling distance(r) = exp(-(r - target)^2) if r > 0, r otherwise;
scaling C1(r) = r if r > 0, r^(1/3) if 0 >= r & r > -1, r^3 otherwise;
scaling C2(r) = r if r > 0, r^3 if 0 >= r & r > -1, r^(1/3) otherwise;
scaling bad(r) = r^2 otherwise;
scaling offset(r) = r + 1;
scaling flip(r) = -r if r > 5, r otherwise;
scaling twice(r) = k*r;
scaling root(r) = r^(1/2) if r >= -1, r otherwise;
scaling mixed(r) = min(r + exp(-r^2) - 1, 3*r) if r > 0, max(r, r^3) * exp(-abs(r)) otherwise;
scaling smooth(r) = r + exp(-r^2) - 1;
"""


def model(overrides=None):
    return resolve(parse(SOURCE, "t.mx"), overrides)


def check(name, overrides=None) -> Obligation:
    m = model(overrides)
    return discharge(m.scalings[name], m.parameters, SOURCE)


def refutation(name, overrides=None) -> str:
    with pytest.raises(MxError) as caught:
        check(name, overrides)
    return str(caught.value)


# ------------------------------------------------------------------ proved


@pytest.mark.parametrize("name", ["strong", "boundary", "distance", "C1", "C2", "twice"])
def test_paper_examples_are_proved(name):
    obligation = check(name)
    assert obligation == Obligation(name, "proved", obligation.detail)
    assert obligation.detail.startswith("sympy: C(0)=0; r*C(r)>0 on ")


def test_example_4_reports_the_three_case_regions():
    assert check("C1").detail == "sympy: C(0)=0; r*C(r)>0 on (0, oo), (-1, 0), (-oo, -1]"


# ----------------------------------------------------------------- refuted


@pytest.mark.parametrize(
    "name, line, counterexample",
    [
        ("bad", 8, "bad(-1) = 1, but bad(r)*r must be > 0 for r != 0"),
        ("offset", 9, "offset(0) = 1, but offset(0) must be 0"),
        ("flip", 10, "flip(6) = -6, but flip(r)*r must be > 0"),
        ("root", 12, "= nan (no real value)"),  # the square root of a negative number
    ],
)
def test_refuted_functions_name_a_real_counterexample(name, line, counterexample):
    message = refutation(name)
    assert message.startswith(f"t.mx:{line}:9: error: scaling function {name} breaks Def. 4: ")
    assert counterexample in message


def test_counterexamples_hold_numerically():
    m = model()
    assert apply_scaling(m.scalings["bad"], -1.0, {}) * -1.0 <= 0
    assert apply_scaling(m.scalings["offset"], 0.0, {}) == 1
    assert apply_scaling(m.scalings["flip"], 6.0, {}) * 6.0 <= 0


def test_parameters_are_substituted():
    assert check("twice", {"k": 3}).status == "proved"
    assert "twice(1) = -1" in refutation("twice", {"k": -1})


# ------------------------------------------------- sympy cannot decide: sampled


def test_undecidable_mix_of_min_max_abs_exp_is_tested_not_crashing():
    assert check("mixed").status in ("tested", "proved")


def test_transcendental_inequality_falls_back_to_sampling():
    obligation = check("smooth")
    assert obligation.status == "tested"
    assert obligation.detail.startswith("sampled ")
    assert "incl. case boundaries; not proved: sympy could not solve " in obligation.detail
    assert "ConditionSet" not in obligation.detail  # said in words, not as a sympy object


def test_beyond_the_work_bounds_is_sampling_and_restores_the_alarm(monkeypatch):
    handler = signal.getsignal(signal.SIGALRM)
    monkeypatch.setitem(obligations.WORK_BOUNDS, "nodes", 1)
    obligation = check("C1")
    assert obligation.status == "tested"
    assert "beyond the proof's work bounds" in obligation.detail
    assert signal.getsignal(signal.SIGALRM) is handler
    assert signal.getitimer(signal.ITIMER_REAL)[0] == 0


def test_sampling_does_not_mistake_float_underflow_for_a_counterexample(monkeypatch):
    # exp(-(r - 1.5)^2) is 0.0 in floats for r > ~29, but positive over the reals
    monkeypatch.setitem(obligations.WORK_BOUNDS, "nodes", 1)
    assert check("distance").status == "tested"


def test_sampling_refutes_too(monkeypatch):
    monkeypatch.setitem(obligations.WORK_BOUNDS, "nodes", 1)
    assert "flip(6) = -6" in refutation("flip")


# ------------------------------------------------------------ apply_scaling


def test_apply_scaling_takes_the_first_matching_case_with_real_roots():
    m = model()
    assert apply_scaling(m.scalings["C1"], -0.55, {}) == pytest.approx(-0.819321, abs=5e-7)
    assert apply_scaling(m.scalings["C1"], -8.0, {}) == -512
    assert apply_scaling(m.scalings["C2"], -8.0, {}) == -2
    assert apply_scaling(m.scalings["C1"], 2.0, {}) == 2
    assert apply_scaling(m.scalings["distance"], 1.5, m.parameters) == 1
    assert math.isnan(apply_scaling(m.scalings["root"], -0.5, {}))
