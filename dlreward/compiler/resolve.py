"""Pass 2, resolve: `Program` -> `Model`, the checked, name-free description of a file.

Entry point: `resolve(program, parameters=None)`. It follows `import`s, binds every name (state
variable, parameter, definition, monitor, scaling function, safety reward), expands definitions
(like `S` in formula (1)), numbers the atoms of every monitor, evaluates parameter values and
reward options, and reports every user error with its position: undefined or twice-declared
names, a term where a formula belongs, post-state variables without a pre-state counterpart.
"""

from __future__ import annotations

import difflib
import keyword
import math
from dataclasses import dataclass, field, replace
from functools import singledispatchmethod
from pathlib import Path
from typing import Optional

from . import ast
from .errors import MxError, error_at
from .parse import parse

LIBRARY = Path(__file__).resolve().parent.parent / "library"

_REWARD_OPTIONS = {"logical_constraint": {"delta": None}, "potential_shaping": {"gamma": 1.0}}


@dataclass(frozen=True)
class Monitor:
    """A resolved monitor: its formula with numbered atoms and its argument lists."""

    name: str
    formula: ast.Formula
    atoms: tuple  # atom_id -> source text
    pre: tuple  # pre-state variables (s0) used, in `state` order
    post: tuple  # post-state variables (s1) used, in `state` order
    parameters: tuple  # parameters used, in declaration order
    span: Optional[ast.Span] = field(default=None, compare=False)

    @property
    def arguments(self) -> tuple:
        """Argument names of the generated functions: pre-state, then post-state (`xpost`)."""
        return self.pre + tuple(name + "post" for name in self.post)


@dataclass(frozen=True)
class Reward:
    kind: str  # "logical_constraint" | "potential_shaping"
    name: str
    safety: ast.SafetyExpr  # resolved: SafetyRefs replaced by their definitions
    monitor: str  # the monitor whose verdict decides Def. 3's branch
    options: dict = field(compare=False)
    span: Optional[ast.Span] = field(default=None, compare=False)


@dataclass(frozen=True)
class Model:
    """Everything the later passes need, with no names left to look up."""

    file: str
    source: str
    parameters: dict  # name -> float, declaration order
    state: tuple
    monitors: dict  # name -> Monitor
    scalings: dict  # name -> ScalingFunction (terms resolved; its variable is a Var)
    safeties: dict  # name -> resolved SafetyExpr
    rewards: dict  # name -> Reward
    tolerance: Optional[float]


def resolve(program: ast.Program, parameters: Optional[dict] = None) -> Model:
    """Check and bind the names of `program`; `parameters` overrides declared defaults."""
    return _Resolver(program, parameters or {}).model()


class _Resolver:
    def __init__(self, program: ast.Program, overrides: dict):
        self.program = program
        self.sources = {program.file: program.source}
        self.overrides = dict(overrides)
        self.declared: dict = {}  # name -> (kind, span)
        self.parameters: dict = {}
        self.state: list = []
        self.definitions: dict = {}
        self.monitors: dict = {}
        self.scalings: dict = {}
        self.safeties: dict = {}
        self.rewards: dict = {}
        self.tolerance: Optional[float] = None
        self.bound_variable: Optional[str] = None  # inside a scaling function
        self.expanding: list = []  # definitions being expanded, for cycle errors

    # ------------------------------------------------------------------ driver
    def model(self) -> Model:
        self._declarations(self.program, ())
        unknown = sorted(set(self.overrides) - set(self.parameters))
        if unknown:
            raise MxError(f"{self.program.file}: unknown parameter(s) {', '.join(unknown)}; "
                          f"declared: {', '.join(self.parameters) or 'none'}")
        return Model(self.program.file, self.program.source, dict(self.parameters),
                     tuple(self.state), self.monitors, self.scalings, self.safeties,
                     self.rewards, self.tolerance)

    def _declarations(self, program: ast.Program, importing: tuple):
        for decl in program.declarations:
            getattr(self, "_decl_" + decl.kind)(decl, program, importing)

    def _error(self, message: str, span: Optional[ast.Span]) -> MxError:
        source = self.sources.get(span.file, "") if span else ""
        return error_at(message, span, source)

    def _declare(self, name: str, kind: str, span: ast.Span):
        if keyword.iskeyword(name) or name.startswith("_"):
            raise self._error(f"'{name}' cannot be used as a name (Python keyword or "
                              "leading underscore)", span)
        if name in self.declared:
            first_kind, first = self.declared[name]
            where = f"{first.file}:{first.line}:{first.column}" if first else "elsewhere"
            raise self._error(f"'{name}' is declared twice (first as {first_kind} at {where})",
                              span)
        self.declared[name] = (kind, span)

    # ------------------------------------------------------------ declarations
    def _decl_import(self, decl, program, importing):
        path = find_import(decl.name, program.file)
        if path is None:
            raise self._error(f"cannot find '{decl.name}' (looked in "
                              f"{Path(program.file).parent} and the dlreward library)",
                              decl.span)
        key = str(path.resolve())
        if key in importing:
            raise self._error(f"circular import of '{decl.name}'", decl.span)
        if key in self.sources:
            return  # imported before: its names are already declared
        text = path.read_text(encoding="utf-8")
        self.sources[key] = text
        self._declarations(parse(text, key), importing + (key,))

    def _decl_param(self, decl, program, importing):
        self._declare(decl.name, "parameter", decl.span)
        value = self.constant(decl.value, f"parameter {decl.name}")
        self.parameters[decl.name] = float(self.overrides.get(decl.name, value))

    def _decl_state(self, decl, program, importing):
        for name, span in decl.value:
            self._declare(name, "state variable", span)
            self.state.append(name)

    def _decl_def(self, decl, program, importing):
        self._declare(decl.name, "definition", decl.span)
        self.definitions[decl.name] = decl.value

    def _decl_tolerance(self, decl, program, importing):
        if self.tolerance is not None:
            raise self._error("the equality tolerance is declared twice", decl.span)
        value = self.constant(decl.value, "the tolerance")
        if not value >= 0:
            raise self._error(f"the tolerance must be >= 0, got {value}", decl.span)
        self.tolerance = value

    def _decl_monitor(self, decl, program, importing):
        self._declare(decl.name, "monitor", decl.span)
        formula = self.formula(decl.value)
        formula, atoms = _number_atoms(formula, self.sources)
        used = free_symbols(formula)
        pre = tuple(n for n in self.state if (n, False) in used)
        post = tuple(n for n in self.state if (n, True) in used)
        params = tuple(n for n in self.parameters if (n, None) in used)
        self.monitors[decl.name] = Monitor(decl.name, formula, atoms, pre, post, params,
                                           decl.span)

    def _decl_scaling(self, decl, program, importing):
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
            raise self._error(f"scaling function {decl.name} needs a last case 'otherwise' "
                              "so that it is defined for every r", pieces[-1].span)
        self.scalings[decl.name] = replace(function, pieces=tuple(pieces))

    def _decl_safety(self, decl, program, importing):
        self._declare(decl.name, "safety reward", decl.span)
        self.safeties[decl.name] = self.safety(decl.value)

    def _decl_reward(self, decl, program, importing):
        self._declare(decl.name, "reward", decl.span)
        reward: ast.RewardDecl = decl.value
        allowed = _REWARD_OPTIONS[reward.kind]
        options = dict(allowed)
        for name, value, span in reward.options:
            if name not in allowed:
                raise self._error(f"{reward.kind} has no option '{name}'; options: "
                                  + ", ".join(allowed), span)
            options[name] = self.constant(value, f"option {name}")
        safety = self.safety(reward.safety)
        self.rewards[decl.name] = Reward(reward.kind, decl.name, safety,
                                         _monitor_of(safety), options, decl.span)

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
        rules = tuple(self._rule(rule) for rule in expr.rules)
        return replace(expr, operand=self.safety(expr.operand), rules=rules)

    def _rule(self, rule: ast.ScaleRule) -> ast.ScaleRule:
        self._scaling_name(rule.scaling, rule.span)
        if rule.target is not None:
            return replace(rule, target=self.term(rule.target))
        arguments = set(self.state) | {name + "post" for name in self.state}
        for name in sorted(rule.variables):
            if name not in arguments:
                raise self._undefined(name, rule.span, self.state, "state variable")
        return rule

    def _scaling_name(self, name: str, span):
        if name not in self.scalings:
            raise self._undefined(name, span, self.scalings, "scaling function")

    # ------------------------------------------------------------ terms/formulas
    def _undefined(self, name, span, candidates, what) -> MxError:
        close = difflib.get_close_matches(name, list(candidates), n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        return self._error(f"undefined {what} '{name}'{hint}", span)

    def constant(self, term: ast.Term, role: str) -> float:
        """Evaluate a constant expression of numbers and parameters."""
        value = _evaluate(self.term(term), self.parameters)
        if value is None:
            raise self._error(f"{role} must be a constant (numbers and parameters only)",
                              term.span)
        if not math.isfinite(value):
            raise self._error(f"{role} evaluates to {value}", term.span)
        return value

    # The errors point at the text as written here: for a definition, its use, not its body.
    def term(self, node):
        bound = self._bind(node)
        if isinstance(bound, ast.FORMULA_TYPES):
            raise self._error(f"a term is needed here, but {self._what(node)} is a formula",
                              node.span)
        return bound

    def formula(self, node):
        bound = self._bind(node)
        if isinstance(bound, ast.TERM_TYPES):
            raise self._error(f"a formula is needed here, but {self._what(node)} is a term",
                              node.span)
        return bound

    def _what(self, node) -> str:
        return f"'{node.name}'" if isinstance(node, ast.Ref) else "this"

    @singledispatchmethod
    def _bind(self, node):
        raise TypeError(f"cannot resolve {type(node).__name__}")

    @_bind.register
    def _(self, node: ast.Num):
        return node

    @_bind.register
    def _(self, node: ast.Truth):
        return node

    @_bind.register
    def _(self, node: ast.Var):  # written `x+`
        if node.name not in self.state:
            raise self._error(f"post-state variable '{node.name}+' has no pre-state "
                              f"counterpart: declare 'state {node.name};'", node.span)
        return node

    @_bind.register
    def _(self, node: ast.Ref):
        name = node.name
        if name == self.bound_variable:
            return ast.Var(name, False, node.span)
        if name in self.parameters:
            return ast.Param(name, node.span)
        if node.nullary_call:
            raise self._undefined(name, node.span, self.parameters, "parameter")
        if name in self.state:
            return ast.Var(name, False, node.span)
        if name in self.definitions:
            return self._expand(name, node.span)
        if name.endswith("post") and len(name) > 4:
            base = name[:-4]
            if base in self.state:
                return ast.Var(base, True, node.span)
            raise self._error(f"post-state variable '{name}' has no pre-state counterpart "
                              f"'{base}': declare 'state {base};'", node.span)
        known = list(self.parameters) + self.state + list(self.definitions)
        raise self._undefined(name, node.span, known, "symbol")

    def _expand(self, name: str, span):
        if name in self.expanding:
            cycle = " -> ".join(self.expanding + [name])
            raise self._error(f"definition cycle: {cycle}", span)
        self.expanding.append(name)
        try:
            return self._bind(self.definitions[name])
        finally:
            self.expanding.pop()

    @_bind.register
    def _(self, node: ast.Neg):
        return replace(node, operand=self.term(node.operand))

    @_bind.register
    def _(self, node: ast.BinOp):
        return replace(node, left=self.term(node.left), right=self.term(node.right))

    @_bind.register
    def _(self, node: ast.Call):
        return replace(node, args=tuple(self.term(a) for a in node.args))

    @_bind.register
    def _(self, node: ast.Compare):
        return replace(node, left=self.term(node.left), right=self.term(node.right))

    @_bind.register
    def _(self, node: ast.Not):
        return replace(node, operand=self.formula(node.operand))

    @_bind.register
    def _(self, node: ast.And):
        return replace(node, parts=tuple(self.formula(p) for p in node.parts))

    @_bind.register
    def _(self, node: ast.Or):
        return replace(node, parts=tuple(self.formula(p) for p in node.parts))

    @_bind.register
    def _(self, node: ast.Implies):
        return replace(node, left=self.formula(node.left), right=self.formula(node.right))

    @_bind.register
    def _(self, node: ast.Iff):
        return replace(node, left=self.formula(node.left), right=self.formula(node.right))


# ------------------------------------------------------------------- helpers


def find_import(name: str, importing_file: str) -> Optional[Path]:
    """`import "name";` reads the file beside the importing one, else the shipped library's."""
    for folder in (Path(importing_file).parent, LIBRARY):
        if (folder / name).is_file():
            return folder / name
    return None


def _monitor_of(safety: ast.SafetyExpr) -> str:
    while not isinstance(safety, ast.QOf):
        safety = safety.operand
    return safety.monitor


def _number_atoms(formula, sources: dict):
    """Give every comparison an id in source order; return the formula and the atom texts."""
    atoms = []

    def walk(node):
        if isinstance(node, ast.Compare):
            span = node.span
            text = sources.get(span.file, "")[span.start:span.end] if span else ""
            atoms.append(" ".join(text.split()))
            return replace(node, atom_id=len(atoms) - 1)
        if isinstance(node, (ast.And, ast.Or)):
            return replace(node, parts=tuple(walk(p) for p in node.parts))
        if isinstance(node, ast.Not):
            return replace(node, operand=walk(node.operand))
        if isinstance(node, (ast.Implies, ast.Iff)):
            return replace(node, left=walk(node.left), right=walk(node.right))
        return node

    return walk(formula), tuple(atoms)


def free_symbols(node) -> set:
    """{(var, post)} for state variables and {(param, None)} for parameters under `node`."""
    found = set()

    def walk(n):
        if isinstance(n, ast.Var):
            found.add((n.name, n.post))
        elif isinstance(n, ast.Param):
            found.add((n.name, None))
        elif hasattr(n, "__dataclass_fields__"):
            for name in n.__dataclass_fields__:
                value = getattr(n, name)
                for child in value if isinstance(value, tuple) else (value,):
                    if hasattr(child, "__dataclass_fields__"):
                        walk(child)

    walk(node)
    return found


def free_variables(term) -> frozenset:
    """FV(f) of Def. 5: the state variables (pre and post) of a term, by name."""
    return frozenset(name for name, post in free_symbols(term) if post is not None)


def _evaluate(term, parameters: dict) -> Optional[float]:
    """Value of a constant term, or None if it mentions a variable."""
    from .terms import evaluate  # the numeric semantics of terms lives in one place

    try:
        return evaluate(term, parameters, {})
    except KeyError:
        return None
