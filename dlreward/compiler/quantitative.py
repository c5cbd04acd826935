"""Pass 4, Q: a normalised formula -> its quantitative interpretation (Def. 2).

Entry point: `robustness(formula, tolerance=None)`.

    Q(θ ≥ 0) = θ            Q(θ > 0) = θ
    Q(θ = 0) = Q(θ ≥ 0 ∧ −θ ≥ 0) = min(θ, −θ)
    Q(θ ≠ 0) = Q(θ > 0 ∨ −θ > 0) = max(θ, −θ)
    Q(θ = 0 ∧ ψ) = Q(ψ) if θ = 0 holds, else −|θ|      (equalities come first, item 3)
    Q(φ ∧ ψ) = min(Q(φ), Q(ψ))    Q(φ ∨ ψ) = max(Q(φ), Q(ψ))    Q(¬φ) = −Q(φ) (item 1)
    Q(true) = +∞, Q(false) = −∞                         (item 4)

The result is a tree of `Min`/`Max`/`Guard` over arithmetic `Leaf`s. Negation is pushed down to
the leaves (−min(f, g) = max(−f, −g), −(if c then f else g) = if c then −f else −g), which keeps
the value and puts the tree in the shape Def. 5 recurses over.

With a declared equality tolerance τ, `θ = 0` holds when |θ| ≤ τ, i.e. it is read as
`θ + τ ≥ 0 ∧ τ − θ ≥ 0`, and `θ ≠ 0` as `θ − τ > 0 ∨ −θ − τ > 0`; for τ = 0 this is exactly
Def. 2 and Lemma 1 keeps holding for any τ, since verdict and Q read equality the same way.
"""

from __future__ import annotations

from functools import singledispatch
from typing import Optional

from . import ast
from .normalise import is_equality


def robustness(formula: ast.Formula, tolerance: Optional[float] = None) -> ast.Robustness:
    """Q(formula) as a robustness tree (Def. 2)."""
    return _q(formula, tolerance)


def negate_term(term: ast.Term) -> ast.Term:
    return term.operand if isinstance(term, ast.Neg) else ast.Neg(term)


def negate(tree: ast.Robustness) -> ast.Robustness:
    """−tree, with the negation pushed to the leaves."""
    if isinstance(tree, ast.Leaf):
        return ast.Leaf(negate_term(tree.term), tree.atom_id)
    if isinstance(tree, ast.Min):
        return ast.Max(tuple(negate(a) for a in tree.args))
    if isinstance(tree, ast.Max):
        return ast.Min(tuple(negate(a) for a in tree.args))
    if isinstance(tree, ast.Guard):
        return ast.Guard(tree.theta, tree.atom_id, negate(tree.holds), negate(tree.violated))
    if isinstance(tree, ast.Infinity):
        return ast.Infinity(not tree.positive)
    raise TypeError(f"cannot negate {tree!r}")


def minimum(args) -> ast.Robustness:
    return _nary(ast.Min, args)


def maximum(args) -> ast.Robustness:
    return _nary(ast.Max, args)


def _nary(kind, args) -> ast.Robustness:
    flat = []
    for arg in args:
        flat.extend(arg.args if isinstance(arg, kind) else (arg,))
    return flat[0] if len(flat) == 1 else kind(tuple(flat))


def _shifted(theta: ast.Term, shift: Optional[float]) -> ast.Term:
    """θ + shift (θ itself without a tolerance)."""
    if not shift:
        return theta
    return ast.BinOp("+", theta, ast.Num(shift, repr(shift)))


def _equality(atom: ast.Atom, tolerance) -> ast.Robustness:
    """Q(θ = 0) = min(θ, −θ) = −|θ| (with τ: min(θ + τ, −θ + τ) = τ − |θ|)."""
    theta = atom.theta
    return minimum((ast.Leaf(_shifted(theta, tolerance), atom.atom_id),
                    ast.Leaf(_shifted(negate_term(theta), tolerance), atom.atom_id)))


def _disequality(atom: ast.Atom, tolerance) -> ast.Robustness:
    """Q(θ ≠ 0) = max(θ, −θ) = |θ| (with τ: max(θ − τ, −θ − τ) = |θ| − τ)."""
    theta, shift = atom.theta, (-tolerance if tolerance else None)
    return maximum((ast.Leaf(_shifted(theta, shift), atom.atom_id),
                    ast.Leaf(_shifted(negate_term(theta), shift), atom.atom_id)))


@singledispatch
def _q(node, tolerance):
    raise TypeError(f"not a normalised formula: {node!r}")


@_q.register
def _(node: ast.Atom, tolerance):
    if node.op in (">=", ">"):
        return ast.Leaf(node.theta, node.atom_id)
    if node.op == "=":
        return _equality(node, tolerance)
    return _disequality(node, tolerance)


@_q.register
def _(node: ast.Truth, tolerance):
    return ast.Infinity(node.value)


@_q.register
def _(node: ast.Not, tolerance):
    return negate(_q(node.operand, tolerance))


@_q.register
def _(node: ast.Or, tolerance):
    return maximum(_q(p, tolerance) for p in node.parts)


@_q.register
def _(node: ast.And, tolerance):
    return _conjunction(node.parts, tolerance)


def _conjunction(parts: tuple, tolerance) -> ast.Robustness:
    first, rest = parts[0], parts[1:]
    if is_equality(first) and rest:
        return ast.Guard(first.theta, first.atom_id, _conjunction(rest, tolerance),
                         _equality(first, tolerance))
    return minimum(_q(p, tolerance) for p in parts)
