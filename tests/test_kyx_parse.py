"""KeYmaera X's archive syntax as KeYmaera X reads it (issue 20): one small model of our own per
construct that the KeYmaera X corpus uses, and KeYmaera X's kinds of negative parser tests,
rejected with a position. The models here are written for these tests."""

from __future__ import annotations

import pytest

from dlreward.compiler.errors import MxError
from dlreward.compiler.language.show import show
from dlreward.kyx import dl, parse_archive, resolve_entry, synthesise
from dlreward.kyx.reader import parse_file


def monitor(text: str, name: str = "m.kyx", **options) -> str:
    return show(synthesise(resolve_entry(parse_archive(text, name)[0]), **options).monitor)


def archive(problem: str, definitions: str = "", variables: str = "Real x, a, t;") -> str:
    return (
        f'ArchiveEntry "m"\n Definitions {definitions} End.\n ProgramVariables '
        f"{variables} End.\n Problem {problem} End.\nEnd.\n"
    )


# --------------------------------------------------------------- semicolons and annotations


def test_a_semicolon_may_follow_any_program_in_a_sequence():
    """KeYmaera X's sequence takes an optional `;` after every program: `{...};`,
    `{...}*@invariant(...);`, `{x' = ...};`, and `;;`."""
    text = archive(
        "x >= 0 -> [{ {a := 1;}; {a := a + 1;;}; t := 0; {x' = a, t' = 1 & t <= 1}; "
        "}*@invariant(x >= 0);] x >= 0"
    )
    # a := 1; a := a + 1 gives a+ = 2; the plant's domain at t = 0 is 0 <= 1 (true)
    assert monitor(text) == "x+ = x & a+ = 2 & t+ = 0"


def test_annotations_are_parsed_and_dropped():
    text = archive(
        "x >= 0 -> [{a := 0; {x' = a}@invariant(x >= 0, x' = 0)}*"
        "@invariant(x >= 0)@variant(x)] x >= 0"
    )
    assert monitor(text) == "x+ = x & a+ = 0"  # `x' = 0` in an annotation parses too


# ------------------------------------------------------------------- archive structure


def test_both_archive_generations_meta_information_and_unnamed_tactics():
    new = (
        'ArchiveEntry "e"\n Definitions Real A, B; End.\n ProgramVariables Real x; End.\n'
        ' Problem A > 0 -> [{x := A + B;}*] x > 0 End.\n Description "after".\n'
        " Tactic master End.\nEnd.\n"
    )
    old = (
        "Functions.\n  R A().\n  R B.\nEnd.\nProgramVariables.\n  R x.\nEnd.\nProblem.\n"
        "  A() > 0 -> [{x := A() + B();}*] x > 0\nEnd.\n"
    )
    assert monitor(new) == monitor(old, "m.key") == "x+ = A() + B()"


def test_a_definitions_package_parses_without_a_problem():
    text = (
        "package kyx.mine\n\nDefinitions\n  Real sq(Real x) = x*x;\n"
        "  Real half<< ._0 * 2 = x >>(Real x);\nEnd.\n"
    )
    parsed = parse_file(text, "mine.kyx")
    assert parsed.package == "kyx.mine" and parsed.entries == ()
    with pytest.raises(
        MxError, match="'package kyx.mine' is a library of definitions, with no Problem"
    ):
        parse_archive(text, "mine.kyx")


def test_kyx_math_imports_closed_forms_and_refuses_the_others_where_used():
    text = archive(
        "x >= 0 -> [{a := sqrt(x) + abs(x) + max(x, 1) + sin(x); t := 0; {x' = a, t' = 1}}*] "
        "x >= 0",
        "import kyx.math.{sqrt, abs, max, sin};",
    )
    # KeYmaera X's sqrt, abs, max and sin are the built-ins of the same names
    assert monitor(text) == "x+ = x & a+ = sqrt(x) + abs(x) + max(x, 1) + sin(x) & t+ = 0"
    with pytest.raises(MxError, match=r"m.kyx:4:36: error: 'tanh' of kyx.math has no closed form"):
        monitor(
            archive(
                "x >= 0 -> [{a := x; {a := tanh(x);} t := 0; {x' = a, t' = 1}}*] x >= 0",
                "import kyx.math.tanh;",
            )
        )


def test_implicit_definitions_parse_and_are_refused_where_used():
    text = archive(
        "x >= 0 -> [{a := e1(x); t := 0; {x' = a, t' = 1}}*] x >= 0",
        "implicit Real e1(Real s) = {{e1 := 1;}; {e1' = e1}};",
    )
    with pytest.raises(MxError, match="'e1' is defined implicitly, as the solution of an ODE"):
        monitor(text)


def test_definitions_with_arguments_and_programs():
    text = archive(
        "x >= 0 -> [{ctrl; t := 0; {x' = a, t' = 1}}*] x >= 0",
        "Real k = 2; Real f(Real u, Real w) = (u*w + k); Bool far(Real u) <-> "
        "u > f(2, 3); HP brake ::= { a := -k; }; HP ctrl ::= { ?far(x); a := f(x, x); "
        "++ brake; };",
    )
    # far(x) is x > f(2, 3) = 2*3 + k, folded to 6 + k
    # (the frame both branches share is factored out)
    assert monitor(text) == "x+ = x & t+ = 0 & (x > 6 + k & a+ = x * x + k | a+ = -k)"


def test_a_nullary_definition_over_declared_constants_is_expanded():
    """`Real Fr() = ms*cr;` over constants without values (was `KeyError: 'ms'`)."""
    text = archive(
        "x >= 0 -> [{a := -Fr(); t := 0; {x' = a, t' = 1 & t <= ep}}*] x >= 0",
        "Real ms; Real cr; Real Fr() = ms*cr; Real ep;",
    )
    # (unary minus binds looser than *, in KeYmaera X as in .mx: -ms()*cr() is -(ms()*cr()))
    assert monitor(text) == "0 <= ep() & x+ = x & a+ = -ms() * cr() & t+ = 0"


def test_if_then_else_is_a_choice_with_tests():
    text = archive(
        "x >= 0 -> [{if (x > 5) {a := 0;} else {a := 1;} t := 0; {x' = a, t' = 1}}*] x >= 0"
    )
    assert monitor(text) == "x+ = x & t+ = 0 & (x > 5 & a+ = 0 | !(x > 5) & a+ = 1)"


def test_quantifiers_over_several_variables_bind_them():
    text = archive(r"\forall u, w (u*w >= 0 -> u*w >= 0) -> [{a := 1;}*] true")
    problem = resolve_entry(parse_archive(text, "m.kyx")[0]).problem
    quantified = problem.left
    assert isinstance(quantified, dl.Quantifier) and quantified.variable == "u"
    assert isinstance(quantified.body, dl.Quantifier) and quantified.body.variable == "w"


def test_numbers_as_in_mx():
    """`.5` and `3.` as in `.mx` (KeYmaera X writes 0.5 and 3.0)."""
    assert monitor(archive("x >= 0 -> [{a := .5 + 3.;}*] x >= 0")) == "a+ = 3.5"


# ------------------------------------------------------------------ KeYmaera 3 forms


def test_keymaera_3_statements_without_their_last_semicolon():
    text = (
        "ProgramVariables.\n  R x.\n  R a.\nEnd.\nProblem.\n  x >= 0 -> [{a := 1 ++ "
        "{?x > 1; a := 2}}*] x >= 0\nEnd.\n"
    )
    assert monitor(text, "m.key") == "a+ = 1 | x > 1 & a+ = 2"


def test_keymaera_3_odes_without_braces_and_their_comma_domain():
    text = (
        "ProgramVariables.\n  R x.\n  R v.\nEnd.\nProblem.\n  v >= 0 -> [{v := 1; "
        "x' = v, v' = 0, v >= 0 & x <= 10;}*] x >= 0\nEnd.\n"
    )
    assert monitor(text, "m.key") == "x <= 10 & x+ = x & v+ = 1"  # domain v >= 0 & x <= 10


def test_keymaera_3_constants_among_the_variables_and_undeclared_names():
    """`R k().` among the program variables is a constant; `Abs` is abs; an undeclared name
    is a variable (x, bound) or a constant (c(), read only)."""
    text = (
        "ProgramVariables.\n  R k().\n  R a.\nEnd.\nProblem.\n  k() > 0 -> [{a := "
        "Abs(k() - c()); x := a;}*] x >= 0\nEnd.\n"
    )
    assert monitor(text, "m.key") == "a+ = abs(k() - c()) & x+ = abs(k() - c())"


# ----------------------------------------------------------- what KeYmaera X rejects too


@pytest.mark.parametrize(
    "problem, where",
    [
        ("< ?a=0 > = 0", "8:10: error: syntax error: unexpected '>'"),  # test without ;
        ("< a:=0 > = 0", "8:12: error: syntax error: unexpected '='"),  # assignment without ;
        ("< a' = 0 > = 0", "8:12: error: syntax error: unexpected '>'"),  # ODE without braces
    ],
)
def test_keymaera_x_negative_parser_tests_are_rejected_with_positions(problem, where):
    """The three kinds of KeYmaera X's negative parser tests (examples/dev/t/parsing/negative),
    written anew: at the positions KeYmaera X reports."""
    text = (
        f'ArchiveEntry "Test"\n\nDefinitions\n  Real a;\nEnd.\n\n'
        f"Problem\n  {problem}\nEnd.\n\nEnd.\n"
    )
    with pytest.raises(MxError, match="n.key:" + where):
        parse_archive(text, "n.key")


def test_a_constant_that_the_program_changes_or_runs_is_refused():
    """KeYmaera X's `finishparse.key` kind: a Definitions constant assigned and run as a
    program; both positioned."""
    text = (
        'ArchiveEntry "T"\n Definitions Real x; End.\n Problem x > 0 -> [x := 1;]x > 0 End.\nEnd.\n'
    )
    with pytest.raises(
        MxError,
        match=r"t.kyx:3:20: error: 'x' is a constant of the Definitions, "
        "so the program cannot change it",
    ):
        synthesise(resolve_entry(parse_archive(text, "t.kyx")[0]))
    text = 'ArchiveEntry "T"\n Definitions Real x; End.\n Problem x > 0 -> [x;]x > 0 End.\nEnd.\n'
    with pytest.raises(MxError, match=r"t.kyx:3:20: error: 'x' is used as a program"):
        resolve_entry(parse_archive(text, "t.kyx")[0])
