"""The exact reference (`dlreward.compiler.checks.exact`) and the generated modules against it.

First the reference itself, on values derived by hand: exact rationals (0.1 is 1/10 as a
literal but the double nearest to it as a state value), the error bound of the float code, and
the three-valued verdict where rounding may decide either way. Then every model in `models/`:
its committed module's verdict and Q agree with the reference on STATES states per monitor
(random ones, the states z3 finds, and perturbations of those; 2,000 in the suite, since the
reference is pure Python; `bash scripts/differential.sh [STATES]` runs 10^5), and a module that
computes something else is caught.
"""

from __future__ import annotations

import math
import os
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from differential import disagreements, random_columns
from shipped import shipped_module

from dlreward.build import import_path
from dlreward.compiler import compile_file, compile_text
from dlreward.compiler.backends.numba import module_source
from dlreward.compiler.checks import exact
from dlreward.compiler.checks.solver import solver_states
from dlreward.compiler.language import ast

ROOT = Path(__file__).resolve().parents[1]
MODELS = sorted(p.stem for p in (ROOT / "models").glob("*.mx"))
STATES = int(os.environ.get("DLREWARD_DIFFERENTIAL_STATES", "2000"))


def atom_of(source_formula: str, state_names: str = "x, y"):
    compiled = compile_text(f"state {state_names};\nmonitor m = {source_formula};\n")
    return compiled.monitors["m"]


# ----------------------------------------------------------------- the reference itself


def test_literals_are_exact_rationals_and_states_are_doubles():
    cm = atom_of("x + 0.2 - 0.3 = 0")
    theta = cm.normal.theta
    value = exact.evaluate(theta, {"x": 0.1})
    # fl(0.1) + 1/5 - 3/10 = fl(0.1) - 1/10: the rounding of the double 0.1 itself
    assert value.exact == Fraction(0.1) - Fraction(1, 10) != 0
    # the float code computes (0.1 + 0.2) - 0.3 = 2^-54 + ... = 5.55e-17: within the bound
    assert abs(Fraction((0.1 + 0.2) - 0.3) - value.exact) <= Fraction(value.bound)
    # so the equality may go either way in floats: undecided
    assert exact.verdict(cm.normal, {"x": 0.1}) is None


def test_min_and_max_order_powers_beyond_the_float_range():
    """(5e-324)^(-300.5) is about 10^97000, an exact sympy power whose float is inf: min must
    still order it exactly against 1 (found by the fuzz)."""
    compiled = compile_text("param A = 5e-324;\nstate x;\nmonitor m = min(A ^ x, 1) <= 2;\n")
    theta = compiled.monitors["m"].normal.theta  # 2 - min(A^x, 1)
    value = exact.evaluate(theta, {"x": -300.5}, compiled.model.parameters)
    assert value.exact == 1
    # the float power overflows, so its bound (and min's) is infinite: honestly undecided
    assert value.bound == math.inf


def test_a_power_with_a_computed_exponent_is_evaluated_numerically_and_exactly_enough():
    """x^y at x = y = 0.6226566278042798 (found by the fuzz): sympy's exact power of two
    53-bit fractions ran for minutes. The reference's 320-bit value against decimal's own
    60-digit power, an independent implementation."""
    import decimal

    x = 0.6226566278042798
    compiled = compile_text("state x, y;\nmonitor m = x ^ y > 1;\n")
    value = exact.evaluate(compiled.monitors["m"].normal.theta, {"x": x, "y": x})
    with decimal.localcontext() as context:
        context.prec = 60
        expected = decimal.Decimal(x) ** decimal.Decimal(x) - 1
    assert abs(value.exact - Fraction(expected)) < Fraction(1, 10**55)
    assert abs(Fraction(x**x - 1) - value.exact) <= Fraction(value.bound)


def test_the_rounding_of_a_subnormal_literal_is_in_the_bound():
    """5e-324 is the double 4.94e-324, 1.2% off: scaled by 1e308 the difference (6e-17) must
    lie within the bound, although as a float it underflows to 0 (found by the fuzz)."""
    compiled = compile_text("param c = 1e308;\nstate x;\nmonitor m = x - 5e-324 * c >= 0;\n")
    theta = compiled.monitors["m"].normal.theta
    value = exact.evaluate(theta, {"x": 0.0}, compiled.model.parameters)
    assert value.exact == -Fraction(5, 10**324) * Fraction(1e308)
    computed = 0.0 - 5e-324 * 1e308
    assert Fraction(computed) != value.exact
    assert abs(Fraction(computed) - value.exact) <= Fraction(value.bound)


def test_exactly_representable_results_have_no_error():
    cm = atom_of("x * x - y = 0")
    value = exact.evaluate(cm.normal.theta, {"x": 3.0, "y": 9.0})
    assert value.exact == 0 and value.bound == 0.0  # 9 is a double: x*x is computed exactly
    assert exact.verdict(cm.normal, {"x": 3.0, "y": 9.0}) is True
    assert exact.verdict(cm.normal, {"x": 3.0, "y": 9.5}) is False


def test_the_bound_grows_with_cancellation():
    """x*y - z with x*y not a double: the bound is about one rounding of x*y."""
    cm = atom_of("x * y - z > 0", "x, y, z")
    value = exact.evaluate(cm.normal.theta, {"x": 0.1, "y": 0.3, "z": 0.03})
    product = Fraction(0.1) * Fraction(0.3)
    assert value.exact == product - Fraction(0.03)
    ulp = 2.0**-53 * float(product)
    assert ulp / 2 <= value.bound <= 8 * ulp
    float_code = 0.1 * 0.3 - 0.03
    assert abs(Fraction(float_code) - value.exact) <= Fraction(value.bound)


def test_real_cube_root_and_undefined_points():
    cm = atom_of("x^(1/3) + 2 >= 0")
    value = exact.evaluate(cm.normal.theta, {"x": -8.0})
    assert value.to_float() == pytest.approx(0.0, abs=1e-300) and exact.sign(value.exact) == 0
    with pytest.raises(exact.Undefined):
        exact.evaluate(atom_of("1/(x - y) > 0").normal.theta, {"x": 2.0, "y": 2.0})
    with pytest.raises(exact.Undefined):
        exact.evaluate(atom_of("x^(1/2) > 0").normal.theta, {"x": -1.0})


def test_q_interval_contains_the_float_value_and_follows_the_equality_guard():
    cm = atom_of("x = y & x > 1 | y < 0")
    # x = y holds exactly: Q = max(Q(x > 1), Q(y < 0)) = max(x - 1, -y) = max(1, -2)
    interval = exact.robustness(cm.robustness, {"x": 2.0, "y": 2.0})
    assert interval.low <= 1.0 <= interval.high and interval.high - interval.low < 1e-15
    # x = y fails: the first violated equality decides, -|x - y| = -1, against -y = -3
    interval = exact.robustness(cm.robustness, {"x": 2.0, "y": 3.0})
    assert interval.contains(-1.0) and not interval.contains(-0.999)


# ------------------------------------------------------------ the models against it


def _columns_for(compiled, monitor: str, rng) -> list:
    """Random states, solver states and perturbations of these: STATES rows."""
    cm = compiled.monitors[monitor]
    count = len(cm.monitor.arguments)
    report = solver_states(cm, compiled.model.parameters, compiled.model.tolerance)
    solved = np.array([s.values for s in report.states], dtype=np.float64).reshape(-1, count)
    random = np.column_stack(random_columns(rng, count, STATES // 4))
    rows = [random, solved]
    remaining = STATES - len(random) - len(solved)
    if len(solved):
        base = solved[rng.integers(0, len(solved), remaining)].copy()
        # move one coordinate of each row a little (or replace it): next to the solver's state
        where = rng.integers(0, count, remaining)
        step = rng.choice([1e-12, 1e-9, 1e-3, 0.5, 7.0], remaining) * rng.choice(
            [-1.0, 1.0], remaining
        )
        rows_index = np.arange(remaining)
        base[rows_index, where] += step
        untouched = rng.random(remaining) < 0.2  # some rows stay the solver's, rounding apart
        base[untouched] = solved[rng.integers(0, len(solved), int(untouched.sum()))]
        rows.append(base)
    else:
        rows.append(np.column_stack(random_columns(rng, count, remaining)))
    table = np.vstack(rows)
    return [np.ascontiguousarray(table[:, k]) for k in range(count)]


@pytest.mark.parametrize("model", MODELS)
def test_module_agrees_with_the_exact_reference(model):
    compiled = compile_file(ROOT / "models" / f"{model}.mx")
    # the committed module (`dlreward check` holds it to a fresh compile): numba compiles its
    # functions once for this test and its sign test in generated/
    module = shipped_module(model)
    rng = np.random.default_rng(sum(map(ord, model)))
    for monitor in compiled.monitors:
        columns = _columns_for(compiled, monitor, rng)
        counts = {}
        assert disagreements(module, compiled, monitor, columns, counts=counts) == []
        # both sides of the verdict are exercised, decided by the reference
        least = max(20, STATES // 100)
        assert counts.get(True, 0) >= least and counts.get(False, 0) >= least, counts


def test_a_module_that_computes_something_else_is_caught(tmp_path):
    """Break the generated code once (an atom's θ off by a relative 1e-9, a comparison flipped)
    and the differential check finds it."""
    path = ROOT / "models" / "slc.mx"
    compiled = compile_file(path)
    source = module_source(compiled)
    rng = np.random.default_rng(7)
    columns = _columns_for(compiled, "slc", rng)
    mutations = {
        "scaled": ("_t3 = A - apost\n", "_t3 = (A - apost) * (1.0 + 1e-9)\n"),
        "flipped": ("(_t1 >= 0.0) & (_t2 >= 0.0)", "(_t1 <= 0.0) & (_t2 >= 0.0)"),
    }
    for name, (old, new) in mutations.items():
        assert old in source
        mutated = tmp_path / f"slc_mutated_{name}.py"
        mutated.write_text(source.replace(old, new), encoding="utf-8")
        module = import_path(mutated)
        assert disagreements(module, compiled, "slc", columns), name


def test_an_unscaled_tree_is_what_the_reference_reads():
    """The reference reads Q trees without scaling; a scaled one is refused, not guessed."""
    tree = ast.Scaled("C", ast.Leaf(ast.Var("x"), 0))
    with pytest.raises(TypeError):
        exact.robustness(tree, {"x": 1.0})
