"""Variable mappings (dlreward.mapping): the expression language, the shipped
Configurations 1 and 2 of Sect. 5, and error messages that name the file and the culprit."""

import json

import numpy as np
import pytest

from dlreward.mapping import (
    MappingError,
    load_mapping,
    mapping_from_dict,
    parse_expression,
    shipped_mapping_names,
)

SLC_ARGUMENTS = ("p", "v", "vdes", "d", "e", "apost")
SLC_PRE_STATE = ("p", "v", "vdes", "d", "e")
SLC_POST_STATE = ("apost",)

S0 = {"position": 240.0, "speed": 12.0, "acceleration": 0.5, "speed_limit": 50 / 3.6,
      "next_limit": 80 / 3.6, "next_limit_distance": 10.0, "second_limit": 40 / 3.6,
      "second_limit_distance": 150.0}
S1 = dict(S0, acceleration=-1.25)


@pytest.mark.parametrize("text, expected", [
    ("s0.position", 240.0),
    ("s0.position + s0.next_limit_distance", 250.0),
    ("2 + 3 * 4", 14.0),
    ("(2 + 3) * 4", 20.0),
    ("10 - 4 - 3", 3.0),            # left associative
    ("12 / 3 / 2", 2.0),
    ("-s1.acceleration", 1.25),
    ("--2", 2.0),
    ("2 * -3", -6.0),
    ("1.5e1 + .5", 15.5),
    ("s1.acceleration - s0.acceleration", -1.75),
    ("  s0.speed*3.6  ", 12.0 * 3.6),
])
def test_expression_values(text, expected):
    assert parse_expression(text).evaluate(S0, S1) == pytest.approx(expected)


def test_expression_evaluates_on_arrays():
    s0 = {key: np.full(3, value) for key, value in S0.items()}
    s0["position"] = np.array([0.0, 10.0, 20.0])
    value = parse_expression("s0.position + s0.next_limit_distance").evaluate(s0, s0)
    np.testing.assert_allclose(value, [10.0, 20.0, 30.0])


@pytest.mark.parametrize("text, message", [
    ("", "empty expression"),
    ("s2.position", "unknown state 's2'"),
    ("__import__('os')", "unexpected"),
    ("s0.position +", "found the end"),
    ("(s0.position", "missing ')'"),
    ("s0.position s0.speed", "unexpected"),
    ("s0.speed ** 2", "expected a number"),
    ("position", "unexpected"),
])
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
        (240.0, 12.0, 50 / 3.6, 80 / 3.6, 250.0, -1.25))


def test_configuration2_is_the_papers():
    """Sect. 5: as Configuration 1 but the current limit -> d."""
    mapping = load_mapping("configuration2")
    mapping.check("slc", SLC_ARGUMENTS, SLC_PRE_STATE, SLC_POST_STATE)
    assert mapping.values(SLC_ARGUMENTS, S0, S1) == pytest.approx(
        (240.0, 12.0, 50 / 3.6, 50 / 3.6, 250.0, -1.25))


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


@pytest.mark.parametrize("data, message", [
    ("{not json", "not valid JSON"),
    ([1, 2], "must be a JSON object"),
    ({"arguments": {}}, "non-empty object"),
    ({"arguments": {"v": "s0.speed"}, "argumnets": {}}, "unknown key"),
    ({"arguments": {"v": "s0.speed +"}}, "argument 'v'"),
    ({"arguments": {"v": ["s0.speed"]}}, "must be a string or a number"),
])
def test_mapping_file_errors_name_the_file(tmp_path, data, message):
    path = _write(tmp_path, data)
    with pytest.raises(MappingError, match=message) as raised:
        load_mapping(path)
    assert str(path) in str(raised.value)


def test_unknown_mapping_name_lists_the_shipped_ones():
    with pytest.raises(MappingError, match="configuration1, configuration2"):
        load_mapping("configuration3")


def test_check_against_the_monitor():
    mapping = mapping_from_dict({"arguments": {"p": "s0.position", "v": "s0.speed",
                                               "extra": "1"}}, source="x.json")
    with pytest.raises(MappingError, match=r"x.json: .*no expression for vdes, d, e, apost; "
                                           r"extra not an argument"):
        mapping.check("slc", SLC_ARGUMENTS, SLC_PRE_STATE, SLC_POST_STATE)


def test_pre_state_must_read_s0_and_post_state_s1():
    arguments = dict(load_mapping("configuration1").texts())
    wrong_pre = mapping_from_dict({"arguments": dict(arguments, v="s1.speed")}, "a.json")
    with pytest.raises(MappingError, match="'v' is a pre-state variable .* reads s1.speed"):
        wrong_pre.check("slc", SLC_ARGUMENTS, SLC_PRE_STATE, SLC_POST_STATE)
    wrong_post = mapping_from_dict({"arguments": dict(arguments, apost="s0.acceleration")},
                                   "b.json")
    with pytest.raises(MappingError, match="'apost' is a post-state variable"):
        wrong_post.check("slc", SLC_ARGUMENTS, SLC_PRE_STATE, SLC_POST_STATE)


def test_unknown_state_key_is_named():
    mapping = mapping_from_dict({"arguments": {"v": "s0.velocity"}}, source="c.json")
    with pytest.raises(MappingError, match=r"c.json: argument 'v': the environment has no "
                                           r"s0.velocity \(it reports position, speed"):
        mapping.check_state_keys(S0, S1)


def test_division_by_zero_is_a_mapping_error():
    mapping = mapping_from_dict({"arguments": {"v": "s0.speed / (s0.position - 240)"}}, "d.json")
    with pytest.raises(MappingError, match="d.json: an expression divides by zero"):
        mapping.values(("v",), S0, S1)
