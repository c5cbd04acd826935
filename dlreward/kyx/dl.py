"""The parts of differential dynamic logic (dL) that `.mx` does not have: hybrid programs,
modalities, quantifiers and applications of defined functions.

Terms and first-order formulas are the compiler's own nodes (`dlreward.compiler.language.ast`), so a
synthesised monitor is an ordinary `.mx` formula; the nodes here exist only between parsing a
KeYmaera X archive and synthesising its controller monitor (`synthesis.py`). Like every node
they are frozen, hash-consed and walked by `traversal.fold`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..compiler.language.ast import Node, Span, Term, node


def _span():
    return field(default=None, compare=False)


@node
class Apply(Node):
    """`f(θ1, ..., θn)`: a function or predicate of the Definitions, expanded away."""

    CHILDREN = ("args",)
    name: str
    args: tuple
    span: Span | None = _span()


@node
class Quantifier(Node):
    """`\\forall x P` or `\\exists x P`."""

    CHILDREN = ("body",)
    kind: str  # "forall" | "exists"
    variable: str
    body: Node
    span: Span | None = _span()


@node
class Modality(Node):
    """`[α]P` (box) or `<α>P` (diamond)."""

    CHILDREN = ("program", "post")
    kind: str  # "box" | "diamond"
    program: Node
    post: Node
    span: Span | None = _span()


# -------------------------------------------------------------------- hybrid programs


@node
class Assign(Node):
    """`x := θ;`"""

    CHILDREN = ("value",)
    variable: str
    value: Term
    span: Span | None = _span()


@node
class AssignAny(Node):
    """`x := *;` (nondeterministic assignment)."""

    variable: str
    span: Span | None = _span()


@node
class Test(Node):
    """`?Q;`"""

    CHILDREN = ("condition",)
    condition: Node
    span: Span | None = _span()


@node
class Choice(Node):
    """`α ++ β`"""

    CHILDREN = ("left", "right")
    left: Node
    right: Node
    span: Span | None = _span()


@node
class Compose(Node):
    """`α β` (sequential composition: `α; β` in the paper's notation)."""

    CHILDREN = ("first", "second")
    first: Node
    second: Node
    span: Span | None = _span()


@node
class Loop(Node):
    """`{α}*`"""

    CHILDREN = ("body",)
    body: Node
    span: Span | None = _span()


@node
class ODE(Node):
    """`{x' = θ, ..., y' = η & Q}`: `variables` and `rates` in order, `domain` (or true)."""

    CHILDREN = ("rates", "domain")
    variables: tuple
    rates: tuple
    domain: Node
    span: Span | None = _span()


@node
class ProgramConst(Node):
    """`ctrl;`: a program of the Definitions (`HP ctrl ::= {...};`), expanded away."""

    name: str
    span: Span | None = _span()


@node
class Game(Node):
    """A hybrid game's construct (`α^@`, `α -- β`, `{α}×`) or an exercise's blank
    `__________`: parsed so that the archive reads, refused where a monitor would need it."""

    CHILDREN = ("parts",)
    what: str
    parts: tuple
    span: Span | None = _span()


PROGRAM_TYPES = (Assign, AssignAny, Test, Choice, Compose, Loop, ODE, ProgramConst, Game)


@dataclass(frozen=True)
class Definition:
    """One entry of `Definitions` (or `Functions`): a constant, a function, a predicate or a
    program, with its parameter names (functions and predicates) and body (if defined)."""

    # "constant" | "function" | "predicate" | "program"; "implicit" (a function defined by an
    # ODE), "interpreted" (a library function `f<<...>>`), "import" (`import kyx.math.f;`,
    # parameters = (library,))
    kind: str
    name: str
    parameters: tuple
    body: Node | None  # None for a declared-only constant or function
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Entry:
    """One archive entry: its name, definitions, program variables and problem."""

    name: str
    kind: str
    definitions: dict  # name -> Definition, in declaration order
    variables: tuple  # program variables, in declaration order
    problem: Node | None  # None for an entry without a Problem section (a definitions package)
    span: Span | None = field(default=None, compare=False)
    file: str = ""
    source: str = field(default="", compare=False)
    constants: tuple = ()  # constants declared among the program variables (`R kd().`)


def statements(program) -> list:
    """The statements of a sequential composition α; β; ..., in order (iteratively: a long
    sequence is not a deep recursion)."""
    return _flatten(program, Compose, "first", "second")


def alternatives(program) -> list:
    """The programs of a choice α ∪ β ∪ ..., in order (iteratively)."""
    return _flatten(program, Choice, "left", "right")


def _flatten(program, kind, first: str, second: str) -> list:
    found, stack = [], [program]
    while stack:
        current = stack.pop()
        if isinstance(current, kind):
            stack += [getattr(current, second), getattr(current, first)]
        else:
            found.append(current)
    return found
