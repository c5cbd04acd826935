"""Parse KeYmaera X archives (`.kyx`), the older `.key`/`.kyx` problem files and definitions
packages (`package kyx.math`).

Entry points: `parse_archive(text, filename) -> list[Entry]` and `parse_file(text, filename)
-> Archive` (which also admits a file without a problem, a definitions package). The grammar
is `grammars/kyx.lark`, written after KeYmaera X's own parser (optional `;` after every program
in a sequence, `import kyx.math...`, `@invariant` annotations parsed and dropped, both archive
generations, the plain KeYmaera 3 forms); its formulas and terms are `grammars/formula.lark`'s,
which the `.mx` grammar imports too (a KeYmaera 3 problem file, `\\problem { ... }`, is read
by `key3.py`). As in the `.mx` front end, the transformer runs
inside the LALR parser and errors carry file, line, column and a caret. Names are left
unresolved (`Ref`): whether `x` is a program variable, a constant or a definition is decided by
`resolve_entry`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

from lark import Lark, Token

from ..compiler.errors import MxError
from ..compiler.language import ast
from ..compiler.language.parse import FormulaBuilder, lalr_parser, run_parser
from ..compiler.language.show import show
from . import dl, key3


@functools.lru_cache(maxsize=1)
def _parser() -> Lark:
    return lalr_parser("kyx.lark", transformer=_Builder())


@dataclass(frozen=True)
class Archive:
    """What a KeYmaera X file holds: its entries (an older-style file is one entry named
    after the file) and, for a definitions package, the package's name."""

    entries: tuple
    package: str | None = None


def parse_file(text: str, filename: str = "<string>") -> Archive:
    """The entries of a KeYmaera X file (none for a definitions package), or of a KeYmaera 3
    problem file (`key3.py`: one that starts with a `\\` keyword, whatever its suffix).
    Raises `MxError` with a position on a syntax error."""
    text = text[1:] if text.startswith("\ufeff") else text  # a byte order mark, as KeYmaera X
    if key3.is_keymaera3(text):
        return Archive(key3.parse_entries(text, filename))
    try:
        tree = run_parser(_parser(), text, filename)
    except MxError as error:
        raise _friendlier(error, key3.start_of_text(text)) from None
    entries, loose, shared, package = [], [], {}, None
    for item in tree.children:
        if isinstance(item, dl.Entry):
            entries.append(item)
        elif isinstance(item, dict):  # SharedDefinitions
            shared.update(item)
        elif isinstance(item, tuple) and item and item[0] == "package":
            package = item[1]
        elif item is not None:
            loose.append(item)
    if any(kind == "problem" for kind, _ in loose) or (loose and package is None):
        entries.insert(0, _entry_of(Path(filename).stem, "problem", loose, None))
    entries = [_with_shared(e, shared, filename, text) for e in entries]
    return Archive(tuple(entries), package)


# names for the archive grammar's terminals that the `.mx` reporter does not know
_NAMES = {
    "'dot'": "'.'",
    "'end_dot'": "'End.'",
    "'dot_term'": "a dot term ._0",
    "'interpretation_end'": "'>>'",
    "'equals'": "'='",
    "'sort'": "Real or Bool",
    "'hp_kw'": "HP",
    "'defs_kw'": "Definitions",
    "'vars_kw'": "ProgramVariables",
    "'entry_kind'": "ArchiveEntry",
    "'meta_kind'": "Description",
    "'if'": "'if'",
    "'else'": "'else'",
    "'tactic'": "Tactic",
    "'blank'": "__________",
    "'dual'": "'^@'",
    "'dual_choice'": "'--'",
    "'dual_loop'": "'×'",
    "'prime'": '"\'"',
}


# what a file whose first word neither format starts with is told
NEITHER = (
    "this is neither a KeYmaera X archive nor a KeYmaera 3 problem file: dlreward reads "
    'KeYmaera X archives (ArchiveEntry "name" ... End., the older Functions. '
    "ProgramVariables. Problem. sections, package definitions) and KeYmaera 3 problem "
    "files (\\functions {...} \\programVariables {...} \\problem {...})"
)


def _friendlier(error: MxError, start: int = -1) -> MxError:
    """The terminals by their spelling; a syntax error at the first word (`start`) says which
    formats are read."""
    message = error.message
    if message.startswith("syntax error"):
        for name, friendly in _NAMES.items():
            message = message.replace(name, friendly)
        if error.span is not None and error.span.start == start:
            message = f"{message.split(';')[0]}: {NEITHER}"
    return MxError(message, error.span, error.source, error.length)


def parse_archive(text: str, filename: str = "<string>") -> list:
    """The entries of a KeYmaera X file; an older-style file (no `ArchiveEntry`) is one entry
    named after the file. Raises `MxError` with a position on a syntax error, and for a file
    with no problem at all."""
    archive = parse_file(text, filename)
    if not archive.entries:
        if archive.package is not None:
            raise MxError(
                f"{filename}: 'package {archive.package}' is a library of "
                "definitions, with no Problem to monitor (import it from a model: "
                f"`import {archive.package}.NAME;` in its Definitions)"
            )
        raise MxError(f"{filename}: no ArchiveEntry and no Problem")
    return list(archive.entries)


def _with_shared(entry: dl.Entry, shared: dict, filename: str, text: str) -> dl.Entry:
    definitions = dict(shared)
    definitions.update(entry.definitions)
    return dl.Entry(
        entry.name,
        entry.kind,
        definitions,
        entry.variables,
        entry.problem,
        entry.span,
        filename,
        text,
        entry.constants,
    )


def _entry_of(name: str, kind: str, sections: list, span) -> dl.Entry:
    definitions, variables, constants, problem = {}, [], [], None
    for kind_of, value in sections:
        if kind_of == "definitions":
            definitions.update(value)
        elif kind_of == "variables":
            names, nullary = value
            variables.extend(names)
            constants.extend(nullary)
        elif kind_of == "problem":
            problem = value
    for name_, span_ in constants:  # `R kd().` among the program variables: a constant
        definitions.setdefault(name_, dl.Definition("constant", name_, (), None, span_))
    return dl.Entry(
        name,
        kind,
        definitions,
        tuple(variables),
        problem,
        span,
        constants=tuple(n for n, _ in constants),
    )


class _Builder(FormulaBuilder):
    """The archive's sections, definitions and hybrid programs, on top of the formulas and
    terms the `.mx` front end builds (a user function `f(x)` is a `dl.Apply` here)."""

    # -- archive structure
    def package(self, children):
        return ("package", ".".join(str(c) for c in children if _is_name(c)))

    def entry(self, children):
        kind, name, *rest = children
        sections = [r for r in rest if isinstance(r, tuple)]
        return _entry_of(str(name)[1:-1], str(kind), sections, self._span(kind))

    def shared(self, children):
        found = {}
        for child in children:
            for name, definition in _definitions_of(child):
                found[name] = definition
        return found

    def meta(self, children):
        return None

    def definitions(self, children):
        found = {}
        for child in children:
            for name, definition in _definitions_of(child):
                if name in found:
                    raise self._error(f"'{name}' is defined twice", definition.span)
                found[name] = definition
        return ("definitions", found)

    def declared(self, children):
        name = children[0]
        parameters = ()
        interpreted = False
        for item in children[1:]:
            if isinstance(item, tuple) and item and item[0] == "signature":
                parameters = item[1]
            elif isinstance(item, tuple) and item and item[0] == "interpretation":
                interpreted = True
        return ("declared", str(name), parameters, interpreted, self._span(name))

    def interpretation(self, children):
        return ("interpretation",)

    def _definition(self, kind, children, body=None):
        name = next(c for c in children if _is_name(c))
        parameters = ()
        for item in children:
            if isinstance(item, tuple) and item and item[0] == "signature":
                parameters = item[1]
        return (str(name), dl.Definition(kind, str(name), parameters, body, self._span(name)))

    def constant(self, children):
        """`Real A;`, `Real A, B;`, `R f(R).`, `Real sqrt<<...>>(Real x);`: declared only (an
        interpretation `<<...>>` is KeYmaera X's definition of a library function)."""
        sort = str(children[0])
        found = []
        for _, name, parameters, interpreted, span in (c for c in children if isinstance(c, tuple)):
            kind = (
                "interpreted"
                if interpreted
                else (
                    "constant"
                    if not parameters and sort in ("Real", "R")
                    else "function"
                    if sort in ("Real", "R")
                    else "predicate"
                )
            )
            found.append((name, dl.Definition(kind, name, parameters, None, span)))
        return ("many", found)

    def function(self, children):
        sort = next(c for c in children if isinstance(c, Token) and c.type == "SORT")
        body = [c for c in children if not isinstance(c, (Token, tuple)) and c is not None][-1]
        kind = "function" if str(sort) in ("Real", "R") else "predicate"
        if any(isinstance(c, tuple) and c and c[0] == "interpretation" for c in children):
            kind = "interpreted"
        return self._definition(kind, children, body)

    def predicate(self, children):
        body = [c for c in children if not isinstance(c, (Token, tuple)) and c is not None][-1]
        return self._definition("predicate", children, body)

    def program_definition(self, children):
        items = [
            c
            for c in children
            if not _punct(c) and not (isinstance(c, Token) and c.type == "HP_KW")
        ]
        name, program = items[0], items[1]
        return (str(name), dl.Definition("program", str(name), (), program, self._span(name)))

    def implicit_definition(self, children):
        """`implicit Real sin(Real t), cos(Real t) = {...};`: functions defined as the solution
        of an ODE. They have no closed form a monitor could evaluate."""
        found = [
            (name, dl.Definition("implicit", name, parameters, None, span))
            for _, name, parameters, _, span in (c for c in children if isinstance(c, tuple))
        ]
        return ("many", found)

    def import_definition(self, children):
        """`import kyx.math.{abs, sqrt};`, `import kyx.math.exp;`, `import kyx.math.*;`."""
        names = [c for c in children if _is_name(c)]
        listed = [c for c in children if isinstance(c, tuple) and c and c[0] == "imported"]
        if listed:
            package, imported = names, list(listed[0][1])
        else:
            package, imported = names[:-1], names[-1:]
        library = ".".join(str(p) for p in package)
        return (
            "many",
            [
                (
                    str(n),
                    dl.Definition(
                        "import",
                        str(n),
                        (library,),
                        None,
                        self._span(n) if isinstance(n, Token) else self._span(names[0]),
                    ),
                )
                for n in imported
            ],
        )

    def import_list(self, children):
        names = [c for c in children if _is_name(c)]
        return ("imported", tuple(names) if names else ("*",))

    def signature(self, children):
        names = [str(c) for c in children if _is_name(c)]
        sorts = [c for c in children if isinstance(c, Token) and c.type == "SORT"]
        if len(names) < len(sorts):  # `R f(R).`: unnamed parameters
            names = [f"_{k}" for k in range(len(sorts))]
        return ("signature", tuple(names))

    def variables(self, children):
        names, nullary = [], []
        for child in children:
            if isinstance(child, tuple) and child and child[0] == "line":
                for name, is_nullary, span in child[1]:
                    (nullary if is_nullary else names).append((name, span) if is_nullary else name)
        return ("variables", (tuple(names), tuple(nullary)))

    def variable_line(self, children):
        return ("line", tuple(c for c in children if isinstance(c, tuple)))

    def variable_name(self, children):
        name = children[0]
        return (
            str(name),
            any(isinstance(c, Token) and c.type == "LPAR" for c in children),
            self._span(name),
        )

    def problem(self, children):
        formula = [c for c in children if not isinstance(c, Token)][0]
        return ("problem", self._formula(formula, "the problem"))

    def annotation(self, children):
        return None

    # -- programs
    def assign(self, children):
        name, value = [c for c in children if not _punct(c)]
        return dl.Assign(
            str(name), self._term(value, f"the value assigned to {name}"), self._span(name, value)
        )

    def assign_any(self, children):
        (name,) = [c for c in children if _is_name(c)]
        return dl.AssignAny(str(name), self._span(name))

    def test(self, children):
        (condition,) = [c for c in children if not _punct(c)]
        return dl.Test(self._formula(condition, "a test ?Q"), condition.span)

    def choice(self, children):
        left, right = [
            c
            for c in children
            if not _punct(c) and not (isinstance(c, Token) and c.type == "CHOICE")
        ]
        return dl.Choice(left, right, left.span)

    def compose(self, children):
        first, second = [c for c in children if not _punct(c)]
        return dl.Compose(first, second, first.span)

    def loop(self, children):
        body = [c for c in children if not _punct(c) and c is not None][0]
        return dl.Loop(body, body.span)

    def if_then(self, children):
        """`if (P) {α}` is `{?P; α} ++ ?!P`, as KeYmaera X reads it."""
        keyword, condition, then = [c for c in children if not _punct(c)]
        condition = self._formula(condition, "the condition of if")
        span = self._span(keyword)
        return dl.Choice(
            dl.Compose(dl.Test(condition, condition.span), then, span),
            dl.Test(ast.Not(condition, condition.span), condition.span),
            span,
        )

    def if_then_else(self, children):
        """`if (P) {α} else {β}` is `{?P; α} ++ {?!P; β}`."""
        keyword, condition, then, otherwise = [c for c in children if not _punct(c)]
        condition = self._formula(condition, "the condition of if")
        span = self._span(keyword)
        return dl.Choice(
            dl.Compose(dl.Test(condition, condition.span), then, span),
            dl.Compose(
                dl.Test(ast.Not(condition, condition.span), condition.span), otherwise, span
            ),
            span,
        )

    def ode(self, children):
        (system,) = [c for c in children if not _punct(c)]
        return system

    def ode_system(self, children):
        items = [c for c in children if not _punct(c)]
        equations = [c for c in items if isinstance(c, tuple)]
        formulas = [
            self._formula(c, "an evolution domain") for c in items if not isinstance(c, tuple)
        ]
        domain = (
            ast.Truth(True)
            if not formulas
            else formulas[0]
            if len(formulas) == 1
            else ast.And(tuple(formulas), formulas[0].span)
        )
        variables = tuple(name for name, _, _ in equations)
        span = equations[0][2] if equations else None
        return dl.ODE(variables, tuple(rate for _, rate, _ in equations), domain, span)

    def ode_inequality(self, children):
        """`x' <= θ` in an ODE: a differential inequality, refused with the reason."""
        primed, relation, rate = [c for c in children if not _punct(c)]
        name = str(primed)[:-1]
        bound = self._term(rate, f"the bound of {name}'")
        text = f"{name}' {relation} {show(bound)}"
        raise self._error(
            f"the differential inequality {text} in an ODE: dlreward reads ODEs x' = θ, as "
            "KeYmaera X's parser does (its test of such a model is ignored). A model monitor "
            "of it would need the set of states that all of its solutions reach, which no "
            "solution of an ODE gives; write the rate as a value chosen each cycle, `u := *; "
            f"?u {relation} {show(bound)}; {{... {name}' = u ...}}` (one constant rate per "
            "cycle: a special case of the inequality)",
            self._span(primed),
        )

    def ode_item(self, children):
        primed, rate = [c for c in children if not _punct(c)]
        return (
            str(primed)[:-1],
            self._term(rate, f"the rate of {str(primed)[:-1]}"),
            self._span(primed),
        )

    def primed(self, children):
        """`x'` in a formula (an annotation's differential invariant): no monitor reads it."""
        (tok,) = children
        return dl.Apply("'", (ast.Ref(str(tok)[:-1], False, self._span(tok)),), self._span(tok))

    def dual(self, children):
        program, dual = [c for c in children if not _punct(c)][:2]
        return dl.Game("a dual α^@ (hybrid games)", (program,), self._span(dual))

    def dual_choice(self, children):
        left, symbol, right = [c for c in children if not _punct(c)]
        return dl.Game("a dual choice α -- β (hybrid games)", (left, right), self._span(symbol))

    def dual_loop(self, children):
        body, symbol = [c for c in children if not _punct(c)]
        return dl.Game("a dual loop {α}× (hybrid games)", (body,), self._span(symbol))

    def exercise(self, children):
        blank = children[0]
        return dl.Game("an exercise's blank __________", (), self._span(blank))

    def exercise_term(self, children):
        (blank,) = children
        return ast.Ref("__________", False, self._span(blank))

    def differential(self, children):
        """`(θ)'`, the differential of a term (differential invariants): no monitor reads it."""
        left, inner, right, prime = children
        return dl.Apply("'", (inner,), self._span(left, prime))

    def program_constant(self, children):
        (name,) = [c for c in children if _is_name(c)]
        return dl.ProgramConst(str(name), self._span(name))

    # -- formulas
    def box(self, children):
        left, program, _, post = children
        return dl.Modality(
            "box", program, self._formula(post, "the formula after [α]"), self._span(left, post)
        )

    def diamond(self, children):
        left, program, _, post = children
        return dl.Modality(
            "diamond", program, self._formula(post, "the formula after <α>"), self._span(left, post)
        )

    def quantified(self, children):
        quantifier, *names, body = [c for c in children if not _punct(c)]
        kind = "forall" if str(quantifier) in ("\\forall", "∀") else "exists"
        body = self._formula(body, f"the formula after {quantifier}")
        for name in reversed(names):
            body = dl.Quantifier(kind, str(name), body, self._span(quantifier, body))
        return body

    def dot(self, children):
        """`._0`: a dot term of KeYmaera X's library definitions (`Real abs<<...>>(Real x)`);
        only an interpretation holds one, and interpretations are not read."""
        (tok,) = children
        return ast.Ref(str(tok), False, self._span(tok))

    def _user_function(self, tok: Token, args: tuple, span: ast.Span):
        return dl.Apply(str(tok), args, span)


def _definitions_of(child) -> list:
    if isinstance(child, tuple) and len(child) == 2 and child[0] == "many":
        return child[1]
    if isinstance(child, tuple) and len(child) == 2 and isinstance(child[1], dl.Definition):
        return [child]
    return []


def _is_name(item) -> bool:
    return isinstance(item, Token) and item.type == "NAME"


def _punct(item) -> bool:
    """Tokens that carry no meaning once the rule is known (sorts, keywords, brackets)."""
    return item is None or (
        isinstance(item, Token)
        and (
            item.type
            in (
                "SORT",
                "LPAR",
                "RPAR",
                "LBRACKET",
                "RBRACKET",
                "LANGLE",
                "RANGLE",
                "END_DOT",
                "ANNOTATION",
                "AND",
                "TIMES",
                "ELSE",
                "SEMICOLON",
                "COMMA",
                "LBRACE",
                "RBRACE",
                "QMARK",
                "COLON",
                "EQUAL",
                "EQUALS",
                "INTERPRETATION_END",
            )
            or item.type.startswith("__")
        )
    )
