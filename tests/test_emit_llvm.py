"""The llvmlite back end (`dlreward.compiler.backends.llvm.emit`) against two independent
computations.

* The numba module of the same source (`dlreward.compile_source`): its batch kernels
  (`_<fn>_kernel`, which fill an array and return the first bad row, or for Q how many rows came
  out NaN) are called with the same
  columns and parameters, and the outputs must be equal **to 0 ulp** (bit patterns, so that a
  -0.0 for 0.0 fails too) on every row the numba kernel writes, and the bad row must be the same
  row. 0 ulp and not a tolerance: both evaluate the same IEEE operations in the same order
  (docs/semantics.md "Lemma 1 and Corollary 1"), so any difference is a different computation.
* The exact reference (`dlreward.compiler.checks.exact`): the verdict wherever the reference decides
  it, Q inside the reference's interval (docs/semantics.md "The exact reference").

States mix uniform values with small integers and copies of other columns, so that equalities
(`xpost = x`), ties between min/max operands and θ = 0 occur, where the first-of-equal rule,
signed zeros and `>=` against `>` are decided.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

import dlreward
from dlreward.compiler import compile_file, compile_text
from dlreward.compiler.backends.llvm.emit import (
    MODES,
    Unsupported,
    compile_llvm,
    emit_ir,
    lower_outputs,
)
from dlreward.compiler.backends.names import python_name
from dlreward.compiler.checks import exact
from dlreward.compiler.language import ast
from dlreward.compiler.language.traversal import distinct_atoms, walk

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from bench_compiler import synthetic_text  # noqa: E402

MODELS = sorted((ROOT / "models").glob("*.mx"))
ROLE = {"robustness": "robustness", "verdict": "verdict", "deciding": "deciding_atom"}


def mixed_states(count: int, rows: int, seed: int) -> list:
    """Columns of uniform values, with small integers, zeros of both signs and copies of
    another column's value in the same row mixed in."""
    rng = np.random.default_rng(seed)
    columns = [rng.uniform(-10.0, 10.0, rows) for _ in range(count)]
    for j, column in enumerate(columns):
        small = rng.random(rows) < 0.25
        column[small] = rng.integers(-3, 4, small.sum())
        zeros = rng.random(rows) < 0.03
        column[zeros] = -0.0
        if j:
            copy = rng.random(rows) < 0.35
            source = rng.integers(0, j, rows)
            column[copy] = np.array(
                [columns[s][i] for s, i in zip(source[copy], np.nonzero(copy)[0], strict=True)]
            )
    return [np.ascontiguousarray(c) for c in columns]


def numba_kernel(module, function: str, mode: str, columns, parameters):
    """(out, first bad row) of the numba module's batch kernel."""
    kernel = getattr(module, f"_{function}_kernel")
    dtype = {"robustness": np.float64, "verdict": np.bool_, "deciding": np.int64}[mode]
    out = np.zeros(columns[0].shape[0], dtype=dtype)
    bad = int(kernel(*columns, *parameters, out))
    if dtype is np.float64:  # a float kernel counts its NaN rows; the first is the bad one
        bad = int(np.flatnonzero(np.isnan(out))[0]) if bad else -1
    return out, bad


def assert_same(mode: str, ours, theirs, what: str):
    (out, bad), (expected, expected_bad) = ours, theirs
    assert bad == expected_bad, f"{what} {mode}: first bad row {bad}, numba {expected_bad}"
    written = slice(None) if mode == "robustness" or bad < 0 else slice(0, bad)
    a, b = out[written], expected[written]
    if mode == "robustness":
        a, b = a.view(np.int64), b.view(np.int64)  # bit patterns: 0 ulp, signed zeros
    differ = np.nonzero(a != b)[0]
    assert differ.size == 0, (
        f"{what} {mode}: {differ.size} rows differ, first row "
        f"{differ[0]}: {out[differ[0]]!r} vs numba {expected[differ[0]]!r}"
    )


def compare_monitor(compiled, module, name: str, columns, what: str, **options):
    monitor = compile_llvm(compiled, name, **options)
    functions = module.MONITORS[name]["functions"]
    parameters = [module.PARAMETERS[p] for p in monitor.parameters]
    for mode in MODES:
        ours = monitor.run(mode, columns, {})
        theirs = numba_kernel(module, functions[ROLE[mode]], mode, columns, parameters)
        assert_same(mode, ours, theirs, what)
    return monitor


# ------------------------------------------------------------- synthetic monitors


@pytest.mark.parametrize("atoms", [10, 40])
def test_synthetic_monitor_equals_numba(atoms):
    text = synthetic_text(atoms)
    compiled = compile_text(text, f"synthetic{atoms}.mx")
    module = dlreward.compile_source(text, f"synthetic{atoms}.mx")
    # 1,003 rows: 250 vectors of 4 and a tail of 3; small chunks, so that values cross chunks
    count = len(compiled.monitors["m"].monitor.arguments)
    columns = mixed_states(count, 1003, atoms)
    compare_monitor(compiled, module, "m", columns, f"synthetic {atoms}", chunk_ops=37)
    compare_monitor(compiled, module, "m", columns, f"synthetic {atoms} width 8", width=8)


def test_synthetic_monitor_against_exact_reference():
    compiled = compile_text(synthetic_text(30), "synthetic30.mx")
    cm = compiled.monitors["m"]
    monitor = compile_llvm(compiled, chunk_ops=50)
    arguments = cm.monitor.arguments
    columns = mixed_states(len(arguments), 150, 7)
    q = monitor.robustness_batch(*columns)
    verdict = monitor.verdict_batch(*columns)
    reference = exact.MonitorReference(cm.normal, cm.robustness)
    decided = 0
    for row in range(150):
        state = {a: float(columns[j][row]) for j, a in enumerate(arguments)}
        holds, interval = reference.evaluate(state)
        assert interval.contains(q[row]), (row, q[row], interval)
        if holds is not None:
            decided += 1
            assert bool(verdict[row]) == holds, row
    assert decided > 100


POWERS = """state x, y, z;
monitor m = x^0.5 >= 1.5 & y^(2/3) - x >= 0.25 | x^(-3) + y^5 > z^1.5
          | abs(x)^y <= 2 & exp(y) - sqrt(abs(z)) >= 1 | x^2^0.5 >= y & z^(-1/3) <= x
          | (x / 3)^70000 >= 0 | min(x, y, z) = max(y, z) | x / (y - z) > 1;
"""


@pytest.mark.parametrize("options", [{}, {"opt": 1}, {"width": 8}])
def test_powers_and_functions_equal_numba(options):
    """Integer powers (numba's unrolled multiplications, 1/x^n, pow beyond 2^16), real roots
    of odd denominators, other real powers, exp, sqrt, abs, n-ary min/max, a division; with
    and without LLVM's IR passes (which rewrite some pow calls)."""
    compiled = compile_text(POWERS, "powers.mx")
    module = dlreward.compile_source(POWERS, "powers.mx")
    rng = np.random.default_rng(1)
    columns = [np.ascontiguousarray(rng.uniform(0.01, 3, 20_003)) for _ in range(3)]
    columns[2][10_000::7] *= -1  # negative z: no real z^1.5, the row is bad
    columns[1][9_990:] = columns[2][9_990:]  # y = z: x / (y - z) is infinite from row 9,990
    compare_monitor(compiled, module, "m", columns, f"powers {options}", **options)


TOLERANT = """tolerance 0.5;
param A = 2;
state x, y, z;
monitor m = xpost = x & ypost != y & z >= A | x = 0 & y = z & z - K() > 0 | !(x > y -> z < y);
"""


def test_tolerance_free_constant_and_negation_equal_numba():
    """`tolerance τ;` (θ = 0 holds when |θ| <= τ, in verdict and Q), a free constant `K()` (an
    argument), a parameter given by keyword, ¬ and → in the formula."""
    compiled = compile_text(TOLERANT, "tolerant.mx")
    module = dlreward.compile_source(TOLERANT, "tolerant.mx")
    monitor = compile_llvm(compiled)
    assert "K" in monitor.arguments and monitor.parameters == ("A",)
    columns = mixed_states(len(monitor.arguments), 3_001, 4)
    for column in columns[1:]:  # nearly equal values, within and beyond the tolerance
        column[::3] = columns[0][::3] + np.round(
            np.random.default_rng(0).uniform(-1, 1, column[::3].size), 1
        )
    functions = module.MONITORS["m"]["functions"]
    for mode in MODES:
        ours = monitor.run(mode, columns, {"A": 1.5})
        theirs = numba_kernel(module, functions[ROLE[mode]], mode, columns, [1.5])
        assert_same(mode, ours, theirs, "tolerance")


CONSTANTS = """state x, y;
param eps = 0.1;
monitor m = x >= 0 & eps >= 0 & y - 1 > 0 | x < -1 & eps - 1 > 0;
"""


def test_conjuncts_over_constants_are_guarded_as_numba_guards_them():
    """`eps >= 0` as a guard on θ >= 0, not an equality (docs/semantics.md, "Conjuncts over
    constants"), with eps passed so that it holds, is on its boundary and fails."""
    compiled = compile_text(CONSTANTS, "constants.mx")
    module = dlreward.compile_source(CONSTANTS, "constants.mx")
    monitor = compile_llvm(compiled)
    columns = mixed_states(len(monitor.arguments), 2_001, 5)
    functions = module.MONITORS["m"]["functions"]
    for eps in (0.1, 0.0, -0.5, 2.0):
        for mode in MODES:
            ours = monitor.run(mode, columns, {"eps": eps})
            theirs = numba_kernel(module, functions[ROLE[mode]], mode, columns, [eps])
            assert_same(mode, ours, theirs, f"constants, eps = {eps}")


# --------------------------------------------------------------------- models


def model_cases():
    for path in MODELS:
        compiled = compile_file(path)
        for name in compiled.monitors:
            yield pytest.param(path, name, id=f"{path.stem}-{name}")


@pytest.mark.parametrize("path, name", list(model_cases()))
def test_model_monitor_equals_numba(path, name):
    compiled = compile_file(path)
    module = dlreward.load(path)
    count = len(compiled.monitors[name].monitor.arguments)
    columns = mixed_states(count, 2_001, hash(name) % 1000)
    compare_monitor(compiled, module, name, columns, path.stem)


@pytest.mark.parametrize("path, name", list(model_cases()))
def test_model_monitor_against_exact_reference(path, name):
    compiled = compile_file(path)
    cm = compiled.monitors[name]
    monitor = compile_llvm(compiled, name)
    arguments = cm.monitor.arguments
    columns = mixed_states(len(arguments), 200, 3)
    q, bad_q = monitor.run("robustness", columns, {})
    verdict, bad_v = monitor.run("verdict", columns, {})
    reference = exact.MonitorReference(
        cm.normal, cm.robustness, compiled.model.parameters, compiled.model.tolerance
    )
    checked = 0
    for row in range(bad_v if bad_v >= 0 else 200):
        state = {a: float(columns[j][row]) for j, a in enumerate(arguments)}
        try:
            holds, interval = reference.evaluate(state)
        except exact.Undefined:
            continue
        if not interval.may_fail:
            assert interval.contains(q[row]), (row, q[row], interval)
        if holds is not None:
            assert bool(verdict[row]) == holds, row
            checked += 1
    assert checked > 50


def safety_cases():
    for path in MODELS:
        compiled = compile_file(path)
        for name, _safety in compiled.safeties.items():
            yield pytest.param(path, name, id=f"{path.stem}-{name}")


@pytest.mark.parametrize("path, name", list(safety_cases()))
def test_scaled_safety_reward_equals_numba(path, name):
    """Scaling functions (real roots, exp, 1/r, piecewise cases): Q of a safety reward's tree
    against the numba kernel of that safety reward, which also flags an infinite result."""
    compiled = compile_file(path)
    module = dlreward.load(path)
    safety = compiled.safeties[name]
    monitor = compile_llvm(compiled, safety.monitor, safety.tree)
    count = len(monitor.arguments)
    columns = mixed_states(count, 1_001, 11)
    parameters = [module.PARAMETERS[p] for p in monitor.parameters]
    out, bad = monitor.run("robustness", columns, {})
    expected, _ = numba_kernel(module, python_name(name), "robustness", columns, parameters)
    # numba's kernel for a safety reward adds (Q - Q): NaN where Q is infinite, which ours is
    finite = ~np.isnan(expected)
    assert np.array_equal(out[finite].view(np.int64), expected[finite].view(np.int64))
    assert np.all(np.isnan(out[~finite]) | np.isinf(out[~finite]))
    assert finite.sum() > 500


# ------------------------------------------------------------------ bad rows


@pytest.mark.parametrize("rows", [[0], [6], [1001], [2, 3, 700], [998, 999, 1000]])
def test_nan_rows_reported_at_the_right_index(rows):
    path = ROOT / "models" / "slc.mx"
    compiled = compile_file(path)
    module = dlreward.load(path)
    columns = mixed_states(6, 1002, 5)
    for k, row in enumerate(rows):  # NaN, an infinity, an overflowing atom in turn
        if k % 3 == 0:
            columns[1][row] = math.nan
        elif k % 3 == 1:
            columns[4][row] = -math.inf
        else:
            columns[3][row] = 1e200  # d^2 overflows: atom 4's θ is -inf
    monitor = compare_monitor(compiled, module, "slc", columns, "slc with bad rows")
    for mode in MODES:
        with pytest.raises(ValueError, match=f"row {min(rows)}:"):
            getattr(monitor, f"{ROLE[mode]}_batch")(*columns)
    with pytest.raises(ValueError, match=f"row {min(rows)}:"):
        module.slc_robustness_batch(*columns)


def test_short_batches_and_parameters():
    """0 to 9 rows (no full vector, one and a tail) and a parameter given as a keyword."""
    path = ROOT / "models" / "slc.mx"
    compiled = compile_file(path)
    module = dlreward.load(path)
    monitor = compile_llvm(compiled)
    for rows in range(10):
        columns = mixed_states(6, rows, rows)
        for mode in MODES:
            assert_same(
                mode,
                monitor.run(mode, columns, {"B": 2.5}),
                numba_kernel(
                    module,
                    module.MONITORS["slc"]["functions"][ROLE[mode]],
                    mode,
                    columns,
                    [3.0, 2.5, 0.1],
                ),
                f"{rows} rows",
            )
    with pytest.raises(ValueError, match="parameter A"):
        monitor.robustness_batch(*mixed_states(6, 4, 0), A=math.inf)


# ----------------------------------------------------------------- refusals


def test_unsupported_nodes_are_refused():
    compiled = compile_file(ROOT / "models" / "slc.mx")
    unknown_function = ast.Leaf(ast.Call("log", (ast.Var("v"),)), 0)
    with pytest.raises(Unsupported, match="function log"):
        emit_ir(compiled, tree=unknown_function)
    unresolved = ast.Leaf(ast.Ref("v"), 0)
    with pytest.raises(Unsupported, match="Ref"):
        emit_ir(compiled, tree=unresolved)


@ast.node
class Softmin(ast.Min):
    """Not an AST type: a min of some other meaning, which must not pass for a `Min`."""


@ast.node
class Xor(ast.Or):
    """Not an AST type either, in a formula."""


@ast.node
class Mystery(ast.Node):
    """A node type of no tree at all."""


def test_walks_refuse_node_types_without_a_rule():
    """The streaming walks dispatch on the exact type, as `traversal.Walker` does: a node type
    without a rule (a subclass of a known one included) is refused, so that the family falls
    back to numba, instead of being lowered as the type it derives from."""
    compiled = compile_file(ROOT / "models" / "slc.mx")
    cm = compiled.monitors["slc"]
    a, b, c = [n for n in walk(cm.robustness, leaves=ast.TERM_TYPES) if isinstance(n, ast.Leaf)][:3]
    for tree, name in [
        (ast.Max((a, Softmin((b, c)))), "Softmin"),
        (ast.Min((a, ast.Guard(b.term, b.atom_id, c, Mystery()))), "Mystery"),
    ]:
        for mode in ("robustness", "deciding"):
            with pytest.raises(Unsupported, match=f"a {name} in a robustness tree"):
                emit_ir(compiled, tree=tree, mode=mode)
    first, second, third = distinct_atoms(cm.normal)[:3]
    formula = ast.And((first, Xor((second, third))))
    with pytest.raises(Unsupported, match="a Xor in a normalised formula"):
        lower_outputs(compiled, "slc", cm.robustness, [("verdict", "verdict", formula)])
