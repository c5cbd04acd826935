"""One monitor, every RL stack (issue 9): the JAX and PyTorch targets against the numba module.

Same semantics on every target: on solver-found and random states of every model, the three
modules' verdicts agree wherever the exact reference decides the verdict, and every target's Q
and rewards lie where the reference says (the float64 error bound of the term). Then what each
target promises of its own: JAX under jit, vmap and grad (no NaN gradient at a boundary), the
validity flag instead of an exception; PyTorch on float32 and float64, broadcasting, its
ValueError naming the row and the culprit.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from differential import random_columns, reference_at
from shipped import shipped_module

import dlreward
from dlreward.compiler import compile_file
from dlreward.compiler.checks.solver import solver_states

jax = pytest.importorskip("jax")
torch = pytest.importorskip("torch")
jax.config.update("jax_enable_x64", True)
jnp = jax.numpy

ROOT = Path(__file__).resolve().parents[1]
MODELS = sorted(p.stem for p in (ROOT / "models").glob("*.mx"))
ROWS = 2000


def modules(model: str):
    path = ROOT / "models" / f"{model}.mx"
    return (
        shipped_module(model),
        dlreward.load(path, target="jax"),
        dlreward.load(path, target="torch"),
        compile_file(path),
    )


def states(compiled, monitor, numba_module):
    cm = compiled.monitors[monitor]
    count = len(cm.monitor.arguments)
    solved = [
        s.values
        for s in solver_states(cm, compiled.model.parameters, compiled.model.tolerance).states
    ]
    table = np.vstack(
        [
            np.array(solved, dtype=np.float64).reshape(-1, count),
            np.column_stack(random_columns(np.random.default_rng(3), count, ROWS)),
        ]
    )
    columns = [np.ascontiguousarray(table[:, k]) for k in range(count)]
    functions = numba_module.MONITORS[monitor]["functions"]
    inside = getattr(numba_module, functions["defined"] + "_batch")(*columns)
    return [c[inside] for c in columns]


def as_jax(columns):
    return [jnp.asarray(c) for c in columns]


def as_torch(columns, dtype=torch.float64):
    return [torch.as_tensor(c, dtype=dtype) for c in columns]


@pytest.mark.parametrize("model", MODELS)
def test_every_target_computes_the_same_monitor(model):
    numba_module, jax_module, torch_module, compiled = modules(model)
    for monitor, info in numba_module.MONITORS.items():
        columns = states(compiled, monitor, numba_module)
        functions = {
            role: info["functions"][role] for role in ("verdict", "robustness", "deciding_atom")
        }
        results = {}
        for name, module, convert in (
            ("numba", numba_module, None),
            ("jax", jax_module, as_jax),
            ("torch", torch_module, as_torch),
        ):
            if convert is None:
                call = {r: getattr(module, f + "_batch") for r, f in functions.items()}
                data = columns
            else:
                call = {r: getattr(module, f) for r, f in functions.items()}
                data = convert(columns)
            results[name] = {
                role: np.asarray(call[role](*data))
                for role in ("verdict", "robustness", "deciding_atom")
            }
        assert np.array_equal(results["torch"]["verdict"], results["numba"]["verdict"])
        assert np.array_equal(results["torch"]["robustness"], results["numba"]["robustness"])
        assert np.array_equal(results["torch"]["deciding_atom"], results["numba"]["deciding_atom"])
        for row in range(len(columns[0])):
            values = {n: float(c[row]) for n, c in zip(info["arguments"], columns, strict=True)}
            verdict, interval = reference_at(compiled, monitor, values)
            for name in ("numba", "jax"):
                assert interval.contains(float(results[name]["robustness"][row])), (name, values)
                if verdict is not None:
                    assert bool(results[name]["verdict"][row]) == verdict, (name, values)


@pytest.mark.parametrize("model", MODELS)
def test_every_target_computes_the_same_rewards(model):
    numba_module, jax_module, torch_module, compiled = modules(model)
    for name, info in numba_module.REWARDS.items():
        monitor = info["monitor"]
        columns = states(compiled, monitor, numba_module)
        q = getattr(
            numba_module, numba_module.MONITORS[monitor]["functions"]["robustness"] + "_batch"
        )(*columns)
        columns = [c[np.isfinite(q)] for c in columns]
        rows = len(columns[0])
        extra = (
            [np.full(rows, -0.25)]
            if info["kind"] == "logical_constraint"
            else [np.full(rows, -0.25), np.linspace(-1.0, 1.0, rows)]
        )
        function = info["functions"]["reward"]
        expected = getattr(numba_module, function + "_batch")(*columns, *extra)
        from_jax = np.asarray(getattr(jax_module, function)(*as_jax(columns + extra)))
        from_torch = getattr(torch_module, function)(*as_torch(columns + extra)).numpy()
        assert np.array_equal(from_torch, expected)
        # JAX (XLA) may contract a*b + c into one rounding: a few ulps of the terms
        scale = np.maximum(1.0, np.abs(expected))
        assert np.all(np.abs(from_jax - expected) <= 1e-12 * scale), name


def test_jax_under_jit_and_vmap_over_4096_environments():
    jax_module = dlreward.load(ROOT / "models" / "slc.mx", target="jax")
    speeds = jnp.linspace(0.0, 30.0, 4096)

    def reward(v, a):
        return jax_module.LCR(0.0, v, 13.89, 22.22, 250.0, a, -0.2)

    batched = jax.jit(jax.vmap(reward))(speeds, jnp.full(4096, 1.0))
    numba_module = dlreward.load(ROOT / "models" / "slc.mx")
    expected = numba_module.LCR_batch(0.0, np.asarray(speeds), 13.89, 22.22, 250.0, 1.0, -0.2)
    np.testing.assert_allclose(np.asarray(batched), expected, rtol=0, atol=1e-12)
    # parameters are arguments: traced under jit, a different A changes the result
    slow = jax.jit(lambda a: jax_module.slc_robustness(0.0, 10.0, 13.89, 22.22, 250.0, 1.0, A=a))
    assert float(slow(3.0)) == 2.0 and float(slow(1.5)) == 0.5


@pytest.mark.parametrize("function", ["slc_robustness", "speed_emphasis", "LCRS", "PBRS"])
def test_jax_gradients_are_finite_at_the_boundaries(function):
    """Where an atom is tight (v = vdes, a+ = -B), where a scaling case switches (vdes - v = 0
    and -1 for C1, C2), the gradient exists and is not NaN."""
    jax_module = dlreward.load(ROOT / "models" / "slc.mx", target="jax")
    extra = {"LCRS": (-0.2,), "PBRS": (-0.2, 0.3)}.get(function, ())
    call = getattr(jax_module, function)
    gradient = jax.grad(lambda *state: call(*state, *extra), argnums=tuple(range(6)))
    for v in (13.0, 13.0 - 1e-12, 14.0, 12.0, 12.5, 13.5, 13.0 + 1e-9):
        for apost in (-3.0, 0.0, 1.0, 3.0):
            grads = gradient(0.0, v, 13.0, 22.0, 250.0, apost)
            assert all(math.isfinite(float(g)) for g in grads), (v, apost, grads)


def test_jax_scaling_functions_have_finite_gradients_everywhere():
    module = dlreward.compile_source(
        'import "scalings.mx";\nstate x;\nmonitor m = x > 0;\n'
        "scaling C1(r) = r if r > 0, r^(1/3) if 0 >= r & r > -1, "
        "r^3 otherwise;\n",
        "grads.mx",
        target="jax",
    )
    for name in ("C1", "strong_penalty", "boundary_preference", "distance_preference"):
        derivative = jax.grad(getattr(module, name))
        for r in (-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 30.0, 1e6):
            assert math.isfinite(float(derivative(r))), (name, r)
        # d/dr 1/r at 1e-300 is -1e600: beyond float64, but an infinity, not a NaN
        assert not math.isnan(float(derivative(1e-300))), name
    # the value is the numba module's
    numba_module = dlreward.compile_source(
        'import "scalings.mx";\nstate x;\nmonitor m = x > 0;\n', "grads.mx"
    )
    for r in (-2.0, -0.5, 0.0, 0.5, 2.0):
        assert float(module.boundary_preference(r)) == numba_module.boundary_preference(r)


def test_jax_reports_validity_instead_of_raising():
    module = dlreward.compile_source(
        "state x, y;\nmonitor m = 1/(x - y) > 0;\n"
        "reward R = logical_constraint(Q(m), delta = 1);\n",
        "validity.mx",
        target="jax",
    )
    value, valid = module.m_robustness_checked(jnp.array([2.0, 1.0, jnp.nan]), 1.0)
    assert np.asarray(valid).tolist() == [True, False, False]
    assert float(value[0]) == 1.0
    reward, valid = module.R_checked(2.0, 1.0, jnp.inf)
    assert not bool(valid)
    assert np.asarray(module.m_defined(jnp.array([2.0, 1.0]), 1.0)).tolist() == [True, False]


def test_torch_float32_float64_and_broadcasting():
    module = dlreward.load(ROOT / "models" / "slc.mx", target="torch")
    numba_module = dlreward.load(ROOT / "models" / "slc.mx")
    speeds = np.linspace(0.0, 30.0, 4096)
    for dtype in (torch.float32, torch.float64):
        v = torch.as_tensor(speeds, dtype=dtype)
        q = module.slc_robustness(0.0, v, 13.89, 22.22, 250.0, 1.0)  # floats broadcast
        assert q.dtype == dtype and q.shape == (4096,)
        expected = numba_module.slc_robustness_batch(
            0.0,
            speeds.astype(np.float32 if dtype == torch.float32 else np.float64).astype(np.float64),
            13.89,
            22.22,
            250.0,
            1.0,
        )
        tolerance = 0.0 if dtype == torch.float64 else 1e-4 * 250
        np.testing.assert_allclose(q.double().numpy(), expected, rtol=0, atol=tolerance)
    batch = torch.zeros(8, 1, dtype=torch.float64) + torch.arange(4, dtype=torch.float64)
    assert module.slc_verdict(0.0, batch, 13.89, 22.22, 250.0, 1.0).shape == (8, 4)
    if torch.cuda.is_available():  # pragma: no cover - CI has no GPU
        on_gpu = module.slc_robustness(0.0, v.cuda(), 13.89, 22.22, 250.0, 1.0)
        assert on_gpu.device.type == "cuda"


def test_torch_raises_like_numba_and_can_be_told_not_to():
    module = dlreward.load(ROOT / "models" / "slc.mx", target="torch")
    v = torch.tensor([10.0, math.nan, 12.0], dtype=torch.float64)
    with pytest.raises(ValueError, match=r"^slc_robustness: row 1: slc: argument v is NaN"):
        module.slc_robustness(0.0, v, 13.89, 22.22, 250.0, 1.0)
    unchecked = module.slc_robustness(0.0, v, 13.89, 22.22, 250.0, 1.0, check=False)
    assert math.isnan(float(unchecked[1])) and float(unchecked[0]) == 2.0
    assert module.slc_defined(0.0, v, 13.89, 22.22, 250.0, 1.0).tolist() == [True, False, True]
    false_monitor = dlreward.compile_source(
        "state x;\nmonitor m = x > 0 & false;\nreward R = logical_constraint(Q(m));\n",
        "false_torch.mx",
        target="torch",
    )
    with pytest.raises(ValueError, match="R: row 0: R: the reward is infinite"):
        false_monitor.R(torch.tensor([1.0]), torch.tensor([0.0]))
