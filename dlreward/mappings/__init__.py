"""Variable mappings: which environment quantity feeds which monitor argument (paper, Sect. 5),
and the mappings shipped with dlreward beside this file (`configuration1.json` and
`configuration2.json`, the two configurations of Sect. 5; `longicontrol_plant.json` and
`longicontrol_model.json`, LongiControl's states for `models/slc.kyx`'s plant and model monitors).

A monitor is evaluated over two states (Def. 1, Fig. 1): s0, the state before the agent acts, and
s1, s0 with the agent's control choice. The environment reports both in `info["s0"]` and
`info["s1"]`; a *variable mapping* says, for every argument of a compiled monitor, which
expression over those two states gives its value. Pre-state arguments (p, v, ...) may read only
s0, post-state arguments (apost) only s1 (docs/semantics.md, "States").

A mapping is data, a JSON file (`dlreward/mappings/configuration1.json` is Configuration 1):

    {
      "name": "configuration1",
      "description": "free text",
      "arguments": {
        "p": "s0.position",
        "e": "s0.position + s0.next_limit_distance",
        "apost": "s1.acceleration"
      }
    }

Expressions are tiny: numbers, `s0.key` / `s1.key`, `+ - * /`, unary minus and parentheses. Lark
parses them by the grammar `grammars/mapping.lark`, never `eval`; they evaluate on plain floats
(one environment) and on numpy arrays (a vector environment) alike, and `str()` writes them back
as text that parses to the same tree (fully parenthesised; not a literal beyond the floats, read
as inf), as a run's config records them. A bad expression's error names the file, line and
column and shows the line with a caret.

Reading order: `load_mapping` / `mapping_from_dict` -> `VariableMapping` (`check`, `values`) ->
the three node types of an expression -> `parse_expression` and the grammar's node builder ->
how an error finds its place in the mapping file.
"""

from __future__ import annotations

import functools
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import lark
from lark import Lark, Transformer, v_args

from dlreward.compiler.errors import positioned_message
from dlreward.compiler.language.ast import Span
from dlreward.compiler.language.parse import lalr_parser, line_and_column

STATE_NAMES = ("s0", "s1")
MAPPING_FILE_KEYS = ("name", "description", "arguments")


class MappingError(ValueError):
    """A mapping file or expression is malformed, or does not fit a monitor or an environment."""


# --- loading ------------------------------------------------------------------------------------
def shipped_mapping_names() -> list[str]:
    """Names of the mappings in `dlreward/mappings/` (`configuration1`, `configuration2`)."""
    folder = resources.files("dlreward.mappings")
    return sorted(
        entry.name[: -len(".json")] for entry in folder.iterdir() if entry.name.endswith(".json")
    )


def load_mapping(name_or_path: str | Path) -> VariableMapping:
    """A shipped mapping by name (`"configuration1"`) or a mapping file by path."""
    text_name = str(name_or_path)
    path = Path(text_name)
    if path.suffix == ".json" or path.exists():
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as error:
            raise MappingError(f"cannot read mapping file {path}: {error.strerror}") from None
        source = str(path)
    else:
        if text_name not in shipped_mapping_names():
            raise MappingError(
                f"unknown mapping {text_name!r}: not a file, and the shipped mappings are "
                f"{', '.join(shipped_mapping_names())}"
            )
        text = (
            resources.files("dlreward.mappings")
            .joinpath(f"{text_name}.json")
            .read_text(encoding="utf-8")
        )
        source = f"dlreward/mappings/{text_name}.json"
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise MappingError(f"{source}: not valid JSON: {error}") from None
    return mapping_from_dict(data, source, default_name=path.stem, file_text=text)


def mapping_from_dict(
    data: Mapping,
    source: str = "<dict>",
    default_name: str = "mapping",
    file_text: str | None = None,
) -> VariableMapping:
    """Build a mapping from the parsed JSON object (or a dict written in Python). `file_text`,
    the JSON that `data` was read from, lets an expression's error point into the file; without
    it the error points into the expression."""
    if not isinstance(data, Mapping):
        raise MappingError(f"{source}: a mapping must be a JSON object, got {type(data).__name__}")
    unknown = sorted(set(data) - set(MAPPING_FILE_KEYS))
    if unknown:
        raise MappingError(
            f"{source}: unknown key(s) {', '.join(map(repr, unknown))}; "
            f"a mapping has {', '.join(MAPPING_FILE_KEYS)}"
        )
    arguments = data.get("arguments")
    if not isinstance(arguments, Mapping) or not arguments:
        raise MappingError(
            f'{source}: "arguments" must be a non-empty object {{monitor argument: expression}}'
        )
    expressions = {}
    for argument, text in arguments.items():
        if isinstance(text, bool) or not isinstance(text, (str, int, float)):
            raise MappingError(
                f"{source}: argument {argument!r}: the expression must be a "
                f"string or a number, got {text!r}"
            )
        try:
            expressions[str(argument)] = parse_expression(str(text))
        except ExpressionError as error:
            raise MappingError(_argument_error(error, str(argument), source, file_text)) from None
    return VariableMapping(
        name=str(data.get("name", default_name)),
        description=str(data.get("description", "")),
        expressions=expressions,
        source=source,
    )


# --- the mapping --------------------------------------------------------------------------------
@dataclass(frozen=True)
class VariableMapping:
    """Monitor argument -> expression over the states s0 and s1."""

    name: str
    expressions: dict  # argument name -> Expression, in file order
    source: str = "<dict>"  # where it came from, for error messages
    description: str = ""

    def check(self, monitor: str, arguments, pre_state, post_state) -> None:
        """Raise `MappingError` unless this mapping gives exactly the monitor's `arguments`,
        pre-state ones from s0 and post-state ones from s1 (Fig. 1)."""
        missing = [a for a in arguments if a not in self.expressions]
        extra = [a for a in self.expressions if a not in arguments]
        if missing or extra:
            problems = []
            if missing:
                problems.append(f"no expression for {', '.join(missing)}")
            if extra:
                problems.append(f"{', '.join(extra)} not an argument of the monitor")
            raise MappingError(
                f"{self.source}: does not fit monitor {monitor}"
                f"({', '.join(arguments)}): {'; '.join(problems)}"
            )
        for argument in arguments:
            allowed = "s0" if argument in pre_state else "s1" if argument in post_state else None
            for state, key in self.expressions[argument].state_values():
                if allowed is not None and state != allowed:
                    kind = "pre-state" if allowed == "s0" else "post-state"
                    raise MappingError(
                        f"{self.source}: argument {argument!r} is a {kind} variable of monitor "
                        f"{monitor} and must read {allowed}, but reads {state}.{key}"
                    )

    def check_state_keys(self, s0: Mapping, s1: Mapping) -> None:
        """Raise `MappingError` if an expression reads a key the environment does not report."""
        states = {"s0": s0, "s1": s1}
        for argument, expression in self.expressions.items():
            for state, key in expression.state_values():
                if key not in states[state]:
                    known = ", ".join(k for k in states[state] if not k.startswith("_"))
                    raise MappingError(
                        f"{self.source}: argument {argument!r}: the environment "
                        f"has no {state}.{key} (it reports {known})"
                    )

    def values(self, arguments, s0: Mapping, s1: Mapping) -> tuple:
        """The monitor's argument values, in the order of `arguments` (floats or arrays)."""
        try:
            return tuple(self.expressions[a].evaluate(s0, s1) for a in arguments)
        except ZeroDivisionError:
            raise MappingError(
                f"{self.source}: an expression divides by zero (s0={dict(s0)}, s1={dict(s1)})"
            ) from None

    def texts(self) -> dict:
        """argument -> expression text, as written back to a run's config."""
        return {argument: str(expression) for argument, expression in self.expressions.items()}


# --- expressions --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Number:
    value: float

    def evaluate(self, s0, s1):
        return self.value

    def state_values(self):
        return set()

    def __str__(self):
        return repr(self.value)


@dataclass(frozen=True)
class StateValue:
    """`s0.key` or `s1.key`."""

    state: str
    key: str

    def evaluate(self, s0, s1):
        return (s0 if self.state == "s0" else s1)[self.key]

    def state_values(self):
        return {(self.state, self.key)}

    def __str__(self):
        return f"{self.state}.{self.key}"


@dataclass(frozen=True)
class Arithmetic:
    """`left op right` for op in + - * /; unary minus is `0 - operand`."""

    operator: str
    left: object
    right: object

    def evaluate(self, s0, s1):
        left, right = self.left.evaluate(s0, s1), self.right.evaluate(s0, s1)
        if self.operator == "+":
            return left + right
        if self.operator == "-":
            return left - right
        if self.operator == "*":
            return left * right
        return left / right

    def state_values(self):
        return self.left.state_values() | self.right.state_values()

    def __str__(self):
        return f"({self.left} {self.operator} {self.right})"


# --- parsing (grammars/mapping.lark) ------------------------------------------------------------
def parse_expression(text: str):
    """The expression tree of `text`, by the grammar `grammars/mapping.lark`; raises
    `ExpressionError`, which says what is wrong and where in `text`."""
    if not text.strip():
        raise ExpressionError("empty expression", text, 0, len(text))
    try:
        return _parser().parse(text)
    except lark.exceptions.UnexpectedInput as error:
        reason, start, end = _syntax_problem(error, text)
    except _BadToken as error:
        reason, start, end = error.args
    raise ExpressionError(reason, text, start, end)


class ExpressionError(MappingError):
    """A malformed expression: `reason`, found at characters `start`..`end` of `text`. The
    message points there; `mapping_from_dict` points into the mapping file instead."""

    def __init__(self, reason: str, text: str, start: int, end: int):
        self.reason, self.text, self.start, self.end = reason, text, start, end
        super().__init__(_positioned(reason, "<expression>", text, start, end))


@functools.lru_cache(maxsize=1)
def _parser() -> Lark:
    # LALR with the builder inline, as in Lark's calc.py example: no parse tree is built
    return lalr_parser("mapping.lark", transformer=_ExpressionBuilder())


def _operation(operator: str):
    """The node constructor the grammar's alias for `left operator right` calls."""
    return staticmethod(functools.partial(Arithmetic, operator))


class _BadToken(Exception):
    """(reason, start, end): a token that lexes but means nothing, raised by the builder."""


@v_args(inline=True)
class _ExpressionBuilder(Transformer):
    """One node constructor per alias of grammars/mapping.lark, called by the parser."""

    add = _operation("+")
    subtract = _operation("-")
    multiply = _operation("*")
    divide = _operation("/")
    # unary minus is `0 - operand`: the tree has no negation node, and str() writes it so
    negate = staticmethod(functools.partial(Arithmetic, "-", Number(0.0)))

    def number(self, token):
        return Number(float(token))

    def state_value(self, token):
        state, key = token.split(".")
        if state not in STATE_NAMES:
            raise _BadToken(
                f"unknown state {state!r}: use s0 (before the step) or s1 (with the "
                f"control choice)",
                token.start_pos,
                token.start_pos + len(state),
            )
        return StateValue(state, key)


_OPERAND = "a number, s0.key, s1.key, '-' or '('"
_BARE_NAME = re.compile(r"[A-Za-z_]\w*")


def _syntax_problem(error: lark.exceptions.UnexpectedInput, text: str) -> tuple:
    """(reason, start, end) of a Lark syntax error in `text`."""
    if isinstance(error, lark.exceptions.UnexpectedCharacters):
        start = error.pos_in_stream
        assert start is not None  # the lexer says where it stopped
        name = _BARE_NAME.match(text, start)
        if name:  # `position` for `s0.position`, or `__import__`
            return (
                f"unexpected {name.group()!r} (a state value is s0.key or s1.key)",
                start,
                name.end(),
            )
        return (
            f"unexpected {text[start]!r} (allowed: numbers, s0.key, s1.key, + - * / ( ))",
            start,
            start + 1,
        )
    assert isinstance(error, lark.exceptions.UnexpectedToken)  # LALR raises no UnexpectedEOF
    token = error.token
    accepted = error.accepts or error.expected
    if "NUMBER" in accepted:
        expected = _OPERAND
    else:  # after an operand, which ')' or the end may follow, as the parentheses stand
        expected = "an operator + - * / or " + ("')'" if "RPAR" in accepted else "the end")
    if token.type != "$END":
        return f"unexpected {str(token)!r}: expected {expected}", token.start_pos, token.end_pos
    missing = "missing ')': " if "RPAR" in accepted else ""
    # Lark places the end at the last token; the caret goes just after it
    return f"{missing}expected {expected} but found the end", token.end_pos, token.end_pos


def _positioned(reason: str, file: str, source: str, start: int, end: int) -> str:
    """The error message for `reason` at characters `start`..`end` of `source` (named `file`),
    as every positioned error reads (`dlreward.compiler.errors`)."""
    line, column = line_and_column(source, start)
    return positioned_message(reason, Span(file, line, column, start, end), source, end - start)


# --- positions in a mapping file ----------------------------------------------------------------
def _argument_error(
    error: ExpressionError, argument: str, source: str, file_text: str | None
) -> str:
    """The message for `error` in the expression of `argument` of mapping `source`: placed in
    the mapping file where its text is known, else in the expression."""
    reason = f"argument {argument!r}: {error.reason}"
    offsets = file_text and _expression_offsets(file_text, argument, error.text)
    if file_text and offsets:
        return _positioned(reason, source, file_text, offsets[error.start], offsets[error.end])
    return _positioned(reason, source, error.text, error.start, error.end)


_JSON = json.JSONDecoder()
_JSON_SPACE = re.compile(r"[ \t\n\r]*")
# one character of a JSON string as written: an escape (a surrogate pair is one character, as
# json decodes it) or the character itself
_JSON_CHARACTER = re.compile(
    r"\\u[dD][89abAB][0-9a-fA-F]{2}\\u[dD][c-fC-F][0-9a-fA-F]{2}|\\u[0-9a-fA-F]{4}|\\.|.", re.DOTALL
)


def _expression_offsets(file_text: str, argument: str, expression: str):
    """Where each character of `argument`'s `expression`, and its end, is written in the
    mapping file `file_text` (valid JSON: json.loads read it); None if that cannot be told."""
    members = {key: start for key, start, _ in _json_members(file_text, 0)}
    arguments = {
        key: (start, end) for key, start, end in _json_members(file_text, members["arguments"])
    }  # the last of a key, as json's
    start, end = arguments[argument]
    if file_text[start] != '"':  # a number, whose expression is its str() (1e400: `inf`)
        return [start] * (len(expression) + 1)
    offsets = [m.start() for m in _JSON_CHARACTER.finditer(file_text, start + 1, end - 1)]
    return offsets + [end - 1] if len(offsets) == len(expression) else None


def _json_members(text: str, position: int):
    """(key, start, end) for each member of the JSON object at or after `position` of valid
    JSON `text`, its value being written at start..end."""
    position = _after_space(text, _after_space(text, position) + 1)  # past the '{'
    while text[position] != "}":
        key, position = _JSON.raw_decode(text, position)
        start = _after_space(text, _after_space(text, position) + 1)  # past the ':'
        _, end = _JSON.raw_decode(text, start)
        yield key, start, end
        position = _after_space(text, end)
        if text[position] == ",":
            position = _after_space(text, position + 1)


def _after_space(text: str, position: int) -> int:
    match = _JSON_SPACE.match(text, position)
    assert match is not None  # the pattern matches the empty string too
    return match.end()
