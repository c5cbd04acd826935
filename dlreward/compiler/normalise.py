"""Pass 3, normalise: a resolved monitor formula -> the normal form Def. 2 is defined on.

Entry point: `normalise(formula, atom_texts)`.

* atoms become `θ ~ 0` with ~ in {=, ≠, ≥, >} (paper-notes item 2): `θ ≥ η` is `θ−η ≥ 0`,
  `θ ≤ η` is `η−θ ≥ 0`, likewise for > and <, `θ = η` is `θ−η = 0`, `θ ≠ η` is `θ−η ≠ 0`;
* `φ → ψ` becomes `¬φ ∨ ψ` and `φ ↔ ψ` becomes `(φ ∧ ψ) ∨ (¬φ ∧ ¬ψ)` (item 4);
* nested `∧` / `∨` are flattened to n-ary nodes;
* every conjunction lists its equalities first, in their original order (item 3).

Negations stay where they are written (item 1): Q negates the whole subformula.
"""

from __future__ import annotations

from functools import singledispatch

from . import ast

# `θ op η` -> (normal operator, whether the difference is η − θ instead of θ − η)
_ATOM_FORMS = {">=": (">=", False), "<=": (">=", True), ">": (">", False),
               "<": (">", True), "=": ("=", False), "!=": ("!=", False)}


def normalise(formula: ast.Formula, atom_texts: tuple = ()) -> ast.Formula:
    """The normal form of `formula`; `atom_texts[i]` becomes the source text of atom i."""
    return _normal(formula, atom_texts)


def difference(left: ast.Term, right: ast.Term) -> ast.Term:
    """`left − right`, written `left` or `−right` when the other side is the literal 0."""
    if isinstance(right, ast.Num) and right.value == 0:
        return left
    if isinstance(left, ast.Num) and left.value == 0:
        return right.operand if isinstance(right, ast.Neg) else ast.Neg(right)
    return ast.BinOp("-", left, right)


@singledispatch
def _normal(node, texts):
    raise TypeError(f"not a formula: {node!r}")


@_normal.register
def _(node: ast.Compare, texts):
    op, swapped = _ATOM_FORMS[node.op]
    theta = difference(node.right, node.left) if swapped else difference(node.left, node.right)
    source = texts[node.atom_id] if 0 <= node.atom_id < len(texts) else ""
    return ast.Atom(op, theta, node.atom_id, source)


@_normal.register
def _(node: ast.Atom, texts):
    return node


@_normal.register
def _(node: ast.Truth, texts):
    return node


@_normal.register
def _(node: ast.Not, texts):
    return ast.Not(_normal(node.operand, texts))


@_normal.register
def _(node: ast.Implies, texts):
    return _normal(ast.Or((ast.Not(node.left), node.right)), texts)


@_normal.register
def _(node: ast.Iff, texts):
    both = ast.And((node.left, node.right))
    neither = ast.And((ast.Not(node.left), ast.Not(node.right)))
    return _normal(ast.Or((both, neither)), texts)


@_normal.register
def _(node: ast.Or, texts):
    return ast.Or(_flatten(ast.Or, (_normal(p, texts) for p in node.parts)))


@_normal.register
def _(node: ast.And, texts):
    parts = _flatten(ast.And, (_normal(p, texts) for p in node.parts))
    equalities = tuple(p for p in parts if is_equality(p))
    others = tuple(p for p in parts if not is_equality(p))
    return ast.And(equalities + others)


def is_equality(node) -> bool:
    return isinstance(node, ast.Atom) and node.op == "="


def _flatten(kind, parts) -> tuple:
    flat = []
    for part in parts:
        flat.extend(part.parts if isinstance(part, kind) else (part,))
    return tuple(flat)
