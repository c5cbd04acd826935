"""Bind the names of a KeYmaera X entry and expand its definitions.

Entry point: `resolve_entry(entry) -> Resolved`. Program variables become `Var`s; constants
become `Param`s (with a value where the definition gives one: `Real b = 2;`, free otherwise);
applications of defined functions and predicates, and program constants (`ctrl;`), are replaced
by their bodies with the parameters substituted. What KeYmaera X leaves uninterpreted (a function
with arguments but no body) has no meaning for a monitor and is an error, as is an unknown name.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field

from ..compiler import ast
from ..compiler.errors import MxError, error_at
from ..compiler.terms import evaluate
from ..compiler.traversal import transform, walk
from . import dl


@dataclass(frozen=True)
class Resolved:
    """An entry with every name bound: the problem, the programs of its definitions, the
    constants with values (`param`s) and those without, in declaration order."""

    entry: dl.Entry
    problem: object
    programs: dict  # HP name -> resolved program
    parameters: dict  # constant -> value
    free_constants: tuple
    variables: tuple
    definitions: dict = field(default_factory=dict)


def resolve_entry(entry: dl.Entry) -> Resolved:
    return _Resolver(entry).resolved()


class _Resolver:
    def __init__(self, entry: dl.Entry):
        self.entry = entry
        self.definitions = entry.definitions
        self.variables = set(entry.variables)
        self.parameters: dict = {}
        self.expanding: list = []
        self.cache: dict = {}

    def error(self, message, span) -> MxError:
        return error_at(message, span, self.entry.source)

    def resolved(self) -> Resolved:
        for name, definition in self.definitions.items():
            if name in self.variables:
                raise self.error(f"'{name}' is both a program variable and a definition",
                                 definition.span)
            if definition.kind in ("constant", "function") and not definition.parameters \
                    and definition.body is not None:
                value = evaluate(self.bind(definition.body, {}), self.parameters, {})
                self.parameters[name] = float(value)
        if self.entry.problem is None:
            raise MxError(f"{self.entry.file}: entry '{self.entry.name}' has no Problem")
        problem = self.bind(self.entry.problem, {})
        programs = {name: self.bind(d.body, {}) for name, d in self.definitions.items()
                    if d.kind == "program"}
        free = tuple(name for name, d in self.definitions.items()
                     if d.kind in ("constant", "function") and not d.parameters
                     and d.body is None)
        return Resolved(self.entry, problem, programs, dict(self.parameters), free,
                        self.entry.variables, dict(self.definitions))

    def bind(self, node, arguments: dict):
        """`node` with names bound; `arguments` maps a function's parameters to terms."""

        def rewrite(current, children):
            if isinstance(current, ast.Ref):
                return self.reference(current, arguments)
            if isinstance(current, dl.Apply):
                return self.apply(current, children)
            if isinstance(current, dl.ProgramConst):
                return self.program(current)
            return None

        return transform(node, rewrite)

    def reference(self, ref: ast.Ref, arguments: dict):
        name = ref.name
        if name in arguments and not ref.nullary_call:
            return arguments[name]
        if name in self.variables and not ref.nullary_call:
            return ast.Var(name, False, None, ref.span)
        definition = self.definitions.get(name)
        if definition is not None and definition.kind in ("constant", "function") and \
                not definition.parameters:
            return ast.Param(name, definition.body is None, ref.span)
        if definition is not None and definition.kind == "predicate" and \
                not definition.parameters:
            return self.expand(definition, (), ref.span)
        known = list(self.variables) + list(self.definitions)
        close = difflib.get_close_matches(name, known, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise self.error(f"undefined symbol '{name}'{hint}", ref.span)

    def apply(self, node: dl.Apply, arguments: tuple):
        definition = self.definitions.get(node.name)
        if definition is None or definition.kind not in ("function", "predicate"):
            raise self.error(f"undefined function '{node.name}'", node.span)
        if len(definition.parameters) != len(arguments):
            raise self.error(f"{node.name} takes {len(definition.parameters)} argument(s), "
                             f"got {len(arguments)}", node.span)
        if definition.body is None:
            raise self.error(f"function {node.name} has no definition: a monitor needs its "
                             "body (`Real f(Real x) = (...);`)", node.span)
        return self.expand(definition, arguments, node.span)

    def expand(self, definition: dl.Definition, arguments: tuple, span):
        if definition.name in self.expanding:
            cycle = " -> ".join(self.expanding + [definition.name])
            raise self.error(f"definition cycle: {cycle}", span)
        self.expanding.append(definition.name)
        try:
            return self.bind(definition.body, dict(zip(definition.parameters, arguments)))
        finally:
            self.expanding.pop()

    def program(self, node: dl.ProgramConst):
        definition = self.definitions.get(node.name)
        if definition is None or definition.kind != "program":
            raise self.error(f"undefined program '{node.name}'", node.span)
        return self.expand(definition, (), node.span)


def variables_of(node) -> set:
    return {n.name for n in walk(node) if isinstance(n, ast.Var)}
