"""dL formulas to z3 and back, for quantifier elimination and equivalence checks.

`to_z3(formula, parameters, names, error)` encodes terms, comparisons, connectives and
existentials (nonlinear real arithmetic); `names` collects z3 name -> AST node so that
`from_z3(expression, names)` can rebuild what z3's `qe` tactic returns as an `.mx` formula.
Pre-state `x` is the z3 real `x`, its post-state `x+`, a free constant `A()`; a constant with a
value is that value, exactly.
"""

from __future__ import annotations

from fractions import Fraction

from ..compiler import ast
from ..compiler.parse import literal_fraction
from ..compiler.terms import rational_exponent
from ..compiler.traversal import fold
from . import dl


def _real(z3, value: Fraction):
    return z3.RealVal(f"{value.numerator}/{value.denominator}")


def to_z3(formula, parameters: dict, names: dict, error=None):
    import z3

    def variable(key: str, node):
        names.setdefault(key, node)
        return z3.Real(key)

    def visit(node, values):
        kind = type(node)
        if kind is ast.Num:
            value = literal_fraction(node.text) if node.text else Fraction(node.value)
            return _real(z3, value)
        if kind is ast.Var:
            key = node.name + ("+" if node.post else "")
            return variable(key, ast.Var(node.name, node.post))
        if kind is ast.Param:
            if node.free or node.name not in parameters:
                return variable(node.name + "()", ast.Param(node.name, True))
            return _real(z3, Fraction(parameters[node.name]))
        if kind is ast.Neg:
            return -values[0]
        if kind is ast.BinOp:
            left, right = values
            if node.op == "^":
                rational = rational_exponent(node.right)
                if rational is None or rational.denominator != 1 or rational < 0:
                    raise _unsupported(error, "a power that is not a natural number", node)
                return left ** int(rational) if int(rational) != 1 else left
            return {"+": left + right, "-": left - right, "*": left * right,
                    "/": left / right}[node.op]
        if kind is ast.Call:
            if node.function == "abs":
                return z3.If(values[0] >= 0, values[0], -values[0])
            if node.function in ("min", "max"):
                result = values[0]
                for value in values[1:]:
                    better = value < result if node.function == "min" else value > result
                    result = z3.If(better, value, result)
                return result
            raise _unsupported(error, "exp", node)
        if kind is ast.Compare:
            left, right = values
            return {"=": left == right, "!=": left != right, "<": left < right,
                    "<=": left <= right, ">": left > right, ">=": left >= right}[node.op]
        if kind is ast.Truth:
            return z3.BoolVal(node.value)
        if kind is ast.Not:
            return z3.Not(values[0])
        if kind is ast.And:
            return z3.And(*values)
        if kind is ast.Or:
            return z3.Or(*values)
        if kind is ast.Implies:
            return z3.Implies(*values)
        if kind is ast.Iff:
            return values[0] == values[1]
        if kind is dl.Quantifier:
            bound = z3.Real(node.variable)
            body = values[0]
            return z3.Exists([bound], body) if node.kind == "exists" else z3.ForAll([bound],
                                                                                  body)
        raise _unsupported(error, kind.__name__, node)

    return fold(formula, visit)


def _unsupported(error, what: str, node):
    message = f"z3 cannot take {what} here"
    if error is not None:
        return error(message, getattr(node, "span", None))
    return ValueError(message)


def from_z3(expression, names: dict):
    """An `.mx` formula or term for a quantifier-free z3 expression."""
    import z3

    from .synthesis import number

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
        comparisons = {z3.Z3_OP_LE: "<=", z3.Z3_OP_GE: ">=", z3.Z3_OP_LT: "<",
                       z3.Z3_OP_GT: ">", z3.Z3_OP_EQ: "=", z3.Z3_OP_DISTINCT: "!="}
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
    return isinstance(term, ast.Num) or isinstance(term, ast.Neg) and isinstance(
        term.operand, ast.Num) or isinstance(term, ast.BinOp) and term.op == "/" and all(
        isinstance(t, ast.Num) for t in (term.left, term.right))


def _chain(op: str, kids: list):
    result = kids[0]
    for kid in kids[1:]:
        result = ast.BinOp(op, result, kid)
    return result


def equivalent(first, second, parameters: dict, rlimit: int = 20_000_000):
    """Whether two quantifier-free formulas are equivalent over the reals (z3: the negation
    of `first <-> second` is unsatisfiable); None if z3 gives up within its work limit."""
    import z3

    names: dict = {}
    solver = z3.Solver()
    solver.set("rlimit", rlimit)
    solver.add(z3.Not(to_z3(first, parameters, names) == to_z3(second, parameters, names)))
    outcome = solver.check()
    return True if outcome == z3.unsat else False if outcome == z3.sat else None
