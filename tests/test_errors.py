"""User errors (issue 2): every one names file:line:col, shows the offending line with a caret
under the offending text, and says what was expected; the CLI prints it and exits 1 without a
traceback, usage errors exit 2, and a failed compile leaves an existing output file untouched.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import dlreward.build
from dlreward.cli import main
from dlreward.compiler import compile_text
from dlreward.compiler.errors import MxError

ROOT = Path(__file__).resolve().parents[1]
SLC = ROOT / "models" / "slc.mx"
BASE = "param A = 1;\nstate v, d;\nmonitor m = v >= 0 & d > v;\n"


def error_of(source: str, filename: str = "f.mx") -> MxError:
    with pytest.raises(MxError) as caught:
        compile_text(source, filename)
    return caught.value


def assert_points_at(
    error, source: str, line: int, column: int, text: str, *fragments: str, filename: str = "f.mx"
):
    """The message starts with file:line:col, quotes the line, and carets exactly `text`."""
    rendered = str(error)
    head, quoted, caret = rendered.split("\n")[:3]
    assert head.startswith(f"{filename}:{line}:{column}: error: "), rendered
    source_line = source.splitlines()[line - 1]
    assert quoted == "    " + source_line, rendered
    assert source_line[column - 1 : column - 1 + len(text)] == text, rendered
    assert caret == "    " + " " * (column - 1) + "^" * len(text), rendered
    for fragment in fragments:
        assert fragment in head, rendered


# ------------------------------------------------------------- syntax errors


@pytest.mark.parametrize(
    "source, line, column, text, expected",
    [
        ("state x\nmonitor m = x > 0;", 2, 1, "monitor", "expected ',', ';'"),
        ("state x;\nmonitor m = (x > 0;", 2, 19, ";", "expected ')'"),
        ("state x;\nmonitor m = x >> 1;", 2, 16, ">", "expected '(', '-'"),
        ("state x;\nmonitor m = x > 0 ->;", 2, 21, ";", "expected '!', '('"),
        ("state x;\nmonitr m = x > 0;", 2, 1, "monitr", "'monitor'"),
        ("state x;\nmonitor m = x < 1 < 2;", 2, 19, "<", "expected '&'"),
        ("state x;\nmonitor m = x > 0 <-> x > 1 <-> x > 2;", 2, 29, "<->", "expected ';'"),
        ("state x;\nmonitor m = x ≥≥ 0;", 2, 16, "≥", "expected '('"),
        (
            "state x;\nreward R = logical(Q(m));",
            2,
            12,
            "logical",
            "expected logical_constraint or potential_shaping",
        ),
    ],
)
def test_syntax_error(source, line, column, text, expected):
    error = error_of(source)
    assert_points_at(error, source, line, column, text, "syntax error", expected)


def test_syntax_error_at_end_of_file():
    source = "state x;\nmonitor m = x >"
    error = error_of(source)
    assert_points_at(error, source, 2, 15, ">", "unexpected end of file", "expected '('")


def test_unexpected_character_is_located():
    source = "state x;\nmonitor m = x $ 0;"
    assert_points_at(error_of(source), source, 2, 15, "$", "unexpected character '$'")


def test_unexpected_character_says_what_was_expected():
    assert "; expected" in str(error_of("state x;\nmonitor m = x $ 0;")).split("\n")[0]


# ------------------------------------------------------------ names


@pytest.mark.parametrize(
    "source, line, column, text, fragments",
    [
        (
            "state velocity;\nmonitor m = velocty > 0;",
            2,
            13,
            "velocty",
            ("undefined symbol 'velocty'", "did you mean 'velocity'?"),
        ),
        (
            BASE + "reward R = logical_constraint(Q(mm), delta = 1);",
            4,
            33,
            "mm",
            ("undefined monitor 'mm'", "did you mean 'm'?"),
        ),
        (
            'import "scalings.mx";\n' + BASE + "safety s = strong_penalti(Q(m));",
            5,
            12,
            "strong_penalti",
            ("undefined scaling function", "did you mean 'strong_penalty'?"),
        ),
        (BASE + "safety s = Q(m) with C9 on {v};", 4, 22, "C9", ("undefined scaling function",)),
        (
            BASE + "safety s = Q(m) with C on {w};\nscaling C(r) = r;",
            4,
            22,
            "C",
            ("undefined scaling function 'C'",),
        ),  # declared after its use
        ("state x;\nmonitor m = qq > 0;", 2, 13, "qq", ("undefined symbol 'qq'",)),
    ],
)
def test_undefined_symbol(source, line, column, text, fragments):
    assert_points_at(error_of(source), source, line, column, text, *fragments)


def test_undefined_variable_in_scaling_rule_suggests_a_state_variable():
    source = BASE + "scaling C(r) = r;\nsafety s = Q(m) with C on {vv};"
    error = error_of(source)
    assert_points_at(
        error, source, 5, 22, "C", "undefined state variable 'vv'", "did you mean 'v'?"
    )


@pytest.mark.parametrize(
    "source, line, column, text, first",
    [
        ("param A = 1;\nstate A;", 2, 7, "A", "first as parameter at f.mx:1:7"),
        (BASE + "def m = 1;", 4, 5, "m", "first as monitor at f.mx:3:9"),
        ("state x, y, x;", 1, 13, "x", "first as state variable at f.mx:1:7"),
        (
            BASE + "scaling C(r) = r;\nscaling C(r) = r^3;",
            5,
            9,
            "C",
            "first as scaling function at f.mx:4:9",
        ),
        (
            'import "scalings.mx";\nstate x;\nparam preferred_distance = 2;',
            3,
            7,
            "preferred_distance",
            "first as parameter at",
        ),
    ],
)
def test_name_declared_twice(source, line, column, text, first):
    error = error_of(source)
    assert_points_at(error, source, line, column, text, f"'{text}' is declared twice", first)


def test_undeclared_constant_is_a_free_constant_and_the_cli_says_so(tmp_path, capsys):
    """KeYmaera X writes constants as `A()`: one without `param` is an argument (as in KeYmaera
    X's generated monitors), and `compile` says so, with the declared name it resembles."""
    source = tmp_path / "typo.mx"
    source.write_text("param Amax = 1;\nstate v;\nmonitor m = v < Amx();\n", encoding="utf-8")
    output = tmp_path / "typo_reward.py"
    assert main(["compile", str(source), "-o", str(output)]) == 0
    err = capsys.readouterr().err
    assert "Amx() has no 'param' declaration" in err and "did you mean Amax()" in err
    module = dlreward.build.import_path(output)
    assert module.MONITORS["m"]["arguments"] == ("v", "Amx")
    assert module.m_verdict(1.0, 2.0) and not module.m_verdict(3.0, 2.0)


def test_definition_cycle():
    source = "def a = b;\ndef b = a + 1;\nstate x;\nmonitor m = a > x;"
    assert_points_at(error_of(source), source, 2, 9, "a", "definition cycle: a -> b -> a")


@pytest.mark.parametrize(
    "source, line, column, text, fragments",
    [
        (
            "state x;\nmonitor m = xpost > 0 & zpost > 0;",
            2,
            25,
            "zpost",
            ("post-state variable 'zpost' has no pre-state counterpart 'z'", "declare 'state z;'"),
        ),
        (
            "state x;\nmonitor m = x+ > 0 & z+ > 0;",
            2,
            22,
            "z+",
            ("post-state variable 'z+' has no pre-state counterpart", "declare 'state z;'"),
        ),
    ],
)
def test_post_state_without_pre_state(source, line, column, text, fragments):
    assert_points_at(error_of(source), source, line, column, text, *fragments)


def test_unknown_parameter_override():
    with pytest.raises(MxError, match=r"unknown parameter\(s\) C; declared: A"):
        compile_text(BASE, "f.mx", {"C": 2.0})


def test_a_front_end_option_for_an_mx_file():
    # `dlreward compile f.mx --entry E`: the option belongs to another kind of file, and is
    # refused rather than ignored; an option left at None is none
    with pytest.raises(MxError, match=r"f.mx: an .mx file takes no option entry"):
        compile_text(BASE, "f.mx", entry="E", monitor=None)
    assert compile_text(BASE, "f.mx", entry=None).monitors


# --------------------------------------------------------------- arity


ARITY = [
    (
        "state x, y;\nmonitor m = min(x) > 0;",
        2,
        13,
        "min(x)",
        "min takes at least 2 argument(s), got 1",
    ),
    (
        "state x, y;\nmonitor m = abs(x, y) > 0;",
        2,
        13,
        "abs(x, y)",
        "abs takes 1 argument(s), got 2",
    ),
    (
        "state x, y;\nmonitor m = sqrt(x, y) > 0;",
        2,
        13,
        "sqrt(x, y)",
        "sqrt takes 1 argument(s), got 2",
    ),
    ("state x, y;\nmonitor m = cbrt(x) > 0;", 2, 13, "cbrt", "unknown function 'cbrt'"),
]


@pytest.mark.parametrize("source, line, column, text, message", ARITY)
def test_arity_error_is_an_mx_error(source, line, column, text, message):
    assert_points_at(error_of(source), source, line, column, text, message)


def test_nullary_call_of_a_builtin_function_is_an_arity_error():
    source = "state x;\nmonitor m = exp() > 0;"
    assert_points_at(error_of(source), source, 2, 13, "exp()", "exp takes 1 argument(s), got 0")


# --------------------------------------------------------- term vs formula


TERM_FORMULA = [
    (
        "state x;\nmonitor m = x + 1;",
        2,
        13,
        "x + 1",
        "a monitor must be a formula, but this is a term",
    ),
    (
        "state x, y;\nmonitor m = x > 0 & y;",
        2,
        21,
        "y",
        "a formula is needed here, but 'y' is a term",
    ),  # a bare name: resolve decides
    ("state x;\nmonitor m = !(x);", 2, 15, "x", "a formula is needed here, but 'x' is a term"),
    (
        "state x, y;\nmonitor m = x + (y > 0) > 0;",
        2,
        18,
        "y > 0",
        "the right operand of '+' must be a term, but this is a formula",
    ),
    (
        "state x;\nmonitor m = (x > 0) > 1;",
        2,
        14,
        "x > 0",
        "the left side of '>' must be a term, but this is a formula",
    ),
    (
        "state x;\nmonitor m = x > 0;\nscaling c(r) = r if r, r^3 otherwise;",
        3,
        21,
        "r",
        "a formula is needed here, but 'r' is a term",
    ),
    (
        "state x;\nmonitor m = x > 0;\nscaling c(r) = (r > 0) otherwise;",
        3,
        17,
        "r > 0",
        "a case value must be a term, but this is a formula",
    ),
]


@pytest.mark.parametrize("source, line, column, text, message", TERM_FORMULA)
def test_term_formula_error_is_an_mx_error(source, line, column, text, message):
    assert_points_at(error_of(source), source, line, column, text, message)


def test_non_constant_parameter_and_option():
    source = "state v;\nparam A = v;"
    assert_points_at(error_of(source), source, 2, 11, "v", "parameter A must be a constant")
    source = BASE + "reward R = logical_constraint(Q(m), delta = v);"
    assert_points_at(error_of(source), source, 4, 45, "v", "option delta must be a constant")


def test_parameter_division_by_zero():
    source = "param p = 1/0;"
    assert_points_at(error_of(source), source, 1, 11, "1/0", "parameter p evaluates to inf")


def test_formula_definition_used_as_formula():
    compiled = compile_text("state v;\ndef ok = v > 0;\nmonitor m = ok & v < 1;", "f.mx")
    assert set(compiled.monitors) == {"m"}


# ---------------------------------------------------------- scaling, rewards


@pytest.mark.parametrize(
    "declaration, counterexample",
    [
        ("scaling bad(r) = r^2 otherwise;", "bad(-1) = 1, but bad(r)*r must be > 0 for r != 0"),
        ("scaling bad(r) = -r;", "bad(1) = -1"),
        ("scaling bad(r) = r + 1 otherwise;", "bad(0) = 1, but bad(0) must be 0"),
        ("scaling bad(r) = r if r > 0, 0 otherwise;", "bad(-1) = 0"),
    ],
)
def test_scaling_function_breaking_def4(declaration, counterexample):
    source = BASE + declaration
    assert_points_at(
        error_of(source), source, 4, 9, "bad", "scaling function bad breaks Def. 4", counterexample
    )


def test_scaling_function_satisfying_def4_compiles():
    compiled = compile_text(BASE + "scaling ok(r) = r if r > 0, r^3 otherwise;", "f.mx")
    assert compiled.obligations["ok"].status == "proved"


@pytest.mark.parametrize(
    "reward, column, option, allowed",
    [
        ("logical_constraint(Q(m), delt = 1)", 37, "delt", "options: delta"),
        ("potential_shaping(Q(m), delta = 1)", 36, "delta", "options: gamma"),
    ],
)
def test_unknown_reward_option(reward, column, option, allowed):
    source = BASE + f"reward R = {reward};"
    assert_points_at(
        error_of(source), source, 4, column, option, f"has no option '{option}'", allowed
    )


def test_missing_otherwise():
    source = BASE + "scaling c(r) = r if r > 0, r^3 if r <= 0;"
    assert_points_at(
        error_of(source),
        source,
        4,
        28,
        "r^3 if r <= 0",
        "scaling function c needs a last case 'otherwise'",
    )


def test_otherwise_not_last():
    source = BASE + "scaling c(r) = r otherwise, r^3 if r <= 0;"
    assert_points_at(
        error_of(source), source, 4, 16, "r otherwise", "'otherwise' must be the last case"
    )


def test_tolerance_errors():
    source = "tolerance 1e-6;\ntolerance 1e-6;"
    assert_points_at(
        error_of(source), source, 2, 1, "tolerance 1e-6", "the equality tolerance is declared twice"
    )
    source = "tolerance -1;"
    assert_points_at(error_of(source), source, 1, 1, "tolerance -1", "the tolerance must be >= 0")


def test_missing_import():
    source = 'import "nope.mx";'
    assert_points_at(error_of(source), source, 1, 8, '"nope.mx"', "cannot find 'nope.mx'")


def test_error_in_an_imported_file_names_that_file(tmp_path):
    (tmp_path / "lib.mx").write_text("param k = 1;\nscaling c(r) = r^2;\n", encoding="utf-8")
    main_file = tmp_path / "main.mx"
    main_file.write_text('import "lib.mx";\nstate x;\nmonitor m = x > k;\n', encoding="utf-8")
    with pytest.raises(MxError) as caught:
        compile_text(main_file.read_text(), str(main_file))
    head, quoted, caret = str(caught.value).split("\n")[:3]
    assert head.startswith(f"{(tmp_path / 'lib.mx').resolve()}:2:9: error: scaling function c")
    assert quoted == "    scaling c(r) = r^2;"
    assert caret == "    " + " " * 8 + "^"


# ------------------------------------------------------------------- CLI


@pytest.fixture
def broken(tmp_path):
    path = tmp_path / "broken.mx"
    path.write_text("state x;\nmonitor m = x >> 0;\n", encoding="utf-8")
    return path


def test_cli_compile_user_error_exits_1(broken, tmp_path, capsys):
    assert main(["compile", str(broken), "-o", str(tmp_path / "out.py")]) == 1
    captured = capsys.readouterr()
    assert f"{broken}:2:16: error: syntax error" in captured.err
    assert "    monitor m = x >> 0;\n" in captured.err
    assert "               ^" in captured.err
    assert "Traceback" not in captured.err + captured.out
    assert not (tmp_path / "out.py").exists()


def test_cli_failed_compile_leaves_output_untouched(broken, tmp_path, capsys):
    output = tmp_path / "reward.py"
    output.write_text("# the previous, good module\n", encoding="utf-8")
    before = output.stat()
    test_output = tmp_path / "test_reward.py"
    test_output.write_text("# the previous sign test\n", encoding="utf-8")
    status = main(["compile", str(broken), "-o", str(output), "--test", str(test_output)])
    assert status == 1
    assert output.read_text(encoding="utf-8") == "# the previous, good module\n"
    assert output.stat().st_mtime_ns == before.st_mtime_ns
    assert test_output.read_text(encoding="utf-8") == "# the previous sign test\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "broken.mx",
        "reward.py",
        "test_reward.py",
    ]  # no temp files
    assert "Traceback" not in capsys.readouterr().err


def test_cli_failed_obligation_leaves_output_untouched(tmp_path, capsys):
    source = tmp_path / "bad_scaling.mx"
    source.write_text(BASE + "scaling bad(r) = r^2 otherwise;\n", encoding="utf-8")
    output = tmp_path / "reward.py"
    output.write_text("old\n", encoding="utf-8")
    assert main(["compile", str(source), "-o", str(output)]) == 1
    assert output.read_text(encoding="utf-8") == "old\n"
    err = capsys.readouterr().err
    assert f"{source}:4:9: error: scaling function bad breaks Def. 4: bad(-1) = 1" in err


def test_write_atomically_keeps_old_file_when_writing_fails(tmp_path, monkeypatch):
    from dlreward import build

    output = tmp_path / "reward.py"
    output.write_text("old\n", encoding="utf-8")

    def failing_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(build.os, "replace", failing_replace)
    with pytest.raises(OSError):
        build.write_atomically(output, "new\n")
    assert output.read_text(encoding="utf-8") == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["reward.py"]


@pytest.mark.parametrize("command", ["show", "eval"])
def test_cli_show_and_eval_user_error_exit_1(command, broken, capsys):
    argv = [command, str(broken)] + (["--at", "x=1"] if command == "eval" else [])
    assert main(argv) == 1
    captured = capsys.readouterr()
    assert f"{broken}:2:16: error: syntax error" in captured.err
    assert "Traceback" not in captured.err


def test_cli_missing_file_exits_1(tmp_path, capsys):
    assert main(["show", str(tmp_path / "missing.mx")]) == 1
    err = capsys.readouterr().err
    assert "cannot read" in err and "missing.mx" in err


@pytest.mark.parametrize(
    "at, message",
    [
        (["p=0", "v=10"], "--at is missing vdes, d, e, apost for monitor slc"),
        (
            ["p=0", "v=10", "vdes=13.89", "d=22.22", "e=250", "apost=1", "speed=3"],
            "--at names no state variable or argument of the monitors: speed",
        ),
        (
            ["p=nan", "v=10", "vdes=13.89", "d=22.22", "e=250", "apost=1"],
            "slc: argument p is NaN or infinite",
        ),
    ],
)
def test_cli_eval_bad_state_exits_1(at, message, capsys):
    assert main(["eval", str(SLC), "--at", *at]) == 1
    captured = capsys.readouterr()
    assert message in captured.err
    assert "Traceback" not in captured.err


def test_cli_param_before_the_file_keeps_the_file(capsys):
    """`--param` takes one NAME=VALUE, so the file after it stays the file."""
    at = ["p=0", "v=10", "vdes=13.89", "d=22.22", "e=250", "apost=1"]
    assert main(["eval", "--param", "A=2", str(SLC), "--at", *at]) == 0
    assert "slc: verdict True" in capsys.readouterr().out


def test_cli_unknown_parameter_exits_1(capsys):
    assert main(["show", str(SLC), "--param", "C=1"]) == 1
    assert "unknown parameter(s) C" in capsys.readouterr().err


def test_cli_arity_error_exits_1(tmp_path, capsys):
    source = tmp_path / "arity.mx"
    source.write_text("state x, y;\nmonitor m = min(x) > 0;\n", encoding="utf-8")
    assert main(["show", str(source)]) == 1
    assert f"{source}:2:13: error: min takes at least 2" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        [],
        ["frobnicate"],
        ["compile"],
        ["compile", "models/slc.mx"],  # -o is required
        ["show", "models/slc.mx", "--stage", "bogus"],
        ["eval", "models/slc.mx"],  # --at is required
        ["eval", "models/slc.mx", "--at", "p=0", "--goal-reward", "much"],
        ["eval", "models/slc.mx", "--at", "p=zero"],  # not a number
        ["eval", "models/slc.mx", "--at", "p"],  # not NAME=VALUE
        ["eval", "--at", "p=0", "models/slc.mx"],  # the file swallowed by --at
        ["check", "--no-such-option"],
    ],
)
def test_cli_usage_error_exits_2(argv, capsys):
    with pytest.raises(SystemExit) as caught:
        main(argv)
    assert caught.value.code == 2
    captured = capsys.readouterr()
    assert "usage:" in captured.err
    assert "Traceback" not in captured.err


def test_cli_success_exits_0(tmp_path, capsys):
    output = tmp_path / "slc_reward.py"
    assert main(["compile", str(SLC), "-o", str(output)]) == 0
    assert output.read_text(encoding="utf-8").startswith("# Generated by dlreward")
    assert f"wrote {output}" in capsys.readouterr().out
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]


def test_definition_of_the_wrong_kind_points_at_its_use():
    source = "state v;\ndef S = v > 1;\nmonitor m = S + 1 > 0;"
    assert_points_at(
        error_of(source), source, 3, 13, "S", "a term is needed here, but 'S' is a formula"
    )


def test_expected_tokens_are_all_named():
    message = str(error_of("stat v;"))
    for keyword in ("'state'", "'tolerance'", "end of file"):
        assert keyword in message
    assert "$END" not in message


def test_cli_compile_reports_each_obligation(tmp_path, capsys):
    output = tmp_path / "slc_reward.py"
    assert main(["compile", str(SLC), "-o", str(output)]) == 0
    printed = capsys.readouterr().out
    assert "scaling C1: Def. 4 proved" in printed and "scaling C2: Def. 4 proved" in printed
    assert output.read_text(encoding="utf-8").startswith("# Generated by dlreward")
