"""`dlreward check` (dlreward.tools.check_generated): stale files fail; another toolchain's files
are explained.

Each case compiles a two-atom model into a scratch `generated/`, then edits the committed copy
the way a stale file or another z3 would have left it, and reads what the check says."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from dlreward.compiler import toolchain
from dlreward.compiler.checks.signtest import SUPPORT_NAME
from dlreward.tools import check_generated as golden

TINY = "state x, u;\nmonitor m = x >= 0 & u+ <= 1 | u+ = 0;\n"


@pytest.fixture()
def tree(tmp_path):
    models, generated = tmp_path / "models", tmp_path / "generated"
    models.mkdir()
    (models / "tiny.mx").write_text(TINY)
    assert golden.check(models, generated, update=True, out=lambda _: None) == 0
    return models, generated


def run_check(models, generated):
    said, errors = [], []
    status = golden.check(models, generated, out=said.append, err=errors.append)
    return status, "\n".join(said), "\n".join(errors)


def other_z3(text: str) -> str:
    """The header as z3-solver 4.8.17 would have written it."""
    line = toolchain.header_line({**toolchain.current(), "z3-solver": "4.8.17"})
    return re.sub(r"^# Toolchain: .*$", line, text, count=1, flags=re.M)


def drop_first_solver_state(text: str) -> str:
    """Other solver states: the first of every per-state list removed (kept states come
    before the boundary ones, so the rest still reads as one consistent set)."""

    def drop(match):
        items = match["items"]
        depth, cut = 0, None
        for i, c in enumerate(items):  # the end of the first top-level item
            depth += c in "([{" and 1 or 0
            depth -= c in ")]}" and 1 or 0
            if c == "," and depth == 0:
                cut = i
                break
        assert cut is not None, "the test needs at least two states"
        return f"{match['head']}[{items[cut + 1 :].lstrip()}],"

    fields = "states|expected|claims|low|high|may_fail|purposes"
    changed, count = re.subn(rf'(?P<head>\s+"(?:{fields})": )\[(?P<items>.+)\],', drop, text)
    assert count == 7
    return changed


def test_up_to_date(tree):
    assert run_check(*tree)[:2] == (0, "1 model(s), generated/ up to date")


def test_any_difference_under_the_same_toolchain_is_stale(tree):
    models, generated = tree
    test = generated / "test_tiny_reward.py"
    test.write_text(drop_first_solver_state(test.read_text()))
    status, _, errors = run_check(models, generated)
    assert status == 1
    assert f"out of date: {test}" in errors


def test_another_z3_explains_other_solver_states_and_both_sign_tests_pass(tree):
    models, generated = tree
    test = generated / "test_tiny_reward.py"
    test.write_text(other_z3(drop_first_solver_state(test.read_text())))
    status, said, errors = run_check(models, generated)
    assert status == 0, errors
    this = toolchain.current()["z3-solver"]
    assert f"generated/ was made with z3-solver 4.8.17; this is z3-solver {this}:" in said
    assert f"{test}: other solver states; its checks pass with either" in said
    assert SUPPORT_NAME not in said + errors  # the same under any toolchain


def test_another_z3_does_not_explain_changed_code(tree):
    models, generated = tree
    module = generated / "tiny_reward.py"
    text = other_z3(module.read_text())
    assert "Monitor m(" in text
    module.write_text(text.replace("Monitor m(", "Monitor  m(", 1))
    status, _, errors = run_check(models, generated)
    assert status == 1
    assert f"out of date (differs beyond what the toolchain explains): {module}" in errors


def test_a_failing_sign_test_fails_an_explained_difference(tree, monkeypatch):
    models, generated = tree
    test = generated / "test_tiny_reward.py"
    test.write_text(other_z3(drop_first_solver_state(test.read_text())))
    monkeypatch.setattr(golden, "sign_tests_pass", lambda old, new: ("1 failed", ""))
    status, said, errors = run_check(models, generated)
    assert status == 1
    assert "its checks FAIL with the committed files" in said and "1 failed" in errors


def test_sign_tests_pass_reports_a_failing_test(tmp_path):
    passing = ("test_t.py", "mod.py", "VALUE = 1\n", "def test_ok():\n    assert True\n", None)
    failing = (
        "test_t.py",
        "mod.py",
        "VALUE = 2\n",
        "def test_bad():\n    assert 1 + 1 == 3, 'arithmetic'\n",
        None,
    )
    committed, regenerated = golden.sign_tests_pass(passing, failing)
    assert committed == ""
    assert "1 failed" in regenerated and "arithmetic" in regenerated


def test_a_header_from_before_toolchains_were_recorded(tree):
    models, generated = tree
    module = generated / "tiny_reward.py"
    module.write_text(toolchain.without_header_line(module.read_text()))
    status, said, _ = run_check(models, generated)
    assert status == 0
    assert "generated/ does not record the toolchain it was made with" in said
    assert "1 other file(s): only the toolchain line differs" in said


def test_a_missing_file_fails(tree):
    models, generated = tree
    (generated / "test_tiny_reward.py").unlink()
    status, _, errors = run_check(models, generated)
    assert status == 1 and "missing: " in errors


def test_the_support_file_is_checked_and_no_toolchain_explains_a_difference_in_it(tree):
    models, generated = tree
    support = generated / SUPPORT_NAME
    text = support.read_text()
    assert "ROWS = 4000" in text
    support.write_text(text.replace("ROWS = 4000", "ROWS = 40"))
    status, _, errors = run_check(models, generated)
    assert (status, errors.splitlines()[0]) == (1, f"out of date: {support}")
    support.unlink()
    status, _, errors = run_check(models, generated)
    assert (status, errors.splitlines()[0]) == (1, f"missing: {support}")
    assert golden.check(models, generated, update=True, out=lambda _: None) == 0
    assert support.read_text() == text


def test_kinds_of_difference(tmp_path):
    module = golden.Output(
        Path("m.mx"),
        Path("m_reward.py"),
        toolchain.header_line() + "\nA\n  Def. 4: proved\nB\n",
        "module",
    )
    assert golden.kind_of_difference(module, "A\n  Def. 4: proved\nB\n") == "header"
    assert golden.kind_of_difference(module, "A\n  Def. 4: tested only\nB\n") == "proof status"
    assert golden.kind_of_difference(module, "A\n  Def. 4: proved\nC\n") == "other"
    kyx = golden.Output(Path("m.kyx"), Path("m_kyx_reward.py"), "A\n", "module")
    assert golden.kind_of_difference(kyx, "B\n") == "synthesised monitor"


def test_which_packages_explain_which_difference():
    z3_only = {"z3-solver": ("4.8.17", "5.5.0.0")}
    output = golden.Output(Path("m.mx"), Path("m_reward.py"), "", "module")
    assert golden.Difference(output, "solver states", z3_only).explained
    assert golden.Difference(output, "synthesised monitor", z3_only).explained
    assert not golden.Difference(output, "proof status", z3_only).explained  # sympy's answer
    assert not golden.Difference(output, "other", z3_only).explained
    assert not golden.Difference(output, "solver states", {}).explained  # same toolchain


def test_every_committed_file_records_its_toolchain():
    root = Path(__file__).resolve().parents[1] / "generated"
    files = sorted(root.glob("*.py"))
    assert len(files) > 1
    for path in files:
        recorded = toolchain.recorded(path.read_text(encoding="utf-8"))
        if path.name == SUPPORT_NAME:  # the same text under any toolchain: it records none
            assert recorded is None, path
            continue
        assert recorded is not None, path
        assert list(recorded) == list(toolchain.PACKAGES), path
