"""Bind the names of a KeYmaera X entry and expand its definitions.

Entry point: `resolve_entry(entry) -> Resolved`. Program variables become `Var`s; constants
become `Param`s (with a value where the definition gives a closed one: `Real b = 2;`, free
otherwise); applications of defined functions and predicates, nullary definitions over other
constants or variables (`Real Fr() = ms*cr;`), and program constants (`ctrl;`), are replaced by
their bodies with the parameters substituted. `import kyx.math.{abs, sqrt};` brings KeYmaera X's
library functions: those with a closed form in `.mx` (abs, min, max, exp, sqrt; div
as `/`, e as exp(1)) become it, the others (sin, cos, pi, ...) are refused where they are used.
What KeYmaera X leaves uninterpreted (a function with arguments but no body) has no meaning for
a monitor and is an error, as is an unknown name, and so is an assignment to a constant (as in
KeYmaera X, a bound name must be a program variable).
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass, field

from ..compiler.errors import MxError, error_at
from ..compiler.language import ast
from ..compiler.language.functions import FUNCTIONS
from ..compiler.language.terms import float_value
from ..compiler.language.traversal import children, transform, walk, with_children
from . import dl

# KeYmaera X's library kyx.math: its arity and what each function is in `.mx` terms. The
# built-ins KeYmaera X has (functions.py) are themselves; div and e are spelled otherwise.
MakeTerm = Callable[[tuple[ast.Term, ...], ast.Span | None], ast.Term]


def _call_of(name: str) -> MakeTerm:
    return lambda args, span: ast.Call(name, args, span)


MATH: dict[str, tuple[int, MakeTerm]] = {
    name: (function.keymaerax, _call_of(name))
    for name, function in FUNCTIONS.items()
    if function.keymaerax is not None
}
MATH["div"] = (2, lambda args, span: ast.BinOp("/", args[0], args[1], span))
MATH["e"] = (0, lambda args, span: ast.Call("exp", (ast.Num(1.0, "1"),), span))


@dataclass(frozen=True)
class Resolved:
    """An entry with every name bound: the problem, the programs of its definitions, the
    constants with values (`param`s) and those without, in declaration order."""

    entry: dl.Entry
    problem: ast.Node
    programs: dict  # HP name -> resolved program
    parameters: dict  # constant -> value
    free_constants: tuple
    variables: tuple
    definitions: dict = field(default_factory=dict)


def resolve_entry(entry: dl.Entry) -> Resolved:
    return _Resolver(entry).resolved()


def bind_in(entry: dl.Entry, node):
    """`node`, a term or formula of `entry` (a definition's body), with its names bound as
    `resolve_entry` binds them."""
    return _Resolver(entry).bind(node, {})


class _Resolver:
    def __init__(self, entry: dl.Entry):
        self.entry = entry
        self.definitions = entry.definitions
        self.variables = set(entry.variables)
        self.parameters: dict = {}
        self.expanding: list = []
        # As KeYmaera X elaborates, an undeclared name that a program assigns or evolves is a
        # program variable. In a KeYmaera 3 problem file (no ArchiveEntry) `x` and `x()` are
        # different symbols and any undeclared name is a variable (`x`) or a constant (`x()`);
        # in an archive an undeclared name that nothing binds is refused (a misspelling).
        self.lax = entry.kind == "problem"
        self.variables |= _bound_names(entry) - (set() if self.lax else set(entry.definitions))

    def error(self, message, span) -> MxError:
        return error_at(message, span, self.entry.source)

    def resolved(self) -> Resolved:
        for name, definition in self.definitions.items():
            if name in entry_variables(self.entry) and not (
                self.lax and definition.kind == "constant"
            ):
                raise self.error(
                    f"'{name}' is both a program variable and a definition", definition.span
                )
        for name, definition in self.definitions.items():
            if self._nullary_value(definition):
                value = self.value_of(definition)
                if value is not None:
                    self.parameters[name] = value
        if self.entry.problem is None:
            message = f"entry '{self.entry.name}' has no Problem (nothing to monitor)"
            if self.entry.span is None:
                raise MxError(f"{self.entry.file}: {message}")
            raise self.error(message, self.entry.span)
        problem = self.bind(self.entry.problem, {})
        programs = {
            name: self.bind(d.body, {})
            for name, d in self.definitions.items()
            if d.kind == "program"
        }
        free = tuple(
            name
            for name, d in self.definitions.items()
            if d.kind in ("constant", "function") and not d.parameters and d.body is None
        )
        variables = tuple(self.entry.variables)
        for root in [problem, *programs.values()]:  # the undeclared ones, in order of use
            for node in walk(root):
                if (
                    isinstance(node, ast.Var)
                    and node.name not in variables
                    and (node.name in self.variables or self.lax)
                ):
                    variables += (node.name,)
        return Resolved(
            self.entry,
            problem,
            programs,
            dict(self.parameters),
            free,
            variables,
            dict(self.definitions),
        )

    @staticmethod
    def _nullary_value(definition) -> bool:
        return (
            definition.kind in ("constant", "function")
            and not definition.parameters
            and definition.body is not None
        )

    def value_of(self, definition):
        """The value of a nullary definition whose body is closed (numbers and constants with
        values); None if it reads a free constant or a variable (then it is expanded where it
        is used, as KeYmaera X expands definitions)."""
        term = self.expand(definition, (), definition.span, inline=True)
        if any(isinstance(n, ast.Var) or isinstance(n, ast.Param) for n in walk(term)):
            return None
        try:
            return float(float_value(term, {}, {}))
        except (ValueError, ZeroDivisionError, OverflowError, TypeError) as error:
            raise self.error(
                f"the value of {definition.name} is not a number", definition.span
            ) from error

    def bind(self, node, arguments: dict, inline: bool = False):
        """`node` with names bound; `arguments` maps a function's parameters (and the
        variables of the quantifiers around `node`) to terms. With `inline`, every nullary
        definition is expanded (to compute values)."""
        if any(isinstance(n, dl.Quantifier) for n in walk(node)):
            return self._bind_scoped(node, arguments, inline)
        return transform(
            node, lambda current, children: self._rewrite(current, children, arguments, inline)
        )

    def _bind_scoped(self, root, arguments: dict, inline: bool):
        """Top-down through the quantifiers, whose variables are bound in their bodies, then
        bottom-up as `bind`'s transform: one explicit stack, so that the depth a quantifier
        stands at is not bounded by Python's recursion limit."""
        values: list = []
        stack = [(root, arguments, False)]
        while stack:
            node, scope, ready = stack.pop()
            if isinstance(node, dl.Quantifier):
                if not ready:
                    inner = dict(scope)
                    inner[node.variable] = ast.Var(node.variable, False, None, node.span)
                    stack += [(node, scope, True), (node.body, inner, False)]
                    continue
                values.append(dl.Quantifier(node.kind, node.variable, values.pop(), node.span))
                continue
            kids = children(node)
            if kids and not ready:
                stack.append((node, scope, True))
                stack.extend((kid, scope, False) for kid in reversed(kids))
                continue
            new = tuple(values[len(values) - len(kids) :]) if kids else ()
            del values[len(values) - len(kids) :]
            rebuilt = with_children(node, new)
            replacement = self._rewrite(rebuilt, new, scope, inline)
            values.append(rebuilt if replacement is None else replacement)
        return values[0]

    def _rewrite(self, current, children, arguments: dict, inline: bool):
        if isinstance(current, ast.Ref):
            return self.reference(current, arguments, inline)
        if isinstance(current, dl.Apply):
            return self.apply(current, tuple(current.args), inline)
        if isinstance(current, dl.ProgramConst):
            return self.program(current)
        if isinstance(current, (dl.Assign, dl.AssignAny)):
            self.check_bound(current.variable, current.span)
        elif isinstance(current, dl.ODE):
            for variable in current.variables:
                self.check_bound(variable, current.span)
        return None

    def check_bound(self, name: str, span) -> None:
        """Only a program variable may be assigned or evolve (KeYmaera X refuses to elaborate
        a bound name to a constant)."""
        if name in self.variables:
            return
        if name in self.definitions:
            raise self.error(
                f"'{name}' is a constant of the Definitions, so the program cannot "
                f"change it: declare it in ProgramVariables instead",
                span,
            )
        raise self.error(
            f"the program changes '{name}', which is no program variable: "
            "declare it in ProgramVariables",
            span,
        )

    def reference(self, ref: ast.Ref, arguments: dict, inline: bool = False):
        name = ref.name
        if name in arguments and not ref.nullary_call:
            return arguments[name]
        if name in self.variables and not ref.nullary_call:
            return ast.Var(name, False, None, ref.span)
        definition = self.definitions.get(name)
        if (
            definition is not None
            and definition.kind in ("constant", "function")
            and not definition.parameters
        ):
            if definition.body is not None and (inline or name not in self.parameters):
                return self.expand(definition, (), ref.span, inline)
            return ast.Param(name, definition.body is None, ref.span)
        if definition is not None and definition.kind == "predicate" and not definition.parameters:
            if definition.body is None:
                raise self.error(
                    f"predicate {name} has no definition: a monitor needs its "
                    f"body (`Bool {name}() <-> ...;`)",
                    ref.span,
                )
            return self.expand(definition, (), ref.span, inline)
        if definition is not None and definition.kind in ("import", "implicit", "interpreted"):
            return self.library(definition, (), ref.span)
        if name in self.variables:  # `x()` for a program variable
            raise self.error(
                f"'{name}' is a program variable, written {name} (not {name}())", ref.span
            )
        if self.lax and not name.startswith(".") and name != "__________":
            return (
                ast.Param(name, True, ref.span)
                if ref.nullary_call
                else ast.Var(name, False, None, ref.span)
            )
        if name == "__________":
            raise self.error(
                "an exercise's blank __________: fill it in to monitor the model", ref.span
            )
        if name.startswith("."):
            raise self.error(
                f"a dot term ({name}) belongs to KeYmaera X's definitions of "
                "library functions: a model cannot be monitored through it",
                ref.span,
            )
        known = list(self.variables) + list(self.definitions)
        close = difflib.get_close_matches(name, known, n=1)
        hint = (
            f"; did you mean '{close[0]}'?"
            if close
            else ("; declare it in ProgramVariables or Definitions")
        )
        raise self.error(f"undefined symbol '{name}'{hint}", ref.span)

    def apply(self, node: dl.Apply, arguments: tuple, inline: bool = False):
        if node.name == "'":
            raise self.error(
                "a differential symbol x' has no value in a monitor (it belongs "
                "to ODEs and differential invariants)",
                node.span,
            )
        definition = self.definitions.get(node.name)
        if definition is not None and definition.kind in ("import", "implicit", "interpreted"):
            return self.library(definition, arguments, node.span)
        if (
            node.name == "Abs"
            and len(arguments) == 1
            and (definition is None or definition.body is None)
        ):
            return ast.Call("abs", tuple(arguments), node.span)  # KeYmaera 3's spelling
        if definition is None or definition.kind not in ("function", "predicate"):
            if node.name in self.variables:
                raise self.error(f"'{node.name}' is a program variable, not a function", node.span)
            raise self.error(
                f"undefined function '{node.name}' (declare it in Definitions: "
                f"`Real {node.name}(Real x) = (...);`)",
                node.span,
            )
        if len(definition.parameters) != len(arguments):
            raise self.error(
                f"{node.name} takes {len(definition.parameters)} argument(s), got {len(arguments)}",
                node.span,
            )
        if definition.body is None:
            example = (
                f"Real {node.name}(Real x) = (...);"
                if definition.kind == "function"
                else f"Bool {node.name}(Real x) <-> (...);"
            )
            raise self.error(
                f"{definition.kind} {node.name} has no definition: a monitor "
                f"needs its body (`{example}`); KeYmaera X leaves it "
                "uninterpreted",
                node.span,
            )
        return self.expand(definition, arguments, node.span, inline)

    def library(self, definition: dl.Definition, arguments: tuple, span):
        name = definition.name
        if definition.kind == "import" and name in MATH:
            arity, meaning = MATH[name]
            if arity != len(arguments):
                raise self.error(f"{name} takes {arity} argument(s), got {len(arguments)}", span)
            return meaning(tuple(arguments), span)
        if definition.kind == "implicit":
            raise self.error(
                f"'{name}' is defined implicitly, as the solution of an ODE: a "
                "monitor needs a closed form (refuse it or replace it by a "
                "definition `Real f(Real x) = (...);`)",
                span,
            )
        library = definition.parameters[0] if definition.kind == "import" else "a library"
        raise self.error(
            f"'{name}' of {library} has no closed form a monitor can evaluate "
            "(available: " + ", ".join(sorted(MATH)) + ")",
            span,
        )

    def expand(self, definition: dl.Definition, arguments: tuple, span, inline: bool = False):
        if definition.name in self.expanding:
            cycle = " -> ".join(self.expanding + [definition.name])
            raise self.error(f"definition cycle: {cycle}", span)
        self.expanding.append(definition.name)
        try:
            return self.bind(
                definition.body, dict(zip(definition.parameters, arguments, strict=True)), inline
            )
        finally:
            self.expanding.pop()

    def program(self, node: dl.ProgramConst):
        definition = self.definitions.get(node.name)
        if definition is None or definition.kind != "program":
            if node.name in self.variables or definition is not None:
                declared = "program variable" if definition is None else definition.kind
                raise self.error(
                    f"'{node.name}' is used as a program ({node.name};) but it is "
                    f"declared as a {declared}",
                    node.span,
                )
            raise self.error(
                f"undefined program '{node.name}' (define it: `HP {node.name} ::= {{ ... }};`)",
                node.span,
            )
        return self.expand(definition, (), node.span)


def entry_variables(entry: dl.Entry) -> set:
    return set(entry.variables)


def _bound_names(entry: dl.Entry) -> set:
    """The names a KeYmaera 3 problem's programs assign or evolve."""
    found = set()
    roots = [entry.problem] + [d.body for d in entry.definitions.values() if d.kind == "program"]
    for root in roots:
        if root is None:
            continue
        for node in walk(root):
            if isinstance(node, (dl.Assign, dl.AssignAny)):
                found.add(node.variable)
            elif isinstance(node, dl.ODE):
                found.update(node.variables)
    return found
