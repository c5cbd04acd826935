"""The code printers of the Python back ends: numba's scalar Python (`PythonPrinter`), the
array printer that JAX and PyTorch specialise (`ArrayPrinter`; `jax/`, `torch/`), the
conditions of scaling functions (`Condition`) and the cold check of a large family
(`CheckPrinter`).

Names come from a map the emitter gives a printer (docs/semantics.md "Names"), and everything
the printed code calls is a `_`-prefixed module global. Code printers are used through
`model.Linearizer`, which decides which subexpressions become temporaries; a printer only
knows how one node looks given its operands. The base `Printer` and the dispatch are the
language's (`language/show.py`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from ..language import ast
from ..language.functions import FUNCTIONS
from ..language.show import ATOM, Printed, Printer, float_text
from ..language.terms import rational_exponent
from ..language.traversal import Walker, walk


class PythonPrinter(Printer):
    """Terms, verdicts and robustness trees as numba-compatible Python expressions.

    `names` maps `.mx` argument and parameter names (`apost`, `A`) to Python identifiers;
    everything the printed code calls is a `_`-prefixed global of the generated module (`_min`,
    `_np`, `_real_root`, `_scaling_C`), so no user name can shadow it.
    """

    LIB = ""  # scalar code: no array library

    # Python's binding strengths
    CONDITIONAL, OR, AND, NOT, COMPARE, BITOR, BITAND = 1, 2, 3, 4, 5, 6, 7
    SUM, PRODUCT, UNARY, POWER = 10, 20, 30, 40

    def __init__(
        self,
        names: Mapping[str, str],
        tolerance: float | None = None,
        scaling_parameters: Mapping[str, Sequence[str]] | None = None,
    ) -> None:
        self.names = names
        self.tolerance = tolerance
        self.scaling_parameters = scaling_parameters or {}

    # ---------------------------------------------------------------- terms
    def _print_Num(self, node: ast.Num) -> Printed:
        return Printed(float_text(node.value), ATOM)

    def _print_Var(self, node: ast.Var) -> Printed:
        return Printed(self.names[node.argument], ATOM)

    def _print_Param(self, node: ast.Param) -> Printed:
        return Printed(self.names[node.name], ATOM)

    def _print_Neg(self, node: ast.Neg, operand: Printed) -> Printed:
        return Printed("-" + self.wrap(operand, self.UNARY), self.UNARY)

    def _print_BinOp(self, node: ast.BinOp, left: Printed, right: Printed) -> Printed:
        if node.op == "^":
            return self.power(node, left, right)
        strength = self.SUM if node.op in "+-" else self.PRODUCT
        right_strength = ATOM if isinstance(node.right, ast.Neg) else strength + 1
        return Printed(
            f"{self.wrap(left, strength)} {node.op} {self.wrap(right, right_strength)}", strength
        )

    def power(self, node: ast.BinOp, base: Printed, exponent: Printed) -> Printed:
        """`x^e` over the reals: integer powers exact, odd roots real (docs/semantics.md)."""
        rational = rational_exponent(node.right)
        if rational is not None and rational.denominator == 1:
            n = int(rational)
            if 0 <= n < 2**31:
                return Printed(f"{self.wrap(base, ATOM)} ** {n}", self.POWER)
            if -(2**31) < n < 0:  # numba raises for 0 ** -n; 1.0 / 0.0 is inf, which we report
                return Printed(f"1.0 / {self.wrap(base, ATOM)} ** {-n}", self.PRODUCT)
            return Printed(f"{self.wrap(base, ATOM)} ** {float_text(float(n))}", self.POWER)
        if rational is not None and rational == 1 / 3:
            return Printed(f"_np.cbrt({base.text})", ATOM)
        if rational is not None and rational.denominator % 2 == 1:
            odd = rational.numerator % 2 == 1
            return Printed(f"_real_root({base.text}, {float_text(float(rational))}, {odd})", ATOM)
        # math.pow: NaN for a negative base in numba, a ValueError (not a complex number) in
        # plain Python, where the compiler's self-check runs the module
        return Printed(f"_math.pow({base.text}, {exponent.text})", ATOM)

    def _print_Call(self, node: ast.Call, args: Sequence[Printed]) -> Printed:
        function = FUNCTIONS[node.function]
        if function.constant:  # `pi()`: `_math.pi`, a value
            return Printed(function.python, ATOM)
        texts = [a.text for a in args]
        if function.most is None:
            return Printed(_grouped(function.python, texts), ATOM)
        return Printed(f"{function.python}({', '.join(texts)})", ATOM)

    # ------------------------------------------------------------- verdicts
    def holds(self, theta: Printed, op: str = "=") -> str:
        """`θ op 0` holds; for `=`: exact equality, or |θ| ≤ τ with a declared tolerance."""
        if op != "=":
            return f"{self.wrap(theta, self.COMPARE + 1)} {op} 0.0"
        if self.tolerance:
            return f"_abs({theta.text}) <= {float_text(self.tolerance)}"
        return f"{self.wrap(theta, self.COMPARE + 1)} == 0.0"

    def _print_Atom(self, node: ast.Atom, theta: Printed) -> Printed:
        if node.op == "!=":
            if self.tolerance:
                return Printed(f"_abs({theta.text}) > {float_text(self.tolerance)}", self.COMPARE)
            return Printed(f"{self.wrap(theta, self.COMPARE + 1)} != 0.0", self.COMPARE)
        return Printed(self.holds(theta, node.op), self.COMPARE)

    def _print_Truth(self, node: ast.Truth) -> Printed:
        return Printed("True" if node.value else "False", ATOM)

    def _print_Not(self, node: ast.Not, operand: Printed) -> Printed:
        return Printed(f"not {self.wrap(operand, self.NOT)}", self.NOT)

    # `&` and `|` on bools, not `and`/`or`: every θ is computed before the verdict anyway, and
    # without short-circuit jumps the verdict is one basic block, which numba types and
    # lowers in a fraction of the time and LLVM can vectorise in a batch loop
    def _print_And(self, node: ast.And, parts: Sequence[Printed]) -> Printed:
        return Printed(balanced("&", [self.wrap(p, self.BITAND + 1) for p in parts]), self.BITAND)

    def _print_Or(self, node: ast.Or, parts: Sequence[Printed]) -> Printed:
        # `(a & b) | c`: the parentheses are for the reader
        return Printed(balanced("|", [self.wrap(p, self.BITAND + 1) for p in parts]), self.BITOR)

    # ------------------------------------------------------ robustness trees
    def _print_Leaf(self, node: ast.Leaf, term: Printed) -> Printed:
        return term

    def _print_Min(self, node: ast.Min, args: Sequence[Printed]) -> Printed:
        return Printed(_grouped("_min", [a.text for a in args]), ATOM)

    def _print_Max(self, node: ast.Max, args: Sequence[Printed]) -> Printed:
        return Printed(_grouped("_max", [a.text for a in args]), ATOM)

    def _print_Guard(
        self, node: ast.Guard, theta: Printed, holds: Printed, violated: Printed
    ) -> Printed:
        return Printed(
            f"{self.wrap(holds, self.OR)} if {self.holds(theta, node.op)} else "
            f"{self.wrap(violated, self.CONDITIONAL)}",
            self.CONDITIONAL,
        )

    def _print_Infinity(self, node: ast.Infinity) -> Printed:
        return Printed(
            "_math.inf" if node.positive else "-_math.inf", ATOM if node.positive else self.UNARY
        )

    def _print_Scaled(self, node: ast.Scaled, operand: Printed) -> Printed:
        extra = "".join(", " + self.names[p] for p in self.scaling_parameters[node.scaling])
        return Printed(f"_scaling_{node.scaling}({operand.text}{extra})", ATOM)


class ArrayPrinter(PythonPrinter):
    """Terms, verdicts and robustness trees over arrays (the JAX and PyTorch targets).

    Elementwise throughout: `where` for the equality guard, binary `minimum`/`maximum` in a
    balanced tree, `&`, `|`, `~` for the connectives. `LIB` is the module alias the template
    imports (`_jnp`, `_torch`). An operand that mentions no argument is a Python float (or
    bool) at run time, which `~`, `minimum` and `where` do not take: it is lifted to an array by
    adding `_zero`, the zeros of the batch's shape, dtype and device.
    """

    LIB = "_xp"

    def __init__(
        self,
        names: Mapping[str, str],
        tolerance: float | None = None,
        scaling_parameters: Mapping[str, Sequence[str]] | None = None,
    ) -> None:
        super().__init__(names, tolerance, scaling_parameters)
        self.constants: dict[int, bool] = {}  # id(node) -> mentions no argument

    def constant(self, node: ast.Node) -> bool:
        key = id(node)
        if key not in self.constants:
            self.constants[key] = not any(
                isinstance(n, ast.Var) or isinstance(n, ast.Param) and n.free for n in walk(node)
            )
        return self.constants[key]

    def array(self, printed: Printed, node: ast.Node) -> str:
        return f"(_zero + {printed.text})" if self.constant(node) else printed.text

    def pairwise(self, function: str, args: Sequence[Printed], nodes: Sequence[ast.Node]) -> str:
        """`minimum(minimum(a, b), minimum(c, d))`: nesting grows with log n, not n."""
        texts = [self.array(a, n) for a, n in zip(args, nodes, strict=True)]
        while len(texts) > 1:
            texts = [
                f"{function}({texts[i]}, {texts[i + 1]})" if i + 1 < len(texts) else texts[i]
                for i in range(0, len(texts), 2)
            ]
        return texts[0]

    def _print_Call(self, node: ast.Call, args: Sequence[Printed]) -> Printed:
        function = f"{self.LIB}.{FUNCTIONS[node.function].array}"
        if FUNCTIONS[node.function].constant:  # `_jnp.pi`: a number, lifted where it must be
            return Printed(function, ATOM)
        if FUNCTIONS[node.function].most is None:
            return Printed(self.pairwise(function, args, node.args), ATOM)
        texts = [self.array(a, n) for a, n in zip(args, node.args, strict=True)]
        return Printed(f"{function}({', '.join(texts)})", ATOM)

    def power(self, node: ast.BinOp, base: Printed, exponent: Printed) -> Printed:
        rational = rational_exponent(node.right)
        if rational is not None and rational.denominator == 1 and abs(int(rational)) < 2**31:
            n = int(rational)
            if n >= 0:
                return Printed(f"{self.wrap(base, ATOM)} ** {n}", self.POWER)
            return Printed(f"1.0 / {self.wrap(base, ATOM)} ** {-n}", self.PRODUCT)
        if rational is not None and rational.denominator % 2 == 1:
            odd = rational.numerator % 2 == 1
            return Printed(
                f"_real_root({self.array(base, node.left)}, {float_text(float(rational))}, {odd})",
                ATOM,
            )
        return Printed(
            f"{self.wrap(base, ATOM)} ** {self.wrap(exponent, self.POWER + 1)}", self.POWER
        )

    def holds_node(self, theta: Printed, node: ast.Node, op: str = "=") -> str:
        """`θ op 0` holds, elementwise (a tolerance applies to `=`)."""
        text = self.array(theta, node)
        if op != "=":
            return f"({text} {op} 0.0)"
        if self.tolerance:
            return f"({self.LIB}.abs({text}) <= {float_text(self.tolerance)})"
        return f"({text} == 0.0)"

    def _print_Atom(self, node: ast.Atom, theta: Printed) -> Printed:
        if node.op == "!=":
            text = self.array(theta, node.theta)
            if self.tolerance:
                return Printed(f"({self.LIB}.abs({text}) > {float_text(self.tolerance)})", ATOM)
            return Printed(f"({text} != 0.0)", ATOM)
        return Printed(self.holds_node(theta, node.theta, node.op), ATOM)

    def _print_Truth(self, node: ast.Truth) -> Printed:
        return Printed("_true" if node.value else "_false", ATOM)

    def _print_Not(self, node: ast.Not, operand: Printed) -> Printed:
        return Printed(f"~{self.wrap(operand, ATOM)}", ATOM)

    def _print_And(self, node: ast.And, parts: Sequence[Printed]) -> Printed:
        return Printed("(" + balanced("&", [p.text for p in parts]) + ")", ATOM)

    def _print_Or(self, node: ast.Or, parts: Sequence[Printed]) -> Printed:
        return Printed("(" + balanced("|", [p.text for p in parts]) + ")", ATOM)

    def _print_Leaf(self, node: ast.Leaf, term: Printed) -> Printed:
        return Printed(self.array(term, node.term), ATOM) if self.constant(node.term) else term

    def _print_Min(self, node: ast.Min, args: Sequence[Printed]) -> Printed:
        return Printed(self.pairwise(f"{self.LIB}.minimum", args, node.args), ATOM)

    def _print_Max(self, node: ast.Max, args: Sequence[Printed]) -> Printed:
        return Printed(self.pairwise(f"{self.LIB}.maximum", args, node.args), ATOM)

    def _print_Guard(
        self, node: ast.Guard, theta: Printed, holds: Printed, violated: Printed
    ) -> Printed:
        return Printed(
            f"{self.LIB}.where({self.holds_node(theta, node.theta, node.op)}, "
            f"{self.array(holds, node.holds)}, "
            f"{self.array(violated, node.violated)})",
            ATOM,
        )

    def _print_Infinity(self, node: ast.Infinity) -> Printed:
        return Printed("(_zero + _inf)" if node.positive else "(_zero - _inf)", ATOM)


def balanced(operator: str, texts: list[str], width: int = 64) -> str:
    """`a & b & ...` for at most `width` operands; beyond, parenthesised groups of `width`,
    nested until one group is left. For `&` and `|` of bools, whose grouping changes no
    value: CPython compiles `a & b & ...` as a left-nested tree, and 3,000 operands in a row
    exceed its compiler's recursion limit."""
    while len(texts) > width:
        texts = [
            "(" + f" {operator} ".join(texts[i : i + width]) + ")"
            if len(texts[i : i + width]) > 1
            else texts[i]
            for i in range(0, len(texts), width)
        ]
    return f" {operator} ".join(texts)


def _grouped(function: str, texts: list[str], width: int = 8) -> str:
    """`_min(a, ..., h)` for at most `width` operands, nested groups beyond (numba types a
    call of 10^3 arguments slowly)."""
    while len(texts) > width:
        texts = [
            f"{function}({', '.join(texts[i : i + width])})"
            if len(texts[i : i + width]) > 1
            else texts[i]
            for i in range(0, len(texts), width)
        ]
    return f"{function}({', '.join(texts)})" if len(texts) > 1 else texts[0]


class Condition(Walker[str]):
    """A case condition of a scaling function (as written, unnormalised), printed as a Boolean
    of the target: Python's here; elementwise arrays in `emit_arrays.ArrayCondition` and LLVM
    operations in `emit_llvm`, which override the rules."""

    LEAVES = ast.TERM_TYPES  # a comparison prints its own terms

    def __init__(self, printer: PythonPrinter) -> None:
        self.printer = printer

    def walk_Compare(self, node: ast.Compare, results: Sequence[str]) -> str:
        op = {"=": "=="}.get(node.op, node.op)
        return f"{self.printer.doprint(node.left)} {op} {self.printer.doprint(node.right)}"

    def walk_Truth(self, node: ast.Truth, results: Sequence[str]) -> str:
        return "True" if node.value else "False"

    def walk_Not(self, node: ast.Not, results: Sequence[str]) -> str:
        return f"not ({results[0]})"

    def walk_Implies(self, node: ast.Implies, results: Sequence[str]) -> str:
        return f"(not ({results[0]}) or ({results[1]}))"

    def walk_Iff(self, node: ast.Iff, results: Sequence[str]) -> str:
        return f"(({results[0]}) == ({results[1]}))"

    def walk_And(self, node: ast.And, results: Sequence[str]) -> str:
        return "(" + " and ".join(f"({p})" for p in results) + ")"

    def walk_Or(self, node: ast.Or, results: Sequence[str]) -> str:
        return "(" + " or ".join(f"({p})" for p in results) + ")"


class CheckPrinter(PythonPrinter):
    """The cold check of a large family, run as plain Python on numpy float64 scalars under
    `errstate` (it names the first NaN or infinite value, as numba's `_finite` does): every
    function numba takes from `math` (exp, sqrt, sin, ...) and pow through numpy, which give
    NaN or infinity where `math` would raise. Which ones is the registry's to say: a row
    spelt `_math.<f>` is called as numpy's `<array>` here."""

    def _print_Call(self, node: ast.Call, args: Sequence[Printed]) -> Printed:
        function = FUNCTIONS[node.function]
        if function.python.startswith("_math.") and not function.constant:
            return Printed(f"_np.{function.array}({', '.join(a.text for a in args)})", ATOM)
        return super()._print_Call(node, args)

    def power(self, node: ast.BinOp, base: Printed, exponent: Printed) -> Printed:
        printed = super().power(node, base, exponent)
        if printed.text.startswith("_math.pow("):
            return Printed("_np.power(" + printed.text[len("_math.pow(") :], printed.strength)
        return printed
