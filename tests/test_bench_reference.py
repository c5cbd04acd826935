"""The benchmark's hand-written Q(robot) kernel and the generated `robot_robustness_batch` agree.

`benchmarks/bench_compiler.py` reports the generated batch over the hand-written kernel of
`benchmarks/hand_kernels.py` as a speed ratio; that ratio means something only if both compute
the same Q, and flag the same rows as not finite. Each is written independently (the kernel from
the formula and docs/semantics.md, the module by the compiler), so a slip in either fails here:
10^5 states in the range the benchmark times, plus states built to reach every branch of the
formula (the frame equalities holding up to each position, each disjunct's own guards holding
or not, exact zeros and signed zeros), plus non-finite and overflowing rows.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from shipped import shipped_module

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import hand_kernels  # noqa: E402
from hand_kernels import ROBOT_ARGUMENTS, robot_reference_kernel  # noqa: E402

FRAME = (
    ("xpost", "x"),
    ("ypost", "y"),
    ("dxpost", "dx"),
    ("dypost", "dy"),
    ("vpost", "v"),
    ("xopost", "xo"),
    ("yopost", "yo"),
    ("tpost", None),
)


@pytest.fixture(scope="module")
def robot():
    return shipped_module("robot_obstacle")


def _hand(columns: dict) -> tuple:
    out = np.empty(len(columns["x"]))
    arrays = [np.ascontiguousarray(columns[n]) for n in ROBOT_ARGUMENTS]
    # numba types a dispatcher's __call__ without arguments
    bad = robot_reference_kernel(*arrays, out)  # type: ignore[call-arg]
    return out, bad


def _generated(robot, columns: dict) -> np.ndarray:
    return robot.robot_robustness_batch(*[columns[n] for n in ROBOT_ARGUMENTS])


def _bench_range(n: int, seed: int) -> dict:
    """What `wide_figures` times: every argument uniform in [-10, 10]."""
    rng = np.random.default_rng(seed)
    return {name: rng.uniform(-10, 10, n) for name in ROBOT_ARGUMENTS}


def _branches(n: int, seed: int) -> dict:
    """States that reach every branch: the frame holds up to a random position (all of it in
    about half the rows), then each disjunct's guards hold or not, with exact and signed zeros."""
    rng = np.random.default_rng(seed)
    c = {name: rng.uniform(-10, 10, n) for name in ROBOT_ARGUMENTS}
    c["v"] = np.where(rng.random(n) < 0.3, 0.0, rng.uniform(0.0, 10.0, n))
    c["kpost_0"] = rng.uniform(-2.5, 2.5, n)
    c["apost"] = rng.choice([-2.0, 0.0, -0.0, 1.0, 1.5, -2.5, 0.3], n)
    c["apost"] = np.where(rng.random(n) < 0.3, rng.uniform(-3, 2, n), c["apost"])
    c["wpost"] = rng.choice(["zero", "negzero", "turn", "other"], n)
    c["wpost"] = np.select(
        [c["wpost"] == "zero", c["wpost"] == "negzero", c["wpost"] == "turn"],
        [0.0, -0.0, c["kpost_0"] * c["v"]],
        rng.uniform(-3, 3, n),
    )
    # obstacle near the robot: the stopping distance decides either way
    near = rng.random(n) < 0.5
    c["xo"] = np.where(near, c["x"] + rng.uniform(-1, 1, n), c["xo"])
    c["yo"] = np.where(near, c["y"] + rng.uniform(-1, 1, n), c["yo"])
    holds_up_to = np.where(rng.random(n) < 0.5, len(FRAME), rng.integers(0, len(FRAME), n))
    for position, (post, pre) in enumerate(FRAME):
        keep = holds_up_to > position
        c[post] = np.where(keep, 0.0 if pre is None else c[pre], c[post])
    c["tpost"] = np.where((holds_up_to > 7) & (rng.random(n) < 0.5), -0.0, c["tpost"])
    return c


@pytest.mark.parametrize("states", [_bench_range, _branches], ids=["bench-range", "branches"])
def test_hand_kernel_is_the_generated_q_on_1e5_states(robot, states):
    columns = states(100_000, seed=7)
    hand, bad = _hand(columns)
    generated = _generated(robot, columns)
    assert bad == 0
    np.testing.assert_allclose(hand, generated, rtol=1e-12, atol=0.0)


def test_branch_states_reach_every_disjunct(robot):
    """The branch states are not all decided by the frame: each disjunct wins somewhere."""
    columns = _branches(100_000, seed=7)
    hand, _ = _hand(columns)
    frame = np.ones(100_000, dtype=bool)
    for post, pre in FRAME:
        frame &= columns[post] == (0.0 if pre is None else columns[pre])
    assert 0.3 < frame.mean() < 0.7
    a, w, v, k = (columns[n] for n in ("apost", "wpost", "v", "kpost_0"))
    assert (frame & (a == -2.0) & (w == 0.0) & (hand == 0.0)).sum() > 100  # brake holds
    assert (frame & (v == 0.0) & (a == 0.0) & (w == 0.0) & (hand == 0.0)).sum() > 100  # stand
    curve = frame & (w == k * v) & (a >= -2.0) & (a <= 1.0) & (np.abs(k) <= 2.0)
    assert (curve & (hand > 0)).sum() > 100 and (curve & (hand < 0)).sum() > 100


def test_the_kernel_constants_are_the_models_parameters(robot):
    assert robot.PARAMETERS == {
        "A": hand_kernels.A_ROBOT,
        "b": hand_kernels.B_ROBOT,
        "ep": hand_kernels.EP_ROBOT,
        "kmax": hand_kernels.KMAX_ROBOT,
    }
    assert robot.MONITORS["robot"]["arguments"] == ROBOT_ARGUMENTS


def _edge_rows() -> list:
    base = {
        name: value for name, value in zip(ROBOT_ARGUMENTS, np.linspace(0.5, 3.0, 18), strict=True)
    }
    base.update(
        xpost=base["x"],
        ypost=base["y"],
        dxpost=base["dx"],
        dypost=base["dy"],
        vpost=base["v"],
        xopost=base["xo"],
        yopost=base["yo"],
        tpost=0.0,
        apost=0.5,
        kpost_0=1.0,
        wpost=base["v"],
    )  # the whole frame holds: every atom is computed
    rows = [dict(base)]
    for name in ROBOT_ARGUMENTS:
        for value in (math.nan, math.inf, -math.inf):
            rows.append(dict(base, **{name: value}))
    rows.append(dict(base, v=1e200, vpost=1e200))  # v^2 overflows: S is infinite
    rows.append(dict(base, x=1.5e308, xpost=1.5e308, xo=-1.5e308, xopost=-1.5e308))  # x - xo
    rows.append(dict(base, y=1.5e308, ypost=1.5e308, yo=-1.5e308, yopost=-1.5e308))  # y - yo
    rows.append(dict(base, xpost=1.7e308, x=-1.7e308))  # the first frame θ overflows
    rows.append(dict(base, v=1e300, vpost=1e300, wpost=1e300, kpost_0=1.0))
    return rows


def test_non_finite_rows_are_flagged_by_both(robot):
    """A row that makes the generated code raise is one the hand kernel counts, and only those."""
    rows = _edge_rows()
    for row in rows:
        columns = {name: np.array([value]) for name, value in row.items()}
        hand, bad = _hand(columns)
        try:
            generated = _generated(robot, columns)
        except ValueError:
            assert bad == 1, row
        else:
            assert bad == 0, row
            np.testing.assert_allclose(hand, generated, rtol=1e-12, atol=0.0)
    assert sum(1 for row in rows if any(not math.isfinite(v) for v in row.values())) == 54
    # all at once: one pass counts every bad row, the generated batch names the first
    columns = {name: np.array([row[name] for row in rows]) for name in ROBOT_ARGUMENTS}
    _, bad = _hand(columns)
    assert bad == len(rows) - 1
    with pytest.raises(ValueError, match="row 1:"):
        _generated(robot, columns)
