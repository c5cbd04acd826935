"""`dlreward plot` (issue 31): the picture says what the monitor says.

The Q = 0 line is taken from the drawn matplotlib contour and checked against the verdict, which
the test computes itself on states it builds itself (e = p + value, p ≠ 0, so that a slice that
set e to the axis value would be found): by Lemma 1 the verdict changes across the line and
nowhere else, so every vertex of the line must have both verdicts within one grid cell of it,
and every change of verdict between neighbouring grid points must have the line within one cell.
The deciding atoms' labels must name the atom that the scalar `slc_deciding_atom` gives at the
label's point; which atoms decide where in this slice is worked out by hand below. Both checks
are shown to fail on a picture whose field is moved or whose label is wrong."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import dlreward

matplotlib = pytest.importorskip("matplotlib")
from dlreward import plot  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SLC = ROOT / "models" / "slc.mx"
# a slice of slc over (v, e - p): A = B = 3, eps = 0.1, a+ = 1 (accelerating), d = 0
AT = {"p": 100.0, "vdes": 13.89, "d": 0.0, "apost": 1.0}
X_RANGE, Y_RANGE, POINTS = (-2.0, 20.0), (-10.0, 80.0), (111, 91)


@pytest.fixture(scope="module")
def slc():
    return dlreward.load(SLC)


@pytest.fixture(scope="module")
def drawn(slc):
    return plot.picture(
        slc,
        "v",
        "e-p",
        AT,
        X_RANGE,
        Y_RANGE,
        reward="LCR",
        reward_arguments={"goal_reward": -0.2},
        points=POINTS,
    )


def grid():
    """The test's own grid: the same ranges and point counts as the picture's."""
    return np.linspace(*X_RANGE, POINTS[0]), np.linspace(*Y_RANGE, POINTS[1])


def verdicts(slc, v, gap):
    """slc's verdict at states built here: v, e = p + gap, the rest from AT."""
    v, gap = np.broadcast_arrays(np.asarray(v, float), np.asarray(gap, float))
    v, gap = v.ravel(), gap.ravel()
    full = np.full(v.shape, 1.0)
    return slc.slc_verdict_batch(
        AT["p"] * full, v, AT["vdes"] * full, AT["d"] * full, AT["p"] + gap, AT["apost"] * full
    )


def misplaced_vertices(slc, picture) -> list:
    """The vertices of the drawn Q = 0 line with one verdict only within one grid cell."""
    xs, ys = grid()
    dx, dy = xs[1] - xs[0], ys[1] - ys[0]
    vertices = np.concatenate(
        [path.vertices for path in picture.contour.get_paths() if len(path.vertices)]
    )
    bad = []
    for x, y in vertices:
        near_x = xs[np.abs(xs - x) <= dx * 1.0001]
        near_y = ys[np.abs(ys - y) <= dy * 1.0001]
        gx, gy = np.meshgrid(near_x, near_y)
        seen = set(verdicts(slc, gx, gy).tolist())
        if seen != {True, False}:
            bad.append((float(x), float(y)))
    return bad


def unmarked_changes(slc, picture) -> list:
    """Neighbouring grid points of different verdicts with no vertex of the line within one
    grid cell of the midpoint between them."""
    xs, ys = grid()
    dx, dy = xs[1] - xs[0], ys[1] - ys[0]
    gx, gy = np.meshgrid(xs, ys)
    verdict = verdicts(slc, gx, gy).reshape(gx.shape)
    vertices = np.concatenate(
        [path.vertices for path in picture.contour.get_paths() if len(path.vertices)]
    )
    midpoints = []
    i, j = np.nonzero(verdict[:, 1:] != verdict[:, :-1])
    midpoints += list(zip((xs[j] + xs[j + 1]) / 2, ys[i], strict=True))
    i, j = np.nonzero(verdict[1:, :] != verdict[:-1, :])
    midpoints += list(zip(xs[j], (ys[i] + ys[i + 1]) / 2, strict=True))
    assert midpoints, "the slice has no change of verdict: it tests nothing"
    return [
        (float(x), float(y))
        for x, y in midpoints
        if not np.any((np.abs(vertices[:, 0] - x) <= dx) & (np.abs(vertices[:, 1] - y) <= dy))
    ]


def wrong_labels(slc, picture) -> list:
    """Labels whose atom is not the one slc_deciding_atom (scalar) gives at their point, or
    whose text is not that atom's source text."""
    wrong = []
    for label in picture.labels:
        atom = slc.slc_deciding_atom(
            AT["p"], label.x, AT["vdes"], AT["d"], AT["p"] + label.y, AT["apost"]
        )
        if atom != label.atom or label.text != f"{atom}: {slc.slc_ATOMS[atom]}":
            wrong.append(label)
    return wrong


def test_the_zero_line_lies_where_the_verdict_changes_and_everywhere_it_does(slc, drawn):
    assert drawn.contour is not None
    assert misplaced_vertices(slc, drawn) == []
    assert unmarked_changes(slc, drawn) == []


def test_the_check_finds_a_moved_field(slc, drawn):
    # Q + 1 changes sign one unit of Q away from where the verdict changes
    moved = plot.draw(plot.offset(drawn.slice, 1.0))
    assert len(misplaced_vertices(slc, moved)) > 0.5 * sum(
        len(p.vertices) for p in moved.contour.get_paths()
    )


def test_the_labels_name_the_atoms_that_decide_there(slc, drawn):
    assert wrong_labels(slc, drawn) == []
    # by hand, with A = B = 3, eps = 0.1, a+ = 1, d = 0, S = v^2/6 + 2 (0.015 + 0.1 v):
    # for 0 < v < vdes far above S the least margin of the first disjunct is A - a+ = 2
    # (atom 3); just under vdes it is vdes - v (atom 1); above vdes + 1 the second disjunct's
    # -a+ = -1 (atom 8) beats the first's vdes - v < -1; below the curve e - p = S and for
    # v < 0, the third disjunct (a+ = -B false: min(a+ + B, -(a+ + B)) = -4, atom 11) or
    # 0 <= v (atom 0) decide; near the curve, e - p > S (atom 4)
    assert {1, 3, 8, 11} <= {label.atom for label in drawn.labels}
    assert all(drawn.slice.xs[0] <= lb.x <= drawn.slice.xs[-1] for lb in drawn.labels)


def test_the_label_check_finds_a_wrong_label(slc, drawn):
    label = drawn.labels[0]
    other = next(a for a in range(len(slc.slc_ATOMS)) if a != label.atom)
    broken = dataclasses.replace(
        drawn,
        labels=[dataclasses.replace(label, atom=other, text=f"{other}: {slc.slc_ATOMS[other]}")],
    )
    assert wrong_labels(slc, broken) == broken.labels


def test_the_slice_sets_a_difference_axis_from_its_base(slc, drawn):
    s = drawn.slice
    xs, ys = grid()
    assert np.array_equal(s.xs, xs) and np.array_equal(s.ys, ys)
    gx, gy = np.meshgrid(xs, ys)
    assert np.array_equal(s.columns["e"], (AT["p"] + gy).ravel())
    assert np.array_equal(s.columns["v"], gx.ravel())
    assert np.all(s.columns["p"] == AT["p"]) and s.fixed == AT
    # the verdict the picture holds is the one computed here
    assert np.array_equal(s.verdict.ravel(), verdicts(slc, gx, gy))
    # LCR, Def. 3: R_G where the monitor holds, R_G + min(Q, 0) - 1 elsewhere
    expected = np.where(s.verdict, -0.2, -0.2 + np.minimum(s.q, 0.0) - 1.0)
    assert np.allclose(s.reward, expected, rtol=0, atol=1e-12)


def test_an_axis_may_be_the_difference_with_the_other_axis(slc):
    s = plot.compute_slice(
        slc,
        "p",
        "e-p",
        {"v": 5.0, "vdes": 13.89, "d": 0.0, "a+": 1.0},
        (0.0, 10.0),
        (0.0, 30.0),
        points=(3, 4),
    )
    gx, gy = np.meshgrid(np.linspace(0, 10, 3), np.linspace(0, 30, 4))
    assert np.array_equal(s.columns["e"], (gx + gy).ravel())
    assert s.fixed == {"v": 5.0, "vdes": 13.89, "d": 0.0, "apost": 1.0}


@pytest.mark.parametrize(
    "x, y, at, message",
    [
        ("v", "e-q", AT, "q is no argument of the monitor"),
        ("vv", "e-p", AT, "did you mean v?"),
        ("v", "v", AT, "both set v"),
        ("v", "e-e", AT, "the difference of an argument with itself"),
        ("v", "e-p", {"p": 0.0}, "--at is missing vdes, d, apost"),
        ("v", "e-p", {**AT, "w": 1.0}, "names no state variable"),
    ],
)
def test_a_bad_axis_or_state_is_a_user_error(slc, x, y, at, message):
    with pytest.raises(dlreward.MxError, match=message.replace("?", r"\?")):
        plot.compute_slice(slc, x, y, at, points=(3, 3))


def test_the_default_range_is_around_the_value_at_gives():
    assert plot.default_range(plot.Axis("v", "v"), {"v": 10.0}) == (0.0, 20.0)
    assert plot.default_range(plot.Axis("e-p", "e", "p"), {"e": 250.0, "p": 50.0}) == (0.0, 400.0)
    assert plot.default_range(plot.Axis("v", "v"), {}) == (-10.0, 10.0)
    assert plot.default_range(plot.Axis("v", "v"), {"v": 0.25}) == (-0.75, 1.25)
