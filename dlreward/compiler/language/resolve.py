"""Pass 2, resolve: `Program` -> `Model`, the checked, name-free description of a file.

Entry point: `resolve(program, parameters=None)`. It follows `import`s, binds every name (state
variable, parameter, definition, monitor, scaling function, safety reward), expands definitions
(like `S` in formula (1)), numbers the atoms of every monitor, evaluates parameter values and
reward options, and reports every user error with its position: undefined or twice-declared
names, a term where a formula belongs, post-state variables without a pre-state counterpart.

Names are read as KeYmaera X prints them (docs/semantics.md, "Names"): `x` is a state variable
(declared with `state`), `xpost`, `xpost()` and `x+` its post-state, `xpost_0` an existential
witness of it, `A()` a constant: a declared `param`, or else a free constant that becomes an
argument of the generated functions. Any identifier is accepted as written: Python's reserved
words are the printer's business, not the language's.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..errors import MxError, error_at
from ..frontends import front_end_for, readable
from ..reward_kinds import reward_kind
from . import ast
from .parse import parse
from .terms import float_value
from .traversal import children, free_symbols, transform, walk

LIBRARY = Path(__file__).resolve().parents[2] / "library"  # dlreward/library

_WITNESS = re.compile(r"^(?P<base>[A-Za-z][A-Za-z0-9_]*?)post_(?P<index>0|[1-9][0-9]*)$")


@dataclass(frozen=True)
class Monitor:
    """A resolved monitor: its formula with numbered atoms and its argument lists."""

    name: str
    formula: ast.Formula
    atoms: tuple[str, ...]  # atom_id -> source text
    pre: tuple[str, ...]  # pre-state variables (s0) used, in `state` order
    post: tuple[str, ...]  # post-state variables (s1) used, in `state` order
    parameters: tuple[str, ...]  # declared parameters used, in declaration order
    witnesses: tuple[tuple[str, int], ...] = ()  # (variable, index) of the witnesses `xpost_i`
    constants: tuple[str, ...] = ()  # free constants `A()` used (no `param`), in first use order
    span: ast.Span | None = field(default=None, compare=False)

    @property
    def arguments(self) -> tuple[str, ...]:
        """Arguments of the generated functions, KeYmaera X spelling: pre-state, post-state
        (`xpost`), witnesses (`xpost_0`), free constants (`A`)."""
        return (
            self.pre
            + tuple(name + "post" for name in self.post)
            + tuple(f"{name}post_{index}" for name, index in self.witnesses)
            + self.constants
        )


@dataclass(frozen=True)
class Reward:
    kind: str  # a keyword of `reward_kinds.REGISTERED`
    name: str
    safety: ast.SafetyExpr  # resolved: SafetyRefs replaced by their definitions
    monitor: str  # the monitor whose verdict decides Def. 3's branch
    options: dict[str, float | None] = field(compare=False)
    span: ast.Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Model:
    """Everything the later passes need, with no names left to look up."""

    file: str
    source: str
    parameters: dict[str, float]  # declaration order
    state: tuple[str, ...]
    monitors: dict[str, Monitor]
    scalings: dict[str, ast.ScalingFunction]  # terms resolved; its variable is a Var
    safeties: dict[str, ast.SafetyExpr]  # resolved
    rewards: dict[str, Reward]
    tolerance: float | None
    # name -> (kind, span)
    declarations: dict[str, tuple[str, ast.Span | None]] = field(
        default_factory=dict, compare=False
    )
    sources: dict[str, str] = field(default_factory=dict, compare=False)  # file -> text


def resolve(program: ast.Program, parameters: dict[str, float] | None = None) -> Model:
    """Check and bind the names of `program`; `parameters` overrides declared defaults."""
    return _Resolver(program, parameters or {}).model()


class _Resolver:
    def __init__(self, program: ast.Program, overrides: dict[str, float]) -> None:
        self.program = program
        self.sources = {program.file: program.source}
        self.overrides = dict(overrides)
        self.declared: dict[str, tuple[str, ast.Span | None]] = {}  # name -> (kind, span)
        self.parameters: dict[str, float] = {}
        self.state: list[str] = []
        self.definitions: dict[str, ast.Node] = {}  # name -> body as parsed
        # (definition, bound variable) -> bound body, shared by its uses
        self.bound: dict[tuple[str, str | None], ast.Node] = {}
        self.monitors: dict[str, Monitor] = {}
        self.scalings: dict[str, ast.ScalingFunction] = {}
        self.safeties: dict[str, ast.SafetyExpr] = {}
        self.rewards: dict[str, Reward] = {}
        self.tolerance: float | None = None
        self.bound_variable: str | None = None  # inside a scaling function
        self.free_constants: list[str] = []  # undeclared `A()`, in order of first use

    # ------------------------------------------------------------------ driver
    def model(self) -> Model:
        for name, value in self.overrides.items():
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise MxError(
                    f"{self.program.file}: parameter {name} = {value!r} is not a finite number"
                )
        self._declarations(self.program, ())
        unknown = sorted(set(self.overrides) - set(self.parameters))
        if unknown:
            raise MxError(
                f"{self.program.file}: unknown parameter(s) {', '.join(unknown)}; "
                f"declared: {', '.join(self.parameters) or 'none'}"
            )
        return Model(
            self.program.file,
            self.program.source,
            dict(self.parameters),
            tuple(self.state),
            self.monitors,
            self.scalings,
            self.safeties,
            self.rewards,
            self.tolerance,
            dict(self.declared),
            dict(self.sources),
        )

    def _declarations(self, program: ast.Program, importing: tuple[str, ...]) -> None:
        for decl in program.declarations:
            getattr(self, "_decl_" + decl.kind)(decl, program, importing)

    def _error(self, message: str, span: ast.Span | None) -> MxError:
        source = self.sources.get(span.file, "") if span else ""
        return error_at(message, span, source)

    def _declare(self, name: str, kind: str, span: ast.Span | None) -> None:
        if name in self.free_constants and kind != "parameter":
            raise self._error(
                f"'{name}' is declared after '{name}()' was used as a free constant", span
            )
        if name in self.declared:
            first_kind, first = self.declared[name]
            where = f"{first.file}:{first.line}:{first.column}" if first else "elsewhere"
            raise self._error(
                f"'{name}' is declared twice (first as {first_kind} at {where})", span
            )
        self.declared[name] = (kind, span)

    # ------------------------------------------------------------ declarations
    def _decl_import(
        self, decl: ast.Declaration, program: ast.Program, importing: tuple[str, ...]
    ) -> None:
        path = self._import_path(decl, program.file)
        key = str(path)
        if key in importing or key == str(_resolved(program.file)):
            raise self._error(f"circular import of '{decl.name}'", decl.span)
        if key in self.sources:
            return  # imported before: its names are already declared
        try:
            text = path.read_bytes().decode("utf-8")
        except OSError as exc:
            raise self._error(f"cannot read '{decl.name}': {exc.strerror}", decl.span) from None
        except UnicodeDecodeError as exc:
            raise self._error(
                f"'{decl.name}' is not UTF-8 text (byte {exc.start})", decl.span
            ) from None
        front_end = front_end_for(path)
        if front_end is not None:  # e.g. a hybrid systems model: its controller monitor
            text, _ = front_end.translate(text, key)
        self.sources[key] = text
        self._declarations(parse(text, key), importing + (key,))

    def _import_path(self, decl: ast.Declaration, importing_file: str) -> Path:
        try:
            return find_import(decl.name, importing_file)
        except ImportRefused as refused:
            raise self._error(str(refused), decl.span) from None

    def _decl_param(
        self, decl: ast.Declaration, program: ast.Program, importing: tuple[str, ...]
    ) -> None:
        if decl.name in self.free_constants:
            raise self._error(
                f"parameter '{decl.name}' is declared after '{decl.name}()' was "
                "used as a free constant: declare it first",
                decl.span,
            )
        self._declare(decl.name, "parameter", decl.span)
        value = self.constant(decl.value, f"parameter {decl.name}")
        self.parameters[decl.name] = float(self.overrides.get(decl.name, value))

    def _decl_state(
        self, decl: ast.Declaration, program: ast.Program, importing: tuple[str, ...]
    ) -> None:
        for name, span in decl.value:
            self._declare(name, "state variable", span)
            self.state.append(name)
        states = set(self.state)
        for name, span in decl.value:
            clash = _post_base(name, states)
            if clash is not None:
                raise self._error(
                    f"state variable '{name}' is also how KeYmaera X writes the "
                    f"post-state of '{clash}' ({clash}+): rename one of them",
                    span,
                )

    def _decl_def(
        self, decl: ast.Declaration, program: ast.Program, importing: tuple[str, ...]
    ) -> None:
        self._declare(decl.name, "definition", decl.span)
        self.definitions[decl.name] = decl.value

    def _decl_tolerance(
        self, decl: ast.Declaration, program: ast.Program, importing: tuple[str, ...]
    ) -> None:
        if self.tolerance is not None:
            raise self._error("the equality tolerance is declared twice", decl.span)
        value = self.constant(decl.value, "the tolerance")
        if not value >= 0:
            raise self._error(f"the tolerance must be >= 0, got {value}", decl.span)
        self.tolerance = value

    def _decl_monitor(
        self, decl: ast.Declaration, program: ast.Program, importing: tuple[str, ...]
    ) -> None:
        self._declare(decl.name, "monitor", decl.span)
        formula = self.formula(decl.value)
        formula, atoms = _number_atoms(formula, self.sources)
        used = free_symbols(formula)
        pre = tuple(n for n in self.state if (n, False) in used)
        post = tuple(n for n in self.state if (n, True) in used)
        witnesses = tuple(sorted((name, kind[1]) for name, kind in used if isinstance(kind, tuple)))
        params = tuple(n for n in self.parameters if (n, None) in used)
        constants = tuple(n for n in self.free_constants if (n, "free") in used)
        monitor = Monitor(
            decl.name, formula, atoms, pre, post, params, witnesses, constants, decl.span
        )
        self._check_arguments(monitor, formula)
        self.monitors[decl.name] = monitor

    def _check_arguments(self, monitor: Monitor, formula: ast.Formula) -> None:
        """Two different symbols may not end up as one argument name (`v+` beside a
        state variable `vpost` is refused at its declaration; this is the last guard)."""
        seen: dict[str, tuple[object, ...]] = {}
        for node in walk(formula):
            key: tuple[object, ...]
            if isinstance(node, ast.Var):
                key, name = (node.name, node.post, node.witness), node.argument
            elif isinstance(node, ast.Param) and node.free:
                key, name = ("constant", node.name), node.name
            else:
                continue
            if seen.setdefault(name, key) != key:
                raise self._error(
                    f"two symbols of monitor {monitor.name} are both written '{name}'", node.span
                )

    def _decl_scaling(
        self, decl: ast.Declaration, program: ast.Program, importing: tuple[str, ...]
    ) -> None:
        self._declare(decl.name, "scaling function", decl.span)
        function = decl.value
        self.bound_variable = function.variable
        try:
            pieces = []
            for i, piece in enumerate(function.pieces):
                if piece.condition is None and i != len(function.pieces) - 1:
                    raise self._error("'otherwise' must be the last case", piece.span)
                condition = None if piece.condition is None else self.formula(piece.condition)
                pieces.append(replace(piece, value=self.term(piece.value), condition=condition))
        finally:
            self.bound_variable = None
        if pieces[-1].condition is not None:
            raise self._error(
                f"scaling function {decl.name} needs a last case 'otherwise' "
                "so that it is defined for every r",
                pieces[-1].span,
            )
        for piece in pieces:
            for part in (piece.value, piece.condition):
                self._only_the_argument(decl.name, function.variable, part)
        self.scalings[decl.name] = replace(function, pieces=tuple(pieces))

    def _only_the_argument(self, scaling: str, variable: str, node: ast.Node | None) -> None:
        """A scaling function C : R -> R reads its argument and declared parameters only."""
        if node is None:
            return
        for sub in walk(node):
            stray = (
                isinstance(sub, ast.Var)
                and (sub.name != variable or sub.post or sub.witness is not None)
                or isinstance(sub, ast.Param)
                and sub.free
            )
            if stray:
                what = "a free constant" if isinstance(sub, ast.Param) else "a state variable"
                shown = sub.name if isinstance(sub, ast.Param) else sub.argument
                raise self._error(
                    f"scaling function {scaling} may use only its argument "
                    f"'{variable}' and declared parameters, but '{shown}' is "
                    f"{what}",
                    sub.span,
                )

    def _decl_safety(
        self, decl: ast.Declaration, program: ast.Program, importing: tuple[str, ...]
    ) -> None:
        self._declare(decl.name, "safety reward", decl.span)
        self.safeties[decl.name] = self.safety(decl.value)

    def _decl_reward(
        self, decl: ast.Declaration, program: ast.Program, importing: tuple[str, ...]
    ) -> None:
        self._declare(decl.name, "reward", decl.span)
        reward: ast.RewardDecl = decl.value
        kind = reward_kind(reward.kind)  # the grammar admits registered keywords only
        options = kind.defaults
        for name, value, span in reward.options:
            if name not in options:
                raise self._error(
                    f"{reward.kind} has no option '{name}'; options: "
                    + ", ".join(kind.option_names),
                    span,
                )
            options[name] = number = self.constant(value, f"option {name}")
            refusal = kind.option(name).check(number)
            if refusal is not None:
                raise self._error(refusal, value.span)
        safety = self.safety(reward.safety)
        self.rewards[decl.name] = Reward(
            reward.kind, decl.name, safety, _monitor_of(safety), options, decl.span
        )

    # ----------------------------------------------------------------- safety
    def safety(self, expr: ast.SafetyExpr) -> ast.SafetyExpr:
        if isinstance(expr, ast.QOf):
            if expr.monitor not in self.monitors:
                raise self._undefined(expr.monitor, expr.span, self.monitors, "monitor")
            return expr
        if isinstance(expr, ast.SafetyRef):
            if expr.name in self.monitors:  # `logical_constraint(slc)` reads as Q(slc)
                return ast.QOf(expr.name, expr.span)
            if expr.name not in self.safeties:
                raise self._undefined(expr.name, expr.span, self.safeties, "safety reward")
            return self.safeties[expr.name]
        if isinstance(expr, ast.Uniform):
            self._scaling_name(expr.scaling, expr.span)
            return replace(expr, operand=self.safety(expr.operand))
        operand = self.safety(expr.operand)
        rules = tuple(self._rule(rule, _monitor_of(operand)) for rule in expr.rules)
        return replace(expr, operand=operand, rules=rules)

    def _rule(self, rule: ast.ScaleRule, monitor: str) -> ast.ScaleRule:
        self._scaling_name(rule.scaling, rule.span)
        if rule.target is not None:
            return replace(rule, target=self.term(rule.target))
        arguments = (
            set(self.monitors[monitor].arguments)
            | set(self.state)
            | {name + "post" for name in self.state}
        )
        for name in sorted(rule.variables or ()):
            if name not in arguments:
                raise self._undefined(name, rule.span, self.state, "state variable")
        return rule

    def _scaling_name(self, name: str, span: ast.Span | None) -> None:
        if name not in self.scalings:
            raise self._undefined(name, span, self.scalings, "scaling function")

    # ------------------------------------------------------------ terms/formulas
    def _undefined(
        self, name: str, span: ast.Span | None, candidates: Iterable[str], what: str
    ) -> MxError:
        close = difflib.get_close_matches(name, list(candidates), n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        return self._error(f"undefined {what} '{name}'{hint}", span)

    def constant(self, term: ast.Term, role: str) -> float:
        """Evaluate a constant expression of numbers and parameters."""
        known_constants = len(self.free_constants)
        bound = self.term(term)
        del self.free_constants[known_constants:]  # `A()` here is no monitor argument
        if any(
            isinstance(n, (ast.Var,)) or isinstance(n, ast.Param) and n.free for n in walk(bound)
        ):
            raise self._error(f"{role} must be a constant (numbers and parameters only)", term.span)

        value = float_value(bound, self.parameters, {})
        if not math.isfinite(value):
            raise self._error(f"{role} evaluates to {value}", term.span)
        return value

    # The errors point at the text as written here: for a definition, its use, not its body.
    def term(self, node: ast.Node) -> ast.Term:
        bound = self._bind(node)
        if isinstance(bound, ast.FORMULA_TYPES):
            raise self._error(
                f"a term is needed here, but {self._what(node)} is a formula", _span_of(node)
            )
        assert isinstance(bound, ast.TERM_TYPES)  # parsed as a term or a formula
        return bound

    def formula(self, node: ast.Node) -> ast.Formula:
        bound = self._bind(node)
        if isinstance(bound, ast.TERM_TYPES):
            raise self._error(
                f"a formula is needed here, but {self._what(node)} is a term", _span_of(node)
            )
        assert isinstance(bound, ast.FORMULA_TYPES)  # parsed as a term or a formula
        return bound

    def _what(self, node: ast.Node) -> str:
        return f"'{node.name}'" if isinstance(node, ast.Ref) else "this"

    def _bind(self, node: ast.Node) -> ast.Node:
        """`node` with every name bound: one post-order walk over the parsed tree."""
        self._bind_definitions_used_by(node)
        self._check_sorts(node)
        return transform(node, self._bind_node)

    def _bind_node(self, node: ast.Node, children: tuple[ast.Node, ...]) -> ast.Node | None:
        if isinstance(node, ast.Ref):
            return self._reference(node)
        if isinstance(node, ast.Var):  # written `x+`
            if node.name not in self.state:
                raise self._error(
                    f"post-state variable '{node.name}+' has no pre-state "
                    f"counterpart: declare 'state {node.name};'",
                    node.span,
                )
        return None

    def _check_sorts(self, node: ast.Node) -> None:
        """Operands of arithmetic are terms, operands of connectives formulas. The parser
        checked what it could see; a name bound to a definition of the other kind is caught
        here, at its use (the body is fine where it was written)."""
        for sub in walk(node):
            if isinstance(sub, (ast.Neg, ast.BinOp, ast.Call, ast.Compare)):
                wanted = "term"
            elif isinstance(sub, (ast.Not, ast.And, ast.Or, ast.Implies, ast.Iff)):
                wanted = "formula"
            else:
                continue
            for child in children(sub):
                if not isinstance(child, ast.Ref):
                    continue
                kind = self._kind(child)
                if kind is not None and kind != wanted:
                    raise self._error(
                        f"a {wanted} is needed here, but '{child.name}' is a {kind}", child.span
                    )

    def _kind(self, ref: ast.Ref) -> str | None:
        """ "term" or "formula" for what a name stands for; None if it is undefined."""
        seen: set[str] = set()
        while (
            ref.name in self.definitions
            and ref.name != self.bound_variable
            and ref.name not in self.parameters
            and ref.name not in seen
        ):
            seen.add(ref.name)
            body = self.definitions[ref.name]
            if not isinstance(body, ast.Ref):
                return "formula" if isinstance(body, ast.FORMULA_TYPES) else "term"
            ref = body
        if ref.name in seen:
            return None  # a cycle: reported when the definitions are bound
        known = (
            ref.name == self.bound_variable
            or ref.name in self.parameters
            or ref.name in self.state
            or ref.nullary_call
            or _post_base(ref.name, set(self.state)) is not None
        )
        return "term" if known else None

    def _reference(self, node: ast.Ref) -> ast.Node:
        name = node.name
        if name == self.bound_variable and not node.nullary_call:
            return ast.Var(name, False, None, node.span)
        if name in self.parameters:
            return ast.Param(name, False, node.span)
        if name in self.definitions:
            return self._definition(name, node)
        state = set(self.state)
        if not node.nullary_call and name in state:
            return ast.Var(name, False, None, node.span)
        base = _post_base(name, state)
        if base is not None:
            return ast.Var(base, True, None, node.span)
        witness = _WITNESS.match(name)
        if witness and witness["base"] in state:
            return ast.Var(witness["base"], False, int(witness["index"]), node.span)
        if node.nullary_call:
            return self._free_constant(node)
        if name.endswith("post") and len(name) > 4:
            raise self._error(
                f"post-state variable '{name}' has no pre-state counterpart "
                f"'{name[:-4]}': declare 'state {name[:-4]};'",
                node.span,
            )
        known = list(self.parameters) + self.state + list(self.definitions)
        error = self._undefined(name, node.span, known, "symbol")
        if difflib.get_close_matches(name, known, n=1):
            raise error
        # a monitor pasted from KeYmaera X writes its constants `S()`; bare, they need a home
        raise self._error(
            f"undefined symbol '{name}': declare it (`state {name};` for a "
            f"variable, `param {name} = VALUE;` for a constant) or write it "
            f"`{name}()`, a free constant that becomes an argument as in "
            "KeYmaera X's monitors",
            node.span,
        )

    def _free_constant(self, node: ast.Ref) -> ast.Param:
        """`A()` with no `param A`: a constant whose value is an argument (KeYmaera X's own
        generated monitors take the constants as a parameter record)."""
        name = node.name
        if self.bound_variable is not None:
            raise self._error(
                f"undefined parameter '{name}': a scaling function may use "
                f"declared parameters only (declare 'param {name} = ...;')",
                node.span,
            )
        if name in self.declared:
            kind, _ = self.declared[name]
            raise self._error(
                f"'{name}()' is a constant in KeYmaera X syntax, but '{name}' is "
                f"declared as a {kind}",
                node.span,
            )
        if name not in self.free_constants:
            self.free_constants.append(name)
        return ast.Param(name, True, node.span)

    def _definition(self, name: str, use: ast.Ref) -> ast.Node:
        key = (name, self.bound_variable)
        body = self.bound.get(key)
        if body is None:  # bound by `_bind_definitions_used_by` before any use
            raise AssertionError(f"definition {name} used before it was bound")
        return body

    def _bind_definitions_used_by(self, node: ast.Node) -> None:
        """Bind, bottom-up, every definition `node` reaches, so that each use is a lookup.

        Iterative depth-first search over the definitions' bodies: definition chains of any
        length need no recursion, and a cycle is reported with its path.
        """
        order: list[str] = []
        state: dict[str, str] = {}  # name -> "open" or "done"
        path: list[str] = []
        stack: list[tuple[str | None, list[tuple[str, ast.Span | None]], int]] = [
            (None, _definitions_in(node, self.definitions), 0)
        ]
        while stack:
            name, uses, index = stack.pop()
            if index < len(uses):
                stack.append((name, uses, index + 1))
                used, span = uses[index]
                if (used, self.bound_variable) in self.bound or state.get(used) == "done":
                    continue
                if state.get(used) == "open":
                    cycle = " -> ".join(path[path.index(used) :] + [used])
                    raise self._error(f"definition cycle: {cycle}", span)
                state[used] = "open"
                path.append(used)
                stack.append((used, _definitions_in(self.definitions[used], self.definitions), 0))
            elif name is not None:
                state[name] = "done"
                path.pop()
                order.append(name)
        for name in order:
            self.bound[(name, self.bound_variable)] = transform(
                self.definitions[name], self._bind_node
            )


# ------------------------------------------------------------------- helpers


class ImportRefused(Exception):
    """An `import` that names no `.mx` file inside the importing file's folder or the library."""


def find_import(name: str, importing_file: str) -> Path:
    """`import "name";` reads `name` beside the importing file (or below it), else the shipped
    library's file of that name. Only `.mx` files (and those of a registered front end), only
    relative paths that stay inside the importing file's folder, also after following symbolic
    links."""
    relative = Path(name)
    if relative.suffix != ".mx" and front_end_for(relative) is None:
        raise ImportRefused(f"cannot import '{name}': only {readable()} can be imported")
    if relative.is_absolute() or ".." in relative.parts or not relative.parts:
        raise ImportRefused(
            f"cannot import '{name}': an import is a path relative to the "
            "importing file, inside its folder"
        )
    folders = [LIBRARY]
    if not importing_file.startswith("<"):
        folders.insert(0, _resolved(importing_file).parent)
    for folder in folders:
        try:
            candidate = (folder / relative).resolve()
            inside = candidate.is_relative_to(folder.resolve())
            found = candidate.is_file()
        except (OSError, ValueError) as error:  # a NUL byte, a path too long, a loop
            raise ImportRefused(f"cannot import '{name}': {error}") from None
        if not inside:
            raise ImportRefused(
                f"cannot import '{name}': it leads outside {folder} (a symbolic link)"
            )
        if found:
            return candidate
    looked = " and ".join(str(f) for f in folders[:-1]) or "nowhere else"
    raise ImportRefused(f"cannot find '{name}' (looked in {looked} and the dlreward library)")


def _resolved(path: str) -> Path:
    try:
        return Path(path).resolve()
    except (OSError, RuntimeError, ValueError):
        return Path(path).absolute()


def _post_base(name: str, states: set[str]) -> str | None:
    """The state variable x when `name` is KeYmaera X's `xpost`, else None."""
    if name.endswith("post") and name[:-4] in states:
        return name[:-4]
    return None


def _definitions_in(
    node: ast.Node, definitions: dict[str, ast.Node]
) -> list[tuple[str, ast.Span | None]]:
    """(name, span) of the definitions referenced in `node`, in order of first use."""
    found: dict[str, ast.Span | None] = {}
    for sub in walk(node):
        if isinstance(sub, ast.Ref) and sub.name in definitions and sub.name not in found:
            found[sub.name] = sub.span
    return list(found.items())


def _monitor_of(safety: ast.SafetyExpr) -> str:
    while not isinstance(safety, ast.QOf):
        assert not isinstance(safety, ast.SafetyRef)  # resolved: no references left
        safety = safety.operand
    return safety.monitor


def _number_atoms(
    formula: ast.Formula, sources: dict[str, str]
) -> tuple[ast.Formula, tuple[str, ...]]:
    """Give every comparison occurrence an id in source order; return the formula and the
    atom texts. Each occurrence of a shared formula definition is an atom of its own."""
    atoms: list[str] = []

    def number(node: ast.Node, children: tuple[ast.Node, ...]) -> ast.Node | None:
        if isinstance(node, ast.Compare):
            span = node.span
            text = sources.get(span.file, "")[span.start : span.end] if span else ""
            atoms.append(" ".join(text.split()))
            return replace(node, atom_id=len(atoms) - 1)
        return None

    numbered = transform(formula, number, leaves=ast.TERM_TYPES, shared=False)
    assert isinstance(numbered, ast.FORMULA_TYPES)  # numbering keeps every node's kind
    return numbered, tuple(atoms)


def _span_of(node: ast.Node) -> ast.Span | None:
    """Where `node` was written (None for a node without a span, as `Atom`)."""
    span: ast.Span | None = getattr(node, "span", None)
    return span
