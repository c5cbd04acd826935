"""Variable mappings: which environment quantity feeds which monitor argument (paper, Sect. 5).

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

Expressions are tiny: numbers, `s0.key` / `s1.key`, `+ - * /`, unary minus and parentheses. They
are parsed by the recursive-descent parser below, never by `eval`, and evaluate on plain floats
(one environment) and on numpy arrays (a vector environment) alike.

Reading order: `load_mapping` / `mapping_from_dict` -> `VariableMapping` (`check`, `values`) ->
the expression parser (`parse_expression`) and its three node types.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Mapping, Union

STATE_NAMES = ("s0", "s1")
MAPPING_FILE_KEYS = ("name", "description", "arguments")


class MappingError(ValueError):
    """A mapping file or expression is malformed, or does not fit a monitor or an environment."""


# --- loading ------------------------------------------------------------------------------------
def shipped_mapping_names() -> list[str]:
    """Names of the mappings in `dlreward/mappings/` (`configuration1`, `configuration2`)."""
    folder = resources.files("dlreward.mappings")
    return sorted(entry.name[: -len(".json")] for entry in folder.iterdir()
                  if entry.name.endswith(".json"))


def load_mapping(name_or_path: Union[str, Path]) -> "VariableMapping":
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
                f"{', '.join(shipped_mapping_names())}")
        text = resources.files("dlreward.mappings").joinpath(f"{text_name}.json").read_text(
            encoding="utf-8")
        source = f"dlreward/mappings/{text_name}.json"
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise MappingError(f"{source}: not valid JSON: {error}") from None
    return mapping_from_dict(data, source, default_name=path.stem)


def mapping_from_dict(data: Mapping, source: str = "<dict>",
                      default_name: str = "mapping") -> "VariableMapping":
    """Build a mapping from the parsed JSON object (or a dict written in Python)."""
    if not isinstance(data, Mapping):
        raise MappingError(f"{source}: a mapping must be a JSON object, got {type(data).__name__}")
    unknown = sorted(set(data) - set(MAPPING_FILE_KEYS))
    if unknown:
        raise MappingError(f"{source}: unknown key(s) {', '.join(map(repr, unknown))}; "
                           f"a mapping has {', '.join(MAPPING_FILE_KEYS)}")
    arguments = data.get("arguments")
    if not isinstance(arguments, Mapping) or not arguments:
        raise MappingError(f"{source}: \"arguments\" must be a non-empty object "
                           f"{{monitor argument: expression}}")
    expressions = {}
    for argument, text in arguments.items():
        if isinstance(text, bool) or not isinstance(text, (str, int, float)):
            raise MappingError(f"{source}: argument {argument!r}: the expression must be a "
                               f"string or a number, got {text!r}")
        try:
            expressions[str(argument)] = parse_expression(str(text))
        except MappingError as error:
            raise MappingError(f"{source}: argument {argument!r}: {error}") from None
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
            raise MappingError(f"{self.source}: does not fit monitor {monitor}"
                               f"({', '.join(arguments)}): {'; '.join(problems)}")
        for argument in arguments:
            allowed = "s0" if argument in pre_state else "s1" if argument in post_state else None
            for state, key in self.expressions[argument].state_values():
                if allowed is not None and state != allowed:
                    kind = "pre-state" if allowed == "s0" else "post-state"
                    raise MappingError(
                        f"{self.source}: argument {argument!r} is a {kind} variable of monitor "
                        f"{monitor} and must read {allowed}, but reads {state}.{key}")

    def check_state_keys(self, s0: Mapping, s1: Mapping) -> None:
        """Raise `MappingError` if an expression reads a key the environment does not report."""
        states = {"s0": s0, "s1": s1}
        for argument, expression in self.expressions.items():
            for state, key in expression.state_values():
                if key not in states[state]:
                    known = ", ".join(k for k in states[state] if not k.startswith("_"))
                    raise MappingError(f"{self.source}: argument {argument!r}: the environment "
                                       f"has no {state}.{key} (it reports {known})")

    def values(self, arguments, s0: Mapping, s1: Mapping) -> tuple:
        """The monitor's argument values, in the order of `arguments` (floats or arrays)."""
        try:
            return tuple(self.expressions[a].evaluate(s0, s1) for a in arguments)
        except ZeroDivisionError:
            raise MappingError(f"{self.source}: an expression divides by zero "
                               f"(s0={dict(s0)}, s1={dict(s1)})") from None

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


_TOKEN = re.compile(r"""
    \s*(?:
      (?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)
    | (?P<state>[A-Za-z_]\w*)\.(?P<key>[A-Za-z_]\w*)
    | (?P<operator>[-+*/()])
    | (?P<bad>\S)
    )""", re.VERBOSE)


def _tokens(text: str) -> list:
    tokens = []
    position = 0
    text = text.rstrip()
    while position < len(text):
        match = _TOKEN.match(text, position)
        if match.group("bad") is not None:
            raise MappingError(f"unexpected {match.group('bad')!r} at column "
                               f"{match.start('bad') + 1} in {text!r} "
                               f"(allowed: numbers, s0.key, s1.key, + - * / ( ))")
        if match.group("number") is not None:
            tokens.append(("number", float(match.group("number"))))
        elif match.group("state") is not None:
            state = match.group("state")
            if state not in STATE_NAMES:
                raise MappingError(f"unknown state {state!r} in {text!r}: "
                                   f"use s0 (before the step) or s1 (with the control choice)")
            tokens.append(("state", (state, match.group("key"))))
        else:
            tokens.append(("operator", match.group("operator")))
        position = match.end()
    return tokens


def parse_expression(text: str):
    """Parse `text` (grammar: sum := product (('+'|'-') product)*; product := unary
    (('*'|'/') unary)*; unary := '-' unary | number | s0.key | s1.key | '(' sum ')')."""
    tokens = _tokens(text)
    if not tokens:
        raise MappingError("empty expression")
    position = 0

    def peek():
        return tokens[position] if position < len(tokens) else ("end", None)

    def take():
        nonlocal position
        token = peek()
        position += 1
        return token

    def expect_operand():
        kind, value = take()
        if kind == "number":
            return Number(value)
        if kind == "state":
            return StateValue(*value)
        if (kind, value) == ("operator", "-"):
            return Arithmetic("-", Number(0.0), expect_operand())
        if (kind, value) == ("operator", "("):
            inner = parse_sum()
            if take() != ("operator", ")"):
                raise MappingError(f"missing ')' in {text!r}")
            return inner
        found = "the end" if kind == "end" else repr(value)
        raise MappingError(f"expected a number, s0.key, s1.key or '(' but found {found} "
                           f"in {text!r}")

    def parse_product():
        node = expect_operand()
        while peek() in (("operator", "*"), ("operator", "/")):
            node = Arithmetic(take()[1], node, expect_operand())
        return node

    def parse_sum():
        node = parse_product()
        while peek() in (("operator", "+"), ("operator", "-")):
            node = Arithmetic(take()[1], node, parse_product())
        return node

    expression = parse_sum()
    if position != len(tokens):
        raise MappingError(f"unexpected {tokens[position][1]!r} in {text!r}")
    return expression
