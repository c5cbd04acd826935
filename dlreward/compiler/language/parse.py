"""Pass 1, parse: `.mx` text -> `Program` (the grammar is `grammars/mx.lark`, its formulas
and terms `grammars/formula.lark`, which the KeYmaera X front end imports too).

Entry point: `parse(source, filename)`. As in Lark's `calc.py` example, the transformer runs
inside the LALR parser: every rule alias is bound to one small method that builds an AST node
from its children, so no parse tree is built and no recursion depends on how deeply the input
nests. Spans come from the children (tokens carry positions, nodes their spans). The methods
only build nodes and check that each operand is a term or a formula where the grammar's shared
expression rule cannot tell; names are resolved by the next pass (`resolve`).
"""

from __future__ import annotations

import functools
import math
import re
import threading
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import Any, cast

import lark
from lark import Lark, Token, Transformer

from ..errors import CompilerBug, MxError, error_at
from ..reward_kinds import keywords
from . import ast
from .functions import FUNCTIONS

# What lark hands a rule's method: its tokens and the nodes the methods below it built
Children = list[Any]
# `kind(safety, ...)` of a reward: (kind, safety expression, options, span)
RewardCall = tuple[str, ast.SafetyExpr, tuple[Any, ...], ast.Span]

# Friendly names for the grammar's terminals in "expected ..." messages.
_TERMINAL_NAMES = {
    "SEMICOLON": "';'",
    "LPAR": "'('",
    "RPAR": "')'",
    "COMMA": "','",
    "EQUAL": "'='",
    "LBRACE": "'{'",
    "RBRACE": "'}'",
    "NAME": "a name",
    "NUMBER": "a number",
    "POSTNAME": "a post-state variable",
    "STRING": "a quoted file name",
    "COMPARE": "a comparison",
    "PLUS": "'+'",
    "MINUS": "'-'",
    "TIMES": "'*'",
    "DIVIDE": "'/'",
    "POWER": "'^'",
    "AND": "'&'",
    "OR": "'|'",
    "NOT": "'!'",
    "IMPLIES": "'->'",
    "REVIMPLIES": "'<-'",
    "IFF": "'<->'",
    "TRUE": "'true'",
    "FALSE": "'false'",
    # terminals of the KeYmaera X archive grammar (kyx.lark) that share this reporter
    "LBRACKET": "'['",
    "RBRACKET": "']'",
    "LANGLE": "'<'",
    "RANGLE": "'>'",
    "QUANTIFIER": "'\\forall' or '\\exists'",
    "PRIMED": "a primed variable x'",
    "CHOICE": "'++'",
    "QMARK": "'?'",
    "ANNOTATION": "'@invariant'",
    "STAR": "'*'",
    "$END": "end of file",
}

# A literal's decimal exponent beyond this cannot be a finite, nonzero double.
_EXPONENT_DIGITS = 5
_LITERAL_LENGTH = 10_000  # characters of one number literal


def grammar_folder() -> Path:
    """The grammars of this dlreward: `dlreward/grammars` in an installed wheel (package data),
    the checkout's `grammars/` beside `dlreward/` otherwise. Found from this file rather than by
    importing `dlreward.grammars`, which an editable install maps to its own checkout: a second
    checkout (a git worktree) reads its own grammars."""
    package = Path(__file__).resolve().parents[2]  # dlreward/ (this is compiler/language/)
    installed = package / "grammars"
    return installed if installed.is_dir() else package.parent / "grammars"


def lalr_parser(
    name: str, terminals: dict[str, tuple[str, ...]] | None = None, **options: Any
) -> Lark:
    """The LALR parser of `grammars/<name>`, read with the file's own path, so that a relative
    `%import` in it (`%import .formula (...)`) is read from the same folder. `terminals` maps a
    terminal the file defines by alternatives (`REWARD_KIND: "a" | "b"`) to the words it
    matches instead."""
    path = grammar_folder() / name
    text = path.read_text(encoding="utf-8")
    for terminal, words in (terminals or {}).items():
        text = with_alternatives(text, terminal, words)
    return Lark(
        text,
        source_path=str(path),
        parser="lalr",
        lexer="contextual",
        maybe_placeholders=False,
        **options,
    )


def with_alternatives(grammar: str, terminal: str, words: tuple[str, ...]) -> str:
    """`grammar` with the definition of `terminal` (one line, `NAME: "a" | "b"`) matching the
    literal `words` instead."""
    line = re.compile(rf'^{terminal}: *"[^"\n]*"(?: *\| *"[^"\n]*")*', re.MULTILINE)
    if len(line.findall(grammar)) != 1 or not words:
        raise CompilerBug(f"the grammar has no single line of alternatives for {terminal}")
    alternatives = " | ".join(f'"{word}"' for word in words)
    return line.sub(lambda _: f"{terminal}: {alternatives}", grammar)


def _parser() -> Lark:
    """The `.mx` parser, its reward keywords the registered kinds' (`reward_kinds`)."""
    return _parser_of(keywords())


@functools.lru_cache(maxsize=2)
def _parser_of(reward_keywords: tuple[str, ...]) -> Lark:
    return lalr_parser(
        "mx.lark", terminals={"REWARD_KIND": reward_keywords}, transformer=_Builder()
    )


def terminal_name(terminal: str) -> str:
    """How an "expected ..." message names `terminal`."""
    if terminal == "REWARD_KIND":
        return " or ".join(keywords())
    return _TERMINAL_NAMES.get(terminal, repr(terminal.lower()))


_PARSING = threading.Lock()  # an inline transformer holds the file being parsed


def parse(source: str, filename: str = "<string>") -> ast.Program:
    """Parse `.mx` text into a `Program`; raises `MxError` with position and caret. A leading
    byte order mark is no character of the program."""
    source = source[1:] if source.startswith("\ufeff") else source
    tree = run_parser(_parser(), source, filename)
    return ast.Program(filename, source, tuple(tree.children))


def run_parser(parser: Lark, source: str, filename: str) -> Any:
    """What `parser` (LALR, with a `FormulaBuilder` inline) makes of `source`; a syntax
    error becomes an `MxError` naming file, line and column. One parse at a time: the builder
    holds the file name and source for the spans and errors of its nodes."""
    builder = parser.options.transformer
    assert isinstance(builder, FormulaBuilder)
    with _PARSING:
        builder.filename, builder.source, builder.extents = filename, source, {}
        try:
            return parser.parse(source)
        except lark.exceptions.UnexpectedInput as exc:
            raise _syntax_error(exc, source, filename) from None
        finally:
            builder.source, builder.extents = "", {}


def _syntax_error(exc: lark.exceptions.UnexpectedInput, source: str, filename: str) -> MxError:
    position = exc.pos_in_stream or 0  # at the end of the file: its last token
    line, column = line_and_column(source, position)
    span = ast.Span(filename, line, column, position, position + 1)
    if isinstance(exc, lark.exceptions.UnexpectedToken):
        found = "end of file" if exc.token.type == "$END" else repr(str(exc.token))
        expected = sorted({terminal_name(t) for t in exc.accepts if not t.startswith("__")})
        what = f"unexpected {found}; expected " + ", ".join(expected)
        length = max(1, len(str(exc.token)))
    elif isinstance(exc, lark.exceptions.UnexpectedCharacters):
        expected = sorted({terminal_name(t) for t in exc.allowed or () if not t.startswith("__")})
        what = f"unexpected character {source[position]!r}"
        if expected:
            what += "; expected " + ", ".join(expected)
        length = 1
    else:  # UnexpectedEOF
        what = "unexpected end of file"
        length = 1
    return MxError(f"syntax error: {what}", span, source, length)


def line_and_column(source: str, position: int) -> tuple[int, int]:
    """1-based line and column of a character offset; lines end at '\\n' only, as for Lark."""
    line = source.count("\n", 0, position) + 1
    return line, position - (source.rfind("\n", 0, position) + 1) + 1


Extent = tuple[int, int, int, int]  # (start, end, line, column)


def _position(item: Token | ast.Node, extents: dict[int, Extent]) -> Extent:
    """(start, end, line, column) of a token or a node, a node with its parentheses."""
    if isinstance(item, Token):
        assert item.start_pos is not None and item.end_pos is not None  # a lexed token has all
        assert item.line is not None and item.column is not None
        return item.start_pos, item.end_pos, item.line, item.column
    if id(item) in extents:
        return extents[id(item)]
    span: ast.Span | None = getattr(item, "span", None)
    assert span is not None  # every node the parser builds has one
    return span.start, span.end, span.line, span.column


class FormulaBuilder(Transformer[Token, Any]):
    """Children -> AST node for the terms and formulas that `.mx` files and KeYmaera X
    archives share (`grammars/formula.lark`); one method per grammar rule alias, called by the
    parser."""

    def __init__(self) -> None:
        super().__init__()
        self.filename = "<string>"
        self.source = ""
        # id(node) -> its extent with the parentheses written around it: a node keeps its own
        # span (errors about it point inside the parentheses), its parent covers them, so
        # that an atom's text `(a + b) > 0` is balanced
        self.extents: dict[int, Extent] = {}

    # -- helpers
    def _span(self, first: Token | ast.Node, last: Token | ast.Node | None = None) -> ast.Span:
        start, end, line, column = _position(first, self.extents)
        if last is not None:
            end = _position(last, self.extents)[1]
        return ast.Span(self.filename, line, column, start, end)

    def _error(self, message: str, span: ast.Span | None) -> MxError:
        return error_at(message, span, self.source)

    def _term(self, node: ast.Node, role: str) -> ast.Term:
        if isinstance(node, ast.FORMULA_TYPES):
            span = getattr(node, "span", None)  # an Atom (normalised) has none; no parse has one
            raise self._error(f"{role} must be a term, but this is a formula", span)
        return cast(ast.Term, node)  # the grammar puts a term or a formula here

    def _formula(self, node: ast.Node, role: str) -> ast.Formula:
        # a bare name may be a formula definition: `resolve` decides
        if isinstance(node, ast.TERM_TYPES) and not isinstance(node, ast.Ref):
            raise self._error(f"{role} must be a formula, but this is a term", node.span)
        # a formula, a name (`Ref`) that `resolve` reads as a formula definition, or a node of
        # a front end's own (KeYmaera X's modalities)
        return cast(ast.Formula, node)

    # -- terms
    def number(self, children: Children) -> ast.Num:
        (tok,) = children
        return ast.Num(self._literal(tok), str(tok), self._span(tok))

    def _literal(self, tok: Token) -> float:
        return _literal_value(str(tok), lambda message: self._error(message, self._span(tok)))

    def name(self, children: Children) -> ast.Ref:
        (tok,) = children
        return ast.Ref(str(tok), False, self._span(tok))

    def postname(self, children: Children) -> ast.Var:
        (tok,) = children
        return ast.Var(str(tok)[:-1], True, None, self._span(tok))

    def nullary(self, children: Children) -> ast.Call | ast.Ref:
        """`A()`: a constant (a parameter or a free constant), or a built-in function of no
        arguments (`pi()`)."""
        tok, close = children
        if str(tok) in FUNCTIONS:
            if FUNCTIONS[str(tok)].takes(0):
                return ast.Call(str(tok), (), self._span(tok, close))
            raise self._error(
                f"{tok} takes {FUNCTIONS[str(tok)].arity_text()} argument(s), got 0",
                self._span(tok, close),
            )
        return ast.Ref(str(tok), True, self._span(tok, close))

    def paren(self, children: Children) -> ast.Node:
        left, inner, right = children
        self.extents[id(inner)] = (left.start_pos, right.end_pos, left.line, left.column)
        node: ast.Node = inner
        return node

    def call(self, children: Children) -> ast.Node:
        """A built-in function's `ast.Call`, or what a front end makes of another name
        (`_user_function`)."""
        tok, *args, close = children
        fname = str(tok)
        span = self._span(tok, close)
        if fname not in FUNCTIONS:
            return self._user_function(tok, tuple(args), span)
        if not FUNCTIONS[fname].takes(len(args)):
            raise self._error(
                f"{fname} takes {FUNCTIONS[fname].arity_text()} argument(s), got {len(args)}", span
            )
        terms = tuple(self._term(a, f"an argument of {fname}") for a in args)
        return ast.Call(fname, terms, span)

    def _user_function(self, tok: Token, args: tuple[ast.Node, ...], span: ast.Span) -> ast.Node:
        raise self._error(
            f"unknown function '{tok}'; known: " + ", ".join(FUNCTIONS), self._span(tok)
        )

    def _binary(self, children: Children, op: str) -> ast.BinOp:
        left, _, right = children
        return ast.BinOp(
            op,
            self._term(left, f"the left operand of '{op}'"),
            self._term(right, f"the right operand of '{op}'"),
            self._span(left, right),
        )

    def add(self, children: Children) -> ast.BinOp:
        return self._binary(children, "+")

    def sub(self, children: Children) -> ast.BinOp:
        return self._binary(children, "-")

    def mul(self, children: Children) -> ast.BinOp:
        return self._binary(children, "*")

    def div(self, children: Children) -> ast.BinOp:
        return self._binary(children, "/")

    def pow(self, children: Children) -> ast.BinOp:
        return self._binary(children, "^")

    def neg(self, children: Children) -> ast.Neg:
        sign, operand = children
        return ast.Neg(self._term(operand, "the operand of unary '-'"), self._span(sign, operand))

    # -- formulas
    def true(self, children: Children) -> ast.Truth:
        return ast.Truth(True, self._span(children[0]))

    def false(self, children: Children) -> ast.Truth:
        return ast.Truth(False, self._span(children[0]))

    def compare(self, children: Children) -> ast.Compare:
        left, op, right = children
        op = {"≤": "<=", "≥": ">=", "≠": "!="}.get(str(op), str(op))
        return ast.Compare(
            op,
            self._term(left, f"the left side of '{op}'"),
            self._term(right, f"the right side of '{op}'"),
            self._span(left, right),
        )

    def not_(self, children: Children) -> ast.Not:
        sign, operand = children
        return ast.Not(self._formula(operand, "the operand of '!'"), self._span(sign, operand))

    def _connective(
        self, children: Children, symbol: str
    ) -> tuple[ast.Formula, ast.Formula, ast.Span]:
        left, _, right = children
        return (
            self._formula(left, f"the left operand of '{symbol}'"),
            self._formula(right, f"the right operand of '{symbol}'"),
            self._span(left, right),
        )

    def and_(self, children: Children) -> ast.And:
        left, right, span = self._connective(children, "&")
        return ast.And((left, right), span)

    def or_(self, children: Children) -> ast.Or:
        left, right, span = self._connective(children, "|")
        return ast.Or((left, right), span)

    def implies(self, children: Children) -> ast.Implies:
        return ast.Implies(*self._connective(children, "->"))

    def reverse_implies(self, children: Children) -> ast.Implies:
        left, right, span = self._connective(children, "<-")
        return ast.Implies(right, left, span)

    def iff(self, children: Children) -> ast.Iff:
        return ast.Iff(*self._connective(children, "<->"))


class _Builder(FormulaBuilder):
    """The `.mx` declarations, scaling functions and rewards on top of the formulas."""

    # -- scaling functions
    def case(self, children: Children) -> ast.Piece:
        value, condition = children
        return ast.Piece(
            self._term(value, "a case value"),
            self._formula(condition, "a case condition"),
            self._span(value, condition),
        )

    def otherwise(self, children: Children) -> ast.Piece:
        value, keyword = children
        return ast.Piece(self._term(value, "a case value"), None, self._span(value, keyword))

    def always(self, children: Children) -> ast.Piece:
        (value,) = children
        return ast.Piece(self._term(value, "a case value"), None, value.span)

    def pieces(self, children: Children) -> tuple[ast.Piece, ...]:
        return tuple(children)

    # -- safety expressions and rewards
    def q_of(self, children: Children) -> ast.QOf:
        (tok,) = children
        return ast.QOf(str(tok), self._span(tok))

    def uniform(self, children: Children) -> ast.Uniform:
        tok, operand = children
        return ast.Uniform(str(tok), operand, self._span(tok))

    def safety_ref(self, children: Children) -> ast.SafetyRef:
        (tok,) = children
        return ast.SafetyRef(str(tok), self._span(tok))

    def rule_variables(self, children: Children) -> ast.ScaleRule:
        tok, names = children
        return ast.ScaleRule(
            str(tok), variables=frozenset(str(n) for n in names), span=self._span(tok)
        )

    def rule_term(self, children: Children) -> ast.ScaleRule:
        tok, target = children
        return ast.ScaleRule(
            str(tok), target=self._term(target, "a scaling target"), span=self._span(tok)
        )

    def componentwise(self, children: Children) -> ast.Componentwise:
        operand, *rules = children
        return ast.Componentwise(operand, tuple(rules), operand.span)

    def option(self, children: Children) -> tuple[str, ast.Term, ast.Span]:
        tok, value = children
        return (str(tok), self._term(value, f"option {tok}"), self._span(tok))

    def reward_call(self, children: Children) -> RewardCall:
        kind, safety, *items = children
        stray = [i for i in items if isinstance(i, ast.ScaleRule)]
        if stray:
            raise self._error(
                f"'{stray[0].scaling} on ...' needs 'with' after the safety reward", stray[0].span
            )
        return (str(kind), safety, tuple(items), self._span(kind))

    def reward_call_with(self, children: Children) -> RewardCall:
        """`kind(R_S with C1 on ..., C2 on ..., option = value, ...)`: rules, then options."""
        kind, safety, *items = children
        options = [i for i in items if not isinstance(i, ast.ScaleRule)]
        count = next(
            (n for n, i in enumerate(items) if not isinstance(i, ast.ScaleRule)), len(items)
        )
        late = [i for i in items[count:] if isinstance(i, ast.ScaleRule)]
        if late:
            raise self._error("scale rules must come before the options", late[0].span)
        rules = tuple(items[:count])
        return (
            str(kind),
            ast.Componentwise(safety, rules, safety.span),
            tuple(options),
            self._span(kind),
        )

    def name_list(self, children: Children) -> tuple[Token, ...]:
        """The variables of `C on {v, w+}`, by argument name (`w+` is `wpost`)."""
        return tuple(
            Token(
                "NAME",
                str(c)[:-1] + "post",
                c.start_pos,
                c.line,
                c.column,
                c.end_line,
                c.end_column,
                c.end_pos,
            )
            if c.type == "POSTNAME"
            else c
            for c in children
        )

    # -- declarations
    def _decl(self, kind: str, name: Token, value: object) -> ast.Declaration:
        return ast.Declaration(kind, str(name), value, self._span(name))

    def param(self, children: Children) -> ast.Declaration:
        tok, value = children
        return self._decl("param", tok, self._term(value, "a parameter value"))

    def state(self, children: Children) -> ast.Declaration:
        (names,) = children
        return ast.Declaration(
            "state",
            "",
            tuple((str(n), self._span(n)) for n in names),
            self._span(names[0], names[-1]),
        )

    def definition(self, children: Children) -> ast.Declaration:
        tok, value = children
        return self._decl("def", tok, value)

    def monitor(self, children: Children) -> ast.Declaration:
        tok, value = children
        return self._decl("monitor", tok, self._formula(value, "a monitor"))

    def scaling(self, children: Children) -> ast.Declaration:
        tok, variable, pieces = children
        function = ast.ScalingFunction(str(tok), str(variable), pieces, self._span(tok))
        return self._decl("scaling", tok, function)

    def safety(self, children: Children) -> ast.Declaration:
        tok, value = children
        return self._decl("safety", tok, value)

    def reward(self, children: Children) -> ast.Declaration:
        tok, (kind, safety, options, span) = children
        return self._decl("reward", tok, ast.RewardDecl(str(tok), kind, safety, options, span))

    def tolerance(self, children: Children) -> ast.Declaration:
        keyword, value = children
        return ast.Declaration(
            "tolerance", "tolerance", self._term(value, "the tolerance"), self._span(keyword, value)
        )

    def import_file(self, children: Children) -> ast.Declaration:
        (tok,) = children
        return ast.Declaration("import", str(tok)[1:-1], None, self._span(tok))


def _literal_value(text: str, error: Callable[[str], Exception]) -> float:
    """The double nearest to a number literal; `error(message)` for one out of range (too
    large, too small to be anything but 0, or absurdly long)."""
    if len(text) > _LITERAL_LENGTH:
        raise error(f"the number {_abbreviate(text)} has more than {_LITERAL_LENGTH} characters")
    mantissa, _, exponent = text.lower().partition("e")
    zero = not re.search("[1-9]", mantissa)
    digits = exponent.lstrip("+-").lstrip("0")
    if not zero and len(digits) > _EXPONENT_DIGITS:
        value = math.inf if not exponent.startswith("-") else 0.0
    else:
        value = float(text)
    if math.isinf(value):
        raise error(f"the number {_abbreviate(text)} is too large for a 64-bit float")
    if value == 0.0 and not zero:
        raise error(
            f"the number {_abbreviate(text)} is too small for a 64-bit float (it would be 0)"
        )
    return value


def _abbreviate(text: str, limit: int = 40) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def literal_fraction(text: str) -> Fraction | None:
    """The exact rational a number literal denotes (`0.1` is 1/10); None for huge exponents."""
    mantissa, _, exponent = text.lower().partition("e")
    if len(exponent.lstrip("+-").lstrip("0")) > _EXPONENT_DIGITS:
        return None
    return Fraction(mantissa) * Fraction(10) ** int(exponent or "0")
