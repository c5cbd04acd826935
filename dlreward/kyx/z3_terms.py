"""dL formulas to z3 and back, for quantifier elimination and equivalence checks.

`to_z3(formula, parameters, names, error)` encodes terms, comparisons, connectives and
existentials (nonlinear real arithmetic); `names` collects z3 name -> AST node so that
`from_z3(expression, names)` can rebuild what z3's `qe` tactic returns as an `.mx` formula.
Pre-state `x` is the z3 real `x`, its post-state `x+`, a free constant `A()`; a constant with a
value is that value, exactly.
"""

from __future__ import annotations

from fractions import Fraction

from ..compiler.checks.z3_printer import Z3Printer
from ..compiler.language import ast
from ..compiler.language.terms import number, rational_exponent


class _DLPrinter(Z3Printer):
    """A dL formula (comparisons, connectives, quantifiers) over pre- and post-state
    variables as a z3 formula; `names` collects z3 name -> AST node for `from_z3`."""

    def __init__(self, parameters: dict, names: dict, error=None, ctx=None):
        super().__init__(ctx)
        self.parameters = parameters
        self.names = names
        self.error = error

    def unsupported(self, what: str, node) -> Exception:
        message = f"z3 cannot take {what} here"
        if self.error is not None:
            return self.error(message, getattr(node, "span", None))
        return ValueError(message)

    def variable(self, key: str, node):
        self.names.setdefault(key, node)
        return self.real_variable(key)

    def _print_Var(self, node, values):
        return self.variable(node.name + ("+" if node.post else ""), ast.Var(node.name, node.post))

    def _print_Param(self, node, values):
        if node.free or node.name not in self.parameters:
            return self.variable(node.name + "()", ast.Param(node.name, True))
        return self.real(Fraction(self.parameters[node.name]))

    def _power(self, node, base):
        rational = rational_exponent(node.right)
        if rational is None or rational.denominator != 1 or rational < 0:
            raise self.unsupported("a power that is not a natural number", node)
        return base ** int(rational) if int(rational) != 1 else base

    def _print_Compare(self, node, values):
        return ast.COMPARE[node.op](*values)

    def _print_Implies(self, node, values):
        return self.z3.Implies(*values, self.ctx)

    def _print_Iff(self, node, values):
        return values[0] == values[1]

    def _print_Quantifier(self, node, values):
        bound = self.real_variable(node.variable)
        make = self.z3.Exists if node.kind == "exists" else self.z3.ForAll
        return make([bound], values[0])


def to_z3(formula, parameters: dict, names: dict, error=None, ctx=None):
    """`formula` as z3, in the z3 context `ctx` (a fresh one if None: see `z3_printer`);
    `error(message, span)` makes the exception for what z3 cannot take."""
    return _DLPrinter(parameters, names, error, ctx).print(formula)


def encoder(parameters: dict, names: dict, error=None, ctx=None):
    """`to_z3` for many formulas in one z3 context, as one printer that keeps each node's
    encoding (by identity) across them: a subtree that several queries share is encoded once.
    The formulas must stay alive while the encoder is used (their ids key its memo)."""
    return _DLPrinter(parameters, names, error, ctx).print


def from_z3(expression, names: dict):
    """An `.mx` formula or term for a quantifier-free z3 expression."""
    import z3  # a native library: loaded only where a query is made

    def convert(e):
        if z3.is_true(e):
            return ast.Truth(True)
        if z3.is_false(e):
            return ast.Truth(False)
        if z3.is_rational_value(e):
            return number(Fraction(e.as_fraction()))
        if z3.is_algebraic_value(e):
            raise ValueError("z3 returned an algebraic number")
        if z3.is_const(e) and e.decl().kind() == z3.Z3_OP_UNINTERPRETED:
            key = e.decl().name()
            if key not in names:
                raise ValueError(f"z3 returned an unknown symbol {key}")
            return names[key]
        kids = [convert(c) for c in e.children()]
        kind = e.decl().kind()
        if kind == z3.Z3_OP_AND:
            return ast.And(tuple(kids)) if len(kids) > 1 else kids[0]
        if kind == z3.Z3_OP_OR:
            return ast.Or(tuple(kids)) if len(kids) > 1 else kids[0]
        if kind == z3.Z3_OP_NOT:
            return ast.Not(kids[0])
        if kind == z3.Z3_OP_IMPLIES:
            return ast.Implies(kids[0], kids[1])
        comparisons = {
            z3.Z3_OP_LE: "<=",
            z3.Z3_OP_GE: ">=",
            z3.Z3_OP_LT: "<",
            z3.Z3_OP_GT: ">",
            z3.Z3_OP_EQ: "=",
            z3.Z3_OP_DISTINCT: "!=",
        }
        if kind in comparisons:
            op, left, right = comparisons[kind], kids[0], kids[1]
            if _is_number(left) and not _is_number(right):  # `cpost = 0`, not `0 = cpost`
                mirrored = {"<=": ">=", ">=": "<=", "<": ">", ">": "<"}.get(op, op)
                return ast.Compare(mirrored, right, left)
            return ast.Compare(op, left, right)
        if kind == z3.Z3_OP_ADD:
            return _chain("+", kids)
        if kind == z3.Z3_OP_MUL:
            return _chain("*", kids)
        if kind == z3.Z3_OP_SUB:
            return _chain("-", kids)
        if kind == z3.Z3_OP_UMINUS:
            return ast.Neg(kids[0])
        if kind == z3.Z3_OP_DIV:
            return ast.BinOp("/", kids[0], kids[1])
        if kind == z3.Z3_OP_POWER:
            return ast.BinOp("^", kids[0], kids[1])
        if kind == z3.Z3_OP_TO_REAL:
            return kids[0]
        raise ValueError(f"z3 returned {e.decl().name()}, which a monitor cannot hold")

    return convert(expression)


def _is_number(term) -> bool:
    return (
        isinstance(term, ast.Num)
        or isinstance(term, ast.Neg)
        and isinstance(term.operand, ast.Num)
        or isinstance(term, ast.BinOp)
        and term.op == "/"
        and all(isinstance(t, ast.Num) for t in (term.left, term.right))
    )


def _chain(op: str, kids: list):
    result = kids[0]
    for kid in kids[1:]:
        result = ast.BinOp(op, result, kid)
    return result


def equivalent(first, second, parameters: dict, rlimit: int = 20_000_000):
    """Whether two quantifier-free formulas are equivalent over the reals (z3: the negation
    of `first <-> second` is unsatisfiable); None if z3 gives up within its work limit."""
    import z3  # a native library: loaded only where a query is made

    names: dict = {}
    ctx = z3.Context()
    solver = z3.Solver(ctx=ctx)
    solver.set("rlimit", rlimit)
    solver.add(
        z3.Not(
            to_z3(first, parameters, names, ctx=ctx) == to_z3(second, parameters, names, ctx=ctx),
            ctx,
        )
    )
    outcome = solver.check()
    return True if outcome == z3.unsat else False if outcome == z3.sat else None
