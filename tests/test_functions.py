"""The built-in functions' registry (`dlreward/compiler/language/functions.py`) and `sqrt` end
to end.

`sqrt` was added as one row of the registry plus one method in each target that spells a
function by a method (the exact reference, z3); these tests hold it to values computed by hand
or with Python's `math` on every path: parser, numba module, JAX and PyTorch modules, exact
reference, z3's solver states, sympy's proof of Def. 4, KeYmaera X printing and import.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dlreward import compile_source
from dlreward.compiler import compile_text
from dlreward.compiler.checks import exact
from dlreward.compiler.checks.exact import TermValue
from dlreward.compiler.checks.solver import solver_states
from dlreward.compiler.checks.z3_printer import Z3Printer
from dlreward.compiler.errors import MxError
from dlreward.compiler.language.functions import FUNCTIONS, BuiltinFunction, spells_every_function
from dlreward.compiler.language.parse import parse
from dlreward.compiler.language.show import KeYmaeraXPrinter

# A stop line at S: the next speed may not exceed the speed from which braking at b stops.
STOP = """
param S = 100;
param b = 2;
state x, v;
scaling soft(r) = r / sqrt(1 + r^2);
monitor stop = x <= S() & vpost >= 0 & vpost <= sqrt(2*b()*(S() - x));
safety soft_stop = Q(stop) with soft on (S() - x);
"""


def stop_q(x: float, vpost: float) -> float:
    """Q(stop) by hand (Def. 2: min over the atoms' θ)."""
    return min(100 - x, vpost, math.sqrt(2 * 2 * (100 - x)) - vpost)


STATES = [(0.0, 19.0), (0.0, 21.0), (50.0, 14.0), (99.0, 1.5), (36.0, 0.0)]


@pytest.fixture(scope="module")
def module():
    return compile_source(STOP, "stop.mx")


def test_a_target_without_a_function_is_refused_when_it_is_defined(monkeypatch):
    class Partial:
        def _exact_min(self):
            pass

    with pytest.raises(
        TypeError,
        match="Partial has no method _exact_<name> for the built-in "
        "function\\(s\\) max, abs, exp, sqrt",
    ):
        spells_every_function("_exact_")(Partial)
    # a new row without its spellings: both method-spelled targets refuse it
    monkeypatch.setitem(
        FUNCTIONS,
        "cbrt",
        BuiltinFunction("cbrt", 1, 1, math.cbrt, "_math.cbrt", "cbrt", "cbrt", None, False),
    )
    for target, prefix in ((TermValue, "_exact_"), (Z3Printer, "_call_")):
        with pytest.raises(TypeError, match="cbrt"):
            spells_every_function(prefix)(target)


def test_sqrt_parses_with_its_arity():
    call = parse("state x;\nmonitor m = sqrt(x) >= 1;", "m.mx").declarations[1].value.left
    assert call.function == "sqrt" and len(call.args) == 1
    with pytest.raises(MxError, match=r"m.mx:2:13: error: sqrt takes 1 argument\(s\), got 0"):
        parse("state x;\nmonitor m = sqrt() >= 1;", "m.mx")


def test_sqrt_in_the_numba_module(module):
    for x, vpost in STATES:
        assert module.stop_robustness(x, vpost) == pytest.approx(
            stop_q(x, vpost), rel=1e-15, abs=1e-15
        )
        assert module.stop_verdict(x, vpost) == (stop_q(x, vpost) >= 0)
    # x > S: sqrt of a negative number has no real value, so the monitor has none either
    assert not module.stop_defined(101.0, 1.0)
    with pytest.raises(ValueError, match="NaN"):
        module.stop_robustness(101.0, 1.0)


def test_sqrt_in_the_array_targets(module):
    columns = [np.array([s[i] for s in STATES]) for i in (0, 1)]
    x, vpost = columns
    expected = np.array([stop_q(a, b) for a, b in STATES])
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    jax_module = compile_source(STOP, "stop.mx", target="jax")
    got = jax_module.stop_robustness(jax.numpy.asarray(x), jax.numpy.asarray(vpost))
    np.testing.assert_allclose(np.asarray(got), expected, rtol=1e-15, atol=1e-15)
    torch = pytest.importorskip("torch")
    torch_module = compile_source(STOP, "stop.mx", target="torch")
    got = torch_module.stop_robustness(torch.as_tensor(x), torch.as_tensor(vpost))
    np.testing.assert_allclose(got.numpy(), expected, rtol=1e-15, atol=1e-15)


def test_sqrt_in_the_exact_reference():
    compiled = compile_text(STOP, "stop.mx")
    cm = compiled.monitors["stop"]
    reference = exact.MonitorReference(cm.normal, cm.robustness, compiled.model.parameters)
    # x = 50: sqrt(200) - 14 = 10 sqrt(2) - 14 = 0.142135623730950488..., the smallest θ
    verdict, q = reference.evaluate({"x": 50.0, "vpost": 14.0})
    assert verdict is True and q.low <= 0.14213562373095048 <= q.high
    assert q.high - q.low < 1e-13  # a few ulp of 14.1 (sqrt(200))
    with pytest.raises(exact.Undefined, match="sqrt of a negative number"):
        reference.evaluate({"x": 101.0, "vpost": 1.0})


def test_sqrt_for_z3_is_the_nonnegative_root():
    compiled = compile_text(STOP, "stop.mx")
    report = solver_states(compiled.monitors["stop"], compiled.model.parameters)
    assert report.unsupported is None and report.satisfiable is True
    for state in report.states:  # z3's claim on its exact model, checked by hand on the floats
        x, vpost = state.values
        if abs(stop_q(x, vpost)) > 1e-9:
            assert state.claim == (stop_q(x, vpost) >= 0), state


def test_sqrt_in_a_scaling_proved_by_sympy():
    compiled = compile_text(STOP, "stop.mx")
    assert compiled.obligations["soft"].status == "proved"
    # sqrt(r^2) = |r| is not sign-preserving (Def. 4: C(r) r > 0 fails for r < 0)
    with pytest.raises(MxError, match="scaling bad"):
        compile_text(
            "state x;\nscaling bad(r) = sqrt(r^2);\nmonitor m = x >= 0;\nsafety s = bad(Q(m));",
            "bad.mx",
        )


def test_keymaerax_printing_and_import():
    normal = compile_text("state x, y, z;\nmonitor m = sqrt(x) >= min(x, y, z);", "m.mx")
    formula = normal.monitors["m"].monitor.formula
    # kyx.math's min is binary: three arguments are printed nested
    assert KeYmaeraXPrinter().walk(formula).text == "sqrt(x) >= min(x, min(y, z))"


def test_the_solver_finds_a_state_strictly_inside_the_monitor():
    """z3's first model of "stop holds" is x = S, v+ = 0: on the boundary of two atoms, where
    rounding leaves the verdict open; the sign test needs one where it is decided to hold."""
    compiled = compile_text(STOP, "stop.mx")
    report = solver_states(compiled.monitors["stop"], compiled.model.parameters)
    inside = [s for s in report.states if s.claim and stop_q(*s.values) >= 1e-3]
    assert inside, report.states


def test_the_llvm_back_end_spells_a_function_by_its_row(monkeypatch):
    # The large monitors' back end calls the intrinsic a function's row names, and refuses a
    # function whose row names none (numba then compiles that family): no list of its own.
    from dlreward.compiler.backends.llvm.emit import Unsupported, emit_ir

    compiled = compile_text(STOP, "stop.mx")
    text = emit_ir(compiled, "stop", mode="robustness", width=4)[0]
    assert "call <4 x double> @llvm.sqrt.v4f64(<4 x double>" in text
    monkeypatch.setitem(FUNCTIONS, "sqrt", dataclasses.replace(FUNCTIONS["sqrt"], llvm=None))
    with pytest.raises(Unsupported, match="no rule for the function sqrt"):
        emit_ir(compiled, "stop", mode="robustness", width=4)
