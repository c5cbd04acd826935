"""The immutable expression tree that every compiler pass takes and returns.

Three layers, in pipeline order:

* **terms** (`Num`, `Var`, `Param`, `Neg`, `BinOp`, `Call`): the arithmetic of ModelPlex
  monitors, the set T of the paper (Sect. 2.2), plus `min`, `max`, `abs`, `exp`;
* **formulas** (`Compare`, `Not`, `And`, `Or`, `Implies`, `Iff`, `Truth`) as parsed, and the
  normalised `Atom` (θ ~ 0 with ~ in {=, ≠, ≥, >}) that `normalise` produces;
* **robustness trees** (`Leaf`, `Min`, `Max`, `Guard`, `Infinity`, `Scaled`): the arithmetic
  expression that Q (Def. 2) makes of a formula, and that scaling (Def. 4, 5) rewrites.

Nodes are frozen dataclasses: a pass builds new nodes instead of mutating old ones. Source
positions (`Span`) are carried for error messages and atom texts but never take part in equality,
so two structurally equal terms compare equal wherever they were written.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Union


@dataclass(frozen=True)
class Span:
    """Where a node was written: 1-based line and column, and character offsets."""

    file: str
    line: int
    column: int
    start: int
    end: int


def _span() -> Optional[Span]:
    return field(default=None, compare=False, repr=False)


# --------------------------------------------------------------------------- terms


@dataclass(frozen=True)
class Num:
    """A numeric literal; `text` keeps the spelling for printing (e.g. `0.1`, `1e-3`)."""

    value: float
    text: str = ""
    span: Optional[Span] = _span()


@dataclass(frozen=True)
class Var:
    """A state variable; `post` marks its value after the control choice (KeYmaera X `xpost`)."""

    name: str
    post: bool = False
    span: Optional[Span] = _span()

    @property
    def argument(self) -> str:
        """The Python argument name in generated code (`apost` for the post-state of `a`)."""
        return self.name + "post" if self.post else self.name


@dataclass(frozen=True)
class Param:
    """A named constant of the model (KeYmaera X `A()`), bound to a value at load time."""

    name: str
    span: Optional[Span] = _span()


@dataclass(frozen=True)
class Ref:
    """An unresolved name as parsed: a variable, a parameter or a definition."""

    name: str
    nullary_call: bool = False  # written `A()`, which KeYmaera X uses for constants
    span: Optional[Span] = _span()


@dataclass(frozen=True)
class Neg:
    operand: "Term"
    span: Optional[Span] = _span()


@dataclass(frozen=True)
class BinOp:
    """`op` is one of `+ - * / ^`."""

    op: str
    left: "Term"
    right: "Term"
    span: Optional[Span] = _span()


@dataclass(frozen=True)
class Call:
    """A built-in function: `min`, `max` (n-ary), `abs`, `exp` (unary)."""

    function: str
    args: tuple
    span: Optional[Span] = _span()


Term = Union[Num, Var, Param, Ref, Neg, BinOp, Call]

# ------------------------------------------------------------------------ formulas


@dataclass(frozen=True)
class Compare:
    """`left op right` as written, `op` one of `= != < <= > >=`."""

    op: str
    left: Term
    right: Term
    span: Optional[Span] = _span()
    atom_id: int = -1  # numbered by `resolve`, kept by every later pass


@dataclass(frozen=True)
class Atom:
    """A normalised atomic proposition `theta op 0`, `op` one of `= != >= >` (Def. 2)."""

    op: str
    theta: Term
    atom_id: int
    source: str = field(default="", compare=False)


@dataclass(frozen=True)
class Truth:
    value: bool
    span: Optional[Span] = _span()


@dataclass(frozen=True)
class Not:
    operand: "Formula"
    span: Optional[Span] = _span()


@dataclass(frozen=True)
class And:
    """Conjunction; binary as parsed, n-ary (flattened) after normalisation."""

    parts: tuple
    span: Optional[Span] = _span()


@dataclass(frozen=True)
class Or:
    parts: tuple
    span: Optional[Span] = _span()


@dataclass(frozen=True)
class Implies:
    left: "Formula"
    right: "Formula"
    span: Optional[Span] = _span()


@dataclass(frozen=True)
class Iff:
    left: "Formula"
    right: "Formula"
    span: Optional[Span] = _span()


Formula = Union[Compare, Atom, Truth, Not, And, Or, Implies, Iff]

FORMULA_TYPES = (Compare, Atom, Truth, Not, And, Or, Implies, Iff)
TERM_TYPES = (Num, Var, Param, Ref, Neg, BinOp, Call)

# ------------------------------------------------------------- robustness trees


@dataclass(frozen=True)
class Leaf:
    """An arithmetic leaf f of a robustness term, from atom `atom_id` (Def. 5's leaves)."""

    term: Term
    atom_id: int


@dataclass(frozen=True)
class Min:
    """The ⊓ of Def. 2 (n-ary)."""

    args: tuple


@dataclass(frozen=True)
class Max:
    """The ⊔ of Def. 2 (n-ary)."""

    args: tuple


@dataclass(frozen=True)
class Guard:
    """The equality rule of Def. 2: `holds` if `theta = 0` holds, `violated` otherwise.

    The condition is always decided on the unscaled `theta` (paper-notes item 7).
    """

    theta: Term
    atom_id: int
    holds: "Robustness"
    violated: "Robustness"


@dataclass(frozen=True)
class Infinity:
    """Q(true) = +∞, Q(false) = −∞ (paper-notes item 4)."""

    positive: bool


@dataclass(frozen=True)
class Scaled:
    """A scaling function applied to a robustness subterm (Def. 4 uniformly, Def. 5 at a leaf)."""

    scaling: str
    operand: "Robustness"


Robustness = Union[Leaf, Min, Max, Guard, Infinity, Scaled]

# ---------------------------------------------------------------- declarations


@dataclass(frozen=True)
class Piece:
    """One case of a piecewise scaling function; `condition` None means `otherwise`."""

    value: Term
    condition: Optional[Formula]
    span: Optional[Span] = _span()


@dataclass(frozen=True)
class ScalingFunction:
    """A user-written C : R -> R (Def. 4), cases tried in order, the first that holds wins."""

    name: str
    variable: str
    pieces: tuple
    span: Optional[Span] = _span()


@dataclass(frozen=True)
class QOf:
    """`Q(monitor)`: the robustness of a monitor (Def. 2)."""

    monitor: str
    span: Optional[Span] = _span()


@dataclass(frozen=True)
class Uniform:
    """`C(R_S)`: uniform scaling of a whole safety reward (Def. 4)."""

    scaling: str
    operand: "SafetyExpr"
    span: Optional[Span] = _span()


@dataclass(frozen=True)
class ScaleRule:
    """`C on {x, y}` (leaves with FV ⊆ V, Def. 5) or `C on (term)` (that leaf term)."""

    scaling: str
    variables: Optional[frozenset] = None
    target: Optional[Term] = None
    span: Optional[Span] = _span()


@dataclass(frozen=True)
class Componentwise:
    """`R_S with C1 on ..., C2 on ...`: component-wise scaling (Def. 5), first rule wins."""

    operand: "SafetyExpr"
    rules: tuple
    span: Optional[Span] = _span()


@dataclass(frozen=True)
class SafetyRef:
    """A named `safety` declaration used inside another safety expression or a reward."""

    name: str
    span: Optional[Span] = _span()


SafetyExpr = Union[QOf, Uniform, Componentwise, SafetyRef]


@dataclass(frozen=True)
class RewardDecl:
    """`reward NAME = logical_constraint(...)` (Def. 3) or `potential_shaping(...)` (Ex. 5)."""

    name: str
    kind: str  # "logical_constraint" | "potential_shaping"
    safety: SafetyExpr
    options: tuple  # ((name, Term, Span), ...)
    span: Optional[Span] = _span()


@dataclass(frozen=True)
class Declaration:
    """One top-level statement of an `.mx` file, as parsed.

    `kind` is one of param, state, def, monitor, scaling, safety, reward, tolerance, import;
    `value` holds the node(s) that kind carries.
    """

    kind: str
    name: str
    value: object
    span: Optional[Span] = _span()


@dataclass(frozen=True)
class Program:
    """A parsed `.mx` file: its declarations in source order."""

    file: str
    source: str
    declarations: tuple
