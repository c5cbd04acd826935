"""A conjunct over constants only guards Q instead of capping it (docs/semantics.md,
"Conjuncts over constants"): Q(c ∧ ψ) = Q(ψ) where c holds, θ_c where it fails.

Expected values are worked out by hand from that rule; Lemma 1 is checked against the verdict
written out in plain Python.
"""

from __future__ import annotations

import numpy as np
import pytest

import dlreward
from dlreward.cli import main

SOURCE = """state x, y;
param eps = 0.1;
monitor m = x >= 0 & eps >= 0 & y > 1;
monitor strict = x >= 0 & eps > 0;
monitor either = x >= 0 | eps >= 0;
monitor free = x >= 0 & A() > 0;
monitor only = x >= 0 | (eps >= 0 & eps - 1 < 0);
"""


@pytest.fixture(scope="module")
def module():
    return dlreward.compile_source(SOURCE, "constants.mx")


def test_a_constant_conjunct_that_holds_leaves_q_to_the_others(module):
    # Def. 2 read literally: min(5, 0.1, 2) = 0.1 for every state this safe
    assert module.m_robustness(5.0, 3.0) == 2.0
    assert module.m_robustness(5.0, 1.5) == 0.5
    assert module.m_robustness(-1.0, 3.0) == -1.0
    assert module.m_deciding_atom(5.0, 3.0) == 2  # y > 1, never the constant atom 1


def test_a_constant_conjunct_that_fails_is_q_itself(module):
    # a batch call's parameter is decided when it runs: eps = -0.5 fails, Q = θ = -0.5
    x, y = np.array([5.0, -1.0]), np.array([3.0, 3.0])
    assert list(module.m_robustness_batch(x, y, eps=-0.5)) == [-0.5, -0.5]
    assert list(module.m_verdict_batch(x, y, eps=-0.5)) == [False, False]
    assert list(module.m_robustness_batch(x, y, eps=0.0)) == [2.0, -1.0]  # 0 >= 0 holds
    assert list(module.m_deciding_atom_batch(x, y, eps=-0.5)) == [1, 1]


def test_a_strict_constant_conjunct_keeps_corollary_1(module):
    # strict atoms only in the failing branch: Q > 0 exactly when it holds
    assert module.MONITORS["strict"]["arguments"] == ("x",)  # the variables it reads
    assert module.strict_robustness(5.0) == 5.0
    assert module.strict_robustness_batch([5.0], eps=0.0)[0] == 0.0
    assert not module.strict_verdict_batch([5.0], eps=0.0)[0]


def test_a_constant_disjunct_is_unchanged(module):
    assert module.either_robustness(5.0) == 5.0  # max(5, 0.1)
    assert module.either_robustness(-1.0) == 0.1  # max(-1, 0.1): the disjunct holds


def test_a_free_constant_is_guarded_as_an_argument(module):
    assert module.MONITORS["free"]["arguments"] == ("x", "A")
    assert module.free_robustness(5.0, 1.0) == 5.0  # min(5, 1) by Def. 2 literally
    assert module.free_robustness(5.0, -2.0) == -2.0
    assert not module.free_verdict(5.0, -2.0)


def test_a_conjunction_of_constants_alone_keeps_the_last_one(module):
    # eps >= 0 holds, so Q(eps >= 0 & 1 - eps > 0) = Q(1 - eps > 0) = 0.9; max(-1, 0.9)
    assert module.only_robustness(-1.0) == pytest.approx(0.9, abs=1e-15)
    assert module.only_robustness_batch([-1.0], eps=-3.0)[0] == -1.0  # max(-1, -3)


def test_lemma_1_holds_for_any_parameter_value(module):
    rng = np.random.default_rng(7)
    x, y = rng.uniform(-3, 3, 4000), rng.uniform(-3, 3, 4000)
    for eps in (-1.0, -1e-9, 0.0, 1e-9, 0.1, 2.0):
        q = module.m_robustness_batch(x, y, eps=eps)
        holds = (x >= 0) & (eps >= 0) & (y > 1)  # the monitor, in plain numpy
        assert np.array_equal(module.m_verdict_batch(x, y, eps=eps), holds)
        assert not np.any((q > 0) & ~holds) and not np.any((q < 0) & holds)


@pytest.mark.parametrize("target", ["jax", "torch"])
def test_the_array_targets_guard_the_same(target):
    pytest.importorskip(target)
    module = dlreward.compile_source(SOURCE, "constants.mx", target=target)
    x, y = np.array([5.0, -1.0, 5.0]), np.array([3.0, 3.0, 1.5])
    assert [float(v) for v in module.m_robustness(x, y)] == [2.0, -1.0, 0.5]
    assert [float(v) for v in module.m_robustness(x, y, eps=-0.5)] == [-0.5, -0.5, -0.5]


def test_compile_still_warns_about_it(tmp_path, capsys):
    source = tmp_path / "constants.mx"
    source.write_text(SOURCE)
    assert main(["compile", str(source), "-o", str(tmp_path / "out.py")]) == 0
    said = capsys.readouterr().err
    assert "atom 'eps >= 0' of monitor m reads no state variable" in said
    assert "guards Q instead of capping it" in said
