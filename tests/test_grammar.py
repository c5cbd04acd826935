"""The `.mx` surface syntax: KeYmaera X precedence and associativity, Unicode, post-state
spellings, built-in functions, numbers, comments (issue 2, "The `.mx` language").

Structure is checked on the parsed and resolved AST (written as s-expressions below), printing
on `show.show`, and meaning on one compiled module evaluated at hand-checked points.
"""

from __future__ import annotations

import math

import pytest

import dlreward
from dlreward.compiler.errors import MxError
from dlreward.compiler.language import ast
from dlreward.compiler.language.parse import parse
from dlreward.compiler.language.resolve import resolve
from dlreward.compiler.language.show import show

HEADER = "param A = 2;\nstate x, y, z;\n"


# ------------------------------------------------------------------ helpers


def sexp(node) -> str:
    """A resolved (or parsed) formula or term as an s-expression, spans ignored."""
    if isinstance(node, ast.Num):
        return repr(node.value)
    if isinstance(node, ast.Var):
        return node.name + ("+" if node.post else "")
    if isinstance(node, ast.Param):
        return f"${node.name}"
    if isinstance(node, ast.Ref):
        return node.name + ("()" if node.nullary_call else "")
    if isinstance(node, ast.Neg):
        return f"(neg {sexp(node.operand)})"
    if isinstance(node, ast.BinOp):
        return f"({node.op} {sexp(node.left)} {sexp(node.right)})"
    if isinstance(node, ast.Call):
        return f"({node.function} {' '.join(sexp(a) for a in node.args)})"
    if isinstance(node, ast.Compare):
        return f"({node.op} {sexp(node.left)} {sexp(node.right)})"
    if isinstance(node, ast.Truth):
        return "true" if node.value else "false"
    if isinstance(node, ast.Not):
        return f"(! {sexp(node.operand)})"
    if isinstance(node, ast.And):
        return f"(& {' '.join(sexp(p) for p in node.parts)})"
    if isinstance(node, ast.Or):
        return f"(| {' '.join(sexp(p) for p in node.parts)})"
    if isinstance(node, ast.Implies):
        return f"(-> {sexp(node.left)} {sexp(node.right)})"
    if isinstance(node, ast.Iff):
        return f"(<-> {sexp(node.left)} {sexp(node.right)})"
    raise TypeError(node)


def formula(text: str, header: str = HEADER):
    """The resolved formula of `monitor m = text;`."""
    return resolve(parse(header + f"monitor m = {text};", "g.mx")).monitors["m"].formula


def parsed(text: str, header: str = HEADER):
    """The parsed (unresolved) formula of `monitor m = text;`."""
    program = parse(header + f"monitor m = {text};", "g.mx")
    return program.declarations[-1].value


def term(text: str):
    """The resolved left side of `text > 0`."""
    return formula(f"{text} > 0").left


def syntax_error(text: str) -> MxError:
    with pytest.raises(MxError) as caught:
        parse(HEADER + f"monitor m = {text};", "g.mx")
    assert "syntax error" in str(caught.value)
    return caught.value


# ---------------------------------------------------------- term precedence


@pytest.mark.parametrize(
    "text, expected",
    [
        ("-x^2", "(neg (^ x 2.0))"),  # ^ binds tighter than unary minus
        ("-x*y", "(neg (* x y))"),  # * / bind tighter than unary minus
        ("-x + y", "(+ (neg x) y)"),  # unary minus tighter than binary +
        ("x - -y", "(- x (neg y))"),
        ("x*-y", "(* x (neg y))"),
        ("x^-2", "(^ x (neg 2.0))"),
        ("2^3^2", "(^ 2.0 (^ 3.0 2.0))"),  # ^ is right-associative
        ("x - y - z", "(- (- x y) z)"),  # binary - is left-associative
        ("x/y/z", "(/ (/ x y) z)"),
        ("x + y*z", "(+ x (* y z))"),
        ("(x + y)*z", "(* (+ x y) z)"),
        ("x*y^2", "(* x (^ y 2.0))"),
    ],
)
def test_term_precedence(text, expected):
    assert sexp(term(text)) == expected


# ------------------------------------------------------- formula precedence


@pytest.mark.parametrize(
    "text, expected",
    [
        ("!x<y & z>0", "(& (! (< x y)) (> z 0.0))"),  # the issue's `!a<b & c`
        ("!!x>0", "(! (! (> x 0.0)))"),
        ("x>0 | y>0 & z>0", "(| (> x 0.0) (& (> y 0.0) (> z 0.0)))"),
        ("x>0 & y>0 | z>0", "(| (& (> x 0.0) (> y 0.0)) (> z 0.0))"),
        ("x>0 -> y>0 | z>0", "(-> (> x 0.0) (| (> y 0.0) (> z 0.0)))"),
        ("x>0 | y>0 -> z>0", "(-> (| (> x 0.0) (> y 0.0)) (> z 0.0))"),
        ("x>0 <-> y>0 -> z>0", "(<-> (> x 0.0) (-> (> y 0.0) (> z 0.0)))"),
        ("x>0 -> y>0 <-> z>0", "(<-> (-> (> x 0.0) (> y 0.0)) (> z 0.0))"),
        ("x + 1 > y * 2", "(> (+ x 1.0) (* y 2.0))"),  # arithmetic inside comparisons
        ("(x>0 | y>0) & z>0", "(& (| (> x 0.0) (> y 0.0)) (> z 0.0))"),
    ],
)
def test_formula_precedence(text, expected):
    assert sexp(formula(text)) == expected


@pytest.mark.parametrize(
    "text, expected",
    [
        ("x>0 & y>0 & z>0", "(& (> x 0.0) (& (> y 0.0) (> z 0.0)))"),
        ("x>0 | y>0 | z>0", "(| (> x 0.0) (| (> y 0.0) (> z 0.0)))"),
        ("x>0 -> y>0 -> z>0", "(-> (> x 0.0) (-> (> y 0.0) (> z 0.0)))"),
    ],
)
def test_right_associative_connectives(text, expected):
    # binary as parsed; `normalise` flattens & and | later
    assert sexp(parsed(text)) == expected


def test_iff_is_not_associative():
    error = syntax_error("x>0 <-> y>0 <-> z>0")
    assert "<->" in str(error)
    assert sexp(formula("(x>0 <-> y>0) <-> z>0")) == "(<-> (<-> (> x 0.0) (> y 0.0)) (> z 0.0))"


def test_comparisons_are_not_associative():
    syntax_error("x < y < z")


def test_unicode_reverse_implication():
    assert sexp(formula("x>0 ← y>0")) == "(-> (> y 0.0) (> x 0.0))"


def test_ascii_reverse_implication():
    assert sexp(formula("x>0 <- y>0")) == "(-> (> y 0.0) (> x 0.0))"


# -------------------------------------------------------------------- Unicode


@pytest.mark.parametrize(
    "unicode, ascii_",
    [
        ("x>0 ∧ y>0", "x>0 & y>0"),
        ("x>0 ∨ y>0", "x>0 | y>0"),
        ("¬x>0", "!x>0"),
        ("x>0 → y>0", "x>0 -> y>0"),
        ("x>0 ↔ y>0", "x>0 <-> y>0"),
        ("x ≤ y", "x <= y"),
        ("x ≥ y", "x >= y"),
        ("x ≠ y", "x != y"),
        (
            "x ≤ y ∧ ¬ y ≥ z ∨ x ≠ 1 → y = 0 ↔ z > 0",
            "x <= y & ! y >= z | x != 1 -> y = 0 <-> z > 0",
        ),
    ],
)
def test_unicode_operators(unicode, ascii_):
    assert sexp(formula(unicode)) == sexp(formula(ascii_))


def test_unicode_precedence_matches_ascii():
    assert sexp(formula("x ≤ y ∧ ¬ y ≥ z ∨ x ≠ 1 → y = 0 ↔ z > 0")) == (
        "(<-> (-> (| (& (<= x y) (! (>= y z))) (!= x 1.0)) (= y 0.0)) (> z 0.0))"
    )


# ------------------------------------------------------ names and spellings


def test_nullary_constant_is_the_parameter():
    assert sexp(parsed("A() > x")) == "(> A() x)"
    assert sexp(formula("A() > x")) == "(> $A x)"
    assert formula("A() > x") == formula("A > x")


@pytest.mark.parametrize("text", ["xpost > y", "x+ > y", "(x+) > y"])
def test_post_state_spellings(text):
    resolved = formula(text)
    assert resolved.left == ast.Var("x", True)
    assert sexp(resolved) == "(> x+ y)"


@pytest.mark.parametrize(
    "text, expected",
    [
        ("x+y > 0", "(> (+ x y) 0.0)"),  # a sum, not a post-state variable
        ("x + y > 0", "(> (+ x y) 0.0)"),
        ("x+(y) > 0", "(> (+ x y) 0.0)"),
        ("x+1 > 0", "(> (+ x 1.0) 0.0)"),
        ("x++y > 0", "(> (+ x+ y) 0.0)"),  # post-state of x plus y
        ("x+ + y > 0", "(> (+ x+ y) 0.0)"),
        ("x+ * 2 > 0", "(> (* x+ 2.0) 0.0)"),
        ("x+ > -y", "(> x+ (neg y))"),
        ("xpost - y > 0", "(> (- x+ y) 0.0)"),
    ],
)
def test_post_state_plus_versus_sum(text, expected):
    assert sexp(formula(text)) == expected


def test_post_state_minus():
    assert sexp(formula("x+ - y > 0")) == "(> (- x+ y) 0.0)"


def test_post_variables_map_to_xpost_arguments():
    program = parse(HEADER + "monitor m = xpost = x + 1 & y+ >= y & z > 0;", "g.mx")
    monitor = resolve(program).monitors["m"]
    assert monitor.arguments == ("x", "y", "z", "xpost", "ypost")


# ------------------------------------------------------ functions, numbers


def test_builtin_functions():
    assert sexp(term("min(x, y, z)")) == "(min x y z)"
    assert sexp(term("max(x, y)")) == "(max x y)"
    assert sexp(term("abs(x - y)")) == "(abs (- x y))"
    assert sexp(term("exp(-x^2)")) == "(exp (neg (^ x 2.0)))"
    assert sexp(term("min(max(x, 1), abs(y))")) == "(min (max x 1.0) (abs y))"


@pytest.mark.parametrize(
    "text, value",
    [
        ("1.5e3", 1500.0),
        ("2E-2", 0.02),
        ("1e+2", 100.0),
        (".5", 0.5),
        ("3.", 3.0),
        ("0.1", 0.1),
        ("42", 42.0),
        ("6.02e23", 6.02e23),
        ("1e-300", 1e-300),
    ],
)
def test_numbers(text, value):
    node = term(text)
    assert isinstance(node, ast.Num) and node.value == value


def test_number_keeps_its_spelling_in_show():
    assert show(formula("x <= 1.5e3 & y < .5")) == "x <= 1.5e3 & y < .5"


def test_true_false():
    assert sexp(formula("true & !false")) == "(& true (! false))"
    assert sexp(formula("x > 0 | false")) == "(| (> x 0.0) false)"


def test_comments():
    text = (
        "// line comment at the start\n"
        "x > 0 // to the end of the line & y > 0\n"
        "  & /* block */ y > 0 /* multi\n line * / ** block */ & z > 0 /* a */ /* b */"
    )
    assert sexp(formula(text)) == "(& (> x 0.0) (& (> y 0.0) (> z 0.0)))"


def test_comment_between_declarations_keeps_positions():
    source = "/* header\n comment */ state x;\n// note\nmonitor m = x > 0 & q > 0;"
    with pytest.raises(MxError) as caught:
        resolve(parse(source, "c.mx"))
    assert str(caught.value).startswith("c.mx:4:21:")


# ------------------------------------------------------------ printing


@pytest.mark.parametrize(
    "text",
    [
        "-x^2 + 4 >= 0",
        "!x < y & z > 0",
        "x > 0 | y > 0 & z > 0",
        "(x > 0 | y > 0) & z > 0",
        "x > 0 -> y > 0 -> z > 0",
        "(x > 0 -> y > 0) -> z > 0",
        "x > 0 <-> y > 0",
        "x - (y - z) > 0",
        "x / (y * z) > 0",
        "(-x)^2 > 0",
        "2^3^2 > x",
        "(2^3)^2 > x",
        "min(x, y, z) > max(x, y) & abs(x) < exp(y)",
        "xpost = x + 1 & y+ >= y",
        "A() >= x",
    ],
)
def test_show_reads_back_as_the_same_formula(text):
    resolved = formula(text)
    assert formula(show(resolved)) == resolved


# ------------------------------------------------- meaning (one compiled module)

SOURCE = (
    HEADER
    + """
monitor negpow = -x^2 + 4 >= 0;                        // -(x^2) + 4
monitor powassoc = 2^3^2 = x;                          // 2^(3^2) = 512
monitor unaryprod = -x*y >= 0;                         // -(x*y)
monitor divassoc = x/y/2 = 1;                          // (x/y)/2
monitor funcs = min(x, y, 3) + max(x, y) - abs(x - y) + exp(0) > A();
monitor sci = x <= 1.5e3 & x >= -2E-2 & y < .5e+1;
monitor truth = true & (false | x > 0);
monitor impl = x > 0 -> y > 0;
monitor iff = x > 0 <-> y > 0;
monitor nested = !x<y & z>0;
monitor post = xpost = x + 1 & y+ >= y;
monitor unicode = x ≥ 0 ∧ ¬(y ≤ 0) ∨ x ≠ x;
"""
)


@pytest.fixture(scope="module")
def grammar_module():
    return dlreward.compile_source(SOURCE, "grammar_eval.mx")


def test_meaning_of_precedence(grammar_module):
    m = grammar_module
    assert m.negpow_robustness(1.0) == 3.0  # -(1) + 4, not (-1)^2 + 4 = 5
    assert m.negpow_robustness(3.0) == -5.0
    assert m.negpow_verdict(2.0)
    assert m.powassoc_verdict(512.0) and not m.powassoc_verdict(64.0)
    assert m.powassoc_robustness(64.0) == -448.0
    assert m.unaryprod_robustness(2.0, 3.0) == -6.0
    assert m.divassoc_robustness(8.0, 2.0) == -1.0  # 8/2/2 = 2 (8/(2/2) would be 8)
    # !(x < y) & z > 0: min(x - y, z)
    assert m.nested_robustness(3.0, 1.0, 5.0) == 2.0
    assert m.nested_robustness(1.0, 3.0, 5.0) == -2.0


def test_meaning_of_functions_and_numbers(grammar_module):
    m = grammar_module
    # min(1, 5, 3) + max(1, 5) - |1 - 5| + e^0 = 1 + 5 - 4 + 1 = 3 > A = 2
    assert m.funcs_robustness(1.0, 5.0) == pytest.approx(1.0)
    assert m.funcs_verdict(1.0, 5.0)
    assert m.sci_verdict(1500.0, 4.9) and not m.sci_verdict(1500.5, 4.9)
    assert m.sci_robustness(0.0, 4.0) == pytest.approx(0.02)  # min(1500, 0.02, 1)


def test_meaning_of_connectives(grammar_module):
    m = grammar_module
    assert m.truth_robustness(2.0) == 2.0  # min(∞, max(-∞, 2))
    assert m.truth_verdict(2.0) and not m.truth_verdict(-2.0)
    assert m.impl_robustness(1.0, -2.0) == -1.0  # max(-x, y)
    assert m.impl_robustness(-1.0, -2.0) == 1.0
    assert m.iff_robustness(1.0, 2.0) == 1.0  # max(min(x, y), min(-x, -y))
    assert m.iff_robustness(-1.0, 2.0) == -1.0
    assert m.iff_robustness(-1.0, -3.0) == 1.0
    assert not m.iff_verdict(-1.0, 2.0)
    # x ≥ 0 ∧ ¬(y ≤ 0) ∨ x ≠ x: max(min(x, y), |x - x|)
    assert m.unicode_robustness(2.0, 1.0) == 1.0
    assert m.unicode_robustness(-2.0, 1.0) == 0.0
    assert not m.unicode_verdict(-2.0, 1.0)


def test_meaning_of_post_state(grammar_module):
    m = grammar_module
    assert m.MONITORS["post"]["arguments"] == ("x", "y", "xpost", "ypost")
    assert m.post_robustness(1.0, 2.0, 2.0, 3.0) == 1.0  # x+ = x + 1 holds: Q(y+ >= y)
    assert m.post_robustness(1.0, 2.0, 2.5, 3.0) == -0.5  # else -|x+ - (x + 1)|
    assert m.post_verdict(1.0, 2.0, 2.0, 2.0)
    assert not m.post_verdict(1.0, 2.0, 2.5, 3.0)


def test_monitor_without_arguments():
    m = dlreward.compile_source(
        "monitor always = true;\nmonitor never = !true;\n", "no_arguments.mx"
    )
    assert m.always_verdict() and m.always_robustness() == math.inf
    assert not m.never_verdict() and m.never_robustness() == -math.inf


def test_componentwise_inline_in_reward_with_options():
    source = (
        HEADER + "scaling C(r) = r if r > 0, r^3 otherwise;\n"
        "monitor m = x > 0;\n"
        "reward R = potential_shaping(Q(m) with C on {x}, gamma = 0.5);\n"
    )
    reward = resolve(parse(source, "inline.mx")).rewards["R"]
    assert reward.options["gamma"] == 0.5
    assert [rule.scaling for rule in reward.safety.rules] == ["C"]
    assert reward.safety.rules[0].variables == frozenset({"x"})


@pytest.mark.parametrize(
    "call, message",
    [
        ("potential_shaping(Q(m), C on {x})", "'C on ...' needs 'with'"),
        (
            "potential_shaping(Q(m) with C on {x}, gamma = 1, C on {x})",
            "scale rules must come before the options",
        ),
    ],
)
def test_scale_rules_in_a_reward_call_are_checked(call, message):
    source = (
        HEADER + "scaling C(r) = r if r > 0, r^3 otherwise;\n"
        "monitor m = x > 0;\n"
        f"reward R = {call};\n"
    )
    with pytest.raises(MxError, match=message):
        parse(source, "rules.mx")


def test_componentwise_in_parentheses_inside_reward():
    source = (
        HEADER + "scaling C(r) = r if r > 0, r^3 otherwise;\n"
        "monitor m = x > 0;\n"
        "reward R = potential_shaping((Q(m) with C on {x}), gamma = 0.5);\n"
    )
    model = resolve(parse(source, "paren.mx"))
    assert model.rewards["R"].options["gamma"] == 0.5


@pytest.mark.parametrize("grammar", ["mx.lark", "kyx.lark", "mapping.lark"])
def test_the_grammars_have_no_lalr_conflicts(grammar, caplog):
    """Lark settles a shift/reduce conflict silently (by shifting): such a conflict once read
    the `&` of an ODE's evolution domain into the last rate. Every conflict is a defect."""
    import logging

    from lark import logger

    from dlreward.compiler.language.parse import lalr_parser

    level = logger.level
    logger.setLevel(logging.DEBUG)
    try:
        with caplog.at_level(logging.DEBUG, logger="lark"):
            lalr_parser(grammar, debug=True)
    finally:
        logger.setLevel(level)
    conflicts = [r.getMessage() for r in caplog.records if "conflict" in r.getMessage()]
    assert conflicts == []
