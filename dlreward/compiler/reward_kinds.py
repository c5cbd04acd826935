"""Reward kinds: each `reward NAME = kind(R_S, option = value, ...)` defined once.

A kind is one `RewardKind`, registered by its keyword (`register`). The paper has two:

* `logical_constraint` (`LOGICAL_CONSTRAINT`), Def. 3: `R = R_G` while the monitor holds on
  (s0, s1), `R = R_G + R_S` otherwise; with `delta`, R_S is the offset form `min(R_S, 0) - |δ|`
  of Sect. 4.3 (the evaluation uses δ = 1). The branch is the Boolean verdict's, not the sign of
  Q, because Q = 0 is inconclusive (docs/semantics.md, "Logical constraint reward").
* `potential_shaping` (`POTENTIAL_SHAPING`), Example 5: the potential of a learning state is
  the safety reward of the transition that led into it, Φ(s) = R_S(s0, s1) of the previous step
  and Φ(s') = R_S(s0', s1') of the current one, and `R' = R + γΦ(s') - Φ(s)`, γ in [0, 1]
  (docs/semantics.md, "Potential-based shaping").

What reads a kind, and which part of it:

* the grammar: `parse` puts the registered keywords into `grammars/mx.lark`'s `REWARD_KIND`;
* the resolver (`language/resolve.py`): the options, their defaults and their checks;
* the reward pass (`passes/rewards.py`): `RewardFunction.formula`;
* the names (`backends/names.py`): one public function per `Role`;
* the module model (`backends/model.py`): each role's value, `combine` or `added` evaluated over
  generated source text (`Source`, `SourceOps`), and its docstring;
* the module's `REWARDS` table (`backends/header.py`) and the sign test's data
  (`checks/signtest.py`): `tabled`; the sign test's support file: `SignTest`;
* the command line (`dlreward eval`, `plot`): `base`, `previous` and their symbols;
* the training harness (`dlreward.experiments`): `options_of` (the compiled options, with the
  overrides of a training run), `combine` and `added` over floats, numpy and jax arrays.

So a new kind is one `register(RewardKind(...))` (docs/backends.md, "A reward kind").
`combine` and `added` are written once for every kind of value: Python floats (`PYTHON`), numpy
or jax arrays (`ArrayOps`), and the text of generated code (`SourceOps`), through `+ - *` and
the three operations of an `Ops`: a kind written with them computes in generated code what it
computes in the harness, operation for operation.

This module imports nothing of the compiler: the language (which reads it first) and every
layer below it may import it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

Options = Mapping[str, float | None]


# ----------------------------------------------------------------------------- values
class Ops(Protocol):
    """What a kind's formula needs beyond `+ - *`, for one kind of value."""

    def select(self, condition: Any, then: Any, otherwise: Any) -> Any:
        """`then` where `condition` holds, else `otherwise` (elementwise over arrays)."""

    def negative_part(self, value: Any) -> Any:
        """min(value, 0)."""

    def group(self, value: Any) -> Any:
        """`value`, in parentheses in source text even where precedence needs none (the
        order of operations is kept without); nothing for numbers."""


class PythonOps:
    """Ops of Python floats: `min(value, 0.0)` as the generated scalar code's `_min`."""

    def select(self, condition: Any, then: Any, otherwise: Any) -> Any:
        return then if condition else otherwise

    def negative_part(self, value: Any) -> Any:
        return min(value, 0.0)

    def group(self, value: Any) -> Any:
        return value


class ArrayOps:
    """Ops of the arrays of `lib` (numpy, jax.numpy): `lib.where`, and min(value, 0) as the
    generated batch forms choose it (0.0 only where 0.0 < value)."""

    def __init__(self, lib: Any):
        self.lib = lib

    def select(self, condition: Any, then: Any, otherwise: Any) -> Any:
        return self.lib.where(condition, then, otherwise)

    def negative_part(self, value: Any) -> Any:
        return self.lib.where(0.0 < value, 0.0, value)

    def group(self, value: Any) -> Any:
        return value


PYTHON = PythonOps()


# How tightly a piece of generated code binds, loosest first: an operand that binds more
# loosely than its place needs is parenthesised.
CONDITIONAL, SUM, PRODUCT, ATOM = range(4)


class Source:
    """A value of generated code, as its source text: `+ - * /` with numbers and other
    `Source`s write the operation (numbers as `repr`, which reads back as the same float), and
    parenthesise an operand only where Python would otherwise group it differently (`a - (b -
    c)`, `a * (b + c)`), so the text computes what the formula wrote, in its order."""

    def __init__(self, text: str, binding: int = ATOM):
        self.text = text
        self.binding = binding

    def __str__(self) -> str:
        return self.text

    def __repr__(self) -> str:
        return f"Source({self.text!r})"

    def _op(self, symbol: str, other: object, reflected: bool = False) -> Source:
        left, right = (other, self) if reflected else (self, other)
        binding = SUM if symbol in "+-" else PRODUCT
        # left to right: a right operand as loose as the operation is grouped
        text = f"{operand(left, binding)} {symbol} {operand(right, binding + 1)}"
        return Source(text, binding)

    def __add__(self, other: object) -> Source:
        return self._op("+", other)

    def __radd__(self, other: object) -> Source:
        return self._op("+", other, reflected=True)

    def __sub__(self, other: object) -> Source:
        return self._op("-", other)

    def __rsub__(self, other: object) -> Source:
        return self._op("-", other, reflected=True)

    def __mul__(self, other: object) -> Source:
        return self._op("*", other)

    def __rmul__(self, other: object) -> Source:
        return self._op("*", other, reflected=True)

    def __truediv__(self, other: object) -> Source:
        return self._op("/", other)

    def __rtruediv__(self, other: object) -> Source:
        return self._op("/", other, reflected=True)


def text_of(value: object) -> str:
    """The source text of a `Source` or a number."""
    if isinstance(value, Source):
        return value.text
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"no source text for {value!r}")
    return repr(value)


def operand(value: object, binding: int) -> str:
    """`value`'s text where an operand must bind at least as tightly as `binding`."""
    loose = isinstance(value, Source) and value.binding < binding
    return f"({text_of(value)})" if loose else text_of(value)


class SourceOps:
    """Ops of generated code in one back end's `dialect` (`backends/model.py`'s and the
    array back ends' `select` and `negative_part`). A choice binds as loosely as Python's
    `a if c else b`; a negative part is a call."""

    def __init__(self, dialect: Any):
        self.dialect = dialect

    def select(self, condition: Any, then: Any, otherwise: Any) -> Source:
        parts = (operand(part, SUM) for part in (condition, then, otherwise))
        return Source(self.dialect.select(*parts), CONDITIONAL)

    def negative_part(self, value: Any) -> Source:
        return Source(self.dialect.negative_part(operand(value, SUM)))

    def group(self, value: Any) -> Source:
        """Parentheses the text shows even where it needs none."""
        return Source(f"({text_of(value)})")


# ----------------------------------------------------------------------------- a kind
def _any_value(value: float) -> str | None:
    return None


@dataclass(frozen=True)
class Option:
    """One `name = value` of a reward declaration. `default` None: unset unless written. `check`
    returns the message refusing a value (the resolver reports it at the value), None if fine."""

    name: str
    default: float | None
    doc: str
    check: Callable[[float], str | None] = _any_value


@dataclass(frozen=True)
class Described:
    """What a function's docstring may say of its reward."""

    reward: str  # the reward's name
    monitor: str  # the monitor whose verdict it reads
    shown: str  # R_S, as math
    formula: str  # the kind's `formula`
    options: Options


@dataclass(frozen=True)
class Role:
    """One public function a reward of the kind gets (in its `REWARDS[...]["functions"]`).

    `value` says what it returns: "current" (R_S of the transition, the family's Q: the safety
    reward the sign test checks the sign of), "added" (the kind's `added`) or "reward" (the
    kind's `combine`). `infinite`: its ValueError where the result would be infinite, with
    `{name}` for the reward's name ("": the reward's message)."""

    name: str  # "reward", "robustness", "potential", ...
    suffix: str  # its public name: the reward's name + suffix
    value: str  # "current" | "added" | "reward"
    doc: Callable[[Described], str]
    infinite: str = ""


# The order the module model writes a reward's functions in: R_S, then what is derived from it.
VALUE_ORDER = ("current", "added", "reward")


@dataclass(frozen=True)
class SignTest:
    """The sign test's obligation for a kind (in `_signtest_support.py`, which never imports
    dlreward, so the check is source text): `doc` one line of `test_reward_identity`'s
    docstring, `check` the statements that run for a reward of the kind, over `functions`
    (role -> the `_batch` function), `columns` (the monitor's arguments, rows where Q is
    finite), `rows`, `verdict`, `rng` (a seeded numpy Generator), `spec` (the reward's data:
    its options by name) and `np`."""

    doc: str
    check: str


@dataclass(frozen=True)
class RewardKind:
    """A reward kind: the paper definition it implements, its options, its functions and its
    formula, and the sign test's obligation for it.

    The reward function takes the monitor's arguments and then `base` (the reward it builds on:
    "goal_reward" for R_G, the goal-oriented part of the task reward that the kind completes,
    "reward" for the task reward R itself) and, where the kind reads the previous transition,
    `previous` (its argument name, e.g. "previous_potential").

    `combine(ops, base, current, previous, verdict, options)` is the reward: `current` is R_S
    of the transition (s0, s1), `previous` R_S of the transition before (None for a kind that
    reads none), `verdict` whether the monitor holds on (s0, s1) (None where the caller has
    none: the training loops give none to a kind that reads the previous transition).
    `added(ops, current, previous, verdict, options)` is what the kind adds to its base: `base +
    added` is `combine` up to the order of the additions (what the Gymnasium wrappers record as
    `safety_reward`). Both are written with `+ - *` and `ops` only (module docstring).
    """

    keyword: str  # the `.mx` keyword
    definition: str  # the paper's definition it implements, for messages and docs
    options: tuple[Option, ...]
    roles: tuple[Role, ...]  # in the order of REWARDS[...]["functions"]: the reward first
    base: str
    previous: str | None
    combine: Callable[..., Any]
    added: Callable[..., Any]
    formula: Callable[[str, Options], str]  # (monitor, options) -> the reward as math
    signtest: SignTest
    base_symbol: str = "R"  # how `dlreward eval` writes the base
    current_symbol: str = "R_S"  # ... and R_S of the transition

    @property
    def arguments(self) -> tuple[str, ...]:
        """The reward function's arguments after the monitor's."""
        return (self.base,) + ((self.previous,) if self.previous else ())

    @property
    def option_names(self) -> tuple[str, ...]:
        return tuple(option.name for option in self.options)

    @property
    def defaults(self) -> dict[str, float | None]:
        return {option.name: option.default for option in self.options}

    def option(self, name: str) -> Option:
        for option in self.options:
            if option.name == name:
                return option
        raise KeyError(name)

    @property
    def safety_role(self) -> str:
        """The role of the function that returns R_S of the transition."""
        return next(role.name for role in self.roles if role.value == "current")

    def options_of(
        self, description: Mapping[str, Any], **overrides: float | None
    ) -> dict[str, float | None]:
        """The options of a compiled reward of this kind (its entry in a module's `REWARDS`):
        the compiled values, each override that is not None in place of one (checked as the
        compiler checks a written value; ValueError if refused or not an option of the kind)."""
        if description["kind"] != self.keyword:
            raise ValueError(f"a {description['kind']} reward is no {self.keyword} reward")
        options = {
            name: None if description[name] is None else float(description[name])
            for name in self.option_names
        }
        for name, value in overrides.items():
            if value is None:
                continue
            if name not in options:
                raise ValueError(
                    f"{self.keyword} has no option '{name}'; options: "
                    + ", ".join(self.option_names)
                )
            message = self.option(name).check(float(value))
            if message is not None:
                raise ValueError(message)
            options[name] = float(value)
        return options


# ----------------------------------------------------------------------------- the registry
REGISTERED: dict[str, RewardKind] = {}  # keyword -> kind, in registration order


def register(kind: RewardKind) -> None:
    """Make `kind` a reward kind of the language (a later one of the same keyword replaces
    the earlier). The grammar is rebuilt with it on the next parse."""
    if not kind.keyword.isidentifier() or not kind.keyword.isascii():
        raise ValueError(f"a reward kind's keyword is an ASCII identifier, not {kind.keyword!r}")
    values = [role.value for role in kind.roles]
    first = kind.roles[0] if kind.roles else None
    if first is None or (first.name, first.value) != ("reward", "reward"):
        raise ValueError(f"{kind.keyword}: its first role is the reward's, named 'reward'")
    if values.count("reward") != 1 or values.count("current") != 1:
        raise ValueError(f"{kind.keyword}: one role is the reward and one R_S")
    if any(value not in VALUE_ORDER for value in values):
        raise ValueError(f"{kind.keyword}: a role's value is one of {', '.join(VALUE_ORDER)}")
    REGISTERED[kind.keyword] = kind


def reward_kind(keyword: str) -> RewardKind:
    """The registered kind of `keyword`; KeyError naming the kinds if none."""
    try:
        return REGISTERED[keyword]
    except KeyError:
        raise KeyError(
            f"unknown reward kind {keyword!r}; reward kinds: {', '.join(REGISTERED)}"
        ) from None


def keywords() -> tuple[str, ...]:
    return tuple(REGISTERED)


def fingerprint() -> str:
    """What the registered kinds make of a module, as text: part of `dlreward.load`'s cache
    key, since a kind registered by a plugin lives in no file the cache fingerprints."""
    return "\n".join(repr(_fingerprint_of(kind)) for kind in REGISTERED.values())


def _fingerprint_of(kind: RewardKind) -> tuple[object, ...]:
    functions: list[Callable[..., Any]] = [
        kind.combine,
        kind.added,
        kind.formula,
        *(role.doc for role in kind.roles),
    ]
    return (
        kind.keyword,
        [(option.name, option.default) for option in kind.options],
        [(role.name, role.suffix, role.value, role.infinite) for role in kind.roles],
        kind.base,
        kind.previous,
        kind.signtest,
        [_code_of(function) for function in functions],
    )


def _code_of(function: Callable[..., Any]) -> tuple[object, ...]:
    """A function's name and bytecode, with the constants that print the same in every process."""
    code = getattr(function, "__code__", None)
    name = (getattr(function, "__module__", ""), getattr(function, "__qualname__", ""))
    if code is None:
        return name
    constants = tuple(c for c in code.co_consts if not isinstance(c, type(code)))
    return (*name, code.co_code, constants)


def tabled(keyword: str, options: Options) -> dict[str, float | None]:
    """A reward's options as a module's `REWARDS` table and a sign test's data list them: every
    option a registered kind has, in registration order, with the reward's value where its
    kind has that option and the option's default elsewhere (so `REWARDS[r]["gamma"]` reads
    for every reward, as it always has)."""
    listed: dict[str, float | None] = {}
    for kind in REGISTERED.values():
        for option in kind.options:
            listed.setdefault(option.name, option.default)
    own = reward_kind(keyword)
    listed.update({name: options[name] for name in own.option_names})
    return listed


# ----------------------------------------------------------------------------- Def. 3
def _penalty(ops: Ops, current: Any, options: Options) -> Any:
    """R_S, or its offset form min(R_S, 0) - |δ| (Sect. 4.3)."""
    delta = options["delta"]
    # grouped, as the module has always written it: `0.0 if _verdict else (_min(_q, 0.0) - 1.0)`
    return current if delta is None else ops.group(ops.negative_part(current) - abs(delta))


def _penalty_text(options: Options) -> str:
    delta = options["delta"]
    return "R_S" if delta is None else f"min(R_S, 0) - {abs(delta):g}"


def _lcr(ops: Ops, base: Any, current: Any, previous: Any, verdict: Any, options: Options) -> Any:
    """R_G while the monitor holds, else R_G + the penalty."""
    return ops.select(verdict, base, base + _penalty(ops, current, options))


def _lcr_added(ops: Ops, current: Any, previous: Any, verdict: Any, options: Options) -> Any:
    """0 while the monitor holds, else the penalty."""
    return ops.select(verdict, 0.0, _penalty(ops, current, options))


def _lcr_formula(monitor: str, options: Options) -> str:
    return f"R_G if {monitor}(s0, s1) else R_G + {_penalty_text(options)}"


def _lcr_doc(d: Described) -> str:
    return f"Logical constraint reward (Def. 3): {d.formula}."


def _lcr_added_doc(d: Described) -> str:
    return (
        f"What Def. 3 adds to R_G: 0 if {d.monitor} holds, else {_penalty_text(d.options)} "
        f"with R_S = {d.shown}."
    )


def _lcr_safety_doc(d: Described) -> str:
    return f"R_S = {d.shown}"


LOGICAL_CONSTRAINT = RewardKind(
    keyword="logical_constraint",
    definition="Def. 3 (logical constraint reward)",
    options=(Option("delta", None, "the offset form min(R_S, 0) - |δ| of R_S when set"),),
    roles=(
        Role("reward", "", "reward", _lcr_doc),
        Role("robustness", "_robustness", "current", _lcr_safety_doc),
        Role("safety_reward", "_safety_reward", "added", _lcr_added_doc),
    ),
    base="goal_reward",
    previous=None,
    combine=_lcr,
    added=_lcr_added,
    formula=_lcr_formula,
    signtest=SignTest(
        "Def. 3: R = R_G if the monitor holds, else R_G + R_S (offset form: min(R_S, 0) - |δ|)",
        """\
goal = rng.uniform(-3.0, 0.0, rows)
total = functions["reward"](*columns, goal)
safety = functions["robustness"](*columns)
penalty = safety if spec["delta"] is None else np.minimum(safety, 0.0) - abs(spec["delta"])
np.testing.assert_array_equal(total[verdict], goal[verdict])
np.testing.assert_allclose(total[~verdict], goal[~verdict] + penalty[~verdict],
                           rtol=0, atol=1e-12)
np.testing.assert_allclose(functions["safety_reward"](*columns), total - goal, rtol=0,
                           atol=1e-12)
""",
    ),
    base_symbol="R_G",
)


# ----------------------------------------------------------------------------- Example 5
def _discount(gamma: float) -> str | None:
    return None if 0.0 <= gamma <= 1.0 else f"gamma is a discount factor in [0, 1], got {gamma:g}"


def _pbrs(ops: Ops, base: Any, current: Any, previous: Any, verdict: Any, options: Options) -> Any:
    """R + γΦ(s') - Φ(s), added left to right."""
    return base + options["gamma"] * current - previous


def _pbrs_added(ops: Ops, current: Any, previous: Any, verdict: Any, options: Options) -> Any:
    """γΦ(s') - Φ(s), the shaping term F of Ng, Harada and Russell."""
    return options["gamma"] * current - previous


def _pbrs_formula(monitor: str, options: Options) -> str:
    return f"R + {options['gamma']:g}*Φ(s') - Φ(s),  Φ = R_S of the transition into the state"


def _pbrs_doc(d: Described) -> str:
    return (
        f"Potential-based shaping (Example 5): {d.formula}; pass Φ of the previous transition "
        "as previous_potential."
    )


def _pbrs_potential_doc(d: Described) -> str:
    return f"The potential Φ = R_S(s0, s1) = {d.shown} (Example 5)."


POTENTIAL_SHAPING = RewardKind(
    keyword="potential_shaping",
    definition="Example 5 (potential-based reward shaping)",
    options=(Option("gamma", 1.0, "the discount of the potential difference", _discount),),
    roles=(
        Role("reward", "", "reward", _pbrs_doc),
        Role(
            "potential",
            "_potential",
            "current",
            _pbrs_potential_doc,
            infinite="{name}: the potential is infinite (true or false decides Q there)",
        ),
    ),
    base="reward",
    previous="previous_potential",
    combine=_pbrs,
    added=_pbrs_added,
    formula=_pbrs_formula,
    signtest=SignTest(
        "Example 5: R' = R + γ Φ(s') - Φ(s)",
        """\
base, previous = rng.uniform(-3.0, 0.0, rows), rng.uniform(-5.0, 5.0, rows)
potential = functions["potential"](*columns)
shaped = functions["reward"](*columns, base, previous)
np.testing.assert_allclose(shaped, base + spec["gamma"] * potential - previous,
                           rtol=1e-12, atol=1e-12)
""",
    ),
    current_symbol="Φ",
)

register(LOGICAL_CONSTRAINT)
register(POTENTIAL_SHAPING)
