"""Acceptance values for `models/slc.mx` (issue 2): formula (1) with A = B = 3, ε = 0.1, the
arguments p, v, vdes, d, e, apost; verdict, Q (Def. 2), Q with Example 4 (`speed_emphasis`) and
LCR with R_G = -0.2 (Def. 3 with δ = 1) for the issue's seven states, through `dlreward.load`,
scalar and batch forms alike. Also: deciding atoms, NaN/inf errors, parameter overrides,
`compile_source`, byte-for-byte determinism and the equality tolerance.
"""

from __future__ import annotations

import hashlib
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import dlreward
from dlreward.compiler import COMPILER_VERSION, compile_file, compile_text
from dlreward.compiler.backends.numba import module_source

ROOT = Path(__file__).resolve().parents[1]
SLC = ROOT / "models" / "slc.mx"
ARGUMENTS = ("p", "v", "vdes", "d", "e", "apost")

# state, verdict, Q, Q with Example 4, LCR with R_G = -0.2 (None: not given in the issue),
# and the atom that decides Q
ROWS = [
    ((0, 10, 13.89, 22.22, 250, 1.0), True, 2.0, 2.0, -0.2, "a+ <= A"),
    ((100, 13.89, 13.89, 22.22, 250, 0.0), True, 0.0, 0.0, -0.2, "v <= vdes"),
    ((100, 15, 13.89, 22.22, 250, 0.5), False, -0.5, -0.5, -1.7, "a+ <= 0"),
    ((450, 22.22, 22.22, 11.11, 500, -3.0), True, 16.19005, 16.19005, -0.2, "e - p <= S"),
    ((450, 22.22, 22.22, 11.11, 500, -1.9), False, -1.1, -1.1, -2.3, "a+ = -B"),
    ((212.97, 22.77, 22.22, 22.22, 268.19, 2.05), False, -0.55, -0.819321, None, "v <= vdes"),
    ((636.97, 11.52, 11.11, 22.22, 643.08, 1.38), False, -0.41, -0.742896, None, "v <= vdes"),
]
R_G = -0.2


def close(value, expected):
    """Equal to the issue's figure to 6 significant digits (or 1e-9 absolutely at 0)."""
    return value == pytest.approx(expected, rel=1e-6, abs=1e-9)


@pytest.fixture(scope="module")
def slc():
    return dlreward.load(SLC)


@pytest.fixture(scope="module")
def columns():
    table = np.array([row[0] for row in ROWS], dtype=np.float64)
    return [np.ascontiguousarray(table[:, i]) for i in range(len(ARGUMENTS))]


# ---------------------------------------------------------------- interface


def test_metadata(slc):
    assert slc.MONITORS["slc"]["arguments"] == ARGUMENTS
    assert slc.MONITORS["slc"]["pre_state"] == ARGUMENTS[:-1]
    assert slc.MONITORS["slc"]["post_state"] == ("apost",)
    assert slc.PARAMETERS == {"A": 3.0, "B": 3.0, "eps": 0.1}
    assert {k: slc.REWARDS["LCR"][k] for k in ("kind", "monitor", "delta", "gamma")} == {
        "kind": "logical_constraint",
        "monitor": "slc",
        "delta": 1.0,
        "gamma": 1.0,
    }
    assert slc.REWARDS["LCR"]["arguments"] == ARGUMENTS + ("goal_reward",)
    assert slc.MONITORS["slc"]["functions"]["verdict"] == "slc_verdict"
    assert slc.REWARDS["PBRS"]["kind"] == "potential_shaping"
    assert slc.SAFETY_REWARDS == {"speed_emphasis": "slc"}
    assert slc.COMPILER_VERSION == COMPILER_VERSION
    assert len(slc.slc_ATOMS) == 13


# -------------------------------------------------------- acceptance table


@pytest.mark.parametrize(
    "state, verdict, q, q_ex4, lcr, atom", ROWS, ids=[f"row{i + 1}" for i in range(len(ROWS))]
)
def test_acceptance_scalar(slc, state, verdict, q, q_ex4, lcr, atom):
    assert slc.slc_verdict(*state) is verdict
    assert close(slc.slc_robustness(*state), q)
    assert close(slc.speed_emphasis(*state), q_ex4)
    expected_lcr = lcr if lcr is not None else R_G + min(q, 0.0) - 1.0  # Def. 3, δ = 1
    assert close(slc.LCR(*state, R_G), expected_lcr)
    assert close(slc.LCRS(*state, R_G), R_G if verdict else R_G + min(q_ex4, 0.0) - 1.0)
    assert slc.slc_ATOMS[slc.slc_deciding_atom(*state)] == atom
    # Lemma 1: the sign of Q agrees with the verdict wherever it is not 0
    q_value = slc.slc_robustness(*state)
    assert (q_value > 0) <= verdict and (q_value < 0) <= (not verdict)


def test_acceptance_batch_agrees_with_scalar(slc, columns):
    n = len(ROWS)
    scalar = {
        "verdict": [slc.slc_verdict(*r[0]) for r in ROWS],
        "robustness": [slc.slc_robustness(*r[0]) for r in ROWS],
        "atom": [slc.slc_deciding_atom(*r[0]) for r in ROWS],
        "ex4": [slc.speed_emphasis(*r[0]) for r in ROWS],
        "lcr": [slc.LCR(*r[0], R_G) for r in ROWS],
        "lcrs": [slc.LCRS(*r[0], R_G) for r in ROWS],
    }
    verdict = slc.slc_verdict_batch(*columns)
    assert verdict.dtype == np.bool_ and verdict.shape == (n,)
    assert verdict.tolist() == scalar["verdict"] == [r[1] for r in ROWS]
    robustness = slc.slc_robustness_batch(*columns)
    assert robustness.dtype == np.float64
    assert robustness.tolist() == scalar["robustness"]
    atom = slc.slc_deciding_atom_batch(*columns)
    assert atom.dtype == np.int64 and atom.tolist() == scalar["atom"]
    assert slc.speed_emphasis_batch(*columns).tolist() == scalar["ex4"]
    assert slc.LCR_batch(*columns, R_G).tolist() == scalar["lcr"]
    assert slc.LCRS_batch(*columns, np.full(n, R_G)).tolist() == scalar["lcrs"]
    for i, (_state, _verdict_i, q, q_ex4, _, _) in enumerate(ROWS):
        assert close(robustness[i], q) and close(slc.speed_emphasis_batch(*columns)[i], q_ex4)


def test_reward_functions(slc, columns):
    """Each reward against the issue's hand-computed Q and Q with Example 4 (ROWS)."""
    for state, verdict, q, q_ex4, lcr, _ in ROWS:
        assert close(slc.LCR_robustness(*state), q)
        assert close(slc.LCRS_robustness(*state), q_ex4)
        penalty = 0.0 if verdict else min(q, 0.0) - 1.0  # Def. 3 with δ = 1
        assert close(slc.LCR_safety_reward(*state), penalty)
        assert close(slc.LCR(*state, R_G), R_G + penalty)
        if lcr is not None:
            assert close(slc.LCR(*state, R_G), lcr)
        penalty_ex4 = 0.0 if verdict else min(q_ex4, 0.0) - 1.0
        assert close(slc.LCRS(*state, R_G), R_G + penalty_ex4)
        # PBRS (Example 5, γ = 1): R' = R + Φ(s') - Φ(s), Φ = Q of the transition
        assert close(slc.PBRS_potential(*state), q)
        assert close(slc.PBRS(*state, 1.0, 0.25), 1.0 + q - 0.25)
    assert slc.PBRS_batch(*columns, 1.0, 0.25).tolist() == [
        slc.PBRS(*r[0], 1.0, 0.25) for r in ROWS
    ]
    assert slc.LCR_safety_reward_batch(*columns).tolist() == [
        slc.LCR_safety_reward(*r[0]) for r in ROWS
    ]


def test_batch_broadcasts_scalars(slc):
    p = np.array([0.0, 100.0, 200.0])
    out = slc.slc_robustness_batch(p, 10.0, 13.89, 22.22, 250.0, 1.0)
    assert out.tolist() == [slc.slc_robustness(x, 10.0, 13.89, 22.22, 250.0, 1.0) for x in p]
    with pytest.raises(ValueError, match="one length"):
        slc.slc_robustness_batch(np.zeros(3), np.zeros(2), 13.89, 22.22, 250.0, 1.0)


def test_scalar_rejects_wrong_arity(slc):
    with pytest.raises(TypeError):
        slc.slc_robustness(0.0, 10.0, 13.89, 22.22, 250.0)


# --------------------------------------------------------- NaN and infinity

GOOD = ROWS[0][0]


@pytest.mark.parametrize("index", range(len(ARGUMENTS)))
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_argument_raises(slc, index, bad):
    state = list(GOOD)
    state[index] = bad
    name = ARGUMENTS[index]
    for function in (slc.slc_verdict, slc.slc_robustness, slc.slc_deciding_atom):
        with pytest.raises(ValueError, match=f"^slc: argument {name} is NaN or infinite"):
            function(*state)
    with pytest.raises(ValueError, match=f"^speed_emphasis: argument {name} is NaN"):
        slc.speed_emphasis(*state)
    # LCR evaluates Q(slc) itself (one check per tree): the message names the monitor
    with pytest.raises(ValueError, match=f"^slc: argument {name} is NaN"):
        slc.LCR(*state, R_G)


def test_nan_reward_argument_raises_in_batch(slc, columns):
    with pytest.raises(ValueError, match="^LCR_batch: row 0: LCR: argument goal_reward is NaN"):
        slc.LCR_batch(*columns, math.nan)
    previous = np.zeros(len(ROWS))
    previous[2] = math.nan
    with pytest.raises(ValueError, match="^PBRS_batch: row 2: PBRS: argument previous_potential"):
        slc.PBRS_batch(*columns, 0.0, previous)


@pytest.mark.parametrize(
    "call",
    [
        lambda m, cols: m.LCR(*GOOD, math.nan),
        lambda m, cols: m.LCR(*GOOD, math.inf),
        lambda m, cols: m.PBRS(*GOOD, math.nan, 0.0),
        lambda m, cols: m.PBRS(*GOOD, 0.0, math.inf),
        lambda m, cols: m.LCR_batch(*cols, math.inf),
        lambda m, cols: m.PBRS_batch(*cols, 0.0, -math.inf),
    ],
    ids=["LCR-nan", "LCR-inf", "PBRS-nan", "PBRS-inf", "LCR_batch-inf", "PBRS_batch-inf"],
)
def test_non_finite_reward_argument_raises(slc, columns, call):
    with pytest.raises(ValueError, match="argument (goal_reward|reward|previous_potential) is"):
        call(slc, columns)


def test_non_finite_intermediate_raises(slc):
    # finite inputs, but v^2 overflows: the atom is named rather than a NaN returned
    with pytest.raises(ValueError, match=r"slc: atom \d+ \(e - p > S\) is NaN or infinite"):
        slc.slc_robustness(0.0, 1e200, 13.89, 22.22, 250.0, 1.0)


def test_batch_names_the_first_bad_row(slc, columns):
    bad = [c.copy() for c in columns]
    bad[4][3] = math.nan  # e of row 3
    bad[5][5] = math.inf  # apost of row 5
    for function in (
        slc.slc_verdict_batch,
        slc.slc_robustness_batch,
        slc.slc_deciding_atom_batch,
        slc.speed_emphasis_batch,
    ):
        with pytest.raises(ValueError, match=r"_batch: row 3: .*argument e is NaN"):
            function(*bad)
    with pytest.raises(ValueError, match=r"^LCR_batch: row 3: slc: argument e is NaN"):
        slc.LCR_batch(*bad, R_G)
    bad[4][3] = 250.0
    with pytest.raises(ValueError, match=r"^slc_robustness_batch: row 5: slc: argument apost"):
        slc.slc_robustness_batch(*bad)


# -------------------------------------------------------------- parameters


def test_parameter_override_at_load(slc):
    slower = dlreward.load(SLC, {"A": 2.0})
    assert slower is not slc
    assert slower.PARAMETERS == {"A": 2.0, "B": 3.0, "eps": 0.1}
    # row 1: A - a+ decides, now 2 - 1 = 1
    assert slower.slc_robustness(*GOOD) == pytest.approx(1.0)
    assert slc.slc_robustness(*GOOD) == pytest.approx(2.0)
    # a+ = 2.5 is allowed with A = 3 and not with A = 2
    state = GOOD[:-1] + (2.5,)
    assert slc.slc_verdict(*state) and not slower.slc_verdict(*state)
    assert slower.slc_robustness(*state) == pytest.approx(-0.5)


def test_parameter_override_in_batch_keywords(slc, columns):
    defaults = slc.slc_robustness_batch(*columns)
    assert slc.slc_robustness_batch(*columns, A=3.0, B=3.0, eps=0.1).tolist() == defaults.tolist()
    changed = slc.slc_robustness_batch(*columns, A=2.0)
    assert changed[0] == pytest.approx(1.0)
    assert (
        changed.tolist() == dlreward.load(SLC, {"A": 2.0}).slc_robustness_batch(*columns).tolist()
    )


def test_compile_source_of_the_same_text(slc):
    text = SLC.read_text(encoding="utf-8")
    again = dlreward.compile_source(text, str(SLC))
    assert again is slc  # same text, compiler and parameters: the cached module
    assert again.slc_robustness(*GOOD) == 2.0


def test_cache_follows_the_compiler(tmp_path):
    import shutil

    text = "state x;\nmonitor m = x > 0;\n"
    cache = tmp_path / "cache"
    env = dict(os.environ, DLREWARD_CACHE=str(cache), PYTHONPATH=str(ROOT))
    script = (
        "import dlreward, sys\n"
        f"m = dlreward.compile_source({text!r}, 'tiny.mx')\n"
        "print(open(m.__file__, encoding='utf-8').read().splitlines()[-1])\n"
    )
    first = subprocess.run(
        [sys.executable, "-c", script],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert first.returncode == 0, first.stderr
    # the same compiler version, but a changed template: a different generated module
    changed = tmp_path / "changed"
    shutil.copytree(
        ROOT / "dlreward", changed / "dlreward", ignore=shutil.ignore_patterns("__pycache__")
    )
    shutil.copytree(
        ROOT / "grammars", changed / "grammars", ignore=shutil.ignore_patterns("__pycache__")
    )
    template = changed / "dlreward" / "templates" / "module.py.j2"
    template.write_text(
        template.read_text(encoding="utf-8") + "# changed template\n", encoding="utf-8"
    )
    second = subprocess.run(
        [sys.executable, "-c", script],
        env=dict(env, PYTHONPATH=str(changed)),
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert second.returncode == 0, second.stderr
    assert second.stdout.strip() == "# changed template"


# ------------------------------------------------------------- determinism


def test_byte_for_byte_determinism():
    text = SLC.read_text(encoding="utf-8")
    first = module_source(compile_text(text, str(SLC)))
    second = module_source(compile_text(text, str(SLC)))
    elsewhere = module_source(compile_text(text, "/some/other/checkout/models/slc.mx"))
    assert first == second == elsewhere
    assert first == module_source(compile_file(SLC))
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
    header = first.splitlines()[0]
    assert header == f"# Generated by dlreward {COMPILER_VERSION} from 'slc.mx' (sha256 {digest})."
    assert f"SOURCE_SHA256 = {digest!r}" in first
    assert f"COMPILER_VERSION = {COMPILER_VERSION!r}" in first
    assert str(ROOT) not in first  # no machine-specific paths


def test_determinism_across_hash_seeds():
    """Set and dict ordering must not leak into the output: two processes, two hash seeds."""
    script = (
        "import hashlib, sys\n"
        "from dlreward.compiler import compile_file\n"
        "from dlreward.compiler.backends.numba import module_source\n"
        "for path in sys.argv[1:]:\n"
        "    print(hashlib.sha256(module_source(compile_file(path)).encode()).hexdigest())\n"
    )
    models = [str(p) for p in sorted((ROOT / "models").glob("*.mx"))]
    digests = []
    for seed in ("1", "12345"):
        env = dict(os.environ, PYTHONHASHSEED=seed, PYTHONPATH=str(ROOT))
        result = subprocess.run(
            [sys.executable, "-c", script, *models],
            env=env,
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert result.returncode == 0, result.stderr
        digests.append(result.stdout.split())
    assert digests[0] == digests[1]
    assert len(digests[0]) == len(models)


def test_different_source_different_header():
    text = SLC.read_text(encoding="utf-8")
    changed = text.replace("param eps = 0.1;", "param eps = 0.2;")
    assert (
        module_source(compile_text(changed, "slc.mx")).splitlines()[0]
        != module_source(compile_text(text, "slc.mx")).splitlines()[0]
    )


# ---------------------------------------------------------------- tolerance

TOLERANCE_SOURCE = """
tolerance 1e-6;
state x, y;
monitor eq = xpost = x + 1 & y >= 0;   // the equality rule of Def. 2 with a tolerance
monitor ne = x != 1;
monitor alone = x = 1;
"""


@pytest.fixture(scope="module")
def tolerant():
    return dlreward.compile_source(TOLERANCE_SOURCE)


def test_tolerance_is_declared(tolerant):
    assert tolerant.TOLERANCE == 1e-6
    assert tolerant.MONITORS["eq"]["arguments"] == ("x", "y", "xpost")


@pytest.mark.parametrize(
    "offset, holds",
    [
        (0.0, True),
        (5e-7, True),
        (-5e-7, True),
        (9e-7, True),
        (2e-6, False),
        (-2e-6, False),
        (1e-3, False),
    ],
)
def test_tolerance_equality_in_verdict_and_q(tolerant, offset, holds):
    m = tolerant
    xpost = 1.0 + offset
    assert m.eq_verdict(0.0, 1.0, xpost) is holds
    q = m.eq_robustness(0.0, 1.0, xpost)
    if holds:
        assert q == 1.0  # the equality holds: Q(y >= 0)
        assert m.eq_ATOMS[m.eq_deciding_atom(0.0, 1.0, xpost)] == "y >= 0"
    else:
        assert q == pytest.approx(1e-6 - abs(offset), rel=1e-6)  # τ - |θ| < 0
        assert m.eq_ATOMS[m.eq_deciding_atom(0.0, 1.0, xpost)] == "xpost = x + 1"
    assert not m.eq_verdict(0.0, -1.0, xpost)  # y >= 0 violated
    assert m.eq_robustness(0.0, -1.0, xpost) < 0


def test_tolerance_keeps_lemma_1(tolerant):
    m = tolerant
    offsets = np.concatenate([np.linspace(-3e-6, 3e-6, 61), [-1e-6, 1e-6, 0.0]])
    xpost = 1.0 + offsets
    for y in (-1.0, 0.0, 1.0):
        verdict = m.eq_verdict_batch(0.0, y, xpost)
        q = m.eq_robustness_batch(0.0, y, xpost)
        assert not np.any((q > 0) & ~verdict) and not np.any((q < 0) & verdict)
    x = 1.0 + offsets
    for name in ("ne", "alone"):
        verdict = getattr(m, f"{name}_verdict_batch")(x)
        q = getattr(m, f"{name}_robustness_batch")(x)
        assert not np.any((q > 0) & ~verdict) and not np.any((q < 0) & verdict)
        assert verdict.tolist() == [getattr(m, f"{name}_verdict")(v) for v in x]
    # θ = 0 within the tolerance: `x = 1` holds and `x != 1` does not
    assert m.alone_verdict(1.0 + 5e-7) and m.alone_robustness(1.0 + 5e-7) > 0
    assert not m.ne_verdict(1.0 + 5e-7) and m.ne_robustness(1.0 + 5e-7) < 0
    assert m.ne_verdict(1.0 + 2e-6) and m.ne_robustness(1.0 + 2e-6) > 0


def test_without_tolerance_equality_is_exact():
    compiled = compile_text(TOLERANCE_SOURCE.replace("tolerance 1e-6;", ""), "exact.mx")
    assert compiled.model.tolerance is None
    assert "TOLERANCE = None" in module_source(compiled)
    assert "== 0.0" in module_source(compiled)
