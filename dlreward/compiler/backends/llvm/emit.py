"""A prototype back end: a compiled monitor -> LLVM IR batch kernels, compiled with llvmlite.

Entry points: `emit_ir(compiled, ...)` (the IR text of one family's kernels) and
`compile_llvm(compiled, ...)` (an object with `robustness_batch`, `verdict_batch` and
`deciding_atom_batch`). Why it exists: numba types and lowers the straight-line Python of
`emit.py` at roughly 10-30 ms per atom, so a monitor of 10^3 atoms takes minutes to become
callable (issue 19). Here the same arithmetic goes to LLVM directly, as vector IR, with no
Python typing in between; llvmlite is what numba itself links against, so nothing new is
installed.

What a kernel computes is what the numba module's batch kernels compute, bit for bit on every
row the numba module accepts (docs/semantics.md "Q (Def. 2)", "Lemma 1 and Corollary 1",
"Powers", "Functions", "No silent NaN"):

* the verdict of the normalised formula (atoms `θ ~ 0` with ~ in =, ≠, ≥, >, exact equality or
  |θ| ≤ τ with a declared tolerance, "Atoms"), with ∧/∨/¬ evaluated without short circuit,
  as the numba module does (every θ is computed anyway);
* Q of the family's robustness tree: `min`/`max` as Python's (the first of equal arguments
  wins: `select(b < a, b, a)`, which numba reproduces), the equality guard as a select on the
  unscaled θ ("Equalities first"), ±∞ for true/false, scaling functions as the first case whose
  condition holds ("Scaling");
* the finiteness checksum Σ (t − t) over the arguments, every atom's θ, every operand that could
  hide a NaN or infinity from its parent (a denominator, a power's base or exponent, an argument
  of exp, min or max) and every scaled value: 0.0 exactly when all are finite, NaN otherwise
  ("No silent NaN"). It is a sum of exact zeros or NaNs, so its order does not matter and it is
  accumulated in four independent chains instead of numba's one;
* the deciding atom: Q's choices followed with (value, atom id) pairs, the id moving only to a
  strictly better argument, −1 for true/false.

Arithmetic is IEEE float64 without fast-math flags (no reassociation, no contraction into fused
multiply-adds), as numba's `error_model="numpy"` code: `+ − × ÷` and `fneg` are correctly
rounded and so equal to numba's; integer powers `x^n` are the same chain of multiplications numba's
`static_power_impl` unrolls (binary exponentiation, `1.0 / x^n` for negative n, `pow` beyond
2^16); `x^(p/q)` with odd q is `_real_root` (|x|^(p/q) through `llvm.pow`, negated for negative x
when p is odd); other powers `llvm.pow`; a function through the intrinsic its row of
`functions.FUNCTIONS` names (`llvm`: for `abs`, `sqrt` and `exp` the ones numba calls).
Node types or shapes outside that list are refused with `Unsupported`, never approximated.

**Layout.** A kernel processes W rows at a time on `<W x double>` vectors (W = 4, or 8 on an
AVX-512 host for monitors of 256 atoms or more: `default_width`), so the vectorisation numba
gets from LLVM's loop vectoriser is built in rather than hoped for. The rows
left over (N mod WIDTH) are copied into a padded block (lanes beyond N repeat the last row, so
they cannot raise a flag of their own) and run through the same code: there is no second,
scalar copy to compile. The straight-line body is cut into chunk functions of at most
`chunk_ops` operations (`noinline`), because LLVM's instruction selection and register
allocation grow faster than linearly in one huge basic block; a value computed in one chunk and
read in a later one goes through a slot of a scratch buffer on the driver's stack.

**Schedule.** Verdict, Q and deciding atom are evaluated by one walk each that folds an n-ary
node's operands into an accumulator as they arrive (streaming, not all operands first), and the
walks advance in step by atom id: the walk whose next leaf has the smallest atom id goes first.
So an atom's θ is computed once and read by the other walks soon after, few values cross a
chunk boundary, and the scratch buffer stays small however large the monitor.

**Kernels.** `robustness`: out[i] = Q + checksum for every row (NaN where the row is bad), and
the first NaN row is returned (-1 if none), as `_<m>_robustness_kernel`. `verdict` (uint8) and
`deciding` (int64): rows are written up to the first row whose checksum is not 0.0, whose index
is returned, as `_<m>_verdict_kernel` and `_<m>_deciding_atom_kernel`.

**Drivers of a generated module** (`emit_drivers`, used by `large_families.attach_llvm`): one LLVM
module per family holding several "outputs" drivers (`_IR.outputs_driver`), each writing, for
every row, its outputs (any of verdict, Q, deciding atom, a monitor's components) and the
checksum into one array each, without stopping at a bad row: the generated module's Python
finds that row in the checksum. The family is lowered once for all drivers, each keeping the
operations its outputs need. `interpret` evaluates a driver's program with numpy, for the
compiler's self-check, which does not generate code.
"""

from __future__ import annotations

import ctypes
import heapq
import itertools
import math
import struct
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

from ...language import ast
from ...language.functions import FUNCTIONS, hidden_operands
from ...language.terms import rational_exponent
from ...language.traversal import (
    UnknownNode,
    Walker,
    children,
    distinct_atoms,
    fold,
    walk,
    walk_all,
)
from ..python_printer import Condition

if TYPE_CHECKING:
    import numpy

    from ...driver import Compiled, CompiledMonitor

Constant = float | bool | int  # a constant's Python value, by its kind "f", "b", "i"
# (value id, attribute) of an operation: (id, code, operand ids, attribute)
Operation = tuple[int, str, tuple[int, ...], Any]
Pair = tuple[int, int]  # the deciding walk's (value, atom id) ids
# the outputs an outputs driver writes: [(role, walk name, root of the walk)]
Wanted = list[tuple[str, str, ast.Node]]

WIDTH = 4  # rows per vector: <4 x double> (AVX2), the default for small monitors
WIDE = 8  # on an AVX-512 host, for monitors of at least WIDE_ATOMS atoms (bench_llvm.py (b):
WIDE_ATOMS = 256  # fewer instructions per row, 1.3x to 1.8x faster from 320 atoms on)
CHUNK_OPS = 2000  # operations per chunk function (see the bench for the measurement)
CHECK_CHAINS = 4  # independent accumulators of the checksum
OUTPUT_GROUP = 32  # outputs stored per function by an outputs driver
MANY_OUTPUTS = 64  # a driver with more outputs (a monitor's components) gets smaller chunks:
MANY_OUTPUTS_CHUNK_OPS = 250  # every output crosses to the driver (10^4 atoms: 16 s -> 6 s)
STATIC_POWER_LIMIT = 0x10000  # numba unrolls x^n up to this |n|, then calls pow
MODES = ("robustness", "verdict", "deciding")


class Unsupported(ValueError):
    """A node or shape this back end does not implement; the numba module still takes it."""


# ------------------------------------------------------------------ operations


@dataclass
class KernelProgram:
    """Straight-line operations on vectors of rows, in SSA form.

    A value is an int id; `types[id]` is "f" (float64), "b" (bool) or "i" (int64). Constants
    are values without an operation (`constants[id]`). Identical operations on identical
    operands are one value (common subterms are computed once, however the tree spells them).
    """

    types: list[str] = field(default_factory=list)
    constants: dict[int, Constant] = field(default_factory=dict)  # id -> python value
    ops: list[Operation] = field(default_factory=list)
    cse: dict[tuple[Any, ...], int] = field(default_factory=dict)

    def _new(self, kind: str) -> int:
        self.types.append(kind)
        return len(self.types) - 1

    def constant(self, kind: str, value: Constant) -> int:
        key = ("const", kind, _constant_key(kind, value))
        if key not in self.cse:
            value_id = self._new(kind)
            self.constants[value_id] = value
            self.cse[key] = value_id
        return self.cse[key]

    def op(
        self, kind: str, code: str, operands: tuple[int, ...] = (), attribute: Any = None
    ) -> int:
        key = (code, operands, attribute)
        found = self.cse.get(key)
        if found is not None:
            return found
        value_id = self._new(kind)
        self.ops.append((value_id, code, operands, attribute))
        self.cse[key] = value_id
        return value_id


def _constant_key(kind: str, value: Constant) -> bytes | int:
    if kind == "f":
        return struct.pack("<d", float(value))  # distinguishes 0.0 from -0.0, NaN payloads
    return int(value)


# operation code -> LLVM instruction template over the vector type; `f` float, `b` bool
_FLOAT_BINARY = {"+": "fadd", "-": "fsub", "*": "fmul", "/": "fdiv"}
_COMPARE = {">=": "oge", ">": "ogt", "<=": "ole", "<": "olt", "==": "oeq", "!=": "une"}


class Lowering:
    """Trees of one family -> operations of a `KernelProgram` (the semantics listed in the module
    docstring live here)."""

    def __init__(
        self,
        arguments: Sequence[str],
        parameters: Sequence[str],
        tolerance: float | None,
        scalings: Mapping[str, ast.ScalingFunction],
        checked: set[ast.Node],
    ) -> None:
        self.program = KernelProgram()
        self.column = {name: i for i, name in enumerate(arguments)}
        self.parameter = {name: i for i, name in enumerate(parameters)}
        self.tolerance = tolerance
        self.scalings = scalings
        self.checked = checked  # term and Scaled nodes (structural) that enter the checksum
        self.term_memo: dict[int, int] = {}  # id(node) -> value, for `fold`
        self.summed: set[int] = set()  # values already in the checksum
        self.chains: list[int | None] = [None] * CHECK_CHAINS
        self.next_chain = itertools.cycle(range(CHECK_CHAINS))

    # -- the checksum
    def add_to_checksum(self, value: int) -> None:
        if value in self.summed:
            return
        self.summed.add(value)
        p = self.program
        zero_or_nan = p.op("f", "-", (value, value))
        k = next(self.next_chain)
        self.chains[k] = (
            zero_or_nan
            if (chain := self.chains[k]) is None
            else p.op("f", "+", (chain, zero_or_nan))
        )

    def checksum(self) -> int:
        chains = [c for c in self.chains if c is not None]
        if not chains:
            return self.program.constant("f", 0.0)
        while len(chains) > 1:
            chains = [
                self.program.op("f", "+", (chains[i], chains[i + 1]))
                if i + 1 < len(chains)
                else chains[i]
                for i in range(0, len(chains), 2)
            ]
        return chains[0]

    # -- terms
    def term(self, node: ast.Term, environment: Mapping[str, int] | None = None) -> int:
        """The value of a term. `environment`: a scaling function's variable -> value (its
        terms get a memo of their own, so that its variable is never a state variable)."""
        memo = self.term_memo if environment is None else {}
        return fold(node, lambda n, kids: self._term(n, kids, environment), memo=memo)

    def _term(
        self, node: ast.Node, kids: tuple[int, ...], environment: Mapping[str, int] | None
    ) -> int:
        p = self.program
        kind = type(node)
        # by the exact type, as every walk dispatches (a subclass of a node type is refused)
        if type(node) is ast.Num:
            value = p.constant("f", node.value)
        elif type(node) is ast.Var:
            if environment is not None and node.argument in environment:
                value = environment[node.argument]
            elif node.argument in self.column:
                value = p.op("f", "arg", (), self.column[node.argument])
            else:
                raise Unsupported(f"variable {node.argument} is not an argument of the family")
        elif type(node) is ast.Param:
            if not node.free and node.name in self.parameter:
                value = p.op("f", "param", (), self.parameter[node.name])
            elif node.name in self.column:
                value = p.op("f", "arg", (), self.column[node.name])
            else:
                raise Unsupported(f"constant {node.name} is neither a parameter nor an argument")
        elif type(node) is ast.Neg:
            value = p.op("f", "neg", kids)
        elif type(node) is ast.BinOp:
            if node.op == "^":
                value = self.power(node, *kids)
            elif node.op in _FLOAT_BINARY:
                value = p.op("f", node.op, kids)
            else:
                raise Unsupported(f"operator {node.op!r}")
        elif type(node) is ast.Call:
            value = self.call(node, kids)
        else:
            raise Unsupported(f"the LLVM back end has no rule for a {kind.__name__} term")
        if environment is None and node in self.checked:
            self.add_to_checksum(value)
        return value

    def power(self, node: ast.BinOp, base: int, exponent: int) -> int:
        """`x^e` as `python_printer.PythonPrinter.power` spells it and numba computes it."""
        p = self.program
        rational = rational_exponent(node.right)
        if rational is not None and rational.denominator == 1:
            n = int(rational)
            if 0 <= n < 2**31:
                return self.integer_power(base, n)
            if -(2**31) < n < 0:
                return p.op("f", "/", (p.constant("f", 1.0), self.integer_power(base, -n)))
            return p.op("f", "pow", (base, p.constant("f", float(n))))
        if rational is not None and rational == 1 / 3:  # the printer's `_np.cbrt` case
            raise Unsupported("x^(1/3) spelt as a float literal (numpy's cbrt)")
        if rational is not None and rational.denominator % 2 == 1:
            magnitude = p.op(
                "f", "pow", (p.op("f", "abs", (base,)), p.constant("f", float(rational)))
            )
            if rational.numerator % 2 == 0:
                return magnitude
            negative = p.op("b", "fcmp", (base, p.constant("f", 0.0)), "olt")
            return p.op("f", "select", (negative, p.op("f", "neg", (magnitude,)), magnitude))
        return p.op("f", "pow", (base, exponent))

    def integer_power(self, base: int, n: int) -> int:
        """numba's `static_power_impl`: result = 1; while n: if n & 1: result *= x; x *= x.
        (1.0 * x is x exactly, so the first factor is taken as it is.)"""
        p = self.program
        if n > STATIC_POWER_LIMIT:  # numba's int_power falls back to math.pow
            return p.op("f", "pow", (base, p.constant("f", float(n))))
        result: int | None = None
        square = base
        while n:
            if n & 1:
                result = square if result is None else p.op("f", "*", (result, square))
            n >>= 1
            if n:
                square = p.op("f", "*", (square, square))
        return p.constant("f", 1.0) if result is None else result

    def call(self, node: ast.Call, kids: tuple[int, ...]) -> int:
        p = self.program
        name = node.function
        if name not in FUNCTIONS:
            raise Unsupported(f"function {name}")
        if name in ("min", "max"):
            accumulator = kids[0]
            for value in kids[1:]:
                accumulator = self.pick(name, accumulator, value)
            return accumulator
        if FUNCTIONS[name].llvm is not None:
            return p.op("f", name, tuple(kids))
        raise Unsupported(f"the LLVM back end has no rule for the function {name}")

    def pick(self, name: str, accumulator: int, value: int) -> int:
        """Python's min/max step (numba's `do_minmax`): `value` replaces the accumulator only
        when strictly better."""
        p = self.program
        better = p.op("b", "fcmp", (value, accumulator), "olt" if name == "min" else "ogt")
        return p.op("f", "select", (better, value, accumulator))

    # -- atoms and conditions
    def holds(self, theta: int, op: str = "=") -> int:
        """`θ op 0` holds; `=`: exact equality, or |θ| <= τ ("Atoms"). A guard's op is `=` or,
        for a conjunct over constants, `>=`/`>` ("Conjuncts over constants")."""
        p = self.program
        if op in (">=", ">"):
            return p.op("b", "fcmp", (theta, p.constant("f", 0.0)), _COMPARE[op])
        if self.tolerance:
            return p.op(
                "b", "fcmp", (p.op("f", "abs", (theta,)), p.constant("f", self.tolerance)), "ole"
            )
        return p.op("b", "fcmp", (theta, p.constant("f", 0.0)), "oeq")

    def atom(self, node: ast.Atom) -> int:
        p = self.program
        theta = self.term(node.theta)
        self.add_to_checksum(theta)  # every atom's θ is checked
        if node.op in ("=", ">=", ">"):
            return self.holds(theta, node.op)
        if node.op == "!=":
            if self.tolerance:
                return p.op(
                    "b",
                    "fcmp",
                    (p.op("f", "abs", (theta,)), p.constant("f", self.tolerance)),
                    "ogt",
                )
            return p.op("b", "fcmp", (theta, p.constant("f", 0.0)), "une")
        raise Unsupported(f"atom operator {node.op!r}")

    def condition(self, formula: ast.Formula, environment: Mapping[str, int]) -> int:
        """A scaling function's case condition, as written (unnormalised): `_Condition`."""
        try:
            return _Condition(self, environment).walk(formula)
        except UnknownNode as error:  # refused here, so that numba's code is used instead
            raise Unsupported(str(error)) from None

    def scale(self, name: str, value: int) -> int:
        """C(value): every case evaluated, the first whose condition holds selected (a case
        not selected may be NaN in its lane; the select drops it)."""
        function = self.scalings[name]
        environment = {function.variable: value}
        p = self.program
        pieces = function.pieces
        result = self.term(pieces[-1].value, environment)
        for piece in reversed(pieces[:-1]):
            assert piece.condition is not None  # only the last case is `otherwise`
            holds = self.condition(piece.condition, environment)
            result = p.op("f", "select", (holds, self.term(piece.value, environment), result))
        return result


# --------------------------------------------------------------------- walks


class _Condition(Walker[int]):
    """`python_printer.Condition`'s walk with each rule an LLVM operation (a value id) instead
    of text: comparisons, ∧, ∨, ¬, →, ↔, true, false."""

    LEAVES = Condition.LEAVES  # a comparison lowers its own terms

    def __init__(self, lowering: Lowering, environment: Mapping[str, int]) -> None:
        self.lowering, self.environment = lowering, environment
        self.program = lowering.program

    def walk_Compare(self, node: ast.Compare, results: Sequence[int]) -> int:
        left = self.lowering.term(node.left, self.environment)
        right = self.lowering.term(node.right, self.environment)
        return self.program.op(
            "b", "fcmp", (left, right), _COMPARE["==" if node.op == "=" else node.op]
        )

    def walk_Truth(self, node: ast.Truth, results: Sequence[int]) -> int:
        return self.program.constant("b", node.value)

    def walk_Not(self, node: ast.Not, results: Sequence[int]) -> int:
        return self.program.op("b", "not", tuple(results))

    def walk_Implies(self, node: ast.Implies, results: Sequence[int]) -> int:
        p = self.program
        return p.op("b", "or", (p.op("b", "not", (results[0],)), results[1]))

    def walk_Iff(self, node: ast.Iff, results: Sequence[int]) -> int:
        return self.program.op("b", "eq", tuple(results))

    def walk_And(self, node: ast.And, results: Sequence[int]) -> int:
        return self.chain("and", results)

    def walk_Or(self, node: ast.Or, results: Sequence[int]) -> int:
        return self.chain("or", results)

    def chain(self, code: str, results: Sequence[int]) -> int:
        accumulator = results[0]
        for part in results[1:]:
            accumulator = self.program.op("b", code, (accumulator, part))
        return accumulator


@dataclass(frozen=True)
class GuardTest:
    """A guard's condition, a leaf of its own in the tree walks: it waits for the guard's atom
    id like any leaf, and is read before either branch. Compared by its guard (structurally),
    so a walk's memo holds one condition per distinct guard."""

    guard: ast.Guard


class _Walk:
    """One streaming walk (module docstring, "Schedule"), as `traversal.Walker` dispatches:
    each step (`kids`, `key`, `leaf`, `combine`, `finish`) finds the rule for the node's type
    in a table built once per class from methods named `<step>_<Type>`, and a type without
    one is refused (`Unsupported`: the numba module takes the family), never treated as some
    other type (by the exact type's name, so a subclass of a known type is refused too). A
    type with a leaf rule and no kids rule is a leaf of the walk."""

    STEPS = ("kids", "key", "leaf", "combine", "finish")
    WHAT = "a tree"  # what the walk reads, for the refusal
    _rules: ClassVar[dict[str, dict[str, Callable[..., Any]]]]  # step -> type name -> rule

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls._rules = {step: {} for step in cls.STEPS}
        for klass in reversed(cls.__mro__):
            for name, method in vars(klass).items():
                step, _, type_name = name.partition("_")
                if step in cls._rules and type_name and callable(method):
                    cls._rules[step][type_name] = method
        for type_name in cls._rules["leaf"]:  # a leaf rule makes the type a leaf: no kids
            cls._rules["kids"].setdefault(type_name, _Walk._no_kids)

    def __init__(self, lowering: Lowering) -> None:
        self.lowering = lowering
        self.program = lowering.program
        self.memo: dict[Any, Any] = {}  # node (structural) -> value, shared by every stream

    def _rule(self, step: str, node: object) -> Callable[..., Any]:
        rule = self._rules[step].get(type(node).__name__)
        if rule is None:
            raise Unsupported(f"a {type(node).__name__} in {self.WHAT} (no {step} rule)")
        return rule

    # A walk's values are each walk's own (a value id; the deciding walk's pair of ids; a
    # guard's partial tuple while its operands arrive): the steps pass them on as Any.
    def kids(self, node: object) -> tuple[Any, ...]:
        """What the walk descends into (nothing: `node` is a leaf)."""
        kids: tuple[Any, ...] = self._rule("kids", node)(self, node)
        return kids

    def key(self, node: object) -> int | None:
        """The atom id a leaf waits for (None: a constant, no need to wait)."""
        key: int | None = self._rule("key", node)(self, node)
        return key

    def leaf(self, node: object) -> Any:
        return self._rule("leaf", node)(self, node)

    def combine(self, node: object, index: int, accumulator: Any, value: Any) -> Any:
        """The accumulator of `node` once its operand `index` (of value `value`) is in."""
        return self._rule("combine", node)(self, node, index, accumulator, value)

    def finish(self, node: object, accumulator: Any) -> Any:
        """The value of `node` from its accumulator, once every operand is in."""
        return self._rule("finish", node)(self, node, accumulator)

    # rules several types share
    def _no_kids(self, node: object) -> tuple[Any, ...]:
        return ()

    def _no_wait(self, node: object) -> None:
        return None

    def _operand(self, node: object, index: int, accumulator: Any, value: Any) -> Any:
        return value  # a node of one operand

    def _accumulated(self, node: object, accumulator: Any) -> Any:
        return accumulator  # the accumulator is the value

    def stream(self, root: Any, results: dict[str, Any], role: str) -> Iterator[float]:
        """A generator: yields the atom id of each leaf before it evaluates it; at the end,
        `results[role]` is the root's value."""
        memo = self.memo
        if root in memo:
            results[role] = memo[root]
            return
        if not self.kids(root):
            key = self.key(root)
            if key is not None:
                yield key
            results[role] = memo[root] = self.leaf(root)
            return
        stack: list[list[Any]] = [[root, self.kids(root), 0, None]]  # node, kids, next, acc
        while stack:
            frame = stack[-1]
            node, kids, index, accumulator = frame
            if index < len(kids):
                kid = kids[index]
                if kid in memo:
                    value = memo[kid]
                elif not self.kids(kid):
                    key = self.key(kid)
                    if key is not None:
                        yield key
                    value = memo[kid] = self.leaf(kid)
                else:
                    stack.append([kid, self.kids(kid), 0, None])
                    continue
                frame[3] = self.combine(node, index, accumulator, value)
                frame[2] += 1
                continue
            value = memo[node] = self.finish(node, accumulator)
            stack.pop()
            if stack:
                parent = stack[-1]
                parent[3] = self.combine(parent[0], parent[2], parent[3], value)
                parent[2] += 1
            else:
                results[role] = value


class _Verdict(_Walk):
    """The verdict of the normalised formula: ∧, ∨, ¬ over atoms and truth values, with no
    short circuit."""

    WHAT = "a normalised formula"

    def kids_And(self, node: ast.And) -> tuple[Any, ...]:
        return node.parts

    kids_Or = kids_And

    def kids_Not(self, node: ast.Not) -> tuple[Any, ...]:
        return (node.operand,)

    def key_Atom(self, node: ast.Atom) -> int:
        return node.atom_id

    key_Truth = _Walk._no_wait

    def leaf_Atom(self, node: ast.Atom) -> int:
        return self.lowering.atom(node)

    def leaf_Truth(self, node: ast.Truth) -> int:
        return self.program.constant("b", node.value)

    def combine_And(self, node: ast.And, index: int, accumulator: Any, value: Any) -> int:
        return value if index == 0 else self.program.op("b", "and", (accumulator, value))

    def combine_Or(self, node: ast.Or, index: int, accumulator: Any, value: Any) -> int:
        return value if index == 0 else self.program.op("b", "or", (accumulator, value))

    combine_Not = _Walk._operand

    def finish_Not(self, node: ast.Not, accumulator: Any) -> int:
        return self.program.op("b", "not", (accumulator,))

    finish_And = finish_Or = _Walk._accumulated


class _Tree(_Walk):
    """What Q and the deciding pairs share: the robustness tree's shape, its leaves' atom
    ids and the guard's condition. Their values are each walk's own: a rule of one never
    applies to the other's values."""

    WHAT = "a robustness tree"

    def kids_Min(self, node: ast.Min) -> tuple[Any, ...]:
        return node.args

    kids_Max = kids_Min

    def kids_Guard(self, node: ast.Guard) -> tuple[Any, ...]:
        return (GuardTest(node), node.holds, node.violated)

    def kids_Scaled(self, node: ast.Scaled) -> tuple[Any, ...]:
        return (node.operand,)

    def key_Leaf(self, node: ast.Leaf) -> int:
        return node.atom_id

    def key_GuardTest(self, node: GuardTest) -> int:
        return node.guard.atom_id

    key_Infinity = _Walk._no_wait

    def leaf_GuardTest(self, node: GuardTest) -> int:
        guard = node.guard
        return self.lowering.holds(self.lowering.term(guard.theta), guard.op)

    def combine_Guard(
        self, node: ast.Guard, index: int, accumulator: Any, value: Any
    ) -> tuple[Any, ...]:  # (condition, holds, violated)
        return (accumulator or ()) + (value,)

    combine_Scaled = _Walk._operand
    finish_Min = finish_Max = _Walk._accumulated

    def infinity(self, node: ast.Infinity) -> int:
        return self.program.constant("f", math.inf if node.positive else -math.inf)

    def scaled(self, node: ast.Scaled, operand: int) -> int:
        """C(operand), a checked value."""
        value = self.lowering.scale(node.scaling, operand)
        self.lowering.add_to_checksum(value)
        return value


class _Q(_Tree):
    """Q of the robustness tree."""

    def leaf_Leaf(self, node: ast.Leaf) -> int:
        return self.lowering.term(node.term)

    def leaf_Infinity(self, node: ast.Infinity) -> int:
        return self.infinity(node)

    def combine_Min(self, node: ast.Min, index: int, accumulator: Any, value: Any) -> int:
        return value if index == 0 else self.lowering.pick("min", accumulator, value)

    def combine_Max(self, node: ast.Max, index: int, accumulator: Any, value: Any) -> int:
        return value if index == 0 else self.lowering.pick("max", accumulator, value)

    def finish_Guard(self, node: ast.Guard, accumulator: Any) -> int:
        condition, holds, violated = accumulator
        return self.program.op("f", "select", (condition, holds, violated))

    def finish_Scaled(self, node: ast.Scaled, accumulator: Any) -> int:
        return self.scaled(node, accumulator)


class _Deciding(_Tree):
    """Q's choices on (value, atom id) pairs: the id moves only to a strictly better
    argument, −1 for ±∞."""

    def leaf_Leaf(self, node: ast.Leaf) -> Pair:
        return self.lowering.term(node.term), self.program.constant("i", node.atom_id)

    def leaf_Infinity(self, node: ast.Infinity) -> Pair:
        return self.infinity(node), self.program.constant("i", -1)

    def combine_Min(self, node: ast.Min, index: int, accumulator: Any, value: Any) -> Pair:
        return value if index == 0 else self.better("olt", accumulator, value)

    def combine_Max(self, node: ast.Max, index: int, accumulator: Any, value: Any) -> Pair:
        return value if index == 0 else self.better("ogt", accumulator, value)

    def better(self, order: str, accumulator: Pair, value: Pair) -> Pair:
        """`Lowering.pick` on the values, the atom id following the value."""
        p = self.program
        (best, atom), (candidate, candidate_atom) = accumulator, value
        better = p.op("b", "fcmp", (candidate, best), order)
        return (
            p.op("f", "select", (better, candidate, best)),
            p.op("i", "select", (better, candidate_atom, atom)),
        )

    def finish_Guard(self, node: ast.Guard, accumulator: Any) -> Pair:
        p = self.program
        condition, holds, violated = accumulator
        return (
            p.op("f", "select", (condition, holds[0], violated[0])),
            p.op("i", "select", (condition, holds[1], violated[1])),
        )

    def finish_Scaled(self, node: ast.Scaled, accumulator: Any) -> Pair:
        return self.scaled(node, accumulator[0]), accumulator[1]


_WALKS = {"verdict": _Verdict, "q": _Q, "deciding": _Deciding}  # `lower_outputs`'s walk names


def _checked_nodes(atoms: Sequence[ast.Atom], roots: Iterable[ast.Node]) -> set[ast.Node]:
    """The nodes whose finiteness the numba family's checksum covers (`families.Linearizer.plan`):
    every atom's θ, every compound operand of a node that may hide a non-finite operand (all
    operands but a numerator), and every scaled value."""
    checked: set[ast.Node] = {atom.theta for atom in atoms}
    for node in walk_all(roots):  # the roots share their atoms' terms: each node once
        if isinstance(node, ast.Scaled):
            checked.add(node)
        hidden = hidden_operands(node)
        checked.update(
            kid for index, kid in enumerate(children(node)) if index in hidden and ast.compound(kid)
        )
    return checked


@dataclass
class LoweredFamily:
    """What one kernel reads and computes: its arguments, parameters and the program."""

    monitor: str
    arguments: tuple[str, ...]  # .mx argument names, the column order
    parameters: tuple[str, ...]  # declared parameter names, the order of the parameter array
    defaults: tuple[float, ...]
    program: KernelProgram
    outputs: dict[str, int]  # "verdict" / "q" / "checksum" / "atom" -> value


def family_signature(
    compiled: Compiled, monitor: str | None = None, tree: ast.Robustness | None = None
) -> tuple[str, CompiledMonitor, ast.Robustness, dict[str, ast.ScalingFunction], tuple[str, ...]]:
    """(monitor name, CompiledMonitor, tree, scalings used, parameters read): the parameters in
    declaration order, as the numba family takes them (the monitor's and its scalings')."""
    model = compiled.model
    name = monitor or next(iter(compiled.monitors))
    cm = compiled.monitors[name]
    tree = cm.robustness if tree is None else tree
    scalings: dict[str, ast.ScalingFunction] = {}
    for node in walk(tree, leaves=ast.TERM_TYPES):
        if isinstance(node, ast.Scaled):
            scalings[node.scaling] = model.scalings[node.scaling]
    used = set(cm.monitor.parameters)
    for function in scalings.values():
        for piece in function.pieces:
            for part in (piece.value, piece.condition):
                if part is not None:
                    used |= {n.name for n in walk(part) if isinstance(n, ast.Param)}
    parameters = tuple(p for p in model.parameters if p in used)
    return name, cm, tree, scalings, parameters


def lower_family(
    compiled: Compiled,
    monitor: str | None = None,
    tree: ast.Robustness | None = None,
    mode: str = "robustness",
) -> LoweredFamily:
    """The operations of one kernel of the family (monitor, tree); `tree` defaults to Q of the
    monitor (a scaled safety reward's tree may be given instead)."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}")
    name, cm, tree, _, _ = family_signature(compiled, monitor, tree)
    by_mode: dict[str, Wanted] = {
        "robustness": [("q", "q", tree)],
        "verdict": [("verdict", "verdict", cm.normal)],
        "deciding": [("atom", "deciding", tree)],
    }
    wanted = by_mode[mode]
    return lower_outputs(compiled, name, tree, wanted)


def lower_outputs(
    compiled: Compiled, monitor: str | None, tree: ast.Robustness | None, wanted: Wanted
) -> LoweredFamily:
    """The operations computing several outputs of the family (monitor, tree) at once:
    `wanted` = [(role, walk, root)] with walk "verdict" (a normalised formula), "q" (a
    robustness tree) or "deciding" (a robustness tree; its atom id is the output), each the
    streaming walk of the module docstring, all interleaved by atom id; the checksum
    (role "checksum") always comes last. `outputs` keeps `wanted`'s order."""
    model = compiled.model
    name, cm, tree, scalings, parameters = family_signature(compiled, monitor, tree)
    atoms = distinct_atoms(cm.normal)
    roots = [root for _, _, root in wanted]
    lowering = Lowering(
        cm.monitor.arguments,
        parameters,
        model.tolerance,
        scalings,
        _checked_nodes(atoms, [a.theta for a in atoms] + [cm.normal, tree] + roots),
    )
    p = lowering.program
    for argument in cm.monitor.arguments:  # every argument is checked, read or not
        lowering.add_to_checksum(p.op("f", "arg", (), lowering.column[argument]))
    walks: dict[str, _Walk] = {kind: walk(lowering) for kind, walk in _WALKS.items()}
    results: dict[str, Any] = {}
    generators = [walks[kind].stream(root, results, role) for role, kind, root in wanted]
    q = walks["q"]
    assert isinstance(q, _Q)
    generators.append(_remaining(lowering, q, atoms, tree))
    heap: list[tuple[float, int]] = []  # (atom id a stream waits for, or inf; the stream)
    for index, generator in enumerate(generators):
        key = next(generator, None)
        if key is not None:
            heapq.heappush(heap, (key, index))
    while heap:
        _, index = heapq.heappop(heap)
        key = next(generators[index], None)
        if key is not None:
            heapq.heappush(heap, (key, index))
    outputs: dict[str, int] = {}
    for role, kind, _ in wanted:
        outputs[role] = results[role][1] if kind == "deciding" else results[role]
    outputs["checksum"] = lowering.checksum()
    _eliminate_dead(p, outputs.values())
    return LoweredFamily(
        name,
        cm.monitor.arguments,
        parameters,
        tuple(float(model.parameters[q]) for q in parameters),
        p,
        outputs,
    )


def _subset(family: LoweredFamily, roles: list[str]) -> LoweredFamily:
    """The family computing only the outputs `roles` and its checksum (a copy; operations and
    constants shared with `family`)."""
    outputs = {role: family.outputs[role] for role in roles}
    outputs["checksum"] = family.outputs["checksum"]
    program = KernelProgram(
        family.program.types, family.program.constants, list(family.program.ops), family.program.cse
    )
    _eliminate_dead(program, outputs.values())
    return LoweredFamily(
        family.monitor, family.arguments, family.parameters, family.defaults, program, outputs
    )


def _eliminate_dead(program: KernelProgram, roots: Iterable[int]) -> None:
    """Drop the operations no output depends on (a verdict kernel walks Q's scaled values for
    the checksum only; LLVM would drop the rest too, but compiling it first costs time)."""
    live = set(roots)
    for value_id, _, operands, _ in reversed(program.ops):
        if value_id in live:
            live.update(operands)
    program.ops = [op for op in program.ops if op[0] in live]


def _remaining(
    lowering: Lowering, q: _Q, atoms: Sequence[ast.Atom], tree: ast.Robustness
) -> Iterator[float]:
    """The checked values no walk of this kernel reached (a verdict kernel reads no scaled
    value, but the family's checksum covers them): each atom's θ in atom order, then the
    scaled values of the tree, last."""
    for atom in atoms:
        yield atom.atom_id
        lowering.add_to_checksum(lowering.term(atom.theta))
    yield math.inf
    if any(isinstance(n, ast.Scaled) for n in walk(tree, leaves=ast.TERM_TYPES)):
        for _ in q.stream(tree, {}, "q"):
            pass


# ------------------------------------------------------------------------ IR


def _float_text(value: float) -> str:
    return "0x{:016X}".format(struct.unpack("<Q", struct.pack("<d", float(value)))[0])


# One operation as the right-hand side of its LLVM instruction: (the IR printer, the operands'
# texts, the operation's attribute, its kind) -> text
Instruction = Callable[["_IR", list[str], Any, str], str]


def _float_binary(op: str) -> Instruction:
    return lambda ir, args, attribute, kind: f"{op} {ir.vf} {args[0]}, {args[1]}"


def _call(name: str, arity: int) -> Instruction:
    return lambda ir, args, attribute, kind: (
        f"call {ir.vf} @{ir.intrinsic(name, arity)}("
        + ", ".join(f"{ir.vf} {a}" for a in args)
        + ")"
    )


# One operation of a `KernelProgram` as the right-hand side of its LLVM instruction, by operation
# code: (the IR printer, the operands' texts, the operation's attribute, its kind) -> text.
_INSTRUCTIONS: dict[str, Instruction] = {
    **{code: _float_binary(op) for code, op in _FLOAT_BINARY.items()},
    "neg": lambda ir, args, attribute, kind: f"fneg {ir.vf} {args[0]}",
    **{f.name: _call(f.llvm, f.fewest) for f in FUNCTIONS.values() if f.llvm is not None},
    "pow": _call("pow", 2),
    "fcmp": lambda ir, args, attribute, kind: f"fcmp {attribute} {ir.vf} {args[0]}, {args[1]}",
    "select": lambda ir, args, attribute, kind: (
        f"select {ir.vb} {args[0]}, {ir.vtype(kind)} {args[1]}, {ir.vtype(kind)} {args[2]}"
    ),
    "and": lambda ir, args, attribute, kind: f"and {ir.vb} {args[0]}, {args[1]}",
    "or": lambda ir, args, attribute, kind: f"or {ir.vb} {args[0]}, {args[1]}",
    "not": lambda ir, args, attribute, kind: f"xor {ir.vb} {args[0]}, {ir.splat('b', True)}",
    "eq": lambda ir, args, attribute, kind: f"icmp eq {ir.vb} {args[0]}, {args[1]}",
}


class _ChunkValues:
    """The operands of one chunk function as it is printed: a constant splatted, a value of
    this chunk by its name, an argument or parameter loaded at its first use, a value of an
    earlier chunk read from its slot at its first use."""

    def __init__(self, ir: _IR, slots: dict[int, int], lines: list[str]) -> None:
        self.ir, self.slots, self.lines = ir, slots, lines
        self.known: set[int] = set()

    def ref(self, value: int) -> str:
        program = self.ir.family.program
        if value in program.constants:
            return self.ir.splat(program.types[value], program.constants[value])
        if value not in self.known:
            self.known.add(value)
            self.lines += (
                self.load_input(value) if value in self.ir.arg_ops else self.load_slot(value)
            )
        return f"%v{value}"

    def load_input(self, value: int) -> list[str]:
        """An argument's column at %row, or a parameter splatted over the lanes."""
        ir = self.ir
        _, code, _, index = ir.arg_ops[value]
        if code == "arg":
            return [
                f"  %p{value} = getelementptr ptr, ptr %cols, i64 {index}",
                f"  %c{value} = load ptr, ptr %p{value}, align 8",
                f"  %a{value} = getelementptr double, ptr %c{value}, i64 %row",
                f"  %v{value} = load {ir.vf}, ptr %a{value}, align 8",
            ]
        return [
            f"  %p{value} = getelementptr double, ptr %params, i64 {index}",
            f"  %e{value} = load double, ptr %p{value}, align 8",
            f"  %i{value} = insertelement {ir.vf} poison, double %e{value}, i64 0",
            f"  %v{value} = shufflevector {ir.vf} %i{value}, {ir.vf} poison, "
            f"<{ir.width} x i32> zeroinitializer",
        ]

    def load_slot(self, value: int) -> list[str]:
        """A value an earlier chunk stored (a Boolean vector as i8 lanes)."""
        ir, kind = self.ir, self.ir.family.program.types[value]
        lines = [f"  %s{value} = getelementptr {ir.vi}, ptr %s, i64 {self.slots[value]}"]
        if kind == "b":
            return lines + [
                f"  %w{value} = load {ir.v8}, ptr %s{value}, align 8",
                f"  %v{value} = trunc {ir.v8} %w{value} to {ir.vb}",
            ]
        return lines + [f"  %v{value} = load {ir.vtype(kind)}, ptr %s{value}, align 8"]


class _IR:
    """LLVM IR text of one family's kernel: chunk functions and the driver."""

    def __init__(
        self, family: LoweredFamily, mode: str, width: int, chunk_ops: int, name: str
    ) -> None:
        self.family, self.mode, self.width = family, mode, width
        self.chunk_ops, self.name = chunk_ops, name
        self.vf: str = f"<{width} x double>"
        self.vb: str = f"<{width} x i1>"
        self.vi: str = f"<{width} x i64>"
        self.v8: str = f"<{width} x i8>"
        self.declarations: set[str] = set()
        # the argument and parameter reads, looked up by every chunk (once per program: a
        # scan per chunk made the IR of 10^4 atoms quadratic)
        self.arg_ops = {op[0]: op for op in family.program.ops if op[1] in ("arg", "param")}

    def vtype(self, kind: str) -> str:
        return {"f": self.vf, "b": self.vb, "i": self.vi}[kind]

    def splat(self, kind: str, value: Constant) -> str:
        if kind == "f":
            element = f"double {_float_text(value)}"
        elif kind == "b":
            element = f"i1 {'true' if value else 'false'}"
        else:
            element = f"i64 {int(value)}"
        return "<" + ", ".join([element] * self.width) + ">"

    def intrinsic(self, name: str, arity: int) -> str:
        full = f"llvm.{name}.v{self.width}f64"
        args = ", ".join([self.vf] * arity)
        self.declarations.add(f"declare {self.vf} @{full}({args})")
        return full

    # -- chunks
    def chunks(self) -> tuple[list[list[Operation]], dict[int, int], int]:
        """Split the operations into chunks; assign scratch slots to the values that cross."""
        program = self.family.program
        ops = [op for op in program.ops if op[1] not in ("arg", "param")]
        chunks: list[list[Operation]] = []
        for start in range(0, len(ops), self.chunk_ops):
            chunks.append(ops[start : start + self.chunk_ops])
        if not chunks:
            chunks.append([])
        last_use: dict[int, int] = {}
        for index, piece in enumerate(chunks):
            for _, _, operands, _ in piece:
                for operand in operands:
                    last_use[operand] = index
        final = len(chunks)  # the driver reads the outputs after the last chunk
        for value in self.family.outputs.values():
            last_use[value] = final
        # linear scan: a value defined in chunk c and read in a later one takes a slot that
        # no value live in chunk c holds
        slots: dict[int, int] = {}  # value -> slot
        free: list[int] = []
        busy: list[tuple[int, int]] = []  # (last chunk, slot)
        count = 0
        for index, piece in enumerate(chunks):
            while busy and busy[0][0] < index:
                free.append(heapq.heappop(busy)[1])
            for value_id, _, _, _ in piece:
                if last_use.get(value_id, -1) > index:
                    slot = free.pop() if free else count
                    count = max(count, slot + 1)
                    slots[value_id] = slot
                    heapq.heappush(busy, (last_use[value_id], slot))
        for value in self.family.outputs.values():  # constants or arguments as outputs
            if value not in slots:
                slots[value] = count
                count += 1
        return chunks, slots, max(count, 1)

    def chunk_function(self, index: int, piece: list[Operation], slots: dict[int, int]) -> str:
        """`void name.c<index>(cols, params, row, s)`: the operations of `piece` on the rows
        %row .. %row + width - 1, reading values of earlier chunks from their slots in `s`
        and storing there those a later chunk or the driver reads (`slots`)."""
        lines = [
            f"define internal void @{self.name}.c{index}(ptr noalias %cols, "
            f"ptr noalias %params, i64 %row, ptr noalias %s) noinline nounwind {{",
            "entry:",
        ]
        values = _ChunkValues(self, slots, lines)
        for value_id, code, operands, attribute in piece:
            kind = self.family.program.types[value_id]
            arguments = [values.ref(o) for o in operands]
            instruction = _INSTRUCTIONS.get(code)
            if instruction is None:  # pragma: no cover - `Lowering` makes no other code
                raise AssertionError(code)
            lines.append(f"  %v{value_id} = {instruction(self, arguments, attribute, kind)}")
            values.known.add(value_id)
            if value_id in slots:
                lines += self.store_slot(
                    f"%s{value_id}", f"%w{value_id}", f"%v{value_id}", kind, slots[value_id]
                )
        if index == self.last_chunk:  # outputs that are constants or arguments: stored here
            program = self.family.program
            for value in dict.fromkeys(self.family.outputs.values()):  # each once
                if value in program.constants or value in self.arg_ops:
                    lines += self.store_slot(
                        f"%o{value}",
                        f"%z{value}",
                        values.ref(value),
                        program.types[value],
                        slots[value],
                    )
        lines += ["  ret void", "}"]
        return "\n".join(lines)

    def store_slot(self, address: str, widened: str, value: str, kind: str, slot: int) -> list[str]:
        """Store `value` into its slot (a Boolean vector widened to i8 lanes, `widened`)."""
        lines = [f"  {address} = getelementptr {self.vi}, ptr %s, i64 {slot}"]
        if kind == "b":
            return lines + [
                f"  {widened} = zext {self.vb} {value} to {self.v8}",
                f"  store {self.v8} {widened}, ptr {address}, align 8",
            ]
        return lines + [f"  store {self.vtype(kind)} {value}, ptr {address}, align 8"]

    # -- driver
    def module(self) -> tuple[str, dict[str, int]]:
        text, statistics = self.functions()
        return "\n\n".join(sorted(self.declarations) + [text]) + "\n", statistics

    def functions(self) -> tuple[str, dict[str, int]]:
        """(the chunk functions and the driver, without declarations; statistics)."""
        chunks, slots, count = self.chunks()
        self.last_chunk = len(chunks) - 1
        bodies = [self.chunk_function(i, piece, slots) for i, piece in enumerate(chunks)]
        if self.mode == "outputs":
            driver = self.outputs_driver(len(chunks), slots, count)
        else:
            driver = self.driver(len(chunks), slots, count)
        return "\n\n".join(bodies + [driver]), dict(
            chunks=len(chunks), slots=count, operations=len(self.family.program.ops)
        )

    def driver(self, chunk_count: int, slots: dict[int, int], slot_count: int) -> str:
        """`i64 name(cols, params, n, out)`: the family's result (`mode`) for rows 0 .. n-1 into
        `out`. The whole vectors of `width` rows run through the chunks; a robustness driver
        writes every one and ORs its NaN lanes into %badslot, the others stop at the first bad
        vector. The rows left over go through `padded_tail`. Returns the first bad row, or -1."""
        columns = len(self.family.arguments)
        lines = self.driver_entry(slot_count, columns, "%out", bad_lanes=True)
        calls = self.chunk_calls(chunk_count)
        lines += calls
        lines += self.store_vector(*self.row_result("m", slots, lines))
        lines += [
            "latch:",
            f"  %inext = add i64 %i, {self.width}",
            "  store i64 %inext, ptr %islot, align 8",
            "  br label %head",
        ]
        lines += self.padded_tail(columns, calls, "%final")
        lines += self.store_tail(*self.row_result("t", slots, lines))
        lines.append("}")
        return "\n".join(lines)

    @property
    def element(self) -> str:
        """The LLVM type of one element of a driver's `out`."""
        return {"robustness": "double", "verdict": "i8", "deciding": "i64"}[self.mode]

    def driver_entry(self, slot_count: int, columns: int, out: str, bad_lanes: bool) -> list[str]:
        """A driver's frame (the slots, the padded block, the row counter and, with
        `bad_lanes`, the vector of lanes seen bad) and the loop head over the whole vectors,
        rows %i .. %i + width - 1 of %nv; `out` names its output parameter."""
        W, vi, v8 = self.width, self.vi, self.v8
        lines = [
            f"define i64 @{self.name}(ptr noalias %cols, ptr noalias %params, i64 %n, "
            f"ptr noalias {out}) nounwind {{",
            "entry:",
            f"  %s = alloca {vi}, i64 {slot_count}, align 32",
            f"  %pad = alloca double, i64 {max(columns, 1) * W}, align 32",
            f"  %padp = alloca ptr, i64 {max(columns, 1)}, align 8",
            "  %islot = alloca i64, align 8",
        ]
        if bad_lanes:
            lines.append(f"  %badslot = alloca {v8}, align 8")
        lines.append("  store i64 0, ptr %islot, align 8")
        if bad_lanes:
            lines.append(f"  store {v8} zeroinitializer, ptr %badslot, align 8")
        return lines + [
            f"  %nv = and i64 %n, {-W}",
            "  br label %head",
            "head:",
            "  %i = load i64, ptr %islot, align 8",
            "  %more = icmp slt i64 %i, %nv",
            "  br i1 %more, label %body, label %tail",
            "body:",
        ]

    def chunk_calls(self, chunk_count: int) -> list[str]:
        """The calls of the chunk functions on the vector of rows at %i."""
        return [
            f"  call void @{self.name}.c{k}(ptr %cols, ptr %params, i64 %i, ptr %s)"
            for k in range(chunk_count)
        ]

    def lanes_before_rem(self, prefix: str, name: str) -> list[str]:
        """`%<name>`: the lanes of the padded block that hold one of the %rem rows left."""
        W, vi = self.width, self.vi
        lanes = "<" + ", ".join(f"i64 {k}" for k in range(W)) + ">"
        return [
            f"  %{prefix}remi = insertelement {vi} poison, i64 %rem, i64 0",
            f"  %{prefix}rems = shufflevector {vi} %{prefix}remi, {vi} poison, "
            f"<{W} x i32> zeroinitializer",
            f"  %{name} = icmp ult {vi} {lanes}, %{prefix}rems",
        ]

    def row_result(
        self, prefix: str, slots: dict[int, int], lines: list[str]
    ) -> tuple[str, str, str]:
        """Append to `lines` the loads of the family's outputs from their slots and the result
        of `mode`; returns (the vector written to `out`, its type, the vector's bad lanes)."""
        vf, v8, vi = self.vf, self.v8, self.vi
        found: dict[str, tuple[str, str]] = {}  # role -> (its vector, its type)
        for role, value in self.family.outputs.items():
            kind = self.family.program.types[value]
            lines.append(f"  %{prefix}{role}.p = getelementptr {vi}, ptr %s, i64 {slots[value]}")
            if kind == "b":
                lines.append(f"  %{prefix}{role}.w = load {v8}, ptr %{prefix}{role}.p, align 8")
                found[role] = (f"%{prefix}{role}.w", v8)
            else:
                t = self.vtype(kind)
                lines.append(f"  %{prefix}{role} = load {t}, ptr %{prefix}{role}.p, align 8")
                found[role] = (f"%{prefix}{role}", t)
        c = found["checksum"][0]
        if self.mode == "robustness":
            q = found["q"][0]
            lines.append(f"  %{prefix}r = fadd {vf} {q}, {c}")
            lines.append(f"  %{prefix}bad = fcmp uno {vf} %{prefix}r, %{prefix}r")
            return f"%{prefix}r", vf, f"%{prefix}bad"
        lines.append(f"  %{prefix}bad = fcmp une {vf} {c}, {self.splat('f', 0.0)}")
        vector, vtype = found["verdict" if self.mode == "verdict" else "atom"]
        return vector, vtype, f"%{prefix}bad"

    def lane_stores(
        self, prefix: str, vector: str, vtype: str, base: str, count: str, after: str
    ) -> list[str]:
        """Store lanes 0 .. count-1 of `vector` at out[base + lane], then go to `after`."""
        lines = [f"  br label %{prefix}l0"]
        for lane in range(self.width):
            nxt = f"{prefix}l{lane + 1}" if lane + 1 < self.width else after
            lines += [
                f"{prefix}l{lane}:",
                f"  %{prefix}k{lane} = icmp slt i64 {lane}, {count}",
                f"  br i1 %{prefix}k{lane}, label %{prefix}d{lane}, label %{after}",
                f"{prefix}d{lane}:",
                f"  %{prefix}e{lane} = extractelement {vtype} {vector}, i64 {lane}",
                f"  %{prefix}r{lane} = add i64 {base}, {lane}",
                f"  %{prefix}a{lane} = getelementptr {self.element}, ptr %out, "
                f"i64 %{prefix}r{lane}",
                f"  store {self.element} %{prefix}e{lane}, ptr %{prefix}a{lane}, align 1",
                f"  br label %{nxt}",
            ]
        return lines

    def store_vector(self, vector: str, vtype: str, bad: str) -> list[str]:
        """A whole vector's result into out[%i ..]: a robustness driver writes it and keeps its
        NaN lanes for the end; the others write it only if no lane is bad, else the lanes
        before the first bad one, and return that row."""
        W, vf, vb, v8 = self.width, self.vf, self.vb, self.v8
        lines = [f"  %mout = getelementptr {self.element}, ptr %out, i64 %i"]
        if self.mode == "robustness":
            return lines + [
                f"  store {vf} {vector}, ptr %mout, align 1",
                f"  %mbad8 = zext {vb} {bad} to {v8}",
                f"  %mold = load {v8}, ptr %badslot, align 8",
                f"  %mnew = or {v8} %mold, %mbad8",
                f"  store {v8} %mnew, ptr %badslot, align 8",
                "  br label %latch",
            ]
        self.declarations.add(f"declare i{W} @llvm.cttz.i{W}(i{W}, i1)")
        return lines + [
            f"  %mmask = bitcast {vb} {bad} to i{W}",
            f"  %many = icmp ne i{W} %mmask, 0",
            "  br i1 %many, label %mfail, label %mfull",
            "mfull:",
            f"  store {vtype} {vector}, ptr %mout, align 1",
            "  br label %latch",
            "mfail:",
            f"  %mfirst = call i{W} @llvm.cttz.i{W}(i{W} %mmask, i1 true)",
            f"  %mk = zext i{W} %mfirst to i64",
            "  %mret = add i64 %i, %mk",
            *self.lane_stores("mf", vector, vtype, "%i", "%mk", "mdone"),
            "mdone:",
            "  ret i64 %mret",
        ]

    def store_tail(self, vector: str, vtype: str, bad: str) -> list[str]:
        """The padded block's result: its first %rem lanes into out[%nv ..], the lanes past
        the last row masked out of `bad`; then the driver's return (`final:`)."""
        W, vb, v8 = self.width, self.vb, self.v8
        lines = self.lanes_before_rem("t", "tvalid") + [f"  %tbadv = and {vb} {bad}, %tvalid"]
        if self.mode == "robustness":
            return lines + [
                f"  %tbad8 = zext {vb} %tbadv to {v8}",
                f"  %told = load {v8}, ptr %badslot, align 8",
                f"  %tnew = or {v8} %told, %tbad8",
                f"  store {v8} %tnew, ptr %badslot, align 8",
                *self.lane_stores("tf", vector, vtype, "%nv", "%rem", "final"),
                *self.first_nan_row(),
            ]
        return lines + [
            f"  %tmask = bitcast {vb} %tbadv to i{W}",
            f"  %tany = icmp ne i{W} %tmask, 0",
            f"  %tfirst = call i{W} @llvm.cttz.i{W}(i{W} %tmask, i1 false)",
            f"  %tk0 = zext i{W} %tfirst to i64",
            "  %tk = select i1 %tany, i64 %tk0, i64 %rem",
            "  %tbadrow = add i64 %nv, %tk",
            "  %tret = select i1 %tany, i64 %tbadrow, i64 -1",
            *self.lane_stores("tf", vector, vtype, "%nv", "%tk", "tdone"),
            "tdone:",
            "  ret i64 %tret",
            "final:",
            "  ret i64 -1",
        ]

    def first_nan_row(self) -> list[str]:
        """A robustness driver's end (`final:`): -1 if no lane was ever NaN, else a scan of
        `out` for the first NaN row (the vectors kept only whether one was)."""
        W, vb, v8 = self.width, self.vb, self.v8
        return [
            "final:",
            f"  %fbad = load {v8}, ptr %badslot, align 8",
            f"  %fbadb = icmp ne {v8} %fbad, zeroinitializer",
            f"  %fmask = bitcast {vb} %fbadb to i{W}",
            f"  %fany = icmp ne i{W} %fmask, 0",
            "  br i1 %fany, label %scan, label %none",
            "none:",
            "  ret i64 -1",
            "scan:",
            "  store i64 0, ptr %islot, align 8",
            "  br label %shead",
            "shead:",
            "  %j = load i64, ptr %islot, align 8",
            "  %jmore = icmp slt i64 %j, %n",
            "  br i1 %jmore, label %sbody, label %none",
            "sbody:",
            "  %ja = getelementptr double, ptr %out, i64 %j",
            "  %jv = load double, ptr %ja, align 8",
            "  %jn = fcmp uno double %jv, %jv",
            "  br i1 %jn, label %sfound, label %snext",
            "sfound:",
            "  ret i64 %j",
            "snext:",
            "  %j1 = add i64 %j, 1",
            "  store i64 %j1, ptr %islot, align 8",
            "  br label %shead",
        ]

    def outputs_driver(self, chunk_count: int, slots: dict[int, int], slot_count: int) -> str:
        """`i64 name(cols, params, n, outs)`: every output of the family (`outputs`, in order)
        for every row, output k into the array `outs[k]` (double, i8 for a Boolean, i64); no
        row stops it (the caller reads the checksum output to find a bad row). Returns 0.
        The outputs are stored by functions of at most OUTPUT_GROUP outputs each (a monitor's
        components are thousands), the padded tail block's with masked stores."""
        W = self.width
        columns = len(self.family.arguments)
        roles = list(self.family.outputs)
        groups = [roles[k : k + OUTPUT_GROUP] for k in range(0, len(roles), OUTPUT_GROUP)]
        functions = []
        for g, group in enumerate(groups):
            first = g * OUTPUT_GROUP
            functions.append(
                self.store_function(f"{self.name}.o{g}", group, first, slots, masked=False)
            )
            functions.append(
                self.store_function(f"{self.name}.m{g}", group, first, slots, masked=True)
            )
        lines = self.driver_entry(slot_count, columns, "%outs", bad_lanes=False)
        calls = self.chunk_calls(chunk_count)
        lines += calls
        lines += [
            f"  call void @{self.name}.o{g}(ptr %s, ptr %outs, i64 %i)" for g in range(len(groups))
        ]
        lines += [
            f"  %inext = add i64 %i, {W}",
            "  store i64 %inext, ptr %islot, align 8",
            "  br label %head",
        ]
        # the rows left over: a padded block through the same chunks, stored under a mask
        lines += self.padded_tail(columns, calls, "%done")
        lines += self.lanes_before_rem("", "mask")
        lines += [
            f"  call void @{self.name}.m{g}(ptr %s, ptr %outs, i64 %nv, {self.vb} %mask)"
            for g in range(len(groups))
        ]
        lines += ["  br label %done", "done:", "  ret i64 0", "}"]
        return "\n\n".join(functions + ["\n".join(lines)])

    def padded_tail(self, columns: int, calls: list[str], done: str) -> list[str]:
        """The rows left over after the whole vectors (%rem of them, from row %nv): copied
        into a padded block, lanes beyond the last row repeating it, and run through the same
        chunk `calls`; with none left, on to `done`."""
        W = self.width
        lines = [
            "tail:",
            "  %rem = sub i64 %n, %nv",
            "  %has = icmp sgt i64 %rem, 0",
            f"  br i1 %has, label %fill, label {done}",
            "fill:",
            "  %lastlane = sub i64 %rem, 1",
        ]
        for lane in range(W):
            lines.append(f"  %ml{lane} = call i64 @llvm.umin.i64(i64 {lane}, i64 %lastlane)")
            lines.append(f"  %row{lane} = add i64 %nv, %ml{lane}")
        self.declarations.add("declare i64 @llvm.umin.i64(i64, i64)")
        for j in range(columns):
            lines.append(f"  %cp{j} = getelementptr ptr, ptr %cols, i64 {j}")
            lines.append(f"  %cc{j} = load ptr, ptr %cp{j}, align 8")
            lines.append(f"  %pb{j} = getelementptr double, ptr %pad, i64 {j * W}")
            lines.append(f"  %pp{j} = getelementptr ptr, ptr %padp, i64 {j}")
            lines.append(f"  store ptr %pb{j}, ptr %pp{j}, align 8")
            for lane in range(W):
                lines.append(f"  %x{j}.{lane}a = getelementptr double, ptr %cc{j}, i64 %row{lane}")
                lines.append(f"  %x{j}.{lane} = load double, ptr %x{j}.{lane}a, align 8")
                lines.append(f"  %y{j}.{lane} = getelementptr double, ptr %pad, i64 {j * W + lane}")
                lines.append(f"  store double %x{j}.{lane}, ptr %y{j}.{lane}, align 8")
        lines += [c.replace("ptr %cols", "ptr %padp").replace("i64 %i,", "i64 0,") for c in calls]
        return lines

    def store_function(
        self, name: str, roles: list[str], first: int, slots: dict[int, int], masked: bool
    ) -> str:
        """Store the vectors of outputs `roles` (outs[first], ...) at row %i: whole, or
        (`masked`) only the lanes of %mask."""
        program, outputs = self.family.program, self.family.outputs
        element = {"f": "double", "b": "i8", "i": "i64"}
        short = {"f": "f64", "b": "i8", "i": "i64"}
        vector = {"f": self.vf, "b": self.v8, "i": self.vi}
        mask = f", {self.vb} %mask" if masked else ""
        lines = [
            f"define internal void @{name}(ptr noalias %s, ptr noalias %outs, i64 %i"
            f"{mask}) noinline nounwind {{",
            "entry:",
        ]
        for offset, role in enumerate(roles):
            k = first + offset
            kind = program.types[outputs[role]]
            t = vector[kind]
            lines += [
                f"  %p{k} = getelementptr ptr, ptr %outs, i64 {k}",
                f"  %o{k} = load ptr, ptr %p{k}, align 8",
                f"  %s{k} = getelementptr {self.vi}, ptr %s, i64 {slots[outputs[role]]}",
                f"  %v{k} = load {t}, ptr %s{k}, align 8",
                f"  %a{k} = getelementptr {element[kind]}, ptr %o{k}, i64 %i",
            ]
            if masked:
                intrinsic = f"llvm.masked.store.v{self.width}{short[kind]}.p0"
                self.declarations.add(f"declare void @{intrinsic}({t}, ptr, i32 immarg, {self.vb})")
                lines.append(
                    f"  call void @{intrinsic}({t} %v{k}, ptr %a{k}, i32 1, {self.vb} %mask)"
                )
            else:
                lines.append(f"  store {t} %v{k}, ptr %a{k}, align 1")
        lines += ["  ret void", "}"]
        return "\n".join(lines)


def emit_ir(
    compiled: Compiled,
    monitor: str | None = None,
    tree: ast.Robustness | None = None,
    mode: str = "robustness",
    width: int = WIDTH,
    chunk_ops: int = CHUNK_OPS,
    name: str = "kernel",
) -> tuple[str, LoweredFamily, dict[str, int]]:
    """(IR text, LoweredFamily, statistics) of one kernel; the kernel's symbol is `name`."""
    family = lower_family(compiled, monitor, tree, mode)
    text, statistics = _IR(family, mode, width, chunk_ops, name).module()
    return text, family, statistics


def emit_drivers(
    compiled: Compiled,
    monitor: str | None,
    tree: ast.Robustness | None,
    drivers: dict[str, Wanted],
    width: int = WIDTH,
    chunk_ops: int | None = None,
) -> tuple[str, dict[str, LoweredFamily]]:
    """(IR text of one LLVM module, {symbol: LoweredFamily}): for each `drivers` entry symbol ->
    `wanted` (as `lower_outputs` takes it), an outputs driver of that symbol (see
    `_IR.outputs_driver`) and its chunk functions; intrinsics declared once. The family is
    lowered once, for every driver's outputs together; each driver keeps the operations its
    outputs and the (common) checksum depend on, in the interleaved order of that lowering."""
    declarations: set[str] = set()
    texts: list[str] = []
    families: dict[str, LoweredFamily] = {}
    chunk_ops = CHUNK_OPS if chunk_ops is None else chunk_ops
    whole = lower_outputs(
        compiled, monitor, tree, [w for wanted in drivers.values() for w in wanted]
    )
    for symbol, wanted in drivers.items():
        family = _subset(whole, [role for role, _, _ in wanted])
        ops = chunk_ops if len(wanted) <= MANY_OUTPUTS else min(chunk_ops, MANY_OUTPUTS_CHUNK_OPS)
        writer = _IR(family, "outputs", width, ops, symbol)
        text, _ = writer.functions()
        declarations |= writer.declarations
        texts.append(text)
        families[symbol] = family
    return "\n\n".join(sorted(declarations) + texts) + "\n", families


def interpret(
    family: LoweredFamily, columns: Sequence[numpy.ndarray], parameters: Sequence[float]
) -> dict[str, numpy.ndarray]:
    """The outputs of a family's program over numpy arrays (role -> array), operation by
    operation: what the compiler's self-check runs in place of the compiled kernel
    (`verify`), as it runs the numba module's code as plain Python. Not bit-exact where LLVM's
    intrinsics and numpy's functions differ (pow, exp); never a reference for values."""
    import numpy as np  # the compiler itself runs without numpy

    program = family.program
    rows = columns[0].shape[0] if columns else 1
    values: dict[int, Any] = dict(program.constants)  # value id -> its array (or constant)
    compare: dict[str, Callable[..., Any]] = {
        "oge": np.greater_equal,
        "ogt": np.greater,
        "ole": np.less_equal,
        "olt": np.less,
        "oeq": np.equal,
        "une": np.not_equal,
    }
    unary: dict[str, Callable[..., Any]] = {
        "neg": np.negative,
        "not": np.logical_not,
        **{f.name: getattr(np, f.array) for f in FUNCTIONS.values() if f.llvm is not None},
    }
    binary: dict[str, Callable[..., Any]] = {
        "+": np.add,
        "-": np.subtract,
        "*": np.multiply,
        "/": np.divide,
        "pow": np.power,
        "and": np.logical_and,
        "or": np.logical_or,
        "eq": np.equal,
    }
    with np.errstate(all="ignore"):
        for value_id, code, operands, attribute in program.ops:
            args = [values[o] for o in operands]
            if code == "arg":
                result = columns[attribute]
            elif code == "param":
                result = np.full(rows, parameters[attribute])
            elif code == "fcmp":
                result = compare[attribute](*args)
            elif code == "select":
                result = np.where(*args)
            elif code in unary:
                result = unary[code](*args)
            else:
                result = binary[code](*args)
            values[value_id] = result
    return {role: np.broadcast_to(values[value], (rows,)) for role, value in family.outputs.items()}


# ----------------------------------------------------------------- loading


# codegen level -> (target machine for passes, MCJIT engine): llvmlite's, which has no types
_ENGINES: dict[int, tuple[Any, Any]] = {}
_NAMES = itertools.count()


def _engine(codegen_opt: int) -> tuple[Any, Any]:
    """One MCJIT engine per process and codegen level, to which every kernel's module is
    added. (An engine owns its target machine and frees it when it is collected, so neither
    is created per kernel and shared; the code of a collected `LlvmMonitor` stays loaded,
    which a prototype can afford.)"""
    import llvmlite.binding as llvm

    if codegen_opt not in _ENGINES:
        llvm.initialize_native_target()
        llvm.initialize_native_asmprinter()
        target = llvm.Target.from_default_triple()

        def machine() -> Any:
            return target.create_target_machine(
                cpu=llvm.get_host_cpu_name(),
                features=llvm.get_host_cpu_features().flatten(),
                opt=codegen_opt,
                jit=True,
            )

        engine = llvm.create_mcjit_compiler(llvm.parse_assembly(""), machine())
        _ENGINES[codegen_opt] = (machine(), engine)
    return _ENGINES[codegen_opt]


@dataclass
class CompiledKernel:
    """One kernel in memory: its symbol in the shared engine and a ctypes entry point."""

    name: str
    function: Callable[..., int]
    timings: dict[str, float]
    statistics: dict[str, int]


def default_width(atoms: int) -> int:
    """Rows per vector: 8 on a host with AVX-512 for a monitor of WIDE_ATOMS atoms or more,
    else 4 (bench_llvm.py (b))."""
    import llvmlite.binding as llvm

    if atoms >= WIDE_ATOMS and llvm.get_host_cpu_features().get("avx512f", False):
        return WIDE
    return WIDTH


def compile_ir(
    text: str, opt: int = 0, codegen_opt: int = 2, name: str = "kernel"
) -> CompiledKernel:
    """Parse, optimise (new pass manager at speed level `opt`, 0 for none) and JIT-compile the
    IR (`codegen_opt`: the code generator's level); the entry point `name` as ctypes.

    `opt=0` is the default: the IR is already what the passes would make of it (vector code,
    common subterms shared, nothing dead), the pipeline cost 0.6 s per 10^4-atom kernel and
    gained nothing measurable in batch speed; the code generator's level 2 matters (level 1
    was 1.6x slower per row)."""
    import llvmlite.binding as llvm

    timings: dict[str, float] = {}
    start = time.perf_counter()
    machine, engine = _engine(codegen_opt)
    module = llvm.parse_assembly(text)
    module.verify()
    module.triple = machine.triple
    module.data_layout = str(machine.target_data)
    timings["parse"] = time.perf_counter() - start
    start = time.perf_counter()
    if opt > 0:
        options = llvm.create_pipeline_tuning_options(speed_level=opt)
        options.loop_vectorization = False  # the code is vector code already
        options.slp_vectorization = False
        builder = llvm.create_pass_builder(machine, options)
        builder.getModulePassManager().run(module, builder)
    timings["optimise"] = time.perf_counter() - start
    start = time.perf_counter()
    engine.add_module(module)
    engine.finalize_object()
    address = engine.get_function_address(name)
    timings["codegen"] = time.perf_counter() - start
    prototype = ctypes.CFUNCTYPE(
        ctypes.c_int64, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p
    )
    return CompiledKernel(name, prototype(address), timings, {})


class LlvmMonitor:
    """The batch functions of one family, compiled with llvmlite (each kernel on first use,
    or all at once with `compile_all`). Arguments: one 1-D array per monitor argument (scalars
    broadcast), parameters as keywords; a bad row raises ValueError naming it, as the numba
    module's batch functions do."""

    DTYPES = {"robustness": "float64", "verdict": "bool", "deciding": "int64"}

    def __init__(
        self,
        compiled: Compiled,
        monitor: str | None = None,
        tree: ast.Robustness | None = None,
        width: int | None = None,
        chunk_ops: int = CHUNK_OPS,
        opt: int = 0,
        codegen_opt: int = 2,
    ) -> None:
        self.compiled, self.monitor_name, self.tree = compiled, monitor, tree
        if width is None:
            width = default_width(
                len(compiled.monitors[monitor or next(iter(compiled.monitors))].monitor.atoms)
            )
        self.width, self.chunk_ops, self.opt, self.codegen_opt = width, chunk_ops, opt, codegen_opt
        self.kernels: dict[str, CompiledKernel] = {}
        self.timings: dict[str, dict[str, float]] = {}
        name, cm, _, _, parameters = family_signature(compiled, monitor, tree)
        self.monitor, self.arguments = name, cm.monitor.arguments
        self.parameters = parameters
        self.defaults = tuple(float(compiled.model.parameters[p]) for p in parameters)

    def kernel(self, mode: str) -> CompiledKernel:
        if mode not in self.kernels:
            start = time.perf_counter()
            name = f"dlreward_{mode}_{next(_NAMES)}"
            text, _, statistics = emit_ir(
                self.compiled, self.monitor_name, self.tree, mode, self.width, self.chunk_ops, name
            )
            emitted = time.perf_counter() - start
            kernel = compile_ir(text, self.opt, self.codegen_opt, name)
            kernel.timings["emit"] = emitted
            kernel.statistics = statistics
            self.kernels[mode] = kernel
            self.timings[mode] = kernel.timings
        return self.kernels[mode]

    def compile_all(self) -> None:
        for mode in MODES:
            self.kernel(mode)

    def run(
        self, mode: str, columns: Sequence[Any], parameters: dict[str, float]
    ) -> tuple[numpy.ndarray, int]:
        """(out, first bad row or -1) without raising."""
        import numpy as np  # the compiler itself runs without numpy

        if len(columns) != len(self.arguments):
            raise TypeError(
                f"{self.monitor}: expected {len(self.arguments)} arguments "
                f"({', '.join(self.arguments)}), got {len(columns)}"
            )
        unknown = set(parameters) - set(self.parameters)
        if unknown:
            raise TypeError(f"{self.monitor}: unknown parameter(s) {', '.join(sorted(unknown))}")
        values = [
            float(parameters.get(name, default))
            for name, default in zip(self.parameters, self.defaults, strict=True)
        ]
        for name, value in zip(self.parameters, values, strict=True):
            if not math.isfinite(value):
                raise ValueError(f"{self.monitor}: parameter {name} = {value} is not finite")
        broadcast = (
            np.broadcast_arrays(*[np.asarray(c, dtype=np.float64) for c in columns])
            if columns
            else []
        )
        arrays = [np.ascontiguousarray(a) for a in broadcast]
        if arrays and arrays[0].ndim != 1:
            raise ValueError(f"{self.monitor}: batch arguments must be 1-D arrays")
        rows = arrays[0].shape[0] if arrays else 0
        out = np.empty(rows, dtype=self.DTYPES[mode])
        pointers = (ctypes.c_void_p * max(len(arrays), 1))(*[a.ctypes.data for a in arrays])
        params = (ctypes.c_double * max(len(values), 1))(*values)
        kernel = self.kernel(mode)
        bad = kernel.function(
            ctypes.addressof(pointers), ctypes.addressof(params), rows, out.ctypes.data
        )
        return out, int(bad)

    def _checked(
        self, mode: str, columns: Sequence[Any], parameters: dict[str, float], function: str
    ) -> numpy.ndarray:
        out, bad = self.run(mode, columns, parameters)
        if bad >= 0:
            raise ValueError(
                f"{function}: row {bad}: an argument, atom or checked subterm is NaN or infinite"
            )
        return out

    def robustness_batch(self, *columns: Any, **parameters: float) -> numpy.ndarray:
        return self._checked("robustness", columns, parameters, f"{self.monitor}_robustness_batch")

    def verdict_batch(self, *columns: Any, **parameters: float) -> numpy.ndarray:
        return self._checked("verdict", columns, parameters, f"{self.monitor}_verdict_batch")

    def deciding_atom_batch(self, *columns: Any, **parameters: float) -> numpy.ndarray:
        return self._checked("deciding", columns, parameters, f"{self.monitor}_deciding_atom_batch")


def compile_llvm(
    compiled: Compiled,
    monitor: str | None = None,
    tree: ast.Robustness | None = None,
    **options: Any,
) -> LlvmMonitor:
    """The llvmlite-compiled batch functions of a monitor's family (see `LlvmMonitor`)."""
    return LlvmMonitor(compiled, monitor, tree, **options)
