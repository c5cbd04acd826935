"""Pass 3, normalise: a resolved monitor formula -> the normal form Def. 2 is defined on.

Entry point: `normalise(formula, atom_texts)`.

* atoms become `θ ~ 0` with ~ in {=, ≠, ≥, >} (docs/semantics.md, "Atoms"): `θ ≥ η` is
  `θ−η ≥ 0`, `θ ≤ η` is `η−θ ≥ 0`, likewise for > and <, `θ = η` is `θ−η = 0`, `θ ≠ η` is
  `θ−η ≠ 0`;
* `φ → ψ` becomes `¬φ ∨ ψ` and `φ ↔ ψ` becomes `(φ ∧ ψ) ∨ (¬φ ∧ ¬ψ)`;
* nested `∧` / `∨` are flattened to n-ary nodes (a chain of 10^4 binary conjunctions is read as
  one conjunction in a single linear walk);
* every conjunction lists its equalities first, in their original order ("Equalities first").

Negations stay where they are written: Q negates the whole subformula.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from ..language import ast
from ..language.traversal import Walker, children

# `θ op η` -> (normal operator, whether the difference is η − θ instead of θ − η)
_ATOM_FORMS = {
    ">=": (">=", False),
    "<=": (">=", True),
    ">": (">", False),
    "<": (">", True),
    "=": ("=", False),
    "!=": ("!=", False),
}


def normalise(formula: ast.Formula, atom_texts: tuple[str, ...] = ()) -> ast.Formula:
    """The normal form of `formula`; `atom_texts[i]` becomes the source text of atom i."""
    return _Normaliser(atom_texts).walk(formula)


class _Normaliser(Walker[ast.Formula]):
    LEAVES = ast.TERM_TYPES  # terms pass through as they are

    def __init__(self, atom_texts: tuple[str, ...]) -> None:
        self.atom_texts = atom_texts

    def expand(self, node: ast.Node) -> tuple[ast.Node, ...]:
        return _chain_parts(node)

    def leaf(self, node: object) -> object:
        return node

    def walk_Compare(self, node: ast.Compare, parts: Sequence[ast.Formula]) -> ast.Formula:
        op, swapped = _ATOM_FORMS[node.op]
        theta = difference(node.right, node.left) if swapped else difference(node.left, node.right)
        texts = self.atom_texts
        source = texts[node.atom_id] if 0 <= node.atom_id < len(texts) else ""
        return ast.Atom(op, theta, node.atom_id, source)

    def walk_Atom(self, node: ast.Atom, parts: Sequence[ast.Formula]) -> ast.Formula:
        return node

    def walk_Truth(self, node: ast.Truth, parts: Sequence[ast.Formula]) -> ast.Formula:
        return node

    def walk_Not(self, node: ast.Not, parts: Sequence[ast.Formula]) -> ast.Formula:
        return ast.Not(parts[0])

    def walk_Or(self, node: ast.Or, parts: Sequence[ast.Formula]) -> ast.Formula:
        return disjunction(parts)

    def walk_And(self, node: ast.And, parts: Sequence[ast.Formula]) -> ast.Formula:
        return conjunction(parts)

    def walk_Implies(self, node: ast.Implies, parts: Sequence[ast.Formula]) -> ast.Formula:
        left, right = parts
        return disjunction((ast.Not(left), right))

    def walk_Iff(self, node: ast.Iff, parts: Sequence[ast.Formula]) -> ast.Formula:
        left, right = parts
        return disjunction(
            (conjunction((left, right)), conjunction((ast.Not(left), ast.Not(right))))
        )


def difference(left: ast.Term, right: ast.Term) -> ast.Term:
    """`left − right`, written `left` or `−right` when the other side is the literal 0."""
    if isinstance(right, ast.Num) and right.value == 0:
        return left
    if isinstance(left, ast.Num) and left.value == 0:
        return right.operand if isinstance(right, ast.Neg) else ast.Neg(right)
    return ast.BinOp("-", left, right)


def conjunction(parts: Iterable[ast.Formula]) -> ast.And:
    """n-ary ∧ of normalised parts, flattened one level, equalities first."""
    flat = _flatten(ast.And, parts)
    equalities = tuple(p for p in flat if is_equality(p))
    return ast.And(equalities + tuple(p for p in flat if not is_equality(p)))


def disjunction(parts: Iterable[ast.Formula]) -> ast.Or:
    return ast.Or(_flatten(ast.Or, parts))


def is_equality(node: object) -> bool:
    return isinstance(node, ast.Atom) and node.op == "="


def _flatten(
    kind: type[ast.And] | type[ast.Or], parts: Iterable[ast.Formula]
) -> tuple[ast.Formula, ...]:
    flat: list[ast.Formula] = []
    for part in parts:
        flat.extend(part.parts if isinstance(part, kind) else (part,))
    return tuple(flat)


def _chain_parts(node: ast.Node) -> tuple[ast.Node, ...]:
    """The operands of a maximal chain of one connective (`a & (b & c)`: a, b, c)."""
    if not isinstance(node, (ast.And, ast.Or)):
        return children(node)
    kind = type(node)
    found: list[ast.Node] = []
    stack: list[ast.Node] = [node]
    while stack:
        current = stack.pop()
        if isinstance(current, (ast.And, ast.Or)) and type(current) is kind:
            stack.extend(reversed(current.parts))
        else:
            found.append(current)
    return tuple(found)
