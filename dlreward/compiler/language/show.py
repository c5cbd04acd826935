"""Readable math: the language's own printers, the one place where trees become text for a
person or for KeYmaera X.

Modelled on sympy's printers: one `_print_<Node>` method per node type, dispatched by type
name, subclasses overriding what differs. Unlike sympy's they do not recurse: `doprint` is one
`traversal.fold`, and each method receives its children already printed (pySMT's walkers), as
`Printed` pairs of text and binding strength, so that a method parenthesises an operand only
where the target's precedence needs it. `Printer` is the base of every printer, the back ends'
code printers (`backends/python_printer.py`) too.

* `MathPrinter` writes readable math in KeYmaera X syntax with the paper's `x+` for post-state
  variables (`dlreward show`, docstrings, messages): `show(node)`, `show_wrapped(node)`;
* `KeYmaeraXPrinter` writes what KeYmaera X itself reads back (`xpost`, `A()`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

from . import ast
from .functions import FUNCTIONS
from .traversal import Walker

ATOM = 100  # binding strength of names, literals and calls: never parenthesised


class Printed(NamedTuple):
    text: str
    strength: int  # larger binds tighter


class Printer(Walker[Printed]):
    """Every node of a tree to `_print_<TypeName>(node, *children)`, bottom-up, as sympy's
    printers do (a node with a tuple of children, `args` or `parts`, gets them as one list)."""

    PREFIX = "_print_"

    def doprint(self, node: ast.Node) -> str:
        return self.fold(node).text

    def fold(self, node: ast.Node) -> Printed:
        return self.walk(node)

    def visit(self, node: ast.Node, children: Sequence[Printed]) -> Printed:
        return self.dispatch(node, children)

    def dispatch(self, node: object, children: Sequence[Printed]) -> Printed:
        rule = self.rule(node)
        if rule is None:
            leaf: Printed = self.leaf(node)
            return leaf
        if getattr(type(node), "CHILDREN", ()) in (("args",), ("parts",)):
            return rule(self, node, children)
        return rule(self, node, *children)

    @staticmethod
    def wrap(operand: Printed, strength: int) -> str:
        return f"({operand.text})" if operand.strength < strength else operand.text


class MathPrinter(Printer):
    """Terms, formulas and robustness trees as math, KeYmaera X precedence."""

    # binding strength: larger binds tighter
    PRECEDENCE = {"+": 10, "-": 10, "neg": 15, "*": 20, "/": 20, "^": 30}
    FORMULA = {"<->": 1, "->": 2, "|": 3, "&": 4, "!": 5, "compare": 6}

    # ---------------------------------------------------------------- terms
    def _print_Num(self, node: ast.Num) -> Printed:
        return Printed(node.text or float_text(node.value), ATOM)

    def _print_Var(self, node: ast.Var) -> Printed:
        if node.witness is not None:
            return Printed(node.argument, ATOM)
        return Printed(node.name + "+" if node.post else node.name, ATOM)

    def _print_Param(self, node: ast.Param) -> Printed:
        return Printed(node.name + "()" if node.free else node.name, ATOM)

    def _print_Ref(self, node: ast.Ref) -> Printed:
        return Printed(node.name + "()" if node.nullary_call else node.name, ATOM)

    def _print_Neg(self, node: ast.Neg, operand: Printed) -> Printed:
        strength = self.PRECEDENCE["neg"]
        return Printed("-" + self.wrap(operand, strength + 1), strength)

    def _print_BinOp(self, node: ast.BinOp, left: Printed, right: Printed) -> Printed:
        strength = self.PRECEDENCE[node.op]
        if node.op == "^":  # right-associative
            return Printed(
                f"{self.wrap(left, strength + 1)}^{self.wrap(right, strength)}", strength
            )
        right_strength = strength + 1 if node.op in "-/" else strength
        if node.op in "+-" and isinstance(node.right, ast.Neg):
            right_strength = ATOM  # `x - (-y)`, not `x - -y`
        return Printed(
            f"{self.wrap(left, strength)} {node.op} {self.wrap(right, right_strength)}", strength
        )

    def _print_Call(self, node: ast.Call, args: Sequence[Printed]) -> Printed:
        return Printed(f"{node.function}({', '.join(a.text for a in args)})", ATOM)

    # ------------------------------------------------------------- formulas
    def _print_Compare(self, node: ast.Compare, left: Printed, right: Printed) -> Printed:
        return Printed(f"{left.text} {node.op} {right.text}", self.FORMULA["compare"])

    def _print_Atom(self, node: ast.Atom, theta: Printed) -> Printed:
        return Printed(f"{theta.text} {node.op} 0", self.FORMULA["compare"])

    def _print_Truth(self, node: ast.Truth) -> Printed:
        return Printed("true" if node.value else "false", ATOM)

    def _print_Not(self, node: ast.Not, operand: Printed) -> Printed:
        strength = self.FORMULA["!"]
        # `!(x > 0)`: KeYmaera X's `!` binds tighter than comparisons
        return Printed("!" + self.wrap(operand, ATOM), strength)

    def _print_And(self, node: ast.And, parts: Sequence[Printed]) -> Printed:
        strength = self.FORMULA["&"]  # associative: a nested `&` needs no parentheses
        return Printed(" & ".join(self.wrap(p, strength) for p in parts), strength)

    def _print_Or(self, node: ast.Or, parts: Sequence[Printed]) -> Printed:
        strength = self.FORMULA["|"]
        return Printed(" | ".join(self.wrap(p, strength) for p in parts), strength)

    def _print_Implies(self, node: ast.Implies, left: Printed, right: Printed) -> Printed:
        strength = self.FORMULA["->"]
        return Printed(f"{self.wrap(left, strength + 1)} -> {self.wrap(right, strength)}", strength)

    def _print_Iff(self, node: ast.Iff, left: Printed, right: Printed) -> Printed:
        strength = self.FORMULA["<->"]
        return Printed(
            f"{self.wrap(left, strength + 1)} <-> {self.wrap(right, strength + 1)}", strength
        )

    # ------------------------------------------------------ robustness trees
    def _print_Leaf(self, node: ast.Leaf, term: Printed) -> Printed:
        return term

    def _print_Min(self, node: ast.Min, args: Sequence[Printed]) -> Printed:
        return Printed("min(" + ", ".join(a.text for a in args) + ")", ATOM)

    def _print_Max(self, node: ast.Max, args: Sequence[Printed]) -> Printed:
        return Printed("max(" + ", ".join(a.text for a in args) + ")", ATOM)

    def _print_Guard(
        self, node: ast.Guard, theta: Printed, holds: Printed, violated: Printed
    ) -> Printed:
        return Printed(f"({holds.text} if {theta.text} {node.op} 0 else {violated.text})", ATOM)

    def _print_Infinity(self, node: ast.Infinity) -> Printed:
        return Printed("∞" if node.positive else "-∞", ATOM)

    def _print_Scaled(self, node: ast.Scaled, operand: Printed) -> Printed:
        return Printed(f"{node.scaling}({operand.text})", ATOM)


class KeYmaeraXPrinter(MathPrinter):
    """Formulas as KeYmaera X reads them: post-state `xpost`, constants `A()`, and calls as
    its library `kyx.math` has them (`min(a, b, c)` as `min(a, min(b, c))`: binary there)."""

    def _print_Call(self, node: ast.Call, args: Sequence[Printed]) -> Printed:
        arity = FUNCTIONS[node.function].keymaerax
        texts = [a.text for a in args]
        if arity is None:
            raise TypeError(f"KeYmaera X has no function {node.function}")
        while len(texts) > arity:  # right-nested, as `min(a, min(b, c))`
            texts[-2:] = [f"{node.function}({texts[-2]}, {texts[-1]})"]
        return Printed(f"{node.function}({', '.join(texts)})", ATOM)

    def _print_Var(self, node: ast.Var) -> Printed:
        return Printed(node.argument, ATOM)

    def _print_Param(self, node: ast.Param) -> Printed:
        return Printed(node.name + "()", ATOM)


def show_wrapped(node: ast.Node, width: int = 90, indent: str = "") -> str:
    """Like `show`, but breaks long min/max/guard nodes and disjunctions over indented lines
    (with an explicit stack: a tree of any depth)."""
    lines: list[str] = []
    # ("line", text) or ("node", node, prefix, suffix)
    stack: list[tuple[str, ast.Node | str, str, str]] = [("node", node, indent, "")]
    while stack:
        item = stack.pop()
        if item[0] == "line":
            assert isinstance(item[1], str)
            lines.append(item[1])
            continue
        _, current, prefix, suffix = item
        assert isinstance(current, ast.Node)
        text = show(current)
        breakable = isinstance(current, (ast.Min, ast.Max, ast.Guard, ast.Or))
        if len(prefix) + len(text) + len(suffix) <= width or not breakable:
            lines.append(prefix + text + suffix)
            continue
        inner = prefix + "    "
        if isinstance(current, (ast.Min, ast.Max)):
            name = "min" if isinstance(current, ast.Min) else "max"
            last = len(current.args) - 1
            todo: list[tuple[str, ast.Node | str, str, str]] = [
                ("line", prefix + name + "(", "", "")
            ]
            todo += [
                ("node", arg, inner, "," if i < last else "") for i, arg in enumerate(current.args)
            ]
            todo.append(("line", prefix + ")" + suffix, "", ""))
        elif isinstance(current, ast.Guard):
            todo = [
                ("line", prefix + f"if {show(current.theta)} {current.op} 0:", "", ""),
                ("node", current.holds, inner, ""),
                ("line", prefix + "else:", "", ""),
                ("node", current.violated, inner, suffix),
            ]
        else:
            todo = [
                ("node", part, prefix + ("  " if i == 0 else "| "), "")
                for i, part in enumerate(_disjuncts(current))
            ]
        stack.extend(reversed(todo))
    return "\n".join(lines)


def _disjuncts(formula: ast.Node) -> list[ast.Node]:
    """The parts of `a | (b | c)` as one list, a, b, c (as parsed, `|` nests to the right):
    each disjunct on a line of its own, after one `|`."""
    found: list[ast.Node] = []
    stack = [formula]
    while stack:
        current = stack.pop()
        if isinstance(current, ast.Or):
            stack.extend(reversed(current.parts))
        else:
            found.append(current)
    return found


def show(node: ast.Node) -> str:
    """Readable math of any AST node."""
    return MathPrinter().doprint(node)


def float_text(value: float) -> str:
    """Shortest text that reads back as the same float (repr), `inf` spelled for Python."""
    if value != value:
        return "_math.nan"
    if math.isinf(value):
        return "_math.inf" if value > 0 else "-_math.inf"
    return repr(float(value))
