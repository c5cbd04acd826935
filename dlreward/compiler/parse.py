"""Pass 1, parse: `.mx` text -> `Program` (the grammar is `grammars/mx.lark`).

Entry point: `parse(source, filename)`. The transformer below only builds AST nodes and checks
that each operand is a term or a formula where the grammar's shared expression rule cannot tell;
names are resolved by the next pass (`resolve`).
"""

from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path

import lark
from lark import Lark, Token, Transformer, v_args

from . import ast
from .errors import MxError, error_at

# Friendly names for the grammar's terminals in "expected ..." messages.
_TERMINAL_NAMES = {
    "SEMICOLON": "';'", "LPAR": "'('", "RPAR": "')'", "COMMA": "','", "EQUAL": "'='",
    "LBRACE": "'{'", "RBRACE": "'}'", "NAME": "a name", "NUMBER": "a number",
    "POSTNAME": "a post-state variable", "STRING": "a quoted file name",
    "COMPARE": "a comparison", "PLUS": "'+'", "MINUS": "'-'", "TIMES": "'*'",
    "DIVIDE": "'/'", "POWER": "'^'", "AND": "'&'", "OR": "'|'", "NOT": "'!'",
    "IMPLIES": "'->'", "REVIMPLIES": "'<-'", "IFF": "'<->'", "TRUE": "'true'",
    "FALSE": "'false'", "REWARD_KIND": "logical_constraint or potential_shaping",
    "$END": "end of file",
}

_FUNCTIONS = {"min": (2, None), "max": (2, None), "abs": (1, 1), "exp": (1, 1)}


def grammar_text() -> str:
    """The grammar shipped as package data (`dlreward.grammars`), or the checkout's copy."""
    try:
        return resources.files("dlreward.grammars").joinpath("mx.lark").read_text("utf-8")
    except (ModuleNotFoundError, FileNotFoundError):
        return (Path(__file__).parents[2] / "grammars" / "mx.lark").read_text("utf-8")


@functools.lru_cache(maxsize=1)
def _parser() -> Lark:
    return Lark(grammar_text(), parser="lalr", propagate_positions=True,
                maybe_placeholders=False)


def parse(source: str, filename: str = "<string>") -> ast.Program:
    """Parse `.mx` text into a `Program`; raises `MxError` with position and caret."""
    try:
        tree = _parser().parse(source)
    except lark.exceptions.UnexpectedInput as exc:
        raise _syntax_error(exc, source, filename) from None
    builder = _Builder(filename, source)
    try:
        declarations = builder.transform(tree).children
    except lark.exceptions.VisitError as exc:  # lark wraps what the transformer raises
        if isinstance(exc.orig_exc, MxError):
            raise exc.orig_exc from None
        raise
    return ast.Program(filename, source, tuple(declarations))


def _syntax_error(exc: lark.exceptions.UnexpectedInput, source: str, filename: str) -> MxError:
    span = ast.Span(filename, exc.line, exc.column, exc.pos_in_stream or 0,
                    (exc.pos_in_stream or 0) + 1)
    if isinstance(exc, lark.exceptions.UnexpectedToken):
        found = "end of file" if exc.token.type == "$END" else repr(str(exc.token))
        expected = sorted({_TERMINAL_NAMES.get(t, repr(t.lower())) for t in exc.accepts
                           if not t.startswith("__")})
        what = f"unexpected {found}; expected " + ", ".join(expected)
        length = max(1, len(str(exc.token)))
    elif isinstance(exc, lark.exceptions.UnexpectedCharacters):
        expected = sorted({_TERMINAL_NAMES.get(t, repr(t.lower())) for t in exc.allowed or ()
                           if not t.startswith("__")})
        what = f"unexpected character {source[exc.pos_in_stream]!r}"
        if expected:
            what += "; expected " + ", ".join(expected)
        length = 1
    else:  # UnexpectedEOF
        what = "unexpected end of file"
        length = 1
    return MxError(f"syntax error: {what}", span, source, length)


@v_args(meta=True)
class _Builder(Transformer):
    """Lark tree -> AST; one method per grammar rule alias."""

    def __init__(self, filename: str, source: str):
        super().__init__()
        self.filename = filename
        self.source = source

    # -- helpers
    def _span(self, meta_or_token) -> ast.Span:
        if isinstance(meta_or_token, Token):
            t = meta_or_token
            return ast.Span(self.filename, t.line, t.column, t.start_pos, t.end_pos)
        m = meta_or_token
        return ast.Span(self.filename, m.line, m.column, m.start_pos, m.end_pos)

    def _term(self, node, role: str):
        if isinstance(node, ast.FORMULA_TYPES):
            raise error_at(f"{role} must be a term, but this is a formula", node.span,
                           self.source)
        return node

    def _formula(self, node, role: str):
        # a bare name may be a formula definition: `resolve` decides
        if isinstance(node, ast.TERM_TYPES) and not isinstance(node, ast.Ref):
            raise error_at(f"{role} must be a formula, but this is a term", node.span,
                           self.source)
        return node

    # -- terms
    def number(self, meta, children):
        (tok,) = children
        return ast.Num(float(tok), str(tok), self._span(tok))

    def name(self, meta, children):
        (tok,) = children
        return ast.Ref(str(tok), False, self._span(tok))

    def postname(self, meta, children):
        (tok,) = children
        return ast.Var(str(tok)[:-1], True, self._span(tok))

    def nullary(self, meta, children):
        (tok,) = children
        return ast.Ref(str(tok), True, self._span(meta))

    def call(self, meta, children):
        tok, *args = children
        fname = str(tok)
        if fname not in _FUNCTIONS:
            raise error_at(f"unknown function '{fname}'; known: " + ", ".join(_FUNCTIONS),
                           self._span(tok), self.source)
        low, high = _FUNCTIONS[fname]
        if len(args) < low or (high is not None and len(args) > high):
            want = f"{low}" if low == high else f"at least {low}"
            raise error_at(f"{fname} takes {want} argument(s), got {len(args)}",
                           self._span(meta), self.source)
        args = tuple(self._term(a, f"an argument of {fname}") for a in args)
        return ast.Call(fname, args, self._span(meta))

    def _binary(self, meta, children, op):
        left, _, right = children
        return ast.BinOp(op, self._term(left, f"the left operand of '{op}'"),
                         self._term(right, f"the right operand of '{op}'"), self._span(meta))

    def add(self, meta, children):
        return self._binary(meta, children, "+")

    def sub(self, meta, children):
        return self._binary(meta, children, "-")

    def mul(self, meta, children):
        return self._binary(meta, children, "*")

    def div(self, meta, children):
        return self._binary(meta, children, "/")

    def pow(self, meta, children):
        return self._binary(meta, children, "^")

    def neg(self, meta, children):
        _, operand = children
        return ast.Neg(self._term(operand, "the operand of unary '-'"), self._span(meta))

    # -- formulas
    def true(self, meta, children):
        return ast.Truth(True, self._span(meta))

    def false(self, meta, children):
        return ast.Truth(False, self._span(meta))

    def compare(self, meta, children):
        left, op, right = children
        op = {"≤": "<=", "≥": ">=", "≠": "!="}.get(str(op), str(op))
        return ast.Compare(op, self._term(left, f"the left side of '{op}'"),
                           self._term(right, f"the right side of '{op}'"), self._span(meta))

    def not_(self, meta, children):
        _, operand = children
        return ast.Not(self._formula(operand, "the operand of '!'"), self._span(meta))

    def _connective(self, meta, children, symbol):
        left, _, right = children
        return (self._formula(left, f"the left operand of '{symbol}'"),
                self._formula(right, f"the right operand of '{symbol}'"), self._span(meta))

    def and_(self, meta, children):
        left, right, span = self._connective(meta, children, "&")
        return ast.And((left, right), span)

    def or_(self, meta, children):
        left, right, span = self._connective(meta, children, "|")
        return ast.Or((left, right), span)

    def implies(self, meta, children):
        return ast.Implies(*self._connective(meta, children, "->"))

    def reverse_implies(self, meta, children):
        left, right, span = self._connective(meta, children, "<-")
        return ast.Implies(right, left, span)

    def iff(self, meta, children):
        return ast.Iff(*self._connective(meta, children, "<->"))

    # -- scaling functions
    def case(self, meta, children):
        value, condition = children
        return ast.Piece(self._term(value, "a case value"),
                         self._formula(condition, "a case condition"), self._span(meta))

    def otherwise(self, meta, children):
        (value,) = children
        return ast.Piece(self._term(value, "a case value"), None, self._span(meta))

    always = otherwise

    def pieces(self, meta, children):
        return tuple(children)

    # -- safety expressions and rewards
    def q_of(self, meta, children):
        (tok,) = children
        return ast.QOf(str(tok), self._span(tok))

    def uniform(self, meta, children):
        tok, operand = children
        return ast.Uniform(str(tok), operand, self._span(tok))

    def safety_ref(self, meta, children):
        (tok,) = children
        return ast.SafetyRef(str(tok), self._span(tok))

    def rule_variables(self, meta, children):
        tok, names = children
        return ast.ScaleRule(str(tok), variables=frozenset(str(n) for n in names),
                             span=self._span(tok))

    def rule_term(self, meta, children):
        tok, target = children
        return ast.ScaleRule(str(tok), target=self._term(target, "a scaling target"),
                             span=self._span(tok))

    def componentwise(self, meta, children):
        operand, *rules = children
        return ast.Componentwise(operand, tuple(rules), self._span(meta))

    def option(self, meta, children):
        tok, value = children
        return (str(tok), self._term(value, f"option {tok}"), self._span(tok))

    def reward_call(self, meta, children):
        kind, safety, *items = children
        stray = [i for i in items if isinstance(i, ast.ScaleRule)]
        if stray:
            raise error_at(f"'{stray[0].scaling} on ...' needs 'with' after the safety reward",
                           stray[0].span, self.source)
        return (str(kind), safety, tuple(items), self._span(kind))

    def reward_call_with(self, meta, children):
        """`kind(R_S with C1 on ..., C2 on ..., option = value, ...)`: rules, then options."""
        kind, safety, *items = children
        options = [i for i in items if not isinstance(i, ast.ScaleRule)]
        count = next((n for n, i in enumerate(items) if not isinstance(i, ast.ScaleRule)),
                     len(items))
        late = [i for i in items[count:] if isinstance(i, ast.ScaleRule)]
        if late:
            raise error_at("scale rules must come before the options", late[0].span,
                           self.source)
        rules = tuple(items[:count])
        return (str(kind), ast.Componentwise(safety, rules, self._span(meta)), tuple(options),
                self._span(kind))

    def name_list(self, meta, children):
        return tuple(children)

    # -- declarations
    def _decl(self, meta, kind, name, value):
        return ast.Declaration(kind, str(name), value, self._span(name) if name else
                               self._span(meta))

    def param(self, meta, children):
        tok, value = children
        return self._decl(meta, "param", tok, self._term(value, "a parameter value"))

    def state(self, meta, children):
        (names,) = children
        return ast.Declaration("state", "", tuple((str(n), self._span(n)) for n in names),
                               self._span(meta))

    def definition(self, meta, children):
        tok, value = children
        return self._decl(meta, "def", tok, value)

    def monitor(self, meta, children):
        tok, value = children
        return self._decl(meta, "monitor", tok, self._formula(value, "a monitor"))

    def scaling(self, meta, children):
        tok, variable, pieces = children
        function = ast.ScalingFunction(str(tok), str(variable), pieces, self._span(tok))
        return self._decl(meta, "scaling", tok, function)

    def safety(self, meta, children):
        tok, value = children
        return self._decl(meta, "safety", tok, value)

    def reward(self, meta, children):
        tok, (kind, safety, options, span) = children
        return self._decl(meta, "reward", tok,
                          ast.RewardDecl(str(tok), kind, safety, options, span))

    def tolerance(self, meta, children):
        (value,) = children
        return ast.Declaration("tolerance", "tolerance",
                               self._term(value, "the tolerance"), self._span(meta))

    def import_file(self, meta, children):
        (tok,) = children
        return ast.Declaration("import", str(tok)[1:-1], None, self._span(tok))

