"""Hand-written numba kernels the compiler benchmark measures the generated batch code against.

`robot_reference_kernel` computes Q(robot) of `models/robot_obstacle.mx` (Def. 2 as
docs/semantics.md reads it) row by row, written from the formula:

* the eight frame equalities `xpost = x`, ..., `yopost = yo`, `tpost = 0` open every one of the
  three disjuncts in the same order, and "equalities first" makes the first violated one decide
  a conjunction (Q = -|θ|). So they decide the whole disjunction once: if one is violated,
  Q = -|θ| of the first; if all hold, Q is the max of what follows them in each disjunct;
* brake: `apost = -b` then `wpost = 0`, both guards;
* stand still: `v = 0`, `apost = 0`, `wpost = 0`, all guards;
* curve: the guard `wpost = kpost_0 * v`, then min(apost + b, A - apost, kpost_0 + kmax,
  kmax - kpost_0, max(|x - xo| - S, |y - yo| - S)) with S the stopping distance.

No silent NaN, as cheaply as a hand-written loop would do it: every atom's θ (each argument is
in one) must be finite, or the row is counted; the kernel returns the count of such rows (the
generated kernel returns the first one, which it finds only when there is one: the same single
pass over the data). The parameters are compile-time constants, as in the slc reference.
"""

from __future__ import annotations

import math

import numba

# models/robot_obstacle.mx's parameters (the test holds them to the generated module's)
A_ROBOT, B_ROBOT, EP_ROBOT, KMAX_ROBOT = 1.0, 2.0, 0.05, 2.0
ROBOT_ARGUMENTS = (
    "x",
    "y",
    "dx",
    "dy",
    "v",
    "xo",
    "yo",
    "xpost",
    "ypost",
    "dxpost",
    "dypost",
    "vpost",
    "wpost",
    "xopost",
    "yopost",
    "apost",
    "tpost",
    "kpost_0",
)

_INF = math.inf


# compiled on its first call (19 C-contiguous float64 arrays), not when bench_compiler is imported
@numba.njit(cache=False, error_model="numpy")
def robot_reference_kernel(
    x,
    y,
    dx,
    dy,
    v,
    xo,
    yo,
    xpost,
    ypost,
    dxpost,
    dypost,
    vpost,
    wpost,
    xopost,
    yopost,
    apost,
    tpost,
    kpost_0,
    out,
):
    bad = 0
    for i in range(out.shape[0]):
        vi, ai, wi, ki = v[i], apost[i], wpost[i], kpost_0[i]
        # the frame, in the written order
        f0 = xpost[i] - x[i]
        f1 = ypost[i] - y[i]
        f2 = dxpost[i] - dx[i]
        f3 = dypost[i] - dy[i]
        f4 = vpost[i] - vi
        f5 = xopost[i] - xo[i]
        f6 = yopost[i] - yo[i]
        f7 = tpost[i]
        brake = ai + B_ROBOT  # apost - (-b)
        turn = wi - ki * vi
        s = vi * vi / (2.0 * B_ROBOT) + (A_ROBOT / B_ROBOT + 1.0) * (
            A_ROBOT / 2.0 * EP_ROBOT * EP_ROBOT + EP_ROBOT * vi
        )
        gap_x = abs(x[i] - xo[i]) - s
        gap_y = abs(y[i] - yo[i]) - s
        if f0 != 0.0:
            q = -abs(f0)
        elif f1 != 0.0:
            q = -abs(f1)
        elif f2 != 0.0:
            q = -abs(f2)
        elif f3 != 0.0:
            q = -abs(f3)
        elif f4 != 0.0:
            q = -abs(f4)
        elif f5 != 0.0:
            q = -abs(f5)
        elif f6 != 0.0:
            q = -abs(f6)
        elif f7 != 0.0:
            q = -abs(f7)
        else:
            first = -abs(wi) if brake == 0.0 else -abs(brake)
            if vi != 0.0:
                second = -abs(vi)
            elif ai != 0.0:
                second = -abs(ai)
            else:
                second = -abs(wi)
            if turn != 0.0:
                third = -abs(turn)
            else:
                third = min(
                    min(min(brake, A_ROBOT - ai), min(ki + KMAX_ROBOT, KMAX_ROBOT - ki)),
                    max(gap_x, gap_y),
                )
            q = max(max(first, second), third)
        out[i] = q
        finite = (
            (abs(f0) < _INF)
            & (abs(f1) < _INF)
            & (abs(f2) < _INF)
            & (abs(f3) < _INF)
            & (abs(f4) < _INF)
            & (abs(f5) < _INF)
            & (abs(f6) < _INF)
            & (abs(f7) < _INF)
            & (abs(vi) < _INF)
            & (abs(ai) < _INF)
            & (abs(wi) < _INF)
            & (abs(brake) < _INF)
            & (abs(A_ROBOT - ai) < _INF)
            & (abs(turn) < _INF)
            & (abs(ki + KMAX_ROBOT) < _INF)
            & (abs(KMAX_ROBOT - ki) < _INF)
            & (abs(gap_x) < _INF)
            & (abs(gap_y) < _INF)
        )
        bad += not finite
    return bad
