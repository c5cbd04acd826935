"""The reward-kind registry (issue 29, docs/backends.md "A reward kind"): each kind is defined
once, in `dlreward.compiler.reward_kinds`, and a third kind is one registration: the grammar,
the resolver, the module, its tables, the sign test and the command line take it from there."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import numpy as np
import pytest

from dlreward.cli import main
from dlreward.compiler import compile_text, reward_kinds
from dlreward.compiler.backends.names import reward_functions
from dlreward.compiler.backends.numba import module_source
from dlreward.compiler.checks.signtest import sign_test_files, support_source
from dlreward.compiler.errors import MxError
from dlreward.compiler.language.parse import grammar_folder
from dlreward.compiler.reward_kinds import (
    LOGICAL_CONSTRAINT,
    POTENTIAL_SHAPING,
    PYTHON,
    ArrayOps,
    Option,
    RewardKind,
    Role,
    SignTest,
    Source,
    SourceOps,
)

BUILT_IN = (LOGICAL_CONSTRAINT, POTENTIAL_SHAPING)


# ----------------------------------------------------------------------------- the two kinds
def test_the_grammar_s_keywords_are_the_built_in_kinds():
    text = (grammar_folder() / "mx.lark").read_text(encoding="utf-8")
    (line,) = re.findall(r"^REWARD_KIND: (.*)$", text, re.MULTILINE)
    assert tuple(re.findall(r'"([^"]*)"', line)) == tuple(k.keyword for k in BUILT_IN)
    assert reward_kinds.keywords() == tuple(k.keyword for k in BUILT_IN)


@pytest.mark.parametrize("delta", [None, 1.0, -2.5])
def test_def3_is_one_formula_for_floats_arrays_and_generated_code(delta):
    options = {"delta": delta}
    current = np.array([-3.0, -0.5, 0.0, 0.5, 2.0])
    verdict = np.array([False, False, True, True, False])
    base = np.array([-0.2, -1.0, 0.5, 0.0, -0.3])
    penalty = current if delta is None else np.minimum(current, 0.0) - abs(delta)
    expected = np.where(verdict, base, base + penalty)
    combine, added = LOGICAL_CONSTRAINT.combine, LOGICAL_CONSTRAINT.added
    arrays = combine(ArrayOps(np), base, current, None, verdict, options)
    np.testing.assert_array_equal(arrays, expected)
    floats = [
        combine(PYTHON, *row, None, bool(v), options)
        for *row, v in zip(base, current, verdict, strict=True)
    ]
    np.testing.assert_array_equal(floats, expected)
    # the reward is its base plus what it adds, exactly
    np.testing.assert_array_equal(
        base + added(ArrayOps(np), current, None, verdict, options), expected
    )


def test_example5_is_one_formula_and_adds_its_shaping_term():
    options = {"gamma": 0.9}
    base, current, previous = 1.0, 2.0, 0.5
    assert POTENTIAL_SHAPING.combine(PYTHON, base, current, previous, None, options) == (
        1.0 + 0.9 * 2.0 - 0.5
    )
    assert POTENTIAL_SHAPING.added(PYTHON, current, previous, None, options) == 0.9 * 2.0 - 0.5
    text = POTENTIAL_SHAPING.combine(
        SourceOps(None), Source("r"), Source("_q"), Source("p"), None, options
    )
    assert str(text) == "r + 0.9 * _q - p"


def test_the_generated_functions_are_the_registry_s_formulas():
    """The numba module's reward functions compute what the registry's formulas compute over
    floats, bit for bit (the same operations in the same order)."""
    module = _module(
        "state x;\nmonitor m = x > 0;\n"
        "reward L = logical_constraint(Q(m), delta = 1);\n"
        "reward P = potential_shaping(Q(m), gamma = 0.75);\n",
        "registry_two.mx",
    )
    for x in (-2.5, -0.25, 0.5, 3.0):
        q, holds = module.m_robustness(x), module.m_verdict(x)
        lcr = {"delta": 1.0}
        assert module.L(x, -0.2) == LOGICAL_CONSTRAINT.combine(PYTHON, -0.2, q, None, holds, lcr)
        assert module.L_safety_reward(x) == LOGICAL_CONSTRAINT.added(PYTHON, q, None, holds, lcr)
        pbrs = {"gamma": 0.75}
        assert module.P(x, 0.3, 1.25) == POTENTIAL_SHAPING.combine(PYTHON, 0.3, q, 1.25, None, pbrs)
    assert module.REWARDS["P"]["gamma"] == 0.75 and module.REWARDS["L"]["delta"] == 1.0


def test_an_option_is_checked_where_it_is_written_and_where_it_is_overridden():
    with pytest.raises(MxError, match=r"gamma is a discount factor in \[0, 1\], got 1.5"):
        compile_text(
            "state x;\nmonitor m = x > 0;\nreward P = potential_shaping(m, gamma = 1.5);\n"
        )
    description = {"kind": "potential_shaping", "gamma": 1.0, "delta": None}
    assert POTENTIAL_SHAPING.options_of(description) == {"gamma": 1.0}
    assert POTENTIAL_SHAPING.options_of(description, gamma=0.99) == {"gamma": 0.99}
    with pytest.raises(ValueError, match=r"gamma is a discount factor in \[0, 1\], got 2"):
        POTENTIAL_SHAPING.options_of(description, gamma=2.0)
    with pytest.raises(ValueError, match="has no option 'delta'"):
        POTENTIAL_SHAPING.options_of(description, delta=1.0)
    with pytest.raises(ValueError, match="is no logical_constraint reward"):
        LOGICAL_CONSTRAINT.options_of(description)


# ----------------------------------------------------------------------------- a third kind
def _barrier(ops, base, current, previous, verdict, options):
    """R + w·min(R_S - m, 0): a penalty that starts a margin m before the monitor's boundary."""
    return base + options["weight"] * ops.negative_part(current - options["margin"])


def _barrier_added(ops, current, previous, verdict, options):
    return options["weight"] * ops.negative_part(current - options["margin"])


def _positive(value: float):
    return None if value > 0.0 else f"weight must be positive, got {value:g}"


BARRIER = RewardKind(
    keyword="barrier",
    definition="a barrier-style penalty (a test's: not in the paper)",
    options=(
        Option("weight", 1.0, "the penalty per unit of R_S below the margin", _positive),
        Option("margin", 0.0, "where the penalty starts"),
    ),
    roles=(
        Role("reward", "", "reward", lambda d: f"Barrier reward: {d.formula}."),
        Role("safety", "_safety", "current", lambda d: f"R_S = {d.shown}"),
        Role("penalty", "_penalty", "added", lambda d: "What the barrier adds to R."),
    ),
    base="reward",
    previous=None,
    combine=_barrier,
    added=_barrier_added,
    formula=lambda monitor, o: f"R + {o['weight']:g}*min(R_S - {o['margin']:g}, 0)",
    signtest=SignTest(
        "Barrier: R' = R + w min(R_S - m, 0)",
        """\
base = rng.uniform(-3.0, 0.0, rows)
total = functions["reward"](*columns, base)
safety = functions["safety"](*columns)
expected = base + spec["weight"] * np.minimum(safety - spec["margin"], 0.0)
np.testing.assert_allclose(total, expected, rtol=0, atol=1e-12)
np.testing.assert_allclose(functions["penalty"](*columns), total - base, rtol=0, atol=1e-12)
""",
    ),
)

TOY = """state x, y;
monitor m = x > 0 & y < 2;
reward B = barrier(Q(m), weight = 2, margin = 0.5);
reward P = potential_shaping(Q(m));
"""


@pytest.fixture
def barrier():
    """The barrier kind, registered for one test: one call of `register`."""
    reward_kinds.register(BARRIER)
    yield BARRIER
    del reward_kinds.REGISTERED[BARRIER.keyword]


def _module(text: str, filename: str):
    import dlreward

    return dlreward.compile_source(text, filename)


def test_without_registration_the_keyword_is_a_syntax_error():
    with pytest.raises(MxError, match="expected logical_constraint or potential_shaping"):
        compile_text(TOY, "toy.mx")


def test_a_registered_kind_is_parsed_resolved_and_compiled(barrier):
    compiled = compile_text(TOY, "toy.mx")
    reward = compiled.rewards["B"]
    assert reward.kind == "barrier" and reward.settings == {"weight": 2.0, "margin": 0.5}
    assert reward.formula == "R + 2*min(R_S - 0.5, 0)"
    assert reward_functions("B", "barrier") == {
        "reward": "B",
        "safety": "B_safety",
        "penalty": "B_penalty",
    }
    assert "def B_penalty(" in module_source(compiled)
    with pytest.raises(MxError, match="weight must be positive, got -1"):
        compile_text(TOY.replace("weight = 2", "weight = -1"), "toy.mx")
    with pytest.raises(MxError, match="barrier has no option 'gamma'; options: weight, margin"):
        compile_text(TOY.replace("weight = 2", "gamma = 1"), "toy.mx")
    with pytest.raises(
        MxError, match="(?m)expected logical_constraint or potential_shaping or barrier$"
    ):
        compile_text(TOY.replace("barrier(", "barier("), "toy.mx")


def test_the_generated_module_computes_the_barrier(barrier):
    module = _module(TOY, "toy_barrier.mx")
    # Q(m) = min(x, 2 - y): by hand, R = R + 2*min(Q - 0.5, 0)
    assert module.B_safety(0.2, 0.0) == 0.2
    assert module.B(0.2, 0.0, 1.0) == pytest.approx(1.0 + 2.0 * (0.2 - 0.5))
    assert module.B(3.0, 1.0, 1.0) == 1.0  # Q = 1 >= the margin: no penalty
    assert module.B(-1.0, 0.0, 0.0) == pytest.approx(2.0 * (-1.0 - 0.5))
    assert module.B_penalty(0.2, 0.0) == pytest.approx(-0.6)
    np.testing.assert_allclose(
        module.B_batch(np.array([0.2, 3.0]), np.array([0.0, 1.0]), np.array([1.0, 1.0])),
        [0.4, 1.0],
    )
    # the other kinds beside it are untouched, and every reward lists every option
    assert module.P(0.2, 0.0, 1.0, 0.1) == pytest.approx(1.0 + 0.2 - 0.1)
    assert module.REWARDS["B"] == {
        "kind": "barrier",
        "monitor": "m",
        "delta": None,
        "gamma": 1.0,
        "weight": 2.0,
        "margin": 0.5,
        "arguments": ("x", "y", "reward"),
        "functions": {"reward": "B", "safety": "B_safety", "penalty": "B_penalty"},
    }


def test_the_sign_test_of_a_registered_kind_runs_and_can_fail(barrier, tmp_path):
    compiled = compile_text(TOY, "toy.mx")
    source = module_source(compiled)
    assert 'elif spec["kind"] == "potential_shaping":' in support_source()
    assert "Barrier: R' = R + w min(R_S - m, 0)." in support_source()
    good, bad = tmp_path / "good", tmp_path / "bad"
    # a module whose barrier forgot its margin: the identity check must notice
    wrong = source.replace("_q - 0.5", "_q - 0.0")
    assert wrong != source
    for folder, text in ((good, source), (bad, wrong)):
        folder.mkdir()
        module = folder / "toy_reward.py"
        module.write_text(text, encoding="utf-8")
        for path, content in sign_test_files(compiled, module, folder / "test_toy.py").items():
            path.write_text(content, encoding="utf-8")
    passed = _run_sign_tests(good)
    assert passed.returncode == 0, passed.stdout[-3000:] + passed.stderr[-3000:]
    assert "passed" in passed.stdout
    failed = _run_sign_tests(bad, "-k", "test_reward_identity")
    assert failed.returncode == 1, failed.stdout[-3000:]
    assert "test_reward_identity[B]" in failed.stdout
    assert "test_reward_identity[P]" not in failed.stdout.split("short test summary")[-1]


def _run_sign_tests(folder, *options) -> subprocess.CompletedProcess:
    """pytest over `folder` in a process without dlreward (and so without the barrier kind):
    the sign test carries its kind's check in its support file."""
    script = (
        "import sys; sys.modules['dlreward'] = None; import pytest; "
        f"sys.exit(pytest.main(['-q', '-rf', '-p', 'no:cacheprovider', *{list(options)!r}, '.']))"
    )
    return subprocess.run(
        [sys.executable, "-c", script],
        cwd=folder,
        capture_output=True,
        text=True,
        timeout=600,
        env=dict(os.environ, NUMBA_NUM_THREADS="1"),
    )


def test_the_command_line_evaluates_a_registered_kind(barrier, tmp_path, capsys):
    source = tmp_path / "toy.mx"
    source.write_text(TOY, encoding="utf-8")
    assert main(["eval", str(source), "--at", "x=0.2", "y=0", "--goal-reward", "1"]) == 0
    out = capsys.readouterr().out
    assert "reward B (R = 1) = 0.4" in out
    assert "reward P (R = 1, previous Φ = 0): Φ = 0.2, R' = 1.2" in out


def test_a_kind_is_refused_at_registration_when_its_roles_do_not_add_up():
    with pytest.raises(ValueError, match="first role is the reward's"):
        reward_kinds.register(
            RewardKind(**{**BARRIER.__dict__, "roles": BARRIER.roles[1:]})  # no reward role
        )
    with pytest.raises(ValueError, match="ASCII identifier"):
        reward_kinds.register(RewardKind(**{**BARRIER.__dict__, "keyword": "bar rier"}))
    assert "barrier" not in reward_kinds.REGISTERED


def test_the_registry_imports_nothing_of_the_compiler():
    """So the language, which reads it first, and every layer below may import it."""
    import ast
    from pathlib import Path

    tree = ast.parse(Path(reward_kinds.__file__).read_text(encoding="utf-8"))
    imported = [
        node.module or "."
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom) and (node.level or "dlreward" in (node.module or ""))
    ]
    imported += [
        alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.Import)
        for alias in node.names
        if alias.name.startswith("dlreward")
    ]
    assert imported == []


def test_the_recipe_in_the_docs_registers_a_kind_that_compiles(tmp_path):
    """docs/backends.md's sketch, run as written."""
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "backends.md").read_text("utf-8")
    recipe = page[page.index("## A reward kind") :]
    (code,) = re.findall(r"```python\n(.*?)```", recipe, re.DOTALL)
    try:
        exec(compile(code, "docs/backends.md", "exec"), {})
        module = _module(TOY, "toy_recipe.mx")
        assert module.B(0.2, 0.0, 1.0) == pytest.approx(0.4)
        assert module.B_penalty(0.2, 0.0) == pytest.approx(-0.6)
        assert "Barrier: R' = R + w min(R_S - m, 0)." in support_source()
    finally:
        reward_kinds.REGISTERED.pop("barrier", None)


@pytest.mark.parametrize(
    ("build", "text"),
    [
        (lambda a, b, c: a + b - c, "a + b - c"),
        (lambda a, b, c: a - (b - c), "a - (b - c)"),
        (lambda a, b, c: a - (b + c), "a - (b + c)"),
        (lambda a, b, c: 2.0 * (a + b) - c, "2.0 * (a + b) - c"),
        (lambda a, b, c: a * (b * c), "a * (b * c)"),
        (lambda a, b, c: a / (b - c) * 0.5, "a / (b - c) * 0.5"),
        (lambda a, b, c: a + 0.75 * b - c, "a + 0.75 * b - c"),
    ],
)
def test_source_text_computes_what_the_formula_wrote(build, text):
    """A kind's formula over `Source` writes the parentheses its order of operations needs,
    and the text computes the same float as the formula over floats."""
    written = build(Source("a"), Source("b"), Source("c"))
    assert str(written) == text
    values = {"a": 0.1, "b": 0.7, "c": 1e-17}
    assert eval(str(written), {}, values) == build(*values.values())


def test_a_choice_is_parenthesised_where_it_is_an_operand():
    from dlreward.compiler.backends.model import Dialect

    ops = SourceOps(Dialect)
    choice = ops.select(Source("v"), Source("a"), Source("b") - 1.0)
    assert str(choice) == "a if v else b - 1.0"
    assert str(Source("r") + choice) == "r + (a if v else b - 1.0)"
    assert str(ops.negative_part(choice)) == "_min((a if v else b - 1.0), 0.0)"
