"""Pass 7's module model: the families and public functions of one generated module, which
every target prints (numba in `emit`, JAX and PyTorch in `emit_arrays`, llvmlite kernels for
large monitors in `large_families`).

Entry point: `ModuleBuilder`, filled by `monitor`, `safety` and `reward` for each declaration of
a compiled model, then `share_identical(builder.functions)`.

**Families.** Every distinct robustness tree of the model (Q of a monitor, each scaled safety
reward) is one *family*: one numba function computing, from the arguments, the monitor verdict,
the tree's value and a finiteness checksum, a second one for a monitor's deciding atom, and one
cold `check` function that names the first NaN or infinite argument or subterm. Each public
function (`m_verdict`, `LCR`, ...) unpacks what it needs from its family; public functions that
compute the same thing (R_S of an unscaled reward is Q of its monitor) are one function bound
to several names (`share_identical`). A batch kernel inlines the family into its loop, where
LLVM drops what is unused; the scalar and row forms call one compiled copy of it (`_scalar`),
since numba's compile time, not the call, is what grows with a monitor. The θ of a monitor's
atoms are computed by one inlined function, `<monitor>_atoms`, that each of its families (Q and
every scaled safety reward), their deciding-atom, components and check functions call
(`share_atom_blocks`). So the source holds each tree once and every function of it reads the
same θ values (Lemma 1 holds in floating point: verdict and Q compare the same numbers).

**Linearizer.** Trees become statements through one bottom-up walk (`Linearizer.value`): a node
gets a temporary when it is an atom's θ, a scaled value or an operand that could swallow a NaN
or infinity (a denominator, a power's base or exponent, an argument of exp, min or max), when
it occurs more than once (common subterms are computed once), or when its expression would
nest too deeply for Python's parser. The checksum `Σ (t − t)` over those temporaries and the
arguments none of them carries (`_carried_into_checks`) is 0.0 exactly when all are finite and
NaN otherwise, so the hot path pays one comparison for "no silent NaN" and stays branch-free
for vectorisation.
"""

from __future__ import annotations

import itertools
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..driver import Compiled, CompiledMonitor
from ..language import ast
from ..language.functions import hidden_operands
from ..language.resolve import Model
from ..language.show import ATOM, Printed, show
from ..language.traversal import Walker, children, distinct_atoms, fold, walk
from ..passes.quantitative import robustness
from ..passes.rewards import RewardFunction, SafetyReward, scalings_used
from ..reward_kinds import VALUE_ORDER, Described, Role, Source, SourceOps, reward_kind, text_of
from .names import fresh, monitor_functions, python_name, reward_functions
from .python_printer import ArrayPrinter, CheckPrinter, PythonPrinter

Namespace = Mapping[str, str]  # .mx name -> Python name of every argument and parameter
ScalingParameters = Mapping[str, tuple[str, ...]]  # scaling function -> the parameters it reads

MAX_DEPTH = 20  # nesting of one printed expression before a temporary is taken
MAX_LENGTH = 240  # characters of one printed expression before a temporary is taken
CHECKSUM_CHUNK = 16  # terms per checksum or validity statement
DOC_LIMIT = 1500  # characters of a formula quoted in a docstring
INLINE_ARGUMENTS = 30  # CPython's STACK_USE_GUIDELINE: more arguments go through a tuple
TUPLE_ITEMS = 30  # and a longer tuple display is built as a list, which numba refuses


# ----------------------------------------------------------------- linearizer


@dataclass
class Statement:
    target: str
    expression: str
    check: str | None = None  # the ValueError message when the target is not finite
    node: ast.Node | None = field(default=None, repr=False, compare=False)  # what it computes


class Linearizer:
    """Straight-line statements for the trees of one family (see the module docstring)."""

    def __init__(self, printer: PythonPrinter, owner: str, atoms: tuple[str, ...]) -> None:
        self.printer = printer
        self.owner = owner
        self.atoms = atoms
        self.statements: list[Statement] = []
        self.bound: dict[ast.Node, Printed] = {}  # node (structural) -> Printed name
        self.depth: dict[int, int] = {}  # id(node) -> nesting depth of its printed text
        self.memo: dict[int, Printed] = {}  # id(node) -> Printed, shared by every walk here
        self.uses: Counter[ast.Node] = Counter()
        self.checked: dict[ast.Node, str] = {}  # node (structural) -> message
        self.counter = itertools.count()
        self.scaled_count = itertools.count()
        self.theta_names: dict[ast.Node, str] = {}  # θ (structural) -> `_t<atom id>`
        self.size_memo: dict[int, int] = {}

    # -- planning: what gets a temporary
    def plan(self, atoms: Sequence[ast.Atom], trees: Iterable[ast.Node]) -> None:
        """Count uses of every subterm over all trees and mark the checked nodes."""
        roots: list[ast.Node] = [a.theta for a in atoms] + list(trees)
        sizes: dict[int, int] = {}
        for root in roots:  # subtree sizes, bottom-up once: messages quote small subterms only
            fold(
                root,
                lambda node, kids: sizes.setdefault(id(node), 1 + sum(kids)),
                memo=self.size_memo,
            )
        seen: set[ast.Node] = set()
        stack = list(roots)
        for root in roots:
            self.uses[root] += 1
        while stack:
            node = stack.pop()
            if node in seen:
                continue
            seen.add(node)
            kids = children(node)
            hidden = hidden_operands(node)
            for index, kid in enumerate(kids):
                self.uses[kid] += 1
                stack.append(kid)
                if index in hidden and ast.compound(kid) and kid not in self.checked:
                    shown = _quote(show(kid)) if sizes.get(id(kid), 0) <= 40 else ("a subterm")
                    self.checked[kid] = f"{self.owner}: {shown} is NaN or infinite"
        named: set[ast.Node] = set()
        for atom in atoms:  # an atom's message is the more useful one; its first atom's
            if atom.theta in named:
                continue
            named.add(atom.theta)
            text = self.atoms[atom.atom_id] if 0 <= atom.atom_id < len(self.atoms) else ""
            self.checked[atom.theta] = (
                f"{self.owner}: atom {atom.atom_id} ({_quote(text)}) is NaN or infinite"
            )

    # -- printing
    def value(self, node: ast.Node) -> Printed:
        """The printed value of `node`: a temporary's name or an inline expression."""
        return fold(node, self._visit, memo=self.memo)

    def _visit(self, node: ast.Node, kids: tuple[Printed, ...]) -> Printed:
        if node in self.bound:
            return self.bound[node]
        printed = self.printer.visit(node, kids)
        depth = 1 + max((self.depth.get(id(k), 0) for k in children(node)), default=0)
        self.depth[id(node)] = depth
        if self._needs_temporary(node, printed, depth):
            return self.bind(node, printed)
        return printed

    def _needs_temporary(self, node: ast.Node, printed: Printed, depth: int) -> bool:
        if isinstance(node, ast.Scaled) or node in self.checked:
            return True
        if not ast.compound(node):
            return False
        return self.uses[node] > 1 or depth > MAX_DEPTH or len(printed.text) > MAX_LENGTH

    def bind(self, node: ast.Node, printed: Printed, name: str | None = None) -> Printed:
        if name is None:
            name = self._name_for(node)
        self.statements.append(Statement(name, printed.text, self._check_for(node), node))
        self.bound[node] = Printed(name, ATOM)
        self.depth[id(node)] = 0
        return self.bound[node]

    def _name_for(self, node: ast.Node) -> str:
        if node in self.theta_names:
            return self.theta_names[node]
        if isinstance(node, ast.Scaled):
            return f"_s{next(self.scaled_count)}"
        prefix = (
            "_r"
            if isinstance(node, ast.ROBUSTNESS_TYPES)
            else ("_b" if isinstance(node, ast.FORMULA_TYPES) else "_u")
        )
        return f"{prefix}{next(self.counter)}"

    def _check_for(self, node: ast.Node) -> str | None:
        if isinstance(node, ast.Scaled):
            return f"{self.owner}: scaling function {node.scaling} gave NaN or infinity"
        return self.checked.get(node)

    def atom_temporaries(self, atoms: Sequence[ast.Atom]) -> None:
        """Every distinct θ first, named after its first atom (`_t4` is atom 4's θ)."""
        for atom in atoms:
            self.theta_names.setdefault(atom.theta, f"_t{atom.atom_id}")
        for atom in atoms:
            self.value(atom.theta)


def _quote(text: str, limit: int = 120) -> str:
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


# ------------------------------------------------------------------- families


@dataclass
class Family:
    """One robustness tree: its inlined evaluation and its cold check (see module docstring)."""

    name: str  # private prefix: `_<name>_family`, `_<name>_check`
    owner: str  # the .mx declaration, for messages
    monitor: str
    arguments: tuple[str, ...]  # Python names of the state arguments
    source_arguments: tuple[str, ...]  # the same in .mx spelling (messages, tables)
    parameters: tuple[str, ...]  # Python names of the parameters the tree reads
    defaults: tuple[str, ...]  # their values, as Python literals (compiled into scalar functions)
    statements: list[Statement]
    verdict: str
    value: str
    atom_lines: list[str]
    atom: str
    checksum_lines: list[str] = field(default_factory=list)
    deciding: bool = False  # some function needs the deciding atom
    unbounded: bool = False  # Q can be ±inf (true/false decide it): a reward checks it is not
    # Q of top-level disjuncts and conjuncts, printed
    components: list[str] = field(default_factory=list)
    components_name: str = ""
    # (disjunct, conjunct or -1, text)
    component_texts: list[tuple[int, int, str]] = field(default_factory=list)
    tree: ast.Robustness | None = field(default=None, repr=False, compare=False)  # Q or R_S
    component_trees: list[ast.Robustness] = field(default_factory=list, repr=False, compare=False)
    large: bool = False  # its monitor has LLVM_ATOMS atoms or more: try the llvmlite path
    # the llvmlite path's kernels (`attach_llvm`: what the template reads), else numba
    llvm: dict[str, Any] | None = None
    atom_statements: int = 0  # how many of `statements` compute the atoms' θ (they come first)
    atom_checksum: list[str] = field(default_factory=list)  # the checksum lines of those alone
    block: AtomBlock | None = None  # the monitor's atom block, where this family calls it

    @property
    def signature(self) -> str:
        return ", ".join(self.arguments + self.parameters)

    @property
    def inline(self) -> bool:
        """Inlined into every function of the family, so that LLVM drops what one function
        does not use. Python compiles a call with more than 30 arguments through a tuple
        (`CALL_FUNCTION_EX`), which numba's inliner does not take: such a family is called."""
        return len(self.arguments) + len(self.parameters) <= INLINE_ARGUMENTS

    @property
    def own_statements(self) -> list[Statement]:
        """The statements the family computes itself: after its atom block, if it calls one."""
        return self.statements[self.block.count :] if self.block else self.statements

    @property
    def prologue(self) -> list[str]:
        """The lines that open each hot function of the family (family, deciding atom,
        components): every temporary and the checksum `_c`."""
        if self.block is None:
            return _assignments(self.statements) + self.checksum_lines
        own = self.own_statements
        return [self.block.call] + _assignments(own) + _checksum(_checked_names(own), extend=True)

    def check_lines(self, finite: str) -> list[str]:
        """The cold check's lines after its arguments' checks: the first NaN or infinite
        temporary in statement order raises, with this family's message, through `finite`
        (`_finite` in numba, `_finite_float` in a large family's plain Python)."""
        own = [
            f"{s.target} = {finite}({s.expression}, {s.check!r})"
            if s.check
            else f"{s.target} = {s.expression}"
            for s in self.own_statements
        ]
        if self.block is None:
            return own
        return (
            [self.block.call]
            + [
                f"{finite}({s.target}, {s.check!r})"
                for s in self.statements[: self.block.count]
                if s.check
            ]
            + own
        )


@dataclass
class AtomBlock:
    """The θ of a monitor's atoms, and the subterms its checks name, as one inlined numba
    function (`<family>_atoms`) that every family of the monitor calls: the statements are
    written once instead of in each family, deciding-atom, components and check function.
    It returns every temporary (LLVM drops what a caller does not read) and the checksum of
    them and of the arguments none of them carries, which a family extends with its own
    checked temporaries (a scaled value): NaN exactly where the family's own checksum is, as
    an argument a family's temporary carries makes that temporary non-finite too."""

    name: str
    signature: str  # its parameters: the monitor family's arguments and parameters
    statements: list[Statement]
    checksum_lines: list[str]

    @property
    def count(self) -> int:
        return len(self.statements)

    @property
    def body(self) -> list[str]:
        return _assignments(self.statements) + self.checksum_lines

    @property
    def returned(self) -> str:
        """The temporaries in chunks of at most 30 (Python builds a longer tuple display as a
        list, which numba refuses), then `_c`."""
        chunks = [self.statements[k : k + TUPLE_ITEMS] for k in range(0, self.count, TUPLE_ITEMS)]
        return (
            ", ".join("(" + ", ".join(s.target for s in chunk) + ",)" for chunk in chunks) + ", _c"
        )

    @property
    def call(self) -> str:
        return f"{self.returned} = {self.name}({self.signature})"


def share_atom_blocks(families: Iterable[Family]) -> None:
    """Give each family the atom block of its monitor (`AtomBlock`) where its first statements
    are the block's, as the monitor's own family and its scaled safety rewards have. A family
    keeps its own statements where they differ, on the llvmlite path, and where it is called
    rather than inlined (more than 30 arguments), and so does one whose atoms need more than
    30 x 29 temporaries."""
    blocks: dict[str, AtomBlock] = {}
    for family in families:  # a monitor's own family comes before its scaled ones
        if family.llvm or not family.inline:
            continue
        block = blocks.get(family.monitor)
        if block is None:
            statements = family.statements[: family.atom_statements]
            if not statements or -(-len(statements) // TUPLE_ITEMS) >= TUPLE_ITEMS:
                continue
            block = blocks[family.monitor] = AtomBlock(
                f"{family.name}_atoms", family.signature, statements, family.atom_checksum
            )
        if [(s.target, s.expression) for s in family.statements[: block.count]] == [
            (s.target, s.expression) for s in block.statements
        ]:
            family.block = block


def build_family(
    name: str,
    owner: str,
    cm: CompiledMonitor,
    tree: ast.Robustness,
    model: Model,
    namespace: Namespace,
    scaling_parameters: ScalingParameters,
    dialect: type[Dialect] | None = None,
    printer: type[PythonPrinter] | None = None,
) -> Family:
    monitor = cm.monitor
    arguments = tuple(namespace[a] for a in monitor.arguments)
    used = set(monitor.parameters)
    for scaling in scalings_used(tree):
        used |= set(scaling_parameters[scaling])
    declared = tuple(p for p in model.parameters if p in used)
    parameters = tuple(namespace[p] for p in declared)
    defaults = tuple(repr(model.parameters[p]) for p in declared)
    code = (printer or (dialect.printer if dialect else PythonPrinter))(
        namespace, model.tolerance, scaling_parameters
    )
    linear = Linearizer(code, owner, monitor.atoms)
    atoms = distinct_atoms(cm.normal)
    linear.plan(atoms, [cm.normal, tree])
    linear.atom_temporaries(atoms)
    atom_statements = list(linear.statements)
    verdict = linear.value(cm.normal).text
    value = linear.value(tree).text
    atom_lines, atom = _deciding_atom(tree, linear, vectorized=code.LIB != "")
    parts = _components(cm.normal, model.tolerance)
    components = [linear.value(q).text for _, _, _, q in parts]
    family = Family(
        name,
        owner,
        monitor.name,
        arguments,
        monitor.arguments,
        parameters,
        defaults,
        linear.statements,
        verdict,
        value,
        atom_lines,
        atom,
    )
    family.components = components
    family.component_texts = [(d, c, text) for d, c, text, _ in parts]
    family.component_trees = [q for _, _, _, q in parts]
    family.checksum_lines = _checksum_of(linear.statements, arguments, namespace)
    family.atom_statements = len(atom_statements)
    family.atom_checksum = _checksum_of(atom_statements, arguments, namespace)
    family.tree = tree
    # otherwise Q is a min/max of checked finite values, finite wherever the checksum is 0
    family.unbounded = any(isinstance(node, ast.Infinity) for node in walk(tree))
    return family


def _components(
    normal: ast.Formula, tolerance: float | None
) -> list[tuple[int, int, str, ast.Robustness]]:
    """(disjunct, conjunct, text, Q tree) for every top-level disjunct (conjunct -1) and every
    top-level conjunct of each: the margins a constrained-RL cost reports (one per constraint of
    the disjunct that decides Q)."""
    disjuncts = normal.parts if isinstance(normal, ast.Or) else (normal,)
    found: list[tuple[int, int, str, ast.Robustness]] = []
    for d, disjunct in enumerate(disjuncts):
        found.append((d, -1, _quote(show(disjunct), 200), robustness(disjunct, tolerance)))
        conjuncts = disjunct.parts if isinstance(disjunct, ast.And) else (disjunct,)
        for c, conjunct in enumerate(conjuncts):
            found.append((d, c, _quote(show(conjunct), 200), robustness(conjunct, tolerance)))
    return found


def _carried_into_checks(statements: Sequence[Statement], namespace: Namespace) -> set[str]:
    """The arguments whose NaN or infinity a checked temporary carries: reached from it
    through operations that pass a non-finite operand on (+, −, ×, a numerator, abs, ...),
    never through one that may hide it (a denominator, a power, `min`: `hidden_operands`,
    whose compound operands are checked themselves). Such an argument needs no `(x − x)` of
    its own in the checksum, whose rows come out bad exactly as before; the fewer terms keep
    fewer loaded arguments alive in a vectorised loop."""
    covered: set[str] = set()
    stack: list[ast.Node] = [
        s.node for s in statements if s.check is not None and isinstance(s.node, ast.TERM_TYPES)
    ]
    seen: set[int] = set()
    while stack:
        node = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, ast.Var) or (isinstance(node, ast.Param) and node.free):
            covered.add(namespace[node.argument if isinstance(node, ast.Var) else node.name])
            continue
        hidden = hidden_operands(node)
        stack.extend(kid for index, kid in enumerate(children(node)) if index not in hidden)
    return covered


def chunked(
    target: str, terms: list[str], joiner: str, empty: str, extend: bool = False
) -> list[str]:
    """`target = t0 <joiner> t1 ...` in statements of `CHECKSUM_CHUNK` terms (a sum of 10^4
    terms is no expression); `empty` where there are none. `extend`: the first statement
    joins `target`'s value so far, and no terms make no statement."""
    lines = []
    for first in range(0, len(terms), CHECKSUM_CHUNK):
        joined = f" {joiner} ".join(terms[first : first + CHECKSUM_CHUNK])
        lines.append(
            f"{target} = {joined}"
            if first == 0 and not extend
            else f"{target} = {target} {joiner} {joined}"
        )
    return lines or ([] if extend else [f"{target} = {empty}"])


def _checksum(names: list[str], extend: bool = False) -> list[str]:
    """`_c = (a - a) + ...`: 0.0 when every name is finite, NaN otherwise."""
    return chunked("_c", [f"({n} - {n})" for n in names], "+", "0.0", extend)


def _checksum_of(
    statements: list[Statement], arguments: tuple[str, ...], namespace: Namespace
) -> list[str]:
    """The checksum of `statements`' checked temporaries and of the arguments none of them
    carries (`_carried_into_checks`)."""
    covered = _carried_into_checks(statements, namespace)
    return _checksum([a for a in arguments if a not in covered] + _checked_names(statements))


def _checked_names(statements: list[Statement]) -> list[str]:
    return [s.target for s in statements if s.check is not None]


def _assignments(statements: list[Statement]) -> list[str]:
    return [f"{s.target} = {s.expression}" for s in statements]


def _deciding_atom(
    tree: ast.Robustness, linear: Linearizer, vectorized: bool = False
) -> tuple[list[str], str]:
    """Statements that follow Q's choices and leave the deciding atom id in a variable:
    (lines, the variable). min and max keep the first of equal arguments; ±∞ (true/false) has
    id −1. `vectorized`: the same choices made elementwise with `where`, for the array
    targets."""
    walker = (DecidingAtomArrays if vectorized else DecidingAtom)(linear)
    _, atom = walker.walk(tree)
    return walker.lines, atom


class DecidingAtom(Walker[tuple[str, str]]):
    """Q's tree -> (value, atom id) of each node, writing the statements that choose them.

    Flat code without branches but at equality guards, so that any depth of tree is valid
    Python and the scalar code stays one basic block; `_least`/`_greatest` (the template's)
    move the id only to a strictly better argument, so the first of equal ones keeps it."""

    LEAVES = (ast.Leaf,) + ast.TERM_TYPES  # a Leaf's term is the linearizer's

    def __init__(self, linear: Linearizer) -> None:
        self.linear = linear
        self.lines: list[str] = []
        self.count = itertools.count()

    def fresh(self) -> tuple[str, str]:
        n = next(self.count)
        return f"_v{n}", f"_a{n}"

    def walk_Leaf(self, node: ast.Leaf, results: Sequence[tuple[str, str]]) -> tuple[str, str]:
        return self.linear.memo[id(node)].text, str(node.atom_id)

    def walk_Infinity(
        self, node: ast.Infinity, results: Sequence[tuple[str, str]]
    ) -> tuple[str, str]:
        return ("_math.inf" if node.positive else "-_math.inf"), "-1"

    def walk_Scaled(self, node: ast.Scaled, results: Sequence[tuple[str, str]]) -> tuple[str, str]:
        return self.linear.memo[id(node)].text, results[0][1]

    def walk_Guard(self, node: ast.Guard, results: Sequence[tuple[str, str]]) -> tuple[str, str]:
        (hv, ha), (vv, va) = results[1], results[2]
        v, a = self.fresh()
        condition = self.linear.printer.holds(self.linear.memo[id(node.theta)], node.op)
        self.lines.append(f"{v}, {a} = ({hv}, {ha}) if {condition} else ({vv}, {va})")
        return v, a

    def walk_Min(self, node: ast.Min, results: Sequence[tuple[str, str]]) -> tuple[str, str]:
        return self.choose("_least", results)

    def walk_Max(self, node: ast.Max, results: Sequence[tuple[str, str]]) -> tuple[str, str]:
        return self.choose("_greatest", results)

    def choose(self, pick: str, results: Sequence[tuple[str, str]]) -> tuple[str, str]:
        v, a = self.fresh()
        (fv, fa), *rest = results
        self.lines.append(f"{v}, {a} = {fv}, {fa}")
        for av, aa in rest:
            self.lines.append(f"{v}, {a} = {pick}({v}, {a}, {av}, {aa})")
        return v, a


class DecidingAtomArrays(DecidingAtom):
    """The same choices elementwise, with the array library's `where` (JAX, PyTorch)."""

    @property
    def printer(self) -> ArrayPrinter:
        printer = self.linear.printer
        assert isinstance(printer, ArrayPrinter)  # an array target's linearizer
        return printer

    def walk_Leaf(self, node: ast.Leaf, results: Sequence[tuple[str, str]]) -> tuple[str, str]:
        return self.printer.array(self.linear.memo[id(node)], node), str(node.atom_id)

    def walk_Infinity(
        self, node: ast.Infinity, results: Sequence[tuple[str, str]]
    ) -> tuple[str, str]:
        return ("(_zero + _inf)" if node.positive else "(_zero - _inf)"), "-1"

    def walk_Guard(self, node: ast.Guard, results: Sequence[tuple[str, str]]) -> tuple[str, str]:
        (hv, ha), (vv, va) = results[1], results[2]
        v, a = self.fresh()
        where = f"{self.printer.LIB}.where"
        condition = self.printer.holds_node(self.linear.memo[id(node.theta)], node.theta, node.op)
        self.lines.append(f"{v} = {where}({condition}, {hv}, {vv})")
        self.lines.append(f"{a} = {where}({condition}, {ha}, {va})")
        return v, a

    def walk_Min(self, node: ast.Min, results: Sequence[tuple[str, str]]) -> tuple[str, str]:
        return self.choose("<", results)

    def walk_Max(self, node: ast.Max, results: Sequence[tuple[str, str]]) -> tuple[str, str]:
        return self.choose(">", results)

    def choose(self, better: str, results: Sequence[tuple[str, str]]) -> tuple[str, str]:
        v, a = self.fresh()
        where = f"{self.printer.LIB}.where"
        (fv, fa), *rest = results
        self.lines.append(f"{v} = {fv}")
        self.lines.append(f"{a} = _izero + {fa}")
        for av, aa in rest:
            self.lines.append(f"{a} = {where}({av} {better} {v}, {aa}, {a})")
            self.lines.append(f"{v} = {where}({av} {better} {v}, {av}, {v})")
        return v, a


# ------------------------------------------------------------------ functions


@dataclass
class Function:
    """One public function: scalar wrapper, `_row` and `_batch` forms, and their kernels."""

    name: str  # Python public name
    family: Family
    doc: str
    result: str  # "float64" | "boolean" | "int64"
    value: str  # the result, over the family's outputs and the extra arguments
    extra: tuple[str, ...] = ()  # Python names of further float arguments (goal_reward, ...)
    finite: bool = False  # the result itself must be finite (a reward)
    raises: bool = True  # False for `m_defined`, a predicate that never raises
    infinite_message: str = ""
    array_value: str = ""  # `value` over arrays of rows (numpy), where it differs (llvmlite path)
    driver: str = ""  # the llvmlite driver it reads (`attach_llvm`), in a large family

    shared: Function | None = None  # an earlier function computing the same: this is it
    sharers: list[Function] = field(default_factory=list)  # the later ones that are this one

    @property
    def deciding(self) -> bool:
        """Reads the deciding atom (from the family's second function)."""
        return self.value == "_atom"

    @property
    def arguments(self) -> tuple[str, ...]:
        return self.family.arguments + self.extra

    @property
    def message(self) -> str:
        """The ValueError of a result that is NaN or infinite with finite arguments and atoms."""
        if self.finite and self.infinite_message:
            return self.infinite_message
        return f"{self.family.owner}: the result is NaN"

    @property
    def computation(self) -> tuple[object, ...]:
        """What decides the generated code: functions equal in it are one function under
        several names (R_S of an unscaled LCR is Q of its monitor)."""
        return (
            self.family.name,
            self.result,
            self.value,
            self.extra,
            self.finite,
            self.raises,
            self.message,
        )

    @property
    def column_reads(self) -> tuple[str, ...]:
        """A batch kernel's family arguments: row `_i` of each column."""
        return tuple(f"_x{i}[_i]" for i in range(len(self.family.arguments)))

    @property
    def row_names(self) -> str:
        """The `_row` functions that share this code, for its length error."""
        return " / ".join(f"{f.name}_row" for f in [self] + self.sharers)

    @property
    def size_argument(self) -> str | None:
        """The batch form's row count argument when no argument is an array."""
        if self.arguments:
            return None
        return fresh("size", self.family.parameters)

    @property
    def check_argument(self) -> str:
        """The array targets' keyword that turns the finiteness check off (`check=False`)."""
        return fresh("check", self.arguments + self.family.parameters)

    @property
    def out_argument(self) -> str:
        """The batch form's keyword for an array to write into (`out=`, as numpy's)."""
        return fresh(
            "out",
            self.arguments
            + self.family.parameters
            + ((self.size_argument,) if self.size_argument else ()),
        )


def share_identical(functions: list[Function]) -> None:
    """Point each function at the first earlier one with the same computation (`shared`)."""
    first: dict[tuple[object, ...], Function] = {}
    for function in functions:
        owner = first.setdefault(function.computation, function)
        if owner is not function:
            function.shared = owner
            owner.sharers.append(function)


class Dialect:
    """How a function's result is written over its family's outputs: scalars for numba."""

    printer: type[PythonPrinter] = PythonPrinter
    valid = "_c == 0.0"

    @staticmethod
    def select(condition: str, then: str, otherwise: str) -> str:
        return f"{then} if {condition} else {otherwise}"

    @staticmethod
    def negative_part(value: str) -> str:
        return f"_min({value}, 0.0)"


class NumpyDialect(Dialect):
    """A function's result over arrays of rows (the llvmlite path's batch forms): the same
    choices as the scalar code, `min(q, 0.0)` as Python's (0.0 only where 0.0 < q)."""

    @staticmethod
    def select(condition: str, then: str, otherwise: str) -> str:
        return f"_np.where({condition}, {then}, {otherwise})"

    @staticmethod
    def negative_part(value: str) -> str:
        return f"_np.where(0.0 < {value}, 0.0, {value})"


class ModuleBuilder:
    """The families and functions of one model."""

    def __init__(
        self,
        compiled: Compiled,
        namespace: Namespace,
        scaling_parameters: ScalingParameters,
        dialect: type[Dialect] = Dialect,
        llvm_atoms: int | None = None,
    ) -> None:
        self.compiled = compiled
        self.model = compiled.model
        self.namespace = namespace
        self.scaling_parameters = scaling_parameters
        self.dialect = dialect
        self.llvm_atoms = llvm_atoms  # None: numba for every family
        self.families: dict[tuple[str, ast.Robustness], Family] = {}  # (monitor, tree) ->
        self.functions: list[Function] = []
        # id(tree) -> (tree, its text): docstrings and tables print the same large trees
        # several times (0.25 s each at 10^4 atoms)
        self._shown: dict[int, tuple[ast.Node, str]] = {}

    def show(self, tree: ast.Node) -> str:
        """`show(tree)`, printed once per tree of this module."""
        if id(tree) not in self._shown:
            self._shown[id(tree)] = (tree, show(tree))  # the tree kept, so its id stays its own
        return self._shown[id(tree)][1]

    def family(self, owner: str, monitor: str, tree: ast.Robustness) -> Family:
        key = (monitor, tree)
        if key not in self.families:
            cm = self.compiled.monitors[monitor]
            name = f"_{python_name(owner)}"
            large = self.llvm_atoms is not None and len(cm.monitor.atoms) >= self.llvm_atoms
            self.families[key] = build_family(
                name,
                owner,
                cm,
                tree,
                self.model,
                self.namespace,
                self.scaling_parameters,
                self.dialect,
                CheckPrinter if large else None,
            )
            self.families[key].large = large
        return self.families[key]

    def extras(self, family: Family, wanted: tuple[str, ...]) -> tuple[str, ...]:
        taken = set(family.arguments) | set(family.parameters)
        chosen: list[str] = []
        for name in wanted:
            chosen.append(fresh(name, taken | set(chosen)))
        return tuple(chosen)

    def monitor(self, name: str, cm: CompiledMonitor) -> None:
        tree = cm.robustness
        family = self.family(name, name, tree)
        family.deciding = True
        family.components_name = python_name(f"{name}_components")
        public = monitor_functions(name)
        shown = doc_formula(self.show(tree))
        self.functions += [
            Function(
                python_name(public["verdict"]),
                family,
                f"The monitor {name} holds on (s0, s1).",
                "boolean",
                "_verdict",
            ),
            Function(
                python_name(public["robustness"]),
                family,
                f"Q({name}) (Def. 2) = {shown}",
                "float64",
                "_q",
            ),
            Function(
                python_name(public["deciding_atom"]),
                family,
                f"Id of the atom that decides Q({name}); its text is "
                f"{python_name(name + '_ATOMS')}[id] (-1: true/false).",
                "int64",
                "_atom",
            ),
            Function(
                python_name(public["defined"]),
                family,
                f"Whether every atom of {name} (and every subterm that could hide one) "
                "has a finite value: False outside the monitor's domain (a zero "
                "denominator, an undefined root) and where float64 overflows.",
                "boolean",
                self.dialect.valid,
                raises=False,
            ),
        ]

    def safety(self, name: str, safety: SafetyReward) -> None:
        family = self.family(name, safety.monitor, safety.tree)
        self.functions.append(
            Function(
                python_name(name),
                family,
                f"The safety reward {name} = {doc_formula(self.show(safety.tree))}",
                "float64",
                "_q",
                finite=family.unbounded,
                infinite_message=f"{name}: the safety reward is infinite (true or false decides "
                "Q there)",
            )
        )

    def reward(self, name: str, reward: RewardFunction) -> None:
        """The functions of one reward: one per role of its kind (`reward_kinds`), each value
        the kind's own formula evaluated over this dialect's source text (and numpy's, for
        the batch forms of a large family, where that differs), R_S first."""
        family = self.family(name, reward.monitor, reward.safety)
        kind = reward_kind(reward.kind)
        public = reward_functions(name, reward.kind)
        options = reward.settings
        extras = self.extras(family, kind.arguments)
        base, previous = extras[0], (extras[1] if kind.previous else None)
        described = Described(
            name, reward.monitor, doc_formula(self.show(reward.safety)), reward.formula, options
        )
        infinite = f"{name}: the reward is infinite (R_S is ±inf where true or false decides Q)"

        def value_in(dialect: type[Dialect], role: Role) -> str:
            ops = SourceOps(dialect)
            current, verdict = Source("_q"), Source("_verdict")
            before = Source(previous) if previous else None
            if role.value == "added":
                return text_of(kind.added(ops, current, before, verdict, options))
            return text_of(kind.combine(ops, Source(base), current, before, verdict, options))

        extra: tuple[str, ...]
        for role in sorted(kind.roles, key=lambda role: VALUE_ORDER.index(role.value)):
            message = role.infinite.format(name=name) if role.infinite else infinite
            if role.value == "current":
                value, array_value, extra, finite = "_q", "_q", (), family.unbounded
            else:
                value, array_value = value_in(self.dialect, role), value_in(NumpyDialect, role)
                extra = extras if role.value == "reward" else extras[1:]
                finite = True
            self.functions.append(
                Function(
                    python_name(public[role.name]),
                    family,
                    role.doc(described),
                    "float64",
                    value,
                    extra,
                    finite=finite,
                    infinite_message=message,
                    array_value="" if array_value == value else array_value,
                )
            )


def doc_formula(text: str) -> str:
    return text if len(text) <= DOC_LIMIT else text[:DOC_LIMIT] + " ... (shortened)"
