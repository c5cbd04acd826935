"""The two KeYmaera X scripts' own logic (issue 20), on text of our own: reading a monitor out
of a Scala test file, reading it over a model's names (witnesses included), and the corpus
run's rows and totals. The runs themselves are scripts (scripts/keymaerax-*.sh), not tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from dlreward.compiler.language.show import show
from dlreward.kyx import parse_archive, resolve_entry
from dlreward.tools.corpus import Row, markdown, run_file, summary_text, totals
from dlreward.tools.differential import Case, expected_text, reference_formula

SCALA = """
  "Cart modelplex" should "find the monitor" in withTactics {
    val x = 1
    result.subgoals.loneElement shouldBe "==> xpost=x&apost=-b".asSequent
  }

  it should "find the monitor with witnesses" in withTactics {
    val expected =
      "xpost=x&apost=apost_0&(apost_0>=-b&apost_0<=A)".asFormula
  }

  "Other" should "find the monitor" in withTactics {
    result.subgoals.loneElement shouldBe "==> vpost=0".asSequent
  }
"""

MODEL = (
    'ArchiveEntry "cart"\n Definitions Real A; Real b; End.\n ProgramVariables Real x, a; '
    "End.\n Problem A >= 0 -> [{a := *; ?-b <= a & a <= A;}*] true End.\nEnd.\n"
)


def test_the_expected_monitor_is_found_by_subject_test_and_anchor():
    case = Case(
        "cart", "", "Cart modelplex", "find the monitor", r"result\.subgoals\.loneElement shouldBe"
    )
    assert expected_text(SCALA, case) == "xpost=x&apost=-b"
    other = Case(
        "other", "", "Other", "find the monitor", r"result\.subgoals\.loneElement shouldBe"
    )
    assert expected_text(SCALA, other) == "vpost=0"  # the same test name, another subject
    with pytest.raises(LookupError, match="no test 'Cart modelplex' should 'nothing'"):
        expected_text(SCALA, Case("x", "", "Cart modelplex", "nothing", "val expected ="))


def test_the_expected_monitor_is_read_over_the_models_names_and_witnesses_pinned():
    resolved = resolve_entry(parse_archive(MODEL, "cart.kyx")[0])
    case = Case("cart", "", "Cart modelplex", "find the monitor with witnesses", "val expected =")
    formula = reference_formula(expected_text(SCALA, case), resolved)
    # apost_0 is pinned by apost = apost_0: read as apost
    assert show(formula) == "x+ = x & a+ >= -b() & a+ <= A()"
    with pytest.raises(LookupError, match="the witness apost_0 is not pinned"):
        reference_formula("xpost=x&(apost_0>=-b)", resolved)


def test_the_corpus_run_reports_each_entry_and_the_totals(tmp_path: Path):
    (tmp_path / "cart.kyx").write_text(MODEL)
    (tmp_path / "broken.kyx").write_text(MODEL.replace("a := *;", "a := ;"))
    (tmp_path / "lemma.kyx").write_text(
        MODEL.replace("[{a := *; ?-b <= a & a <= A;}*] true", "A >= 0")
    )
    rows = [
        row
        for name in ("broken.kyx", "cart.kyx", "lemma.kyx")
        for row in run_file(tmp_path / name, tmp_path, False, 60, tmp_path)
    ]
    broken, cart, lemma = rows
    assert not broken.parsed and broken.refusal.startswith("syntax: broken.kyx:4:")
    assert cart.shape == "loop" and cart.compiled and not cart.refusal
    assert lemma.shape == "other" and lemma.parsed and not lemma.synthesised
    assert "lemma.kyx:4:" in lemma.refusal and "concludes" in lemma.refusal
    summary = totals(rows)
    assert summary["files"] == 3 and summary["parsed"] == 2 and summary["tracebacks"] == 0
    assert summary["shapes"]["loop"] == dict(
        entries=1, synthesised=1, compiled=1, passed=0, vacuous=0, failed=0
    )
    assert "loop" in summary_text(summary)


def test_the_corpus_table_says_what_a_passed_sign_test_did_not_test():
    vacuous = Row("a.kyx", "A", "loop", True, True, True, "passed", "false", sign_seconds=3.0)
    vacuous.notes.append("the monitor is false: its sign test tests nothing")
    refused = Row("b.kyx", "B", "loop", True, refusal="b.kyx:2:3: error: x | y")
    broken = Row("c.kyx", "C", "loop", True, traceback=True, notes=["Traceback\n  line 1"])
    table = markdown([vacuous, refused, broken], {}).splitlines()
    assert table[2].endswith("| passed (3 s) | the monitor is false: its sign test tests nothing |")
    assert table[3].endswith("| b.kyx:2:3: error: x \\| y |")
    assert table[4].endswith("| a Python traceback |")
