"""Printers for every stage: readable math (`dlreward show`) and Python source (emit).

Modelled on sympy's printers: one `_print_<Node>` method per node type, dispatched by type name,
with subclasses overriding what differs. `MathPrinter` writes KeYmaera X syntax with the paper's
`x+` for post-state variables; `PythonPrinter` writes numba-compatible expressions.
"""

from __future__ import annotations

from . import ast
from .terms import rational_exponent


class Printer:
    """Dispatch `doprint(node)` to `_print_<TypeName>`."""

    def doprint(self, node) -> str:
        method = getattr(self, "_print_" + type(node).__name__, None)
        if method is None:
            raise TypeError(f"{type(self).__name__} cannot print {type(node).__name__}")
        return method(node)


class MathPrinter(Printer):
    """Terms, formulas and robustness trees as math, KeYmaera X precedence."""

    # binding strength: larger binds tighter
    PRECEDENCE = {"+": 10, "-": 10, "neg": 15, "*": 20, "/": 20, "^": 30}
    ATOM = 100

    # ---------------------------------------------------------------- terms
    def precedence(self, term) -> int:
        if isinstance(term, ast.BinOp):
            return self.PRECEDENCE[term.op]
        if isinstance(term, ast.Neg):
            return self.PRECEDENCE["neg"]
        if isinstance(term, ast.Num) and term.value < 0:
            return self.PRECEDENCE["neg"]
        return self.ATOM

    def wrap(self, term, strength: int) -> str:
        text = self.doprint(term)
        return f"({text})" if self.precedence(term) < strength else text

    def _print_Num(self, node):
        return node.text or _float_text(node.value)

    def _print_Var(self, node):
        return node.name + "+" if node.post else node.name

    def _print_Param(self, node):
        return node.name

    def _print_Neg(self, node):
        return "-" + self.wrap(node.operand, self.PRECEDENCE["neg"] + 1)

    def _print_BinOp(self, node):
        strength = self.PRECEDENCE[node.op]
        if node.op == "^":  # right-associative
            return f"{self.wrap(node.left, strength + 1)}^{self.wrap(node.right, strength)}"
        right_strength = strength + 1 if node.op in "-/" else strength
        if node.op in "+-" and isinstance(node.right, ast.Neg):
            right_strength = self.ATOM  # `x - (-y)`, not `x - -y`
        return (f"{self.wrap(node.left, strength)} {node.op} "
                f"{self.wrap(node.right, right_strength)}")

    def _print_Call(self, node):
        return f"{node.function}({', '.join(self.doprint(a) for a in node.args)})"

    # ------------------------------------------------------------- formulas
    def _print_Compare(self, node):
        return f"{self.doprint(node.left)} {node.op} {self.doprint(node.right)}"

    def _print_Atom(self, node):
        return f"{self.doprint(node.theta)} {node.op} 0"

    def _print_Truth(self, node):
        return "true" if node.value else "false"

    def _print_Not(self, node):
        return "!" + self._formula_operand(node.operand, ast.Not)

    def _print_And(self, node):
        return " & ".join(self._formula_operand(p, ast.And) for p in node.parts)

    def _print_Or(self, node):
        return " | ".join(self._formula_operand(p, ast.Or) for p in node.parts)

    def _print_Implies(self, node):
        return f"({self.doprint(node.left)}) -> ({self.doprint(node.right)})"

    def _print_Iff(self, node):
        return f"({self.doprint(node.left)}) <-> ({self.doprint(node.right)})"

    def _formula_operand(self, node, parent) -> str:
        """Parenthesise a looser operand (| under &, & or | under !); & and | associate."""
        looseness = {ast.Iff: 0, ast.Implies: 0, ast.Or: 1, ast.And: 2}
        text = self.doprint(node)
        bound = {ast.Or: 1, ast.And: 2, ast.Not: 3}[parent]
        if type(node) in looseness and looseness[type(node)] < bound:
            return f"({text})"
        if isinstance(node, (ast.Compare, ast.Atom)) and parent is ast.Not:
            return f"({text})"
        return text

    # ------------------------------------------------------ robustness trees
    def _print_Leaf(self, node):
        return self.doprint(node.term)

    def _print_Min(self, node):
        return "min(" + ", ".join(self.doprint(a) for a in node.args) + ")"

    def _print_Max(self, node):
        return "max(" + ", ".join(self.doprint(a) for a in node.args) + ")"

    def _print_Guard(self, node):
        return (f"({self.doprint(node.holds)} if {self.doprint(node.theta)} = 0 "
                f"else {self.doprint(node.violated)})")

    def _print_Infinity(self, node):
        return "∞" if node.positive else "-∞"

    def _print_Scaled(self, node):
        return f"{node.scaling}({self.doprint(node.operand)})"


class PythonPrinter(MathPrinter):
    """Terms as numba-compatible Python; variables by argument name (`apost` for a+)."""

    PRECEDENCE = {"+": 10, "-": 10, "*": 20, "/": 20, "neg": 30, "^": 40}

    def _print_Num(self, node):
        return _float_text(node.value)

    def _print_Var(self, node):
        return node.argument

    def _print_BinOp(self, node):
        if node.op != "^":
            return super()._print_BinOp(node)
        base = self.wrap(node.left, self.ATOM)
        exponent = rational_exponent(node.right)
        if exponent is not None and exponent.denominator == 1:
            return f"{base} ** {int(exponent)}"  # integer power: exact for negative bases
        if exponent is not None and exponent == 1 / 3:
            return f"np.cbrt({self.doprint(node.left)})"
        if exponent is not None and exponent.denominator % 2 == 1:
            return (f"_real_root({self.doprint(node.left)}, {exponent.numerator}, "
                    f"{exponent.denominator})")
        return f"{base} ** {self.wrap(node.right, self.ATOM)}"

    def _print_Call(self, node):
        function = {"exp": "math.exp"}.get(node.function, node.function)
        return f"{function}({', '.join(self.doprint(a) for a in node.args)})"


def _float_text(value: float) -> str:
    """Shortest text that reads back as the same float (repr), with `inf` spelled for numba."""
    if value != value:
        return "math.nan"
    if value in (float("inf"), float("-inf")):
        return "math.inf" if value > 0 else "-math.inf"
    text = repr(float(value))
    return text


def show_wrapped(node, width: int = 90, indent: str = "") -> str:
    """Like `show`, but breaks long min/max/guard nodes over indented lines."""
    text = show(node)
    if len(indent) + len(text) <= width:
        return indent + text
    inner = indent + "    "
    if isinstance(node, (ast.Min, ast.Max)):
        name = "min" if isinstance(node, ast.Min) else "max"
        args = ",\n".join(show_wrapped(a, width, inner) for a in node.args)
        return f"{indent}{name}(\n{args}\n{indent})"
    if isinstance(node, ast.Guard):
        return (f"{indent}if {show(node.theta)} = 0:\n{show_wrapped(node.holds, width, inner)}"
                f"\n{indent}else:\n{show_wrapped(node.violated, width, inner)}")
    if isinstance(node, ast.Or):
        return f"{indent}  " + f"\n{indent}| ".join(show(p) for p in node.parts)
    return indent + text


def show(node) -> str:
    """Readable math of any AST node."""
    return MathPrinter().doprint(node)
