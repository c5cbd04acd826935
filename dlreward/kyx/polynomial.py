"""Comparisons over polynomials in the normal form a reader writes, for what z3's quantifier
elimination returns: `(-1) * B() + (-1) * A() <= 0` becomes `A() + B() >= 0`.

Entry point: `normal_compare(compare)`. Both sides are expanded into sums of monomials with
exact rational coefficients (a subterm that is no polynomial, `abs(x)` or `x / y`, is one
opaque factor); the monomials with a positive coefficient go to the left, those with a negative
one (negated) to the right, and a side that holds only a number goes to the right.
"""

from __future__ import annotations

from fractions import Fraction
from math import gcd

from ..compiler.language import ast
from ..compiler.language.parse import literal_fraction
from ..compiler.language.show import show
from ..compiler.language.terms import number

MAX_DEGREE = 8  # x^n is expanded up to this n; beyond, the power is an opaque factor
MAX_MONOMIALS = 200


class _Opaque(Exception):
    pass


def polynomial(term) -> dict:
    """monomial -> coefficient; a monomial is a sorted tuple of (factor text, factor, power)."""
    kind = type(term)
    if kind is ast.Num:
        value = literal_fraction(term.text) if term.text else Fraction(term.value)
        if value is None:
            raise _Opaque
        return {(): value} if value else {}
    if kind in (ast.Var, ast.Param):
        return {((show(term), term, 1),): Fraction(1)}
    if kind is ast.Neg:
        return {m: -c for m, c in polynomial(term.operand).items()}
    if kind is ast.BinOp and term.op in "+-":
        left, right = polynomial(term.left), polynomial(term.right)
        sign = 1 if term.op == "+" else -1
        for monomial, coefficient in right.items():
            left[monomial] = left.get(monomial, 0) + sign * coefficient
        return {m: c for m, c in left.items() if c}
    if kind is ast.BinOp and term.op == "*":
        return _times(polynomial(term.left), polynomial(term.right))
    if kind is ast.BinOp and term.op == "/":
        denominator = polynomial(term.right)
        if list(denominator) == [()]:
            scale = denominator[()]
            return {m: c / scale for m, c in polynomial(term.left).items()}
    if kind is ast.BinOp and term.op == "^":
        exponent = polynomial(term.right)
        if (
            list(exponent) == [()]
            and exponent[()].denominator == 1
            and 0 <= exponent[()] <= MAX_DEGREE
        ):
            result = {(): Fraction(1)}
            base = polynomial(term.left)
            for _ in range(int(exponent[()])):
                result = _times(result, base)
            return result
        if not exponent:  # x^0
            return {(): Fraction(1)}
    return {((show(term), term, 1),): Fraction(1)}  # an opaque factor


def expanded(term) -> dict | None:
    """`polynomial(term)`, or None where it is too large to expand (over MAX_MONOMIALS)."""
    try:
        return polynomial(term)
    except _Opaque:
        return None


def _times(left: dict, right: dict) -> dict:
    result: dict = {}
    for m1, c1 in left.items():
        for m2, c2 in right.items():
            monomial = _multiply(m1, m2)
            result[monomial] = result.get(monomial, 0) + c1 * c2
    if len(result) > MAX_MONOMIALS:
        raise _Opaque
    return {m: c for m, c in result.items() if c}


def _multiply(first: tuple, second: tuple) -> tuple:
    powers: dict = {}
    for text, factor, power in first + second:
        previous = powers.get(text)
        powers[text] = (factor, power + (previous[1] if previous else 0))
    return tuple(sorted((text, factor, power) for text, (factor, power) in powers.items()))


def _primitive(poly: dict) -> dict:
    """The polynomial times the positive rational that makes its coefficients coprime
    integers (`0.5*a+ - 1` is `a+ - 2`): a comparison with 0 keeps its truth."""
    if not poly:
        return poly
    denominators = 1
    for coefficient in poly.values():
        denominators = (
            denominators * coefficient.denominator // gcd(denominators, coefficient.denominator)
        )
    scaled = {m: c * denominators for m, c in poly.items()}
    common = 0
    for coefficient in scaled.values():
        common = gcd(common, int(coefficient))
    return {m: c / common for m, c in scaled.items()} if common > 1 else scaled


def _degree(monomial: tuple) -> int:
    return sum(power for _, _, power in monomial)


def term_of(poly: dict):
    """The sum of the monomials, highest degree first, then by their factors' names."""
    if not poly:
        return number(Fraction(0))
    ordered = sorted(
        poly.items(), key=lambda item: (-_degree(item[0]), [(t, -p) for t, _, p in item[0]])
    )
    result = None
    for monomial, coefficient in ordered:
        factors = [
            factor if power == 1 else ast.BinOp("^", factor, number(Fraction(power)))
            for _, factor, power in monomial
        ]
        product = None
        for factor in factors:
            product = factor if product is None else ast.BinOp("*", product, factor)
        magnitude = abs(coefficient)
        if product is None:
            piece = number(magnitude)
        elif magnitude == 1:
            piece = product
        else:
            piece = ast.BinOp("*", number(magnitude), product)
        if result is None:
            result = piece if coefficient > 0 else ast.Neg(piece)
        else:
            result = ast.BinOp("+" if coefficient > 0 else "-", result, piece)
    return result


_MIRROR = {"<=": ">=", ">=": "<=", "<": ">", ">": "<", "=": "=", "!=": "!="}


def normal_compare(compare: ast.Compare) -> ast.Compare | None:
    """`compare` with both sides in normal form (see the module docstring); None if a side
    is too large to expand."""
    try:
        difference = polynomial(ast.BinOp("-", compare.left, compare.right))
    except _Opaque:
        return None
    difference = _primitive(difference)
    positive = {m: c for m, c in difference.items() if c > 0}
    negative = {m: -c for m, c in difference.items() if c < 0}
    op = compare.op
    if all(m == () for m in positive) and any(m != () for m in negative):
        positive, negative, op = negative, positive, _MIRROR[op]
    return ast.Compare(op, term_of(positive), term_of(negative), compare.span)


def affine(term, variable) -> tuple | None:
    """(c, d) with `term` = c·x + d, c and d free of the variable x (a `Var`), c not 0; None
    if `term` is not of that form (or not a polynomial)."""
    try:
        poly = polynomial(term)
    except _Opaque:
        return None
    key = show(variable)
    linear, rest = {}, {}
    for monomial, coefficient in poly.items():
        powers = [p for text, _, p in monomial if text == key]
        others = [(text, factor, p) for text, factor, p in monomial if text != key]
        if any(key in text for text, _, _ in others):
            return None  # x inside an opaque factor
        if not powers:
            rest[monomial] = coefficient
        elif powers == [1]:
            linear[tuple(others)] = coefficient
        else:
            return None
    if not linear:
        return None
    return term_of(linear), term_of(rest)
