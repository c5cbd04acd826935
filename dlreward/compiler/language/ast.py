"""The immutable expression tree that every compiler pass takes and returns.

Three layers, in pipeline order:

* **terms** (`Num`, `Var`, `Param`, `Neg`, `BinOp`, `Call`): the arithmetic of ModelPlex
  monitors, the set T of the paper (Sect. 2.2), plus the built-in functions of
  `functions.py` (`min`, `max`, `abs`, `exp`, `sqrt`);
* **formulas** (`Compare`, `Not`, `And`, `Or`, `Implies`, `Iff`, `Truth`) as parsed, and the
  normalised `Atom` (θ ~ 0 with ~ in {=, ≠, ≥, >}) that `normalise` produces;
* **robustness trees** (`Leaf`, `Min`, `Max`, `Guard`, `Infinity`, `Scaled`): the arithmetic
  expression that Q (Def. 2) makes of a formula, and that scaling (Def. 4, 5) rewrites.

Nodes are frozen dataclasses: a pass builds new nodes instead of mutating old ones. Source
positions (`Span`) are carried for error messages and atom texts but never take part in equality,
so two structurally equal terms compare equal wherever they were written.

Real monitors are large (10^4 atoms) and terms can be deep (a sum of 10^3 terms parses as a
left-leaning chain), so nothing here recurses: every node caches its hash, computed from its
children's cached hashes when it is built, and equality walks both trees with an explicit
stack. Passes traverse with `traversal.fold`, which is iterative for the same reason.
"""

from __future__ import annotations

import dataclasses
import operator
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar, TypeVar, dataclass_transform

_T = TypeVar("_T")


@dataclass_transform(frozen_default=True, eq_default=False, field_specifiers=(field,))
def node(cls: type[_T]) -> type[_T]:
    """A node class: frozen, structural equality of our own (iterative), a shallow repr (a
    deep one would recurse)."""
    return dataclass(frozen=True, eq=False, repr=False)(cls)


@dataclass(frozen=True)
class Span:
    """Where a node was written: 1-based line and column, and character offsets."""

    file: str
    line: int
    column: int
    start: int
    end: int


def _span() -> Span | None:
    """A node's `span` field: a default of None, never compared."""
    return field(default=None, compare=False)


_COMPARED: dict[type, tuple[str, ...]] = {}  # node class -> the fields that take part in equality


def compared_fields(cls: type) -> tuple[str, ...]:
    names = _COMPARED.get(cls)
    if names is None:
        names = tuple(f.name for f in dataclasses.fields(cls) if f.compare)
        _COMPARED[cls] = names
    return names


class Node:
    """Base of every tree node: cached structural hash, iterative structural equality.

    `CHILDREN` names the fields that hold sub-nodes (a field may hold a tuple of them), in
    evaluation order; `traversal` reads it to walk any tree without per-type code.
    """

    CHILDREN: ClassVar[tuple[str, ...]] = ()
    _hash: int  # set once by __post_init__ (the node is frozen)
    __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[Any]]]  # every node is one

    def __post_init__(self) -> None:
        key = (type(self).__name__,) + tuple(getattr(self, n) for n in compared_fields(type(self)))
        object.__setattr__(self, "_hash", hash(key))  # children's hashes are already cached

    def __hash__(self) -> int:
        return self._hash

    def __eq__(self, other: object) -> bool:
        if self is other:
            return True
        if type(other) is not type(self):
            return NotImplemented
        return _structurally_equal(self, other)

    def __ne__(self, other: object) -> bool:
        result = self.__eq__(other)
        return result if result is NotImplemented else not result

    def __repr__(self) -> str:
        return _shallow_repr(self, 3)


def _structurally_equal(first: object, second: object) -> bool:
    stack: list[tuple[object, object]] = [(first, second)]
    while stack:
        a, b = stack.pop()
        if a is b:
            continue
        if isinstance(a, Node):
            if type(a) is not type(b) or a._hash != b._hash:
                return False
            stack.extend((getattr(a, n), getattr(b, n)) for n in compared_fields(type(a)))
        elif isinstance(a, tuple):
            if not isinstance(b, tuple) or len(a) != len(b):
                return False
            stack.extend(zip(a, b, strict=True))
        elif isinstance(b, (Node, tuple)) or a != b:
            return False
    return True


def _shallow_repr(value: object, depth: int) -> str:
    if isinstance(value, Node):
        if depth == 0:
            return f"{type(value).__name__}(...)"
        inner = ", ".join(
            _shallow_repr(getattr(value, n), depth - 1) for n in compared_fields(type(value))
        )
        return f"{type(value).__name__}({inner})"
    if isinstance(value, tuple):
        if depth == 0:
            return "(...)"
        return "(" + ", ".join(_shallow_repr(v, depth - 1) for v in value) + ",)"
    return repr(value)


# --------------------------------------------------------------------------- terms


@node
class Num(Node):
    """A numeric literal; `text` keeps the spelling for printing and for its exact value
    (`0.1` is the rational 1/10 in the exact reference, the nearest double in generated code)."""

    value: float
    text: str = field(default="", compare=False)
    span: Span | None = _span()


@node
class Var(Node):
    """A state variable; `post` marks its value after the control choice (KeYmaera X `xpost`).

    `witness` numbers an existential witness of the post-state (KeYmaera X prints `xpost_0`):
    an extra argument, the value the controller's nondeterministic choice took.
    """

    name: str
    post: bool = False
    witness: int | None = None
    span: Span | None = _span()

    @property
    def argument(self) -> str:
        """The monitor argument this variable is, in KeYmaera X spelling (`apost`, `fpost_0`)."""
        if self.witness is not None:
            return f"{self.name}post_{self.witness}"
        return self.name + "post" if self.post else self.name


@node
class Param(Node):
    """A named constant of the model (KeYmaera X `A()`).

    Declared with `param A = 3;` it is bound to a value at compile or load time; undeclared
    (`free`), it is an argument of the generated functions, as in KeYmaera X's own generated
    monitors, which take the constants as a parameter record.
    """

    name: str
    free: bool = False
    span: Span | None = _span()


@node
class Ref(Node):
    """An unresolved name as parsed: a variable, a parameter or a definition."""

    name: str
    nullary_call: bool = False  # written `A()`, which KeYmaera X uses for constants
    span: Span | None = _span()


@node
class Neg(Node):
    CHILDREN = ("operand",)
    operand: Term
    span: Span | None = _span()


@node
class BinOp(Node):
    """`op` is one of `+ - * / ^`."""

    CHILDREN = ("left", "right")
    op: str
    left: Term
    right: Term
    span: Span | None = _span()


@node
class Call(Node):
    """A built-in function, by its name in `functions.FUNCTIONS` (`min`, `max` n-ary, the
    others unary)."""

    CHILDREN = ("args",)
    function: str
    args: tuple[Term, ...]
    span: Span | None = _span()


Term = Num | Var | Param | Ref | Neg | BinOp | Call

# ------------------------------------------------------------------------ formulas


@node
class Compare(Node):
    """`left op right` as written, `op` one of `= != < <= > >=`."""

    CHILDREN = ("left", "right")
    op: str
    left: Term
    right: Term
    span: Span | None = _span()
    atom_id: int = -1  # numbered by `resolve`, kept by every later pass


@node
class Atom(Node):
    """A normalised atomic proposition `theta op 0`, `op` one of `= != >= >` (Def. 2)."""

    CHILDREN = ("theta",)
    op: str
    theta: Term
    atom_id: int
    source: str = field(default="", compare=False)


@node
class Truth(Node):
    value: bool
    span: Span | None = _span()


@node
class Not(Node):
    CHILDREN = ("operand",)
    operand: Formula
    span: Span | None = _span()


@node
class And(Node):
    """Conjunction; binary as parsed, n-ary (flattened) after normalisation."""

    CHILDREN = ("parts",)
    parts: tuple[Formula, ...]
    span: Span | None = _span()


@node
class Or(Node):
    CHILDREN = ("parts",)
    parts: tuple[Formula, ...]
    span: Span | None = _span()


@node
class Implies(Node):
    CHILDREN = ("left", "right")
    left: Formula
    right: Formula
    span: Span | None = _span()


@node
class Iff(Node):
    CHILDREN = ("left", "right")
    left: Formula
    right: Formula
    span: Span | None = _span()


Formula = Compare | Atom | Truth | Not | And | Or | Implies | Iff

FORMULA_TYPES = (Compare, Atom, Truth, Not, And, Or, Implies, Iff)
TERM_TYPES = (Num, Var, Param, Ref, Neg, BinOp, Call)


def compound(node: object) -> bool:
    """A node that computes something: not a number, a name, a truth value or ±∞."""
    return isinstance(node, Node) and not isinstance(node, (Num, Var, Param, Truth, Infinity))


# a Compare's or an Atom's `op` as the function that decides it: `COMPARE[op](left, right)`, an
# atom `COMPARE[op](theta, 0)`; on floats, Fractions, sympy or z3 values alike, and only the one
# comparison asked for is built (a z3 context keeps every term made in it)
COMPARE: dict[str, Callable[[Any, Any], Any]] = {
    "=": operator.eq,
    "!=": operator.ne,
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
}
# the BinOp operators every domain takes as they are (`/` and `^` need each pass's own care)
RING: dict[str, Callable[[Any, Any], Any]] = {
    "+": operator.add,
    "-": operator.sub,
    "*": operator.mul,
}

# ------------------------------------------------------------- robustness trees


@node
class Leaf(Node):
    """An arithmetic leaf f of a robustness term, from atom `atom_id` (Def. 5's leaves)."""

    CHILDREN = ("term",)
    term: Term
    atom_id: int


@node
class Min(Node):
    """The ⊓ of Def. 2 (n-ary)."""

    CHILDREN = ("args",)
    args: tuple[Robustness, ...]


@node
class Max(Node):
    """The ⊔ of Def. 2 (n-ary)."""

    CHILDREN = ("args",)
    args: tuple[Robustness, ...]


@node
class Guard(Node):
    """`holds` if the atom `theta op 0` holds, `violated` otherwise: the equality rule of
    Def. 2 (`op` "="), and the same rule for a conjunct that reads no state variable (`op`
    ">=" or ">"; docs/semantics.md, "Conjuncts over constants").

    The condition is always decided on the unscaled `theta` (docs/semantics.md, scaling).
    """

    CHILDREN = ("theta", "holds", "violated")
    theta: Term
    atom_id: int
    holds: Robustness
    violated: Robustness
    op: str = "="


@node
class Infinity(Node):
    """Q(true) = +∞, Q(false) = −∞ (docs/semantics.md, implication and constants)."""

    positive: bool


@node
class Scaled(Node):
    """A scaling function applied to a robustness subterm (Def. 4 uniformly, Def. 5 at a leaf)."""

    CHILDREN = ("operand",)
    scaling: str
    operand: Robustness


Robustness = Leaf | Min | Max | Guard | Infinity | Scaled
ROBUSTNESS_TYPES = (Leaf, Min, Max, Guard, Infinity, Scaled)

# ---------------------------------------------------------------- declarations


@node
class Piece(Node):
    """One case of a piecewise scaling function; `condition` None means `otherwise`."""

    value: Term
    condition: Formula | None
    span: Span | None = _span()


@node
class ScalingFunction(Node):
    """A user-written C : R -> R (Def. 4), cases tried in order, the first that holds wins."""

    name: str
    variable: str
    pieces: tuple[Piece, ...]
    span: Span | None = _span()


@node
class QOf(Node):
    """`Q(monitor)`: the robustness of a monitor (Def. 2)."""

    monitor: str
    span: Span | None = _span()


@node
class Uniform(Node):
    """`C(R_S)`: uniform scaling of a whole safety reward (Def. 4)."""

    scaling: str
    operand: SafetyExpr
    span: Span | None = _span()


@node
class ScaleRule(Node):
    """`C on {x, y}` (leaves with FV ⊆ V, Def. 5) or `C on (term)` (that leaf term)."""

    scaling: str
    variables: frozenset[str] | None = None
    target: Term | None = None
    span: Span | None = _span()


@node
class Componentwise(Node):
    """`R_S with C1 on ..., C2 on ...`: component-wise scaling (Def. 5), first rule wins."""

    operand: SafetyExpr
    rules: tuple[ScaleRule, ...]
    span: Span | None = _span()


@node
class SafetyRef(Node):
    """A named `safety` declaration used inside another safety expression or a reward."""

    name: str
    span: Span | None = _span()


SafetyExpr = QOf | Uniform | Componentwise | SafetyRef


@node
class RewardDecl(Node):
    """`reward NAME = kind(...)`: `logical_constraint(...)` (Def. 3), `potential_shaping(...)`
    (Ex. 5), or another kind of `reward_kinds.REGISTERED`."""

    name: str
    kind: str  # its keyword
    safety: SafetyExpr
    options: tuple[tuple[str, Term, Span | None], ...]
    span: Span | None = _span()


@node
class Declaration(Node):
    """One top-level statement of an `.mx` file, as parsed.

    `kind` is one of param, state, def, monitor, scaling, safety, reward, tolerance, import;
    `value` holds the node(s) that kind carries.
    """

    kind: str
    name: str
    # what its kind carries: a Term (param, tolerance), ((name, Span), ...) (state), a parsed
    # formula or term (def, monitor), a ScalingFunction, a SafetyExpr, a RewardDecl, None
    # (import)
    value: Any
    span: Span | None = _span()


@dataclass(frozen=True)
class Program:
    """A parsed `.mx` file: its declarations in source order."""

    file: str
    source: str
    declarations: tuple[Declaration, ...]
