"""Read KeYmaera 3 problem files (`\\functions {...} \\programVariables {...} \\problem {...}`)
into the dL entry that the KeYmaera X form of the same model gives.

Entry point: `parse_entries(text, filename) -> (Entry,)`; `reader.parse_file` calls it for a
file that starts, after comments and white space, with a `\\` keyword (`is_keymaera3`): `.key`
names problem files of both generations, so the content decides, not the suffix. The grammar is
`grammars/key3.lark`; as for archives, the transformer runs inside the LALR parser and every
error names file, line and column with a caret. docs/keymaera3.md has the whole mapping.

The entry is read as the KeYmaera X `ArchiveEntry` that `dlreward convert` writes for it (named
after the file, `kind` "ArchiveEntry"), so names are bound as strictly as KeYmaera 3 binds them:
`\\functions` constants are Definitions constants, written `b` or `b()`; the variables of
`\\programVariables` and `\\nonRigid R u;` (in the order of the file), then those a modality
declares (`\\[R x; ...\\]`), are the ProgramVariables; an external function that `.mx` has
(`\\external R Sqrt(R);`, and the built-in Abs, Min, Max) is KeYmaera X's `import kyx.math.sqrt;`
where it is used. KeYmaera 3 constructs without a meaning for a controller monitor (trace
modalities, games, parallel composition, sorts other than R, differential inequalities and
differential-algebraic constraints, external functions `.mx` does not have) are refused by name
where they are written.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from pathlib import Path

from lark import Lark, Token

from ..compiler.errors import MxError
from ..compiler.language import ast
from ..compiler.language.ast import Node, Span, node
from ..compiler.language.functions import FUNCTIONS
from ..compiler.language.parse import FormulaBuilder, lalr_parser, run_parser
from ..compiler.language.traversal import transform, walk
from . import dl
from .archive import number_text
from .elaborate import MATH

LIBRARY = "kyx.math"

# KeYmaera 3's external functions with a meaning in `.mx`: their names in KeYmaera X's kyx.math
EXTERNALS = {
    name: kyx
    for name, kyx in (
        ("Sqrt", "sqrt"),
        ("Exp", "exp"),
        ("Abs", "abs"),
        ("Min", "min"),
        ("Max", "max"),
        ("E", "e"),
    )
    if kyx in MATH
}
# the externals every KeYmaera 3 problem has, declared by its own rules (dLRules.key)
BUILT_IN = {"Abs": 1, "Min": 2, "Max": 2}

# Tokens refused as they are read: what follows them is not KeYmaera 3 that dlreward reads
REFUSED = {
    "TRACE_OPEN": "{token} is a trace modality of differential temporal dynamic logic (dTL): "
    "it speaks about every state of a run, which a controller monitor of one "
    "control step cannot check; write \\[ ... \\] for the box modality",
    "GAME_OPEN": "{token} opens a hybrid game of differential game logic (dDGL): a game has no "
    "controller monitor",
    "PARALLEL": "{token} is KeYmaera 3's parallel composition of programs: it has no "
    "meaning for a controller monitor (dL has no parallel composition)",
    "UPDATE_OPEN": "{token} starts a KeY update {{x := θ}}φ, which belongs to KeY's proofs: "
    "write the assignment as a program, \\[x := θ\\]φ",
    "OTHER_SECTION": "{token} is not read: dlreward reads KeYmaera 3's hybrid problem files, "
    "whose sections are \\sorts, \\functions, \\programVariables, "
    "\\predicates, \\problem and \\settings, and whose formulas use "
    "\\forall, \\exists, \\[...\\] and \\<...\\>",
}

# KeY keywords that an `OTHER_SECTION` token may be, with what they are
KEY_KEYWORDS = {
    "\\throughout": "a trace modality of differential temporal dynamic logic (dTL), which a "
    "controller monitor of one control step cannot check",
    "\\box": "KeY's long form of a modality: write \\[ α \\]",
    "\\diamond": "KeY's long form of a modality: write \\< α \\>",
    "\\modality": "a schematic modality of KeY's proof rules",
    "\\schemaVariables": "a section of KeY's proof rules (taclets), not of a hybrid model",
    "\\rules": "a section of KeY's proof rules (taclets), not of a hybrid model",
    "\\javaSource": "a section of KeY's Java verification problems, not of a hybrid model",
    "\\include": "an inclusion of KeY's rule files",
}

# names for the KeYmaera 3 grammar's terminals that the `.mx` reporter does not know
_NAMES = {
    "'box_open'": "'\\['",
    "'box_close'": "'\\]'",
    "'diamond_open'": "'\\<'",
    "'diamond_close'": "'\\>'",
    "'assign'": "':='",
    "'if'": "'if'",
    "'then'": "'then'",
    "'else'": "'else'",
    "'fi'": "'fi'",
    "'end'": "'end'",
    "'while'": "'while'",
    "'elihw'": "'elihw'",
    "'sorts'": "\\sorts",
    "'functions'": "\\functions",
    "'programvariables'": "\\programVariables",
    "'predicates'": "\\predicates",
    "'problem'": "\\problem",
    "'settings'": "\\settings",
    "'external'": "\\external",
    "'nonrigid'": "\\nonRigid",
    "'other_section'": "another \\section",
    "'trace_open'": "'\\[['",
    "'game_open'": "'\\('",
    "'parallel'": "'||'",
    "'primes'": "x''",
    "a quoted file name": "a quoted string",
    "'at'": "'@'",
    "'dot'": "'.'",
    "'seqarrow'": "'==>'",
    "'update_open'": "'{'",
    "'dollar_name'": "$n",
}

_LEADING = re.compile(r"(\s+|//[^\n]*|/\*(.|\n)*?\*/)*")


@functools.lru_cache(maxsize=1)
def _parser() -> Lark:
    builder = _Builder()
    return lalr_parser(
        "key3.lark",
        transformer=builder,
        lexer_callbacks={name: builder.refuse_token for name in REFUSED},
    )


def start_of_text(text: str) -> int:
    """The offset of the first character after the leading white space and comments."""
    match = _LEADING.match(text)
    assert match is not None  # the pattern matches the empty string too
    return match.end()


def is_keymaera3(text: str) -> bool:
    """A KeYmaera 3 problem file starts, after comments and white space, with a `\\` keyword
    (`\\sorts`, `\\functions`, `\\programVariables`, `\\problem`, ...); no KeYmaera X archive
    does."""
    return text.startswith("\\", start_of_text(text))


def parse_entries(text: str, filename: str = "<string>") -> tuple:
    """The one entry of a KeYmaera 3 problem file, named after the file. Raises `MxError` with
    a position on a syntax error and on what is refused."""
    try:
        tree = run_parser(_parser(), text, filename)
    except MxError as error:
        raise _as_keymaera3(error) from None
    return (_entry(tree.children, filename, text),)


def _as_keymaera3(error: MxError) -> MxError:
    """A syntax error says that the file was read as a KeYmaera 3 problem file."""
    message = error.message
    if message.startswith("syntax error"):
        message = message.replace(
            "syntax error", "syntax error (read as a KeYmaera 3 problem file)", 1
        )
        for name, friendly in _NAMES.items():
            message = message.replace(name, friendly)
    return MxError(message, error.span, error.source, error.length)


# ------------------------------------------------------------------------------ the entry


@dataclass(frozen=True)
class External:
    """`\\external R Sqrt(R);`: its KeYmaera X name (None: `.mx` has no such function)."""

    name: str
    kyx: str | None
    arity: int
    span: Span | None  # None for a built-in one


def _entry(sections: list, filename: str, text: str) -> dl.Entry:
    """The sections, in any order, as one entry: the definitions, the program variables
    (`\\programVariables` and `\\nonRigid` ones in the order of the file, then the modalities'
    declarations), the problem with its external functions in KeYmaera X's terms (and an
    `import` definition for each one it uses)."""
    definitions, variables, problems = {}, [], []
    externals = {
        name: External(name, EXTERNALS.get(name), arity, None) for name, arity in BUILT_IN.items()
    }
    seen: dict = {}
    for section in (s for s in sections if s is not None):
        kind, items = section
        if kind == "problem":
            problems.append(items)
            continue
        for item in items:
            _declare_once(item.name, item.span, seen, text)
            externals.pop(item.name, None)  # a declaration of Abs overrides the built-in one
            if isinstance(item, dl.Definition):
                definitions[item.name] = item
            elif isinstance(item, External):
                externals[item.name] = item
            else:
                variables.append(item.name)
    if not problems:
        raise MxError(
            f"{filename}: a KeYmaera 3 problem file without a \\problem section: nothing to monitor"
        )
    if len(problems) > 1:
        raise _error_in(
            text, "a second \\problem: a KeYmaera 3 problem file has one", problems[1][2]
        )
    problem, declared, span = problems[0]
    for name, where in declared:
        if name in seen and name not in variables:  # a constant, a function, an external
            raise _error_in(
                text,
                f"'{name}' is declared in \\functions and again as a "
                "program variable of a modality, which KeYmaera 3 reads as "
                "a new variable hiding the function: rename one of them",
                where,
            )
        if name not in variables:
            variables.append(name)
    problem, used = _with_externals(problem, externals, text)
    imports = {
        kyx: dl.Definition("import", kyx, (LIBRARY,), None, externals[name].span)
        for name, kyx in used
    }
    return dl.Entry(
        Path(filename).stem,
        "ArchiveEntry",
        {**imports, **definitions},
        tuple(variables),
        problem,
        span,
        filename,
        text,
    )


@dataclass(frozen=True)
class _Variable:
    name: str
    span: Span


def _declare_once(name: str, span: Span, seen: dict, text: str) -> None:
    if name in seen:
        raise _error_in(text, f"'{name}' is declared twice (first at line {seen[name].line})", span)
    seen[name] = span


def _error_in(text: str, message: str, span: Span) -> MxError:
    return MxError(message, span, text, max(1, span.end - span.start))


def _with_externals(problem, externals: dict, text: str) -> tuple:
    """Each use of an external function as KeYmaera X writes it: `Sqrt(x)` is `sqrt(x)`, `E`
    is `e()` of kyx.math; one without a `.mx` meaning is refused where it is used. Also the
    (KeYmaera 3 name, kyx.math name) of those used, in the order of the text."""
    used: dict = {}

    def rewrite(current, children):
        if isinstance(current, (dl.Apply, ast.Ref)) and current.name in externals:
            external = externals[current.name]
            args = current.args if isinstance(current, dl.Apply) else ()
            used.setdefault(current.span.start, (external.name, external.kyx))
            return _external_call(external, args, current.span, text)
        return None

    problem = transform(problem, rewrite)
    return problem, list(dict.fromkeys(used[start] for start in sorted(used)))


def _external_call(external: External, args: tuple, span: Span, text: str):
    if external.kyx is None:
        raise _error_in(
            text,
            f"'{external.name}' is an external function of KeYmaera 3 that "
            ".mx does not have, so a monitor cannot evaluate it (those it "
            f"has: {', '.join(EXTERNALS)})",
            span,
        )
    if len(args) != external.arity:
        raise _error_in(
            text, f"{external.name} takes {external.arity} argument(s), got {len(args)}", span
        )
    if external.kyx not in FUNCTIONS:  # a constant of kyx.math (`E` is `e()`)
        return ast.Ref(external.kyx, True, span)
    while len(args) > 2 and FUNCTIONS[external.kyx].keymaerax == 2:  # Min(a, b, c)
        args = args[:-2] + (ast.Call(external.kyx, args[-2:], span),)
    return ast.Call(external.kyx, tuple(args), span)


@node
class Declared(Node):
    """`R x, y; α` at the start of a modality's program: the program variables it declares and
    the program after them (None: a modality of declarations only, `\\[R x\\]φ`, which is φ).
    Only the parser holds one: `_without_declarations` takes it apart."""

    CHILDREN = ("program",)
    names: tuple  # ((name, span), ...)
    program: Node
    span: Span | None = None


def _without_declarations(problem) -> tuple:
    """The problem without `Declared` programs, and the (name, span) they declare in the order
    of the text, each name once."""
    declared = []

    def rewrite(current, children):
        if isinstance(current, dl.Modality) and isinstance(current.program, Declared):
            declared.extend(current.program.names)
            if current.program.program is None:
                return current.post
            return dl.Modality(current.kind, current.program.program, current.post, current.span)
        return None

    problem = transform(problem, rewrite)
    names: dict = {}
    for name, span in sorted(declared, key=lambda item: item[1].start):
        names.setdefault(name, span)
    return problem, tuple(names.items())


# --------------------------------------------------------------------------- the builder


class _Builder(FormulaBuilder):
    """KeYmaera 3's sections, declarations and hybrid programs, on top of the formulas and
    terms that `.mx` and archives share (a user function `f(x)` is a `dl.Apply` here)."""

    def refuse_token(self, token: Token) -> Token:
        """Called by the lexer for the tokens of `REFUSED`."""
        message = REFUSED[token.type].format(token=f"'{token}'")
        if token.type == "OTHER_SECTION" and str(token) in KEY_KEYWORDS:
            message = f"'{token}' is {KEY_KEYWORDS[str(token)]}; dlreward does not read it"
        raise self._error(message, self._span(token))

    # -- sections
    def sorts(self, children):
        for sort in children[1:]:
            self._real(sort)
        return None

    def _real(self, sort: Token) -> None:
        """KeYmaera 3's sort of the reals, R; any other sort is refused."""
        if str(sort) != "R":
            raise self._error(
                f"the sort {sort}: only the reals R have a meaning for a "
                "controller monitor (KeYmaera 3's other sorts, QdL's object "
                "sorts and KeY's Java types, do not)",
                self._span(sort),
            )

    def functions(self, children):
        return ("declarations", [c for c in children[1:] if c is not None])

    def declared(self, children):
        """`R b;` is a constant, `R f(R);` a function without a definition."""
        sort, name, *arguments = children
        self._real(sort)
        parameters = arguments[0] if arguments else ()
        kind = "function" if parameters else "constant"
        return dl.Definition(kind, str(name), parameters, None, self._span(name))

    def external(self, children):
        """`\\external R Sqrt(R);`: a function KeYmaera 3's arithmetic interprets."""
        _, sort, name, *arguments = children
        self._real(sort)
        return External(
            str(name),
            EXTERNALS.get(str(name)),
            len(arguments[0]) if arguments else 0,
            self._span(name),
        )

    def nonrigid(self, children):
        """`\\nonRigid R u;` is a program variable; a non-rigid function `\\nonRigid R f(C);`
        (QdL's arrays) has no meaning for a monitor."""
        *_, sort, name = [c for c in children if not isinstance(c, tuple)]
        self._real(sort)
        if isinstance(children[-1], tuple) and children[-1]:
            raise self._error(
                f"the non-rigid function {name}: KeYmaera 3's functions that a "
                "program changes (QdL) have no meaning for a controller monitor",
                self._span(name),
            )
        return _Variable(str(name), self._span(name))

    def arguments(self, children):
        sorts = [c for c in children if isinstance(c, Token) and c.type == "NAME"]
        for sort in sorts:
            self._real(sort)
        return tuple(f"_{k}" for k in range(len(sorts)))

    def variables(self, children):
        return ("declarations", [v for line in children[1:] for v in line])

    def variable_line(self, children):
        sort, *names = children
        self._real(sort)
        return [_Variable(str(n), self._span(n)) for n in names]

    def predicates(self, children):
        return ("declarations", children[1:])

    def predicate(self, children):
        name, *arguments = children
        return dl.Definition(
            "predicate", str(name), arguments[0] if arguments else (), None, self._span(name)
        )

    def problem(self, children):
        keyword, formula = children
        formula, declared = _without_declarations(self._formula(formula, "the problem"))
        return ("problem", (formula, declared, self._span(keyword)))

    def sequent(self, children):
        """KeY's sequent `Γ ==> Δ`: the conjunction of Γ implies the disjunction of Δ."""
        arrow = next(c for c in children if isinstance(c, Token))
        antecedent = children[0] if children[0] is not arrow else ()
        succedent = children[-1] if children[-1] is not arrow else ()
        right = _joined(ast.Or, list(succedent), ast.Truth(False, self._span(arrow)))
        if not antecedent:
            return right
        return ast.Implies(
            _joined(ast.And, list(antecedent), None), right, self._span(antecedent[0], arrow)
        )

    def formulas(self, children):
        if len(children) == 1:
            return (self._formula(children[0], "a formula of a sequent"),)
        return children[0] + (self._formula(children[1], "a formula of a sequent"),)

    def settings(self, children):
        return None

    # -- declarations
    def declaration(self, children):
        """`R x, y`: program variables (a modality's) or quantified variables."""
        sort, *names = children
        self._real(sort)
        return tuple((str(n), self._span(n)) for n in names)

    def declarations(self, children):
        return tuple(name for declaration in children for name in declaration)

    def modal_program(self, children):
        if len(children) == 1 and not isinstance(children[0], tuple):
            return children[0]
        names, program = children[0], (children[1] if len(children) > 1 else None)
        return Declared(names, program, names[0][1])

    # -- programs
    def test(self, children):
        _, condition = children
        return dl.Test(self._formula(condition, "a test ?Q"), condition.span)

    def assign(self, children):
        name, _, value = children
        return dl.Assign(
            str(name), self._term(value, f"the value assigned to {name}"), self._span(name, value)
        )

    def assign_any(self, children):
        name = children[0]
        return dl.AssignAny(str(name), self._span(name))

    def array_assign(self, children):
        name = children[0]
        raise self._error(
            f"an assignment to {name}(...): KeYmaera 3's functions that a program "
            "changes (QdL) have no meaning for a controller monitor",
            self._span(name),
        )

    def quantified_statement(self, children):
        """`\\exists R u; {x' = u}` (a differential-algebraic constraint) and `\\forall R i;
        x := ...` (QdL's quantified assignments and ODEs): no controller monitor."""
        quantifier, _, statement = children
        what = (
            "a differential-algebraic constraint"
            if str(quantifier) == "\\exists"
            else "a quantified differential equation (QdL)"
        )
        if not isinstance(statement, dl.ODE):
            what = "a quantified assignment (QdL)"
        raise self._error(
            f"{what} {quantifier} ... in a program: dlreward monitors ODEs "
            "x' = θ and assignments of dL only",
            self._span(quantifier),
        )

    def choice(self, children):
        left, _, right = children
        return dl.Choice(left, right, left.span)

    def compose(self, children):
        first, second = children
        return dl.Compose(first, second, first.span)

    def group(self, children):
        _, program, _ = children
        return program

    def annotated(self, children):
        """An annotation (`@invariant(...)`, `@candidate(...)`) is a proof hint: dropped."""
        return children[0]

    def annotation(self, children):
        return None

    def loop(self, children):
        body = children[0]
        return dl.Loop(body, body.span)

    def if_then(self, children):
        """`if F then α fi` is `{?F; α} ++ ?!F`, as KeYmaera X reads its `if (F) {α}`."""
        keyword, condition, _, then, _ = children
        condition = self._formula(condition, "the condition of if")
        span = self._span(keyword)
        return dl.Choice(
            dl.Compose(dl.Test(condition, condition.span), then, span),
            dl.Test(ast.Not(condition, condition.span), condition.span),
            span,
        )

    def if_then_else(self, children):
        """`if F then α else β fi` is `{?F; α} ++ {?!F; β}`."""
        keyword, condition, _, then, _, otherwise, _ = children
        condition = self._formula(condition, "the condition of if")
        span = self._span(keyword)
        return dl.Choice(
            dl.Compose(dl.Test(condition, condition.span), then, span),
            dl.Compose(
                dl.Test(ast.Not(condition, condition.span), condition.span), otherwise, span
            ),
            span,
        )

    def while_loop(self, children):
        """`while (F) α end` is `{?F; α}*; ?!F`."""
        keyword, _, condition, _, body, _ = children
        condition = self._formula(condition, "the condition of while")
        span = self._span(keyword)
        return dl.Compose(
            dl.Loop(dl.Compose(dl.Test(condition, condition.span), body, span), span),
            dl.Test(ast.Not(condition, condition.span), condition.span),
            span,
        )

    # -- ODEs
    def bare_ode(self, children):
        """`x' = θ` without braces (KeYmaera 3): an ODE of one equation, no domain."""
        primed, op, rate = children
        equation = self.compare([self.primed([primed]), op, rate])
        variable, rate = self._equation(equation)
        return dl.ODE((variable,), (rate,), ast.Truth(True), self._span(primed))

    def ode(self, children):
        """`{x' = θ, y' = η, Q}`, `{x' = θ & Q}`, `{x' = θ; y' = η}`: each part's conjuncts
        are equations `x' = θ` or, free of primes, the evolution domain."""
        variables, rates, domain = [], [], []
        for part in children[1:-1]:
            for conjunct in _conjuncts(self._formula(part, "a part of an ODE")):
                if not _primed(conjunct):
                    domain.append(conjunct)
                    continue
                variable, rate = self._equation(conjunct)
                if variable in variables:
                    raise self._error(f"{variable}' is given twice in one ODE", conjunct.span)
                variables.append(variable)
                rates.append(rate)
        if not variables:
            raise self._error(
                "an ODE without equations, only an evolution domain {Q}: "
                "dlreward monitors ODEs x' = θ (write ?Q for a test)",
                self._span(children[0]),
            )
        return dl.ODE(
            tuple(variables),
            tuple(rates),
            _joined(ast.And, domain, ast.Truth(True)),
            self._span(children[0]),
        )

    def _equation(self, formula) -> tuple:
        """(x, θ) of the equation `x' = θ`; what else an ODE may hold in KeYmaera 3 is refused
        by name: a differential inequality, a differential-algebraic constraint."""
        if isinstance(formula, ast.Compare) and formula.op in ("<", "<=", ">", ">="):
            raise self._error(
                f"a differential inequality ({formula.op} with a primed "
                "variable): dlreward monitors ODEs x' = θ only",
                formula.span,
            )
        if not isinstance(formula, ast.Compare) or formula.op != "=":
            raise self._error(
                "a differential-algebraic constraint (a formula over primed "
                "variables that is no equation x' = θ): dlreward monitors ODEs "
                "x' = θ only",
                formula.span,
            )
        left, right = formula.left, formula.right
        if not (_is_primed(left) and not _primed(right)):
            raise self._error(
                "a differential-algebraic constraint: an equation of an ODE is "
                "x' = θ, with the primed variable on the left and no primes in θ",
                formula.span,
            )
        assert isinstance(left, dl.Apply)  # `_is_primed`: x' is the function ' applied to x
        variable = left.args[0]
        assert isinstance(variable, ast.Ref)  # as `primed` builds it
        return variable.name, right

    def primed(self, children):
        """`x'` (or `` x` ``): in an ODE or an annotation."""
        (tok,) = children
        return dl.Apply("'", (ast.Ref(str(tok)[:-1], False, self._span(tok)),), self._span(tok))

    def primes(self, children):
        (tok,) = children
        raise self._error(
            f"a higher derivative {tok}: dlreward monitors first-order ODEs "
            "x' = θ (introduce a variable for the derivative)",
            self._span(tok),
        )

    # -- formulas and terms
    def number(self, children):
        """A literal, spelt as KeYmaera X spells it (`.5` is `0.5`), so that the monitor
        reads as the KeYmaera X model's."""
        (tok,) = children
        return ast.Num(self._literal(tok), number_text(str(tok)), self._span(tok))

    def box(self, children):
        left, program, _, post = children
        return dl.Modality(
            "box", program, self._formula(post, "the formula after \\[α\\]"), self._span(left, post)
        )

    def diamond(self, children):
        left, program, _, post = children
        return dl.Modality(
            "diamond",
            program,
            self._formula(post, "the formula after \\<α\\>"),
            self._span(left, post),
        )

    def quantified(self, children):
        """`\\forall R x; φ` (also `.` after the variable); `R x, y` quantifies both."""
        quantifier, names, body = children
        kind = "forall" if str(quantifier) == "\\forall" else "exists"
        body = self._formula(body, f"the formula after {quantifier}")
        for name, _ in reversed(names):
            body = dl.Quantifier(kind, name, body, self._span(quantifier, body))
        return body

    def _user_function(self, tok: Token, args: tuple, span: ast.Span):
        return dl.Apply(str(tok), args, span)


def _conjuncts(formula) -> list:
    """The conjuncts of a conjunction, in order (iteratively)."""
    found, stack = [], [formula]
    while stack:
        current = stack.pop()
        if isinstance(current, ast.And):
            stack.extend(reversed(current.parts))
        else:
            found.append(current)
    return found


def _joined(kind, parts: list, empty):
    """`a & (b & c)`, as KeYmaera X reads `a & b & c` (or `|`); `empty` for none."""
    if not parts:
        return empty
    result = parts[-1]
    for part in reversed(parts[:-1]):
        result = kind((part, result), part.span)
    return result


def _is_primed(term) -> bool:
    return isinstance(term, dl.Apply) and term.name == "'"


def _primed(formula) -> bool:
    return any(_is_primed(n) for n in walk(formula))
