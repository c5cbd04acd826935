"""KeYmaera 3 problem files (issue 27, item 2): every construct read, each model of our own
checked against a KeYmaera X twin written by hand (the same entry, the same monitor text), the
refusals positioned and by name, and `dlreward convert`'s archive read back as the same entry.
The models here are written for these tests."""

from __future__ import annotations

import dataclasses

import pytest

from dlreward.cli import main
from dlreward.compiler.errors import MxError
from dlreward.compiler.language.show import show
from dlreward.kyx import dl, monitor_of, parse_archive, resolve_entry, synthesise
from dlreward.kyx.archive import archive_text
from dlreward.kyx.reader import parse_file


def entry_of(text: str, filename: str = "m.key") -> dl.Entry:
    return parse_archive(text, filename)[0]


def monitor(text: str, filename: str = "m.key") -> str:
    return show(synthesise(resolve_entry(entry_of(text, filename))).monitor)


def archive(problem: str, definitions: str = "", variables: str = "") -> str:
    """The KeYmaera X twin, an entry named as the KeYmaera 3 file `m.key` is."""
    return (
        f'ArchiveEntry "m"\n Definitions {definitions} End.\n ProgramVariables '
        f"{variables} End.\n Problem {problem} End.\nEnd.\n"
    )


def assert_twins(key3: str, kyx: str) -> None:
    """The same entry (definitions, program variables, problem: spans aside) and the same
    monitor text; both read under one file name, so that the monitors' headers agree too."""
    assert entry_of(key3) == entry_of(kyx)
    assert monitor_of(key3, "m.key")[0] == monitor_of(kyx, "m.key")[0]


def refusal(text: str, filename: str = "m.key") -> str:
    """The first line of the message a model is refused with, from reading to synthesis."""
    with pytest.raises(MxError) as caught:
        synthesise(resolve_entry(entry_of(text, filename)))
    return str(caught.value).split("\n")[0]


# ----------------------------------------------------------------- the models and twins

TANK = r"""/* a tank of our own: level y, inflow u */
\sorts { R; }
\settings { "[DLOptions]first=1
[DLOptions]second=2" }
\functions {
  R f;   // the inflow when open
  R ep;
}
\programVariables { R y, u; R t; }
\problem {
  f > 0 & ep > 0 & y >= 0
  -> \[ ((u := f ++ u := 0); t := 0; {y' = u, t' = 1, t <= ep})* \] y >= 0
}
"""
TANK_KYX = archive(
    "f > 0 & ep > 0 & y >= 0 -> [{{u := f; ++ u := 0;} t := 0; "
    "{y' = u, t' = 1 & t <= ep}}*] y >= 0",
    "Real f; Real ep;",
    "Real y; Real u; Real t;",
)

DECLARED = r"""\functions { R b; }
\problem {
  \[ R x, v \] (\[ R a; R t; a := 0; t := 0; \]
    (b > 0 & v >= 0 -> \[ ((a := -b ++ a := 0); t := 0; {x' = v, v' = a, t' = 1 & v >= 0})*
                       \] v >= 0))
}
"""
DECLARED_KYX = archive(
    "[a := 0; t := 0;](b > 0 & v >= 0 -> [{{a := -b; ++ a := 0;} t := 0; "
    "{x' = v, v' = a, t' = 1 & v >= 0}}*] v >= 0)",
    "Real b;",
    "Real x; Real v; Real a; Real t;",
)

QUANTIFIED = r"""\functions { R c; }
\programVariables { R x, a; }
\problem {
  \forall R s; (s^2 >= 0) & \exists R w. w > c
  -> \[ (a := *; ?\exists R w; (w = a + 1 & w > 0); x := x + a)* \] x >= 0
}
"""
QUANTIFIED_KYX = archive(
    r"\forall s (s^2 >= 0) & \exists w w > c -> "
    r"[{a := *; ?\exists w (w = a + 1 & w > 0); x := x + a;}*] x >= 0",
    "Real c;",
    "Real x; Real a;",
)

CONDITIONAL = r"""\programVariables { R x, a, t; }
\problem {
  x >= 0 -> \[ (if (x > 5) then a := 0 else a := 1 fi; if x < 2 then a := a + 1 fi;
                t := 0; {x' = a, t' = 1})* \] x >= 0
}
"""
CONDITIONAL_KYX = archive(
    "x >= 0 -> [{if (x > 5) {a := 0;} else {a := 1;} "
    "if (x < 2) {a := a + 1;} t := 0; {x' = a, t' = 1}}*] x >= 0",
    variables="Real x; Real a; Real t;",
)

ODES = r"""\functions { R A; R ep; }
\programVariables { R x, v, a, t, y; }
\problem {
  v >= 0 -> \[ (a := A; t := 0;
                {x' = v, v' = a, t' = 1 & v >= 0 & t <= ep};
                {y' = 1, x' = v, y <= 10, x >= 0, v >= 0};
                {x' = v; v` = -a, (v >= 0 & t <= ep)};
                y' = 2)* \] x >= 0
}
"""
ODES_KYX = archive(
    "v >= 0 -> [{a := A; t := 0; {x' = v, v' = a, t' = 1 & v >= 0 & t <= ep} "
    "{y' = 1, x' = v & y <= 10 & x >= 0 & v >= 0} {x' = v, v' = -a & v >= 0 & t <= ep} {y' = 2}}*] "
    "x >= 0",
    "Real A; Real ep;",
    "Real x; Real v; Real a; Real t; Real y;",
)

EXTERNAL = r"""\functions { R k; \external R Sqrt(R); \external R Exp(R); \external R E;
  \external R Sin(R); R g(R); }
\programVariables { R x, a; }
\problem {
  k > 0 -> \[ (a := Sqrt(Abs(x)) + Max(x, k) - Min(x, 0) + Exp(x) * E)* \] x >= 0
}
"""
EXTERNAL_KYX = archive(
    "k > 0 -> [{a := sqrt(abs(x)) + max(x, k) - min(x, 0) + exp(x) * e();}*] x >= 0",
    "import kyx.math.{sqrt, abs, max, min, exp, e}; Real k; Real g(Real);",
    "Real x; Real a;",
)

SEMICOLONS = r"""\programVariables { R x, a, b; }
\problem {
  x >= 0 -> \[ (a := 1 ++ a := 2; b := a;)*@invariant(b >= 1) \] x >= 0
}
"""
# `;` binds looser than `++` in KeYmaera 3: (a := 1 ++ a := 2); b := a
SEMICOLONS_KYX = archive(
    "x >= 0 -> [{{a := 1; ++ a := 2;} b := a;}*] x >= 0", variables="Real x; Real a; Real b;"
)

PER_LINE = r"""\programVariables {
  R x;
  R a;
}
\problem { \[ R t; R s; \] \[ (a := 1; t := 0;)* \] x >= 0 }
"""

LOOPS = r"""\programVariables { R x, a; }
\problem {
  x >= 0 -> \[ a := 0; x := x + 1*; (a := a + 1)*@invariant(a >= 0);
               (if x > 0 then a := 1 fi)* \] x >= 0
}
"""

WHILE = r"""\programVariables { R x; }
\problem { x >= 0 -> \[ while (x < 5) x := x + 1 end \] x >= 5 }
"""

CHOSEN = r"""\functions { R b; R A; }
\programVariables { R x, v, a; }
\problem { v >= 0 -> \[ (a := *; ?-b <= a & a <= .5*A; {x' = v, v' = a})* \] v >= 0 }
"""

SIGNS = r"""\programVariables { R x, y, a; }
\problem { x >= 0 -> \[ (a := -x*y + -x^2 - -y + x^-2)* \] x >= 0 }
"""

GROUPED = r"""\programVariables { R x; }
\problem { (x > 0 & x > 1) & x > 2 | x > 3 -> \[ (x := x)* \] x >= 0 }
"""

DIAMOND = r"""\functions { R A; }
\programVariables { R x, a; }
\problem { \< a := *; ?a <= A; ?[x := x + a] x <= A + x \> (apost = a) }
"""

SEQUENT = r"""\programVariables { R x, y; }
\problem { x > 0, y > 0 ==> \[ (x := x + y)* \] x > 0, y < 0 }
"""

NONRIGID = r"""\functions { \nonRigid R u; R c; }
\predicates { ok(R); }
\programVariables { R x; }
\problem { c > 0 -> \[ (u := c; x := u)* \] x > 0 }
"""

KEY3_MODELS = [TANK, DECLARED, QUANTIFIED, CONDITIONAL, ODES, EXTERNAL, SEMICOLONS]
ROUND_TRIP = KEY3_MODELS + [
    PER_LINE,
    LOOPS,
    WHILE,
    CHOSEN,
    SIGNS,
    GROUPED,
    DIAMOND,
    SEQUENT,
    NONRIGID,
]


@pytest.mark.parametrize(
    "key3, kyx",
    [
        (TANK, TANK_KYX),
        (DECLARED, DECLARED_KYX),
        (QUANTIFIED, QUANTIFIED_KYX),
        (CONDITIONAL, CONDITIONAL_KYX),
        (ODES, ODES_KYX),
        (EXTERNAL, EXTERNAL_KYX),
        (SEMICOLONS, SEMICOLONS_KYX),
    ],
    ids=["sections", "declarations", "quantifiers", "if", "odes", "externals", "semicolons"],
)
def test_a_keymaera_3_model_reads_as_its_keymaera_x_twin(key3, kyx):
    assert_twins(key3, kyx)


# ----------------------------------------------------- the constructs, one by one, by hand


def test_sections_comments_and_settings_are_read_and_the_constants_are_definitions():
    entry = entry_of(TANK)
    assert entry.variables == ("y", "u", "t") and entry.name == "m"
    assert [(d.kind, d.name) for d in entry.definitions.values()] == [
        ("constant", "f"),
        ("constant", "ep"),
    ]
    # at duration 0 the domain t <= ep is 0 <= ep, a conjunct over the constant ep
    assert monitor(TANK) == "0 <= ep() & y+ = y & t+ = 0 & (u+ = f() | u+ = 0)"


def test_semicolon_binds_looser_than_choice():
    """`a := 1 ++ a := 2; b := a` is `(a := 1 ++ a := 2); b := a`: b gets the chosen a (were
    `;` tighter, as in KeYmaera X, the first branch would keep b: a+ = 1 & b+ = b)."""
    assert monitor(SEMICOLONS) == "a+ = 1 & b+ = 1 | a+ = 2 & b+ = 2"


def test_declarations_in_modalities_are_program_variables_and_a_declaring_modality_is_its_post():
    entry = entry_of(DECLARED)
    assert entry.variables == ("x", "v", "a", "t")
    assert isinstance(entry.problem, dl.Modality)  # [a := 0; t := 0](...): the [R x, v] is gone
    assert isinstance(entry.problem.program, dl.Compose)


def test_one_declaration_per_line_and_trailing_semicolons():
    key3 = PER_LINE
    kyx = archive("[{a := 1; t := 0;}*] x >= 0", variables="Real x; Real a; Real t; Real s;")
    assert_twins(key3, kyx)


def test_loops_written_star_after_a_statement_an_if_and_parentheses():
    key3 = LOOPS
    kyx = archive(
        "x >= 0 -> [a := 0; {x := x + 1;}* {a := a + 1;}* {if (x > 0) {a := 1;}}*] x >= 0",
        variables="Real x; Real a;",
    )
    assert entry_of(key3) == entry_of(kyx)
    assert entry_of(
        key3.replace("(if x > 0 then a := 1 fi)*", "if x > 0 then a := 1 fi*")
    ) == entry_of(kyx)


def test_while_is_a_loop_of_its_test_and_body_then_the_negated_test():
    key3 = WHILE
    kyx = archive("x >= 0 -> [{?x < 5; x := x + 1;}* ?!(x < 5);] x >= 5", variables="Real x;")
    assert entry_of(key3) == entry_of(kyx)
    # a loop with a statement after it: both are refused alike (no controller monitor)
    assert refusal(key3).split(": error: ")[1] == refusal(kyx).split(": error: ")[1]
    assert entry_of(key3.replace(" end ", " elihw ")) == entry_of(kyx)  # the other closing


def test_nondeterministic_assignment_and_a_test_after_it():
    key3 = CHOSEN
    kyx = archive(
        "v >= 0 -> [{a := *; ?-b <= a & a <= 0.5*A; {x' = v, v' = a}}*] v >= 0",
        "Real b; Real A;",
        "Real x; Real v; Real a;",
    )
    assert_twins(key3, kyx)
    # by hand: the chosen a is a+, bounded by the test; `.5` is written as KeYmaera X writes it
    assert monitor(key3) == "-b() <= a+ & a+ <= 0.5 * A() & x+ = x & v+ = v"


def test_ode_forms_domains_and_separators():
    entry = entry_of(ODES)
    odes = [s for s in dl.statements(entry.problem.right.program.body) if isinstance(s, dl.ODE)]
    assert [o.variables for o in odes] == [("x", "v", "t"), ("y", "x"), ("x", "v"), ("y",)]
    assert [show(o.domain) for o in odes] == [
        "v >= 0 & t <= ep",
        "y <= 10 & x >= 0 & v >= 0",
        "v >= 0 & t <= ep",
        "true",
    ]


def test_unary_minus_binds_tighter_than_times_and_a_power_may_take_a_signed_exponent():
    """KeYmaera 3 reads `-x*y` as `(-x)*y` (KeYmaera X as `-(x*y)`), `-x^2` as `-(x^2)`."""
    key3 = SIGNS
    kyx = archive(
        "x >= 0 -> [{a := (-x)*y + (-(x^2)) - (-y) + x^(-2);}*] x >= 0",
        variables="Real x; Real y; Real a;",
    )
    assert entry_of(key3) == entry_of(kyx)
    assert entry_of(key3) != entry_of(kyx.replace("(-x)*y", "-x*y"))


def test_conjunctions_are_read_to_the_right_and_parentheses_kept():
    key3 = GROUPED
    kyx = archive("(x > 0 & x > 1) & x > 2 | x > 3 -> [{x := x;}*] x >= 0", variables="Real x;")
    assert entry_of(key3) == entry_of(kyx)
    assert entry_of(key3) != entry_of(kyx.replace("(x > 0 & x > 1)", "x > 0 & x > 1"))


def test_diamond_modality_and_a_box_inside_a_test():
    key3 = DIAMOND
    kyx = archive(
        "<a := *; ?a <= A; ?[x := x + a;] x <= A + x;> (apost = a)", "Real A;", "Real x; Real a;"
    )
    assert entry_of(key3) == entry_of(kyx)


def test_a_sequent_is_its_antecedent_implying_its_succedent():
    key3 = SEQUENT
    kyx = archive("x > 0 & y > 0 -> [{x := x + y;}*] x > 0 | y < 0", variables="Real x; Real y;")
    assert entry_of(key3) == entry_of(kyx)


def test_non_rigid_nullary_functions_and_predicates():
    key3 = NONRIGID
    # the program variables in the order of the file: \nonRigid u first
    kyx = archive(
        "c > 0 -> [{u := c; x := u;}*] x > 0", "Real c; Bool ok(Real);", "Real u; Real x;"
    )
    assert_twins(key3, kyx)


def test_constants_may_be_written_with_parentheses_and_names_must_be_declared():
    key3 = r"""\functions { R c; }
\programVariables { R x; }
\problem { c() > 0 -> \[ (x := c)* \] x > 0 }
"""
    assert monitor(key3) == "x+ = c()"
    undeclared = key3.replace(r"(x := c)*", r"(x := d)*")
    assert "m.key:3:32: error: undefined symbol 'd'" in refusal(undeclared)


def test_a_keymaera_3_file_is_told_apart_by_its_content_not_its_suffix():
    assert entry_of(TANK, "m.kyx").variables == ("y", "u", "t")
    assert entry_of(TANK_KYX, "m.key").variables == ("y", "u", "t")
    assert parse_file("// a comment first\n" + TANK, "m.key").entries[0].variables == (
        "y",
        "u",
        "t",
    )


# ------------------------------------------------------------------------- the refusals


@pytest.mark.parametrize(
    "text, expected",
    [
        (
            r"\problem { \[[ x := 1 \]] x > 0 }",
            r"m.key:1:12: error: '\[[' is a trace modality of differential temporal dynamic logic",
        ),
        (
            r"\problem { x > 0 -> \<< x := 1 \>> x > 0 }",
            r"m.key:1:21: error: '\<<' is a trace modality",
        ),
        (r"\problem { \( x := 1 \) x > 0 }", r"m.key:1:12: error: '\(' opens a hybrid game"),
        (
            "\\sorts { R; C; }\n\\problem { true }",
            "m.key:1:13: error: the sort C: only the reals R have a meaning",
        ),
        (
            "\\programVariables { C x; }\n\\problem { true }",
            "m.key:1:21: error: the sort C: only the reals R",
        ),
        (r"\problem { \forall Q i; i > 0 }", "m.key:1:20: error: the sort Q"),
        (
            "\\programVariables { R x, u; }\n\\problem { \\[ \\exists R u; {x' = u} \\] x > 0 }",
            r"m.key:2:15: error: a differential-algebraic constraint \exists ... in a program",
        ),
        (
            "\\programVariables { R x, v; }\n"
            "\\problem { \\[ {x' = v, \\exists R w; v' = w} \\] x > 0 }",
            "m.key:2:24: error: a differential-algebraic constraint (a formula over primed "
            "variables that is no equation x' = θ)",
        ),
        (
            "\\programVariables { R x, v; }\n\\problem { \\[ {x' = v, v' <= 2} \\] x > 0 }",
            "m.key:2:24: error: a differential inequality (<= with a primed variable)",
        ),
        (
            "\\programVariables { R x; }\n\\problem { \\[ x' >= 1 \\] x > 0 }",
            "m.key:2:15: error: a differential inequality (>= with a primed variable)",
        ),
        (
            "\\programVariables { R x, v; }\n\\problem { \\[ {x' = v, v = x'} \\] x > 0 }",
            "m.key:2:24: error: a differential-algebraic constraint: "
            "an equation of an ODE is x' = θ",
        ),
        (
            "\\programVariables { R x; }\n\\problem { \\[ {x'' = 1} \\] x > 0 }",
            "m.key:2:16: error: a higher derivative x''",
        ),
        (
            "\\programVariables { R x; }\n\\problem { \\[ x := 1 || x := 2 \\] x > 0 }",
            "m.key:2:22: error: '||' is KeYmaera 3's parallel composition",
        ),
        (
            "\\programVariables { R x; }\n\\problem { {x := 1} x > 0 }",
            "m.key:2:12: error: '{' starts a KeY update",
        ),
        (
            "\\schemaVariables { }\n\\problem { true }",
            r"m.key:1:1: error: '\schemaVariables' is a section of KeY's proof rules",
        ),
        (
            "\\functions { \\nonRigid R f(R); }\n\\problem { true }",
            "m.key:1:26: error: the non-rigid function f",
        ),
        (
            "\\programVariables { R x; }\n\\problem { \\[ {x > 0} \\] x > 0 }",
            "m.key:2:15: error: an ODE without equations",
        ),
        (
            "\\functions { \\external R Sin(R); }\n\\programVariables { R x; }\n"
            "\\problem { \\[ x := Sin(x) + 1 \\] x > 0 }",
            "m.key:3:20: error: 'Sin' is an external function of KeYmaera 3 that .mx does not have",
        ),
        (
            "\\programVariables { R x; R x; }\n\\problem { true }",
            "m.key:1:28: error: 'x' is declared twice (first at line 1)",
        ),
        (
            "\\functions { R x; }\n\\problem { \\[ R x; x := 1 \\] x > 0 }",
            r"m.key:2:17: error: 'x' is declared in \functions and again as a program variable",
        ),
        ("\\problem { true }\n\\problem { false }", r"m.key:2:1: error: a second \problem"),
    ],
)
def test_what_has_no_meaning_for_a_monitor_is_refused_by_name_where_it_is_written(text, expected):
    assert refusal(text).startswith(expected)


def test_a_keymaera_3_syntax_error_is_positioned_with_a_caret_and_says_how_it_was_read():
    text = "\\programVariables { R x; }\n\\problem {\n  \\[ x := 1; ; \\] x > 0\n}\n"
    with pytest.raises(MxError) as caught:
        entry_of(text)
    first, source, caret = str(caught.value).split("\n")
    assert first.startswith(
        "m.key:3:14: error: syntax error (read as a KeYmaera 3 problem "
        "file): unexpected ';'; expected "
    )
    assert (source, caret) == ("      \\[ x := 1; ; \\] x > 0", "    " + " " * 13 + "^")


def test_a_file_in_neither_format_is_told_which_formats_are_read():
    with pytest.raises(MxError) as caught:
        entry_of("/* notes */\nhello world\n", "notes.key")
    message = str(caught.value)
    assert message.startswith(
        "notes.key:2:1: error: syntax error: unexpected 'hello': this is "
        "neither a KeYmaera X archive nor a KeYmaera 3 problem file"
    )
    assert "ArchiveEntry" in message and "\\problem" in message
    # a KeYmaera X archive broken later is told its own syntax error, not this
    with pytest.raises(MxError) as caught:
        entry_of(TANK_KYX.replace("Problem f > 0", "Problem f > > 0"))
    assert "neither" not in str(caught.value)


# ------------------------------------------------------------------- convert and the CLI


@pytest.mark.parametrize("key3", ROUND_TRIP)
def test_the_keymaera_x_archive_of_a_model_reads_back_as_the_same_entry_and_monitor(key3):
    converted = archive_text(parse_archive(key3, "m.key"))
    assert dataclasses.replace(entry_of(converted, "m.kyx"), file="") == dataclasses.replace(
        entry_of(key3), file=""
    )
    assert outcome(converted, "m.kyx") == outcome(key3)


def outcome(text: str, filename: str = "m.key") -> str:
    """The monitor, or the message (without its position) that refuses to make one."""
    try:
        return monitor(text, filename)
    except MxError as error:
        return error.message


def test_dlreward_convert_writes_the_archive_and_refuses_to_overwrite_its_input(tmp_path, capsys):
    old, new = tmp_path / "tank.key", tmp_path / "tank.kyx"
    old.write_text(TANK)
    assert main(["convert", str(old), "-o", str(new)]) == 0
    assert capsys.readouterr().out == f"wrote {new}: 1 KeYmaera X archive entry (tank)\n"
    assert new.read_text().startswith('ArchiveEntry "tank"')
    assert main(["monitor", str(new)]) == 0
    from_archive = capsys.readouterr().out.split("\n", 1)[1]  # past the line naming the file
    assert main(["monitor", str(old)]) == 0
    assert capsys.readouterr().out.split("\n", 1)[1] == from_archive
    assert main(["convert", str(old), "-o", str(old)]) == 1
    assert "refusing to overwrite it" in capsys.readouterr().err
    assert old.read_text() == TANK


def test_dlreward_compile_takes_a_keymaera_3_file(tmp_path, capsys):
    old = tmp_path / "tank.key"
    old.write_text(TANK)
    reward, test = tmp_path / "tank_reward.py", tmp_path / "test_tank_reward.py"
    assert main(["compile", str(old), "-o", str(reward), "--test", str(test)]) == 0
    assert reward.exists() and test.exists()


def test_convert_keeps_an_archive_entry_s_kind_and_refuses_an_older_keymaera_x_problem_file():
    theorem = TANK_KYX.replace('ArchiveEntry "m"', 'Theorem "m"')
    assert archive_text(parse_archive(theorem, "m.kyx")).startswith('Theorem "m"')
    older = (
        "ProgramVariables.\n  R x.\nEnd.\nProblem.\n  x >= 0 -> [{x := x + c();}*] x >= 0\nEnd.\n"
    )
    with pytest.raises(MxError, match="entry 'm' is an older KeYmaera X problem file"):
        archive_text(parse_archive(older, "m.key"))
