"""Parse KeYmaera X archives (`.kyx`) and the older `.key`/`.kyx` problem files.

Entry point: `parse_archive(text, filename) -> list[Entry]`. The grammar is
`grammars/kyx.lark`; as in the `.mx` front end, the transformer runs inside the LALR parser and
errors carry file, line, column and a caret. Names are left unresolved (`Ref`): whether `x` is
a program variable, a constant or a definition is decided by `resolve_entry`.
"""

from __future__ import annotations

import functools
from pathlib import Path

from lark import Lark, Token

from ..compiler import ast
from ..compiler.errors import MxError
from ..compiler.parse import FormulaBuilder, grammar_text, run_parser
from . import dl


@functools.lru_cache(maxsize=1)
def _parser() -> Lark:
    return Lark(grammar_text("kyx.lark"), parser="lalr", lexer="contextual",
                maybe_placeholders=False, transformer=_Builder())


def parse_archive(text: str, filename: str = "<string>") -> list:
    """The entries of a KeYmaera X file; an older-style file (no `ArchiveEntry`) is one entry
    named after the file. Raises `MxError` with a position on a syntax error."""
    tree = run_parser(_parser(), text, filename)
    entries, loose, shared = [], [], {}
    for item in tree.children:
        if isinstance(item, dl.Entry):
            entries.append(item)
        elif isinstance(item, dict):  # SharedDefinitions
            shared.update(item)
        else:
            loose.append(item)
    if loose:
        entries.insert(0, _entry_of(Path(filename).stem, "problem", loose, None))
    entries = [_with_shared(e, shared, filename, text) for e in entries]
    if not entries:
        raise MxError(f"{filename}: no ArchiveEntry and no Problem")
    return entries


def _with_shared(entry: dl.Entry, shared: dict, filename: str, text: str) -> dl.Entry:
    definitions = dict(shared)
    definitions.update(entry.definitions)
    return dl.Entry(entry.name, entry.kind, definitions, entry.variables, entry.problem,
                    entry.span, filename, text)


def _entry_of(name: str, kind: str, sections: list, span) -> dl.Entry:
    definitions, variables, problem = {}, [], None
    for kind_of, value in sections:
        if kind_of == "definitions":
            definitions.update(value)
        elif kind_of == "variables":
            variables.extend(value)
        elif kind_of == "problem":
            problem = value
    return dl.Entry(name, kind, definitions, tuple(variables), problem, span)


class _Builder(FormulaBuilder):
    """The archive's sections, definitions and hybrid programs, on top of the formulas and
    terms the `.mx` front end builds (a user function `f(x)` is a `dl.Apply` here)."""

    # -- archive structure
    def entry(self, children):
        kind, name, *rest = children
        sections = [r for r in rest if isinstance(r, tuple)]
        return _entry_of(str(name)[1:-1], str(kind), sections, self._span(kind))

    def shared(self, children):
        return dict(c for c in children if isinstance(c, tuple) and c and isinstance(
            c[1], dl.Definition))

    def meta(self, children):
        return None

    def definitions(self, children):
        found = {}
        for child in children:
            if isinstance(child, tuple) and len(child) == 2 and isinstance(child[1],
                                                                           dl.Definition):
                name, definition = child
                if name in found:
                    raise self._error(f"'{name}' is defined twice", definition.span)
                found[name] = definition
        return ("definitions", found)

    def _definition(self, kind, children, body=None):
        name = next(c for c in children if isinstance(c, Token) and c.type == "NAME")
        parameters = ()
        for item in children:
            if isinstance(item, tuple) and item and item[0] == "signature":
                parameters = item[1]
        return (str(name), dl.Definition(kind, str(name), parameters, body, self._span(name)))

    def constant(self, children):
        return self._definition("constant", children)

    def function(self, children):
        sort = next(c for c in children if isinstance(c, Token) and c.type == "SORT")
        body = children[-1] if not isinstance(children[-1], Token) else children[-2]
        kind = "function" if str(sort) in ("Real", "R") else "predicate"
        return self._definition(kind, children, body)

    def predicate(self, children):
        body = [c for c in children if not isinstance(c, (Token, tuple)) and c is not None][-1]
        return self._definition("predicate", children, body)

    def program_definition(self, children):
        items = [c for c in children if not _punct(c)]
        name, program = items[0], items[-1]
        return (str(name), dl.Definition("program", str(name), (), program, self._span(name)))

    def signature(self, children):
        names = [str(c) for c in children if isinstance(c, Token) and c.type == "NAME"]
        return ("signature", tuple(names))

    def variables(self, children):
        names = []
        for child in children:
            if isinstance(child, tuple) and child and child[0] == "line":
                names.extend(child[1])
        return ("variables", tuple(names))

    def variable_line(self, children):
        return ("line", tuple(str(c) for c in children
                              if isinstance(c, Token) and c.type == "NAME"))

    def problem(self, children):
        formula = [c for c in children if not isinstance(c, Token)][0]
        return ("problem", formula)

    def annotation(self, children):
        return None

    # -- programs
    def assign(self, children):
        name, value = [c for c in children if not _punct(c)]
        return dl.Assign(str(name), value, self._span(name, value))

    def assign_any(self, children):
        (name,) = [c for c in children if isinstance(c, Token) and c.type == "NAME"]
        return dl.AssignAny(str(name), self._span(name))

    def test(self, children):
        (condition,) = [c for c in children if not _punct(c)]
        return dl.Test(condition, condition.span)

    def choice(self, children):
        left, _, right = children
        return dl.Choice(left, right, left.span)

    def compose(self, children):
        first, second = children
        return dl.Compose(first, second, first.span)

    def loop(self, children):
        body = [c for c in children if not _punct(c) and c is not None][0]
        return dl.Loop(body, body.span)

    def ode(self, children):
        (system,) = children
        return system

    def ode_system(self, children):
        items = [c for c in children if not _punct(c)]
        equations = [c for c in items if isinstance(c, tuple)]
        domain = items[-1] if items and not isinstance(items[-1], tuple) else ast.Truth(True)
        variables = tuple(name for name, _, _ in equations)
        span = equations[0][2] if equations else None
        return dl.ODE(variables, tuple(rate for _, rate, _ in equations), domain, span)

    def ode_item(self, children):
        primed, rate = [c for c in children if not _punct(c)]
        return (str(primed)[:-1], rate, self._span(primed))

    def program_constant(self, children):
        (name,) = [c for c in children if isinstance(c, Token) and c.type == "NAME"]
        return dl.ProgramConst(str(name), self._span(name))

    # -- formulas
    def box(self, children):
        left, program, _, post = children
        return dl.Modality("box", program, post, self._span(left, post))

    def diamond(self, children):
        left, program, _, post = children
        return dl.Modality("diamond", program, post, self._span(left, post))

    def quantified(self, children):
        quantifier, name, body = children
        kind = "forall" if str(quantifier) in ("\\forall", "∀") else "exists"
        return dl.Quantifier(kind, str(name), body, self._span(quantifier, body))

    def _user_function(self, tok: Token, args: tuple, span: ast.Span):
        return dl.Apply(str(tok), args, span)


def _punct(item) -> bool:
    """Tokens that carry no meaning once the rule is known (sorts, keywords, brackets)."""
    return item is None or (isinstance(item, Token) and item.type in (
        "SORT", "LPAR", "RPAR", "LBRACKET", "RBRACKET", "LANGLE", "RANGLE", "END_DOT",
        "ANNOTATION", "AND", "__ANON_0"))
