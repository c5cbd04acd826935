"""`sin`, `cos` and `pi()` end to end (KeYmaera X's kyx.math has them, and its corpus's
implicit definitions use them): three rows of the built-in registry, held to values computed by
hand with Python's `math` on every path: parser, numba module, JAX and PyTorch modules, the
exact reference (with its bounds), z3 (which has no sine: sampled states judged by the exact
reference stand in for its states) and the generated sign test."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from fractions import Fraction

import numpy as np
import pytest

from dlreward import compile_source
from dlreward.compiler import compile_text
from dlreward.compiler.backends.numba import module_source
from dlreward.compiler.checks import exact
from dlreward.compiler.checks.signtest import sign_test_files
from dlreward.compiler.checks.solver import solver_states
from dlreward.compiler.errors import MxError
from dlreward.compiler.language.parse import parse

# A swing of length L: the next angle within 60 degrees of the vertical, the bob no further
# than 1.5 to the side, the angular speed above -pi.
SWING = """
param L = 2;
state th, w;
monitor swing = cos(thpost) >= cos(pi()/3) & abs(L() * sin(thpost)) <= 1.5 & wpost >= -pi();
safety soft = Q(swing);
"""


def swing_q(thpost: float, wpost: float) -> float:
    """Q(swing) by hand (Def. 2: the minimum over the atoms' θ)."""
    return min(
        math.cos(thpost) - math.cos(math.pi / 3), 1.5 - abs(2 * math.sin(thpost)), wpost + math.pi
    )


# inside, outside by the angle (cos), by the side (sin: 2 sin(0.9) = 1.567), by the speed
STATES = [(0.1, 0.0), (1.2, 0.0), (0.9, 1.0), (-0.9, 1.0), (0.3, -3.2), (0.3, -3.1)]


@pytest.fixture(scope="module")
def module():
    return compile_source(SWING, "swing.mx")


def test_pi_is_a_call_of_no_arguments_and_sin_takes_one():
    monitor = parse("state x;\nmonitor m = x <= pi();", "m.mx").declarations[1].value
    assert monitor.right.function == "pi" and monitor.right.args == ()
    with pytest.raises(MxError, match=r"m.mx:2:13: error: sin takes 1 argument\(s\), got 0"):
        parse("state x;\nmonitor m = sin() >= 0;", "m.mx")
    with pytest.raises(MxError, match=r"m.mx:2:13: error: cos takes 1 argument\(s\), got 2"):
        parse("state x;\nmonitor m = cos(x, x) >= 0;", "m.mx")


def test_the_numba_module_computes_q_and_the_verdict(module):
    verdicts = []
    for thpost, wpost in STATES:
        q = swing_q(thpost, wpost)
        assert module.swing_robustness(thpost, wpost) == pytest.approx(q, rel=1e-15, abs=1e-15)
        verdicts.append(bool(module.swing_verdict(thpost, wpost)))
    # by hand: cos(1.2) = 0.362 < 0.5; 2 sin(0.9) = 1.567 > 1.5; -3.2 < -pi < -3.1
    assert verdicts == [True, False, False, False, False, True]


def test_sin_of_an_infinite_angle_has_no_value(module):
    assert not module.swing_defined(math.inf, 0.0)
    with pytest.raises(ValueError, match="NaN"):
        module.swing_robustness(math.inf, 0.0)


def test_the_array_targets_agree_with_math():
    thpost = np.array([s[0] for s in STATES])
    wpost = np.array([s[1] for s in STATES])
    expected = np.array([swing_q(*s) for s in STATES])
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    jax_module = compile_source(SWING, "swing.mx", target="jax")
    got = jax_module.swing_robustness(jax.numpy.asarray(thpost), jax.numpy.asarray(wpost))
    np.testing.assert_allclose(np.asarray(got), expected, rtol=1e-14, atol=1e-15)
    torch = pytest.importorskip("torch")
    torch_module = compile_source(SWING, "swing.mx", target="torch")
    got = torch_module.swing_robustness(torch.as_tensor(thpost), torch.as_tensor(wpost))
    np.testing.assert_allclose(got.numpy(), expected, rtol=1e-14, atol=1e-15)


def test_the_exact_reference_bounds_the_float_code():
    compiled = compile_text(SWING, "swing.mx")
    cm = compiled.monitors["swing"]
    reference = exact.MonitorReference(cm.normal, cm.robustness, compiled.model.parameters)
    # th+ = 1: the smallest θ is 1.5 - 2 sin(1) = -0.18294196961579301..., by mpmath at 50 digits
    verdict, q = reference.evaluate({"thpost": 1.0, "wpost": 0.0})
    assert verdict is False
    assert q.low <= -0.18294196961579301 <= q.high and q.high - q.low < 1e-13
    # w+ = -3.1: the smallest θ is pi - 3.1, exact only through pi's own bound
    verdict, q = reference.evaluate({"thpost": 0.0, "wpost": -3.1})
    assert verdict is True and q.low <= math.pi - 3.1 <= q.high and q.high - q.low < 1e-13


def test_the_exact_pi_and_sine_are_sympys_values_with_a_bound():
    import sympy

    pi = exact.TermValue._exact_pi((), False)
    assert pi.exact == sympy.pi and 0 < pi.bound < 1e-15
    assert abs(math.pi - float(sympy.N(sympy.pi, 30))) <= pi.bound
    one = exact.Value(Fraction(1), 0.0, False)
    sine = exact.TermValue._exact_sin((one,), False)
    assert sine.exact == sympy.sin(1)
    assert abs(math.sin(1.0) - float(sympy.N(sympy.sin(1), 30))) <= sine.bound < 1e-15
    # an argument known only to within 0.1: the bound covers sin over the whole interval
    wide = exact.TermValue._exact_sin((exact.Value(Fraction(1), 0.1, False),), False)
    assert wide.bound >= math.sin(1.1) - math.sin(1.0) > 0.04


def test_z3_has_no_sine_so_the_solver_states_say_so():
    compiled = compile_text(SWING, "swing.mx")
    report = solver_states(compiled.monitors["swing"], compiled.model.parameters)
    # the first transcendental function met, cos(th+), is named
    assert report.unsupported == "cos (transcendental)"
    assert report.states == [] and report.satisfiable is None


def run_sign_test(folder, compiled, source: str) -> subprocess.CompletedProcess:
    module, test = folder / "swing_reward.py", folder / "test_swing.py"
    files = {module: source, **sign_test_files(compiled, module, test)}
    for path, text in files.items():
        path.write_text(text, encoding="utf-8")
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rfs", str(folder)],
        cwd=folder,
        capture_output=True,
        text=True,
        timeout=600,
        env=dict(os.environ, NUMBA_NUM_THREADS="1"),
    )


def test_the_generated_sign_test_passes_and_catches_a_wrong_function(tmp_path):
    """Without z3's states the sign test's states are sampled ones judged by the exact
    reference: a module that spells sin as cos passes Lemma 1 (its Q and verdict agree with
    each other) but fails against them."""
    compiled = compile_text(SWING, "swing.mx")
    source = module_source(compiled)
    right, wrong = tmp_path / "right", tmp_path / "wrong"
    right.mkdir(), wrong.mkdir()
    result = run_sign_test(right, compiled, source)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert " passed" in result.stdout
    assert "_math.sin(" in source
    result = run_sign_test(wrong, compiled, source.replace("_math.sin(", "_math.cos("))
    assert result.returncode == 1, result.stdout[-3000:] + result.stderr[-3000:]
    failed = [line for line in result.stdout.splitlines() if line.startswith("FAILED")]
    assert any("test_solver_states_match_the_exact_reference" in line for line in failed), failed
    assert not any("test_lemma1" in line for line in failed), failed
