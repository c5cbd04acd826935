"""Entries as a KeYmaera X archive: the text `dlreward convert` writes for a KeYmaera 3 problem
file (or a KeYmaera X archive, written again), which dlreward and KeYmaera X read back.

Entry point: `archive_text(entries) -> str`, one `ArchiveEntry "name" Definitions ... End.
ProgramVariables ... End. Problem ... End. End.` per entry. `ArchivePrinter` prints programs,
formulas and terms in KeYmaera X syntax with the fewest braces and parentheses that keep the
tree: reading the text back gives equal entries (`reads_back` checks it), the same tree, not
only the same meaning. So KeYmaera 3's groupings survive where KeYmaera X would group
otherwise: `(a ++ b); c` is written `{a ++ b} c`, `(-x)*y` keeps its parentheses.
"""

from __future__ import annotations

import dataclasses
from decimal import Decimal

from ..compiler.errors import MxError
from ..compiler.language import ast
from ..compiler.language.show import ATOM, KeYmaeraXPrinter, Printed
from . import dl

ENTRY_KINDS = ("ArchiveEntry", "Theorem", "Lemma", "Exercise")  # KeYmaera X's entry keywords

# binding strengths of programs (larger binds tighter): a choice is loosest in KeYmaera X
CHOICE, SEQUENCE, STATEMENT = 1, 2, 3
PREFIX = KeYmaeraXPrinter.FORMULA["!"]  # modalities and quantifiers, as `!`


class ArchivePrinter(KeYmaeraXPrinter):
    """The parsed nodes of an entry (names unresolved, dL's programs, modalities and
    quantifiers) in KeYmaera X syntax."""

    # -- terms
    def _print_Num(self, node):
        return Printed(number_text(node.text or repr(node.value)), ATOM)

    def _print_BinOp(self, node, left, right):
        """`a - (b + c)` and `a * (b * c)` keep their parentheses: KeYmaera X reads `+ - * /`
        to the left, `^` to the right."""
        strength = self.PRECEDENCE[node.op]
        if node.op == "^":
            return Printed(
                f"{self.wrap(left, strength + 1)}^{self.wrap(right, strength)}", strength
            )
        needed = ATOM if isinstance(node.right, ast.Neg) else strength + 1
        return Printed(
            f"{self.wrap(left, strength)} {node.op} {self.wrap(right, needed)}", strength
        )

    def _print_Ref(self, node):
        return Printed(node.name + "()" if node.nullary_call else node.name, ATOM)

    def _print_Apply(self, node, args):
        if node.name == "'":  # x', of an annotation or a differential invariant
            return Printed(args[0].text + "'", ATOM)
        return Printed(f"{node.name}({', '.join(a.text for a in args)})", ATOM)

    # -- formulas
    def _print_And(self, node, parts):
        return self._right_nested(parts, "&")

    def _print_Or(self, node, parts):
        return self._right_nested(parts, "|")

    def _right_nested(self, parts, symbol: str) -> Printed:
        """`a & b & c` is `a & (b & c)` in KeYmaera X: a conjunction on the left keeps its
        parentheses, `(a & b) & c`."""
        strength = self.FORMULA[symbol]
        texts = [self.wrap(p, strength + 1) for p in parts[:-1]] + [self.wrap(parts[-1], strength)]
        return Printed(f" {symbol} ".join(texts), strength)

    def _print_Quantifier(self, node, body):
        word = "\\forall" if node.kind == "forall" else "\\exists"
        return Printed(f"{word} {node.variable} ({body.text})", PREFIX)

    def _print_Modality(self, node, program, post):
        left, right = ("[", "]") if node.kind == "box" else ("<", ">")
        return Printed(f"{left}{program.text}{right}{self.wrap(post, PREFIX)}", PREFIX)

    # -- programs
    def _print_Assign(self, node, value):
        return Printed(f"{node.variable} := {value.text};", STATEMENT)

    def _print_AssignAny(self, node):
        return Printed(f"{node.variable} := *;", STATEMENT)

    def _print_Test(self, node, condition):
        return Printed(f"?{condition.text};", STATEMENT)

    def _print_Choice(self, node, left, right):
        return Printed(f"{_braced(left, SEQUENCE)} ++ {right.text}", CHOICE)

    def _print_Compose(self, node, first, second):
        """`α β`; KeYmaera X groups `α β γ` as `(α β) γ`, so a sequence on the right keeps its
        braces, and a choice on either side."""
        first, second = _braced(first, SEQUENCE), _braced(second, STATEMENT)
        return Printed(f"{first} {second}", SEQUENCE)

    def _print_Loop(self, node, body):
        return Printed(f"{{{body.text}}}*", STATEMENT)

    def _print_ODE(self, node, *parts):
        rates, domain = parts[:-1], parts[-1]
        equations = ", ".join(
            f"{x}' = {rate.text}" for x, rate in zip(node.variables, rates, strict=True)
        )
        if node.domain == ast.Truth(True):
            return Printed(f"{{{equations}}}", STATEMENT)
        return Printed(f"{{{equations} & {domain.text}}}", STATEMENT)

    def _print_ProgramConst(self, node):
        return Printed(f"{node.name};", STATEMENT)

    def _print_Game(self, node, *parts):
        raise MxError(f"{node.what} has no KeYmaera X archive form that dlreward writes")


def number_text(text: str) -> str:
    """A literal as KeYmaera X reads it: digits, optionally a point and more digits (`.5` is
    0.5, `2.` is 2, `1e-3` is 0.001), the same number."""
    if text.replace(".", "", 1).isdigit() and not text.startswith(".") and not text.endswith("."):
        return text
    return format(Decimal(text), "f")


def _braced(program: Printed, strength: int) -> str:
    return f"{{{program.text}}}" if program.strength < strength else program.text


def archive_text(entries) -> str:
    """The entries as one KeYmaera X archive."""
    return "\n".join(entry_text(entry) for entry in entries)


def entry_text(entry: dl.Entry) -> str:
    """One `ArchiveEntry` (or `Theorem`, `Lemma`, `Exercise`, as the entry was read): its
    definitions, program variables and problem."""
    if entry.kind not in ENTRY_KINDS:
        raise MxError(
            f"{entry.file}: entry '{entry.name}' is an older KeYmaera X problem file "
            "(Functions. ProgramVariables. Problem.), whose undeclared names are "
            "bound loosely: an archive of it would not mean the same, so it is not "
            "converted (dlreward reads it as it is)"
        )
    printer = ArchivePrinter()
    name = entry.name.replace('"', "'")
    lines = [f'{entry.kind} "{name}"', "", "Definitions"]
    lines += [
        f"  {_definition_text(d, printer)}"
        for d in entry.definitions.values()
        if d.name not in entry.constants
    ]
    lines += ["End.", "", "ProgramVariables"]
    lines += [f"  Real {v};" for v in entry.variables]
    lines += [f"  Real {c}();" for c in entry.constants]
    if entry.problem is not None:
        lines += ["End.", "", "Problem", f"  {printer.doprint(entry.problem)}"]
    lines += ["End.", "", "End.", ""]
    return "\n".join(lines)


def _definition_text(definition: dl.Definition, printer: ArchivePrinter) -> str:
    """`Real b;`, `Real f(Real);`, `Real f(Real x) = (θ);`, `Bool p(Real x) <-> (φ);`,
    `HP a ::= {α};`, `import kyx.math.sqrt;`."""
    kind, name, body = definition.kind, definition.name, definition.body
    if kind == "import":
        return f"import {definition.parameters[0]}.{name};"
    if kind == "program":
        assert body is not None  # a program definition has its program
        return f"HP {name} ::= {{{printer.doprint(body)}}};"
    if kind not in ("constant", "function", "predicate"):
        raise MxError(f"the {kind} definition {name} has no archive form that dlreward writes")
    sort = "Bool" if kind == "predicate" else "Real"
    unnamed = all(p == f"_{k}" for k, p in enumerate(definition.parameters))
    signature = ", ".join(
        "Real" if unnamed and body is None else f"Real {p}" for p in definition.parameters
    )
    head = (
        f"{sort} {name}({signature})"
        if definition.parameters or kind == "predicate"
        else f"{sort} {name}"
    )
    if body is None:
        return f"{head};"
    return f"{head} {'<->' if kind == 'predicate' else '='} ({printer.doprint(body)});"


def reads_back(entries, text: str, read) -> None:
    """`read(text)` (the archive parser) gives entries equal to `entries`: what `convert`
    writes means what it read. An `MxError` names the first entry that differs."""
    try:
        again = read(text)
    except MxError as error:
        raise MxError(
            "the KeYmaera X archive written for these entries does not read back (a "
            "bug in dlreward's archive printer: please report it): " + error.message
        ) from None
    for before, after in zip(entries, again, strict=True):
        if dataclasses.replace(before, file="") != dataclasses.replace(after, file=""):
            raise MxError(
                f"the KeYmaera X archive of entry '{before.name}' does not read back "
                "as the same entry (a bug in dlreward's archive printer: please "
                "report it)"
            )
    if len(again) != len(entries):
        raise MxError(
            "the KeYmaera X archive does not read back as the same number of "
            "entries (a bug in dlreward's archive printer: please report it)"
        )
