"""One formula grammar (issue "One place per change"): the formulas, terms and number literals
of `.mx` files and of KeYmaera X archives are `grammars/formula.lark`'s, which both front ends
import. The same text parses to the same AST through either; the expected trees are written by
hand from the precedence table (`^` right, `* /` left, unary `-`, `+ -` left, comparisons, `!`,
`&` and `|` right, `->` right, `<->`) and the decimal values of the literals."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from dlreward.compiler.errors import MxError
from dlreward.compiler.language import ast
from dlreward.compiler.language.parse import grammar_folder, lalr_parser, parse
from dlreward.kyx.reader import parse_archive

ROOT = Path(__file__).resolve().parents[1]


def through_mx(formula: str):
    return parse(f"monitor m = {formula};\n", "f.mx").declarations[0].value


def through_kyx(formula: str):
    return parse_archive(f'ArchiveEntry "f"\nProblem {formula}\nEnd.\nEnd.\n', "f.kyx")[0].problem


x, y, z, a, b = (ast.Ref(n) for n in "xyzab")
zero, one, two, three = (ast.Num(v) for v in (0.0, 1.0, 2.0, 3.0))


@pytest.mark.parametrize(
    "formula, tree",
    [
        # numbers: KeYmaera X's own digits[.digits], and the wider forms of the .mx language
        ("x > 3.25", ast.Compare(">", x, ast.Num(3.25))),
        ("x > 007", ast.Compare(">", x, ast.Num(7.0))),
        ("x > .5", ast.Compare(">", x, ast.Num(0.5))),
        ("x >= 3.", ast.Compare(">=", x, three)),
        ("x <= 1.5e3", ast.Compare("<=", x, ast.Num(1500.0))),
        ("x < 2E-2", ast.Compare("<", x, ast.Num(0.02))),
        ("x = 1e+2", ast.Compare("=", x, ast.Num(100.0))),
        ("x != .5e1", ast.Compare("!=", x, ast.Num(5.0))),
        ("x > (-5)", ast.Compare(">", x, ast.Neg(ast.Num(5.0)))),  # a literal in KeYmaera X
        # terms
        (
            "x*-y^-2 > 0",
            ast.Compare(">", ast.BinOp("*", x, ast.Neg(ast.BinOp("^", y, ast.Neg(two)))), zero),
        ),
        (
            "-x^2 + 2^3^2 - y/z*x >= 0",
            ast.Compare(
                ">=",
                ast.BinOp(
                    "-",
                    ast.BinOp(
                        "+",
                        ast.Neg(ast.BinOp("^", x, two)),
                        ast.BinOp("^", two, ast.BinOp("^", three, two)),
                    ),
                    ast.BinOp("*", ast.BinOp("/", y, z), x),
                ),
                zero,
            ),
        ),
        (
            "min(x, 1) <= abs(y - a())",
            ast.Compare(
                "<=",
                ast.Call("min", (x, one)),
                ast.Call("abs", (ast.BinOp("-", y, ast.Ref("a", True)),)),
            ),
        ),
        # formulas
        (
            "x > 0 | y > 0 & !z = 1 -> true <-> false",
            ast.Iff(
                ast.Implies(
                    ast.Or(
                        (
                            ast.Compare(">", x, zero),
                            ast.And((ast.Compare(">", y, zero), ast.Not(ast.Compare("=", z, one)))),
                        )
                    ),
                    ast.Truth(True),
                ),
                ast.Truth(False),
            ),
        ),
        ("a > 0 <- b > 0", ast.Implies(ast.Compare(">", b, zero), ast.Compare(">", a, zero))),
        (
            "x ≤ y ∧ ¬(y ≥ 1) → x ≠ 0",
            ast.Implies(
                ast.And((ast.Compare("<=", x, y), ast.Not(ast.Compare(">=", y, one)))),
                ast.Compare("!=", x, zero),
            ),
        ),
    ],
)
def test_the_same_text_is_the_same_tree_through_both_front_ends(formula, tree):
    assert through_mx(formula) == tree
    assert through_kyx(formula) == tree


@pytest.mark.parametrize(
    "formula, column",
    [
        ("x > 5e", 6),  # an exponent needs digits
        ("x > 1.2.3", 8),  # one point per literal: `1.2` and then `.3`
        ("x > 0x10", 6),  # no hexadecimal
        ("x > 1_000", 6),  # no digit separators
    ],
)
def test_a_malformed_number_is_refused_by_both_at_the_same_place(formula, column):
    """The formula starts at column 13 of `monitor m = ...;` and column 9 of `Problem ...`."""
    with pytest.raises(MxError, match=rf"^f\.mx:1:{12 + column}: error: syntax error"):
        through_mx(formula)
    with pytest.raises(MxError, match=rf"^f\.kyx:2:{8 + column}: error: syntax error"):
        through_kyx(formula)


def _defined(grammar: str) -> set:
    """Names of the rules and terminals a grammar file defines itself (not those it imports)."""
    text = (grammar_folder() / grammar).read_text("utf-8")
    return set(re.findall(r"^[?!]?(\w+)(?:\.-?\d+)?\s*:", text, flags=re.MULTILINE))


@pytest.mark.parametrize("front_end", ["mx.lark", "kyx.lark"])
def test_the_formula_rules_are_written_once(front_end):
    shared = _defined("formula.lark")
    assert {"expr", "primary", "NUMBER", "NAME", "COMPARE"} <= shared
    assert _defined(front_end) & shared == set()


@pytest.mark.parametrize("front_end", ["mx.lark", "kyx.lark"])
def test_the_import_renames_no_terminal_and_no_alias(front_end):
    """Lark prefixes what an import leaves unlisted (`formula__COMPARE`): error messages name
    the terminals, the transformers' methods are the aliases, so each must be listed."""
    parser = lalr_parser(front_end)
    renamed = [t.name for t in parser.terminals if "formula__" in t.name]
    renamed += [str(r.alias) for r in parser.rules if "formula__" in str(r.alias)]
    assert renamed == []


def test_an_installed_package_reads_its_grammars_and_their_import(tmp_path):
    """A wheel puts grammars/ at dlreward/grammars (pyproject's package-dir and package data):
    laid out so, with no checkout beside it, both front ends still find formula.lark."""
    site = tmp_path / "site"
    shutil.copytree(
        ROOT / "dlreward", site / "dlreward", ignore=shutil.ignore_patterns("__pycache__")
    )
    shutil.copytree(
        ROOT / "grammars",
        site / "dlreward" / "grammars",
        ignore=shutil.ignore_patterns("__pycache__"),
    )
    script = (
        "from dlreward.compiler.language.parse import grammar_folder, parse\n"
        "from dlreward.kyx.reader import parse_archive\n"
        "print(grammar_folder())\n"
        "print(parse('monitor m = x > .5;', 'i.mx').declarations[0].value.right.value)\n"
        "print(parse_archive('Problem x > 1.5e3 End.', 'i.kyx')[0].problem.right.value)\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", script],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        env={"PYTHONPATH": str(site)},
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.split("\n")[:3] == [str(site / "dlreward" / "grammars"), "0.5", "1500.0"]
