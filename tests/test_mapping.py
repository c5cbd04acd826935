"""Variable mappings (dlreward.mappings): the expression language, the shipped
Configurations 1 and 2 of Sect. 5, and error messages that name the file and the culprit."""

import dataclasses
import json

import hypothesis.strategies as st
import numpy as np
import pytest
from hypothesis import given, settings

from dlreward.mappings import (
    Arithmetic,
    MappingError,
    Number,
    StateValue,
    load_mapping,
    mapping_from_dict,
    parse_expression,
    shipped_mapping_names,
)

SLC_ARGUMENTS = ("p", "v", "vdes", "d", "e", "apost")
SLC_PRE_STATE = ("p", "v", "vdes", "d", "e")
SLC_POST_STATE = ("apost",)

S0 = {
    "position": 240.0,
    "speed": 12.0,
    "acceleration": 0.5,
    "speed_limit": 50 / 3.6,
    "next_limit": 80 / 3.6,
    "next_limit_distance": 10.0,
    "second_limit": 40 / 3.6,
    "second_limit_distance": 150.0,
}
S1 = dict(S0, acceleration=-1.25)


@pytest.mark.parametrize(
    "text, expected",
    [
        ("s0.position", 240.0),
        ("s0.position + s0.next_limit_distance", 250.0),
        ("2 + 3 * 4", 14.0),
        ("(2 + 3) * 4", 20.0),
        ("10 - 4 - 3", 3.0),  # left associative
        ("12 / 3 / 2", 2.0),
        ("-s1.acceleration", 1.25),
        ("--2", 2.0),
        ("2 * -3", -6.0),
        ("1.5e1 + .5", 15.5),
        ("s1.acceleration - s0.acceleration", -1.75),
        ("  s0.speed*3.6  ", 12.0 * 3.6),
    ],
)
def test_expression_values(text, expected):
    assert parse_expression(text).evaluate(S0, S1) == pytest.approx(expected)


def test_expression_evaluates_on_arrays():
    s0 = {key: np.full(3, value) for key, value in S0.items()}
    s0["position"] = np.array([0.0, 10.0, 20.0])
    value = parse_expression("s0.position + s0.next_limit_distance").evaluate(s0, s0)
    np.testing.assert_allclose(value, [10.0, 20.0, 30.0])


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "empty expression"),
        ("s2.position", "unknown state 's2'"),
        ("__import__('os')", "unexpected"),
        ("s0.position +", "found the end"),
        ("(s0.position", "missing ')'"),
        ("s0.position s0.speed", "unexpected"),
        ("s0.speed ** 2", "expected a number"),
        ("position", "unexpected"),
    ],
)
def test_expression_errors(text, message):
    with pytest.raises(MappingError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse_expression(text)


def test_shipped_mappings():
    assert {"configuration1", "configuration2"} <= set(shipped_mapping_names())


def test_configuration1_is_the_papers():
    """Sect. 5: x->p, v->v, v_lim->vdes, a->a+, first upcoming limit -> d, x + distance -> e."""
    mapping = load_mapping("configuration1")
    mapping.check("slc", SLC_ARGUMENTS, SLC_PRE_STATE, SLC_POST_STATE)
    assert mapping.values(SLC_ARGUMENTS, S0, S1) == pytest.approx(
        (240.0, 12.0, 50 / 3.6, 80 / 3.6, 250.0, -1.25)
    )


def test_configuration2_is_the_papers():
    """Sect. 5: as Configuration 1 but the current limit -> d."""
    mapping = load_mapping("configuration2")
    mapping.check("slc", SLC_ARGUMENTS, SLC_PRE_STATE, SLC_POST_STATE)
    assert mapping.values(SLC_ARGUMENTS, S0, S1) == pytest.approx(
        (240.0, 12.0, 50 / 3.6, 50 / 3.6, 250.0, -1.25)
    )


def _write(tmp_path, data):
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return path


def test_mapping_file_roundtrip(tmp_path):
    path = _write(tmp_path, {"name": "mine", "arguments": {"v": "s0.speed", "apost": 0}})
    mapping = load_mapping(path)
    assert mapping.name == "mine" and mapping.source == str(path)
    assert mapping.values(("v", "apost"), S0, S1) == (12.0, 0.0)
    assert mapping.texts() == {"v": "s0.speed", "apost": "0.0"}


@pytest.mark.parametrize(
    "data, message",
    [
        ("{not json", "not valid JSON"),
        ([1, 2], "must be a JSON object"),
        ({"arguments": {}}, "non-empty object"),
        ({"arguments": {"v": "s0.speed"}, "argumnets": {}}, "unknown key"),
        ({"arguments": {"v": "s0.speed +"}}, "argument 'v'"),
        ({"arguments": {"v": ["s0.speed"]}}, "must be a string or a number"),
    ],
)
def test_mapping_file_errors_name_the_file(tmp_path, data, message):
    path = _write(tmp_path, data)
    with pytest.raises(MappingError, match=message) as raised:
        load_mapping(path)
    assert str(path) in str(raised.value)


def test_unknown_mapping_name_lists_the_shipped_ones():
    with pytest.raises(MappingError, match="configuration1, configuration2"):
        load_mapping("configuration3")


def test_check_against_the_monitor():
    mapping = mapping_from_dict(
        {"arguments": {"p": "s0.position", "v": "s0.speed", "extra": "1"}}, source="x.json"
    )
    with pytest.raises(
        MappingError,
        match=r"x.json: .*no expression for vdes, d, e, apost; "
        r"extra not an argument",
    ):
        mapping.check("slc", SLC_ARGUMENTS, SLC_PRE_STATE, SLC_POST_STATE)


def test_pre_state_must_read_s0_and_post_state_s1():
    arguments = dict(load_mapping("configuration1").texts())
    wrong_pre = mapping_from_dict({"arguments": dict(arguments, v="s1.speed")}, "a.json")
    with pytest.raises(MappingError, match="'v' is a pre-state variable .* reads s1.speed"):
        wrong_pre.check("slc", SLC_ARGUMENTS, SLC_PRE_STATE, SLC_POST_STATE)
    wrong_post = mapping_from_dict(
        {"arguments": dict(arguments, apost="s0.acceleration")}, "b.json"
    )
    with pytest.raises(MappingError, match="'apost' is a post-state variable"):
        wrong_post.check("slc", SLC_ARGUMENTS, SLC_PRE_STATE, SLC_POST_STATE)


def test_unknown_state_key_is_named():
    mapping = mapping_from_dict({"arguments": {"v": "s0.velocity"}}, source="c.json")
    with pytest.raises(
        MappingError,
        match=r"c.json: argument 'v': the environment has no "
        r"s0.velocity \(it reports position, speed",
    ):
        mapping.check_state_keys(S0, S1)


def test_division_by_zero_is_a_mapping_error():
    mapping = mapping_from_dict({"arguments": {"v": "s0.speed / (s0.position - 240)"}}, "d.json")
    with pytest.raises(MappingError, match="d.json: an expression divides by zero"):
        mapping.values(("v",), S0, S1)


# --- the grammar (grammars/mapping.lark): each operator, precedence, associativity ------------
A0 = {"speed": np.array([12.0, 6.0])}
A1 = {"acceleration": np.array([-1.25, 0.5])}


@pytest.mark.parametrize(
    "text, on_floats, on_arrays",
    [
        # s0.speed = 12 (arrays: 12, 6), s1.acceleration = -1.25 (arrays: -1.25, 0.5)
        ("s0.speed + s1.acceleration", 10.75, [10.75, 6.5]),
        ("s0.speed - s1.acceleration", 13.25, [13.25, 5.5]),
        ("s0.speed * s1.acceleration", -15.0, [-15.0, 3.0]),
        ("s0.speed / s1.acceleration", -9.6, [-9.6, 12.0]),
        ("-s0.speed", -12.0, [-12.0, -6.0]),
        ("(s0.speed)", 12.0, [12.0, 6.0]),
        ("0.5", 0.5, 0.5),
    ],
)
def test_each_operator_on_floats_and_arrays(text, on_floats, on_arrays):
    expression = parse_expression(text)
    assert expression.evaluate(S0, S1) == pytest.approx(on_floats)
    np.testing.assert_allclose(expression.evaluate(A0, A1), on_arrays)


@pytest.mark.parametrize(
    "text, tree",
    [
        ("s0.a - s0.b - s0.c", "((s0.a - s0.b) - s0.c)"),  # one level: to the left
        ("s0.a / s0.b / s0.c", "((s0.a / s0.b) / s0.c)"),
        ("s0.a - s0.b + s0.c", "((s0.a - s0.b) + s0.c)"),
        ("s0.a / s0.b * s0.c", "((s0.a / s0.b) * s0.c)"),
        ("s0.a - (s0.b - s0.c)", "(s0.a - (s0.b - s0.c))"),
        ("s0.a + s0.b * s0.c", "(s0.a + (s0.b * s0.c))"),  # * / above + -
        ("s0.a * s0.b - s0.c / s0.d", "((s0.a * s0.b) - (s0.c / s0.d))"),
        ("-s0.a * s0.b", "((0.0 - s0.a) * s0.b)"),  # unary minus above * /
        ("s0.a * -s0.b", "(s0.a * (0.0 - s0.b))"),
        ("s0.a - -s0.b", "(s0.a - (0.0 - s0.b))"),
        ("--s0.a", "(0.0 - (0.0 - s0.a))"),
        ("-(s0.a + s0.b)", "(0.0 - (s0.a + s0.b))"),
        ("((s1.a))", "s1.a"),
        ("2", "2.0"),
        ("1e3", "1000.0"),
        (".5", "0.5"),
        ("7.", "7.0"),
        ("2E-2", "0.02"),
    ],
)
def test_precedence_and_associativity(text, tree):
    assert str(parse_expression(text)) == tree


def test_the_tree_is_made_of_frozen_nodes():
    tree = parse_expression("s0.a - s0.b - 2")
    assert tree == Arithmetic(
        "-", Arithmetic("-", StateValue("s0", "a"), StateValue("s0", "b")), Number(2.0)
    )
    with pytest.raises(dataclasses.FrozenInstanceError):
        tree.operator = "+"


@pytest.mark.parametrize(
    "text, expected",
    [
        ("1 - 2 * 3 / 4 + 5", 4.5),  # 1 - 1.5 + 5
        ("2 / 4 / 8", 0.0625),  # (2 / 4) / 8, not 2 / (4 / 8) = 4
        ("-2 * -3 - -1", 7.0),
        ("-(1 - 4) * 2", 6.0),
    ],
)
def test_evaluation_follows_precedence(text, expected):
    assert parse_expression(text).evaluate({}, {}) == expected


def _trees():
    leaves = st.one_of(
        st.floats(min_value=0, allow_infinity=False, allow_nan=False).map(Number),
        st.builds(
            StateValue,
            st.sampled_from(["s0", "s1"]),
            st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,6}", fullmatch=True),
        ),
    )
    return st.recursive(
        leaves,
        lambda inner: st.builds(Arithmetic, st.sampled_from("+-*/"), inner, inner),
        max_leaves=12,
    )


@given(_trees())
@settings(max_examples=200, deadline=None)
def test_str_parses_back_to_the_same_tree(tree):
    """What a run's config records (`texts()`) reads back as the mapping it ran with."""
    assert parse_expression(str(tree)) == tree


def test_texts_are_the_fully_parenthesised_expressions():
    assert load_mapping("configuration1").texts() == {
        "p": "s0.position",
        "v": "s0.speed",
        "vdes": "s0.speed_limit",
        "d": "s0.next_limit",
        "e": "(s0.position + s0.next_limit_distance)",
        "apost": "s1.acceleration",
    }


# --- positioned errors ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    "text, message",
    [
        (
            "s0.speed ** 2",
            "<expression>:1:11: error: unexpected '*': "
            "expected a number, s0.key, s1.key, '-' or '('\n"
            "    s0.speed ** 2\n"
            "              ^",
        ),
        (
            "(s0.speed + 1",
            "<expression>:1:14: error: missing ')': "
            "expected an operator + - * / or ')' but found the end\n"
            "    (s0.speed + 1\n"
            "                 ^",
        ),
        (
            "s0.speed s1.x",
            "<expression>:1:10: error: unexpected 's1.x': expected an operator + - * / or the end\n"
            "    s0.speed s1.x\n"
            "             ^^^^",
        ),
        (
            "2 * speed",
            "<expression>:1:5: error: unexpected 'speed' (a state value is s0.key or s1.key)\n"
            "    2 * speed\n"
            "        ^^^^^",
        ),
        (
            "1 + s0.v % 2",
            "<expression>:1:10: error: unexpected '%' "
            "(allowed: numbers, s0.key, s1.key, + - * / ( ))\n"
            "    1 + s0.v % 2\n"
            "             ^",
        ),
        (
            "1 + st.v",
            "<expression>:1:5: error: unknown state 'st': use s0 (before the step) or s1 (with the "
            "control choice)\n"
            "    1 + st.v\n"
            "        ^^",
        ),
    ],
)
def test_an_expression_error_shows_line_column_and_the_offending_text(text, message):
    with pytest.raises(MappingError) as raised:
        parse_expression(text)
    assert str(raised.value) == message


MAPPING_FILE = """{
  "name": "mine",
  "arguments": {
    "p": "s0.position",
    "v": %s
  }
}
"""


@pytest.mark.parametrize(
    "written, column, caret",
    [
        ('"s0.speed +"', 21, "^"),  # the end: the closing quote
        ('"s0.\\u0073peed $"', 25, "^"),  # an escape is six characters in the file
        ('"s0.x\\ud835\\udc65 $"', 28, "^"),  # a surrogate pair, twelve for one character
        ('"s0.speed * (s9.x)"', 23, "^^"),
        ("1e400", 10, "^"),  # a number read as inf
    ],
)
def test_an_error_in_a_mapping_file_points_into_the_file(tmp_path, written, column, caret):
    path = tmp_path / "mine.json"
    path.write_text(MAPPING_FILE % written)
    with pytest.raises(MappingError) as raised:
        load_mapping(path)
    where, shown, underline = str(raised.value).split("\n")
    assert where.startswith(f"{path}:5:{column}: error: argument 'v': ")
    assert shown == f'        "v": {written}'
    assert underline == " " * (4 + column - 1) + caret


def test_an_error_in_a_dict_points_into_the_expression():
    with pytest.raises(MappingError) as raised:
        mapping_from_dict({"arguments": {"v": "s0.speed +"}}, source="x.json")
    assert str(raised.value) == (
        "x.json:1:11: error: argument 'v': expected a number, s0.key, s1.key, '-' or '(' but "
        "found the end\n"
        "    s0.speed +\n"
        "              ^"
    )
