"""Pass 4, Q: a normalised formula -> its quantitative interpretation (Def. 2).

Entry point: `robustness(formula, tolerance=None)`.

    Q(θ ≥ 0) = θ            Q(θ > 0) = θ
    Q(θ = 0) = Q(θ ≥ 0 ∧ −θ ≥ 0) = min(θ, −θ)
    Q(θ ≠ 0) = Q(θ > 0 ∨ −θ > 0) = max(θ, −θ)
    Q(θ = 0 ∧ ψ) = Q(ψ) if θ = 0 holds, else −|θ|      (equalities come first)
    Q(φ ∧ ψ) = min(Q(φ), Q(ψ))    Q(φ ∨ ψ) = max(Q(φ), Q(ψ))    Q(¬φ) = −Q(φ)
    Q(true) = +∞, Q(false) = −∞

The result is a tree of `Min`/`Max`/`Guard` over arithmetic `Leaf`s. Negation is pushed down to
the leaves (−min(f, g) = max(−f, −g), −(if c then f else g) = if c then −f else −g), which keeps
the value and puts the tree in the shape Def. 5 recurses over. One bottom-up walk computes, for
every subformula φ, both Q(φ) and −Q(φ), so that `¬` costs nothing however deeply it nests.

With a declared equality tolerance τ, `θ = 0` holds when |θ| ≤ τ, i.e. it is read as
`θ + τ ≥ 0 ∧ τ − θ ≥ 0`, and `θ ≠ 0` as `θ − τ > 0 ∨ −θ − τ > 0`; for τ = 0 this is exactly
Def. 2 and Lemma 1 keeps holding for any τ, since verdict and Q read equality the same way.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from ..language import ast
from ..language.traversal import Walker, state_arguments, transform
from .normalise import is_equality

Pair = tuple[ast.Robustness, ast.Robustness]  # (Q(φ), −Q(φ))


def robustness(formula: ast.Formula, tolerance: float | None = None) -> ast.Robustness:
    """Q(formula) as a robustness tree (Def. 2)."""
    return _Robustness(tolerance).walk(formula)[0]


class _Robustness(Walker[Pair]):
    """(Q(φ), −Q(φ)) of every subformula φ; the θ of an atom is read from the atom itself."""

    LEAVES = ast.TERM_TYPES

    def __init__(self, tolerance: float | None) -> None:
        self.tolerance = tolerance

    def walk_Atom(self, node: ast.Atom, pairs: Sequence[Pair]) -> Pair:
        return _atom(node, self.tolerance)

    def walk_Truth(self, node: ast.Truth, pairs: Sequence[Pair]) -> Pair:
        return ast.Infinity(node.value), ast.Infinity(not node.value)

    def walk_Not(self, node: ast.Not, pairs: Sequence[Pair]) -> Pair:
        positive, negative = pairs[0]
        return negative, positive

    def walk_Or(self, node: ast.Or, pairs: Sequence[Pair]) -> Pair:
        return maximum(p for p, _ in pairs), minimum(n for _, n in pairs)

    def walk_And(self, node: ast.And, pairs: Sequence[Pair]) -> Pair:
        return _conjunction(node.parts, pairs, self.tolerance)


def is_constant_conjunct(node: object) -> bool:
    """An inequality atom over constants only: the same truth in every state."""
    return isinstance(node, ast.Atom) and node.op in (">=", ">") and not state_arguments(node.theta)


def negate_term(term: ast.Term) -> ast.Term:
    return term.operand if isinstance(term, ast.Neg) else ast.Neg(term)


def minimum(args: Iterable[ast.Robustness]) -> ast.Robustness:
    return _nary(ast.Min, args)


def maximum(args: Iterable[ast.Robustness]) -> ast.Robustness:
    return _nary(ast.Max, args)


def _nary(kind: type[ast.Min] | type[ast.Max], args: Iterable[ast.Robustness]) -> ast.Robustness:
    flat: list[ast.Robustness] = []
    for arg in args:
        flat.extend(arg.args if isinstance(arg, kind) else (arg,))
    if len(flat) == 1:
        return flat[0]
    return _shared_guards_first(kind, tuple(flat))


def _shared_guards_first(
    kind: type[ast.Min] | type[ast.Max], args: tuple[ast.Robustness, ...]
) -> ast.Robustness:
    """kind(args) with the guards that every argument opens with taken out in front:
    max(g ? A : V, g ? B : V) = g ? max(A, B) : V, the same value and the same deciding atom
    (where g fails every argument is V, and min/max keep the first of equal arguments).
    Disjuncts that repeat one frame (x+ = x & ...) share its guards so; vectorised code, which
    evaluates both sides of every guard, then evaluates that chain once, not once per
    disjunct."""
    first = args[0]
    guards = [a for a in args if isinstance(a, ast.Guard)]
    if not (
        isinstance(first, ast.Guard)
        and len(guards) == len(args)
        and all(a.op == first.op and a.theta == first.theta for a in guards[1:])
    ):
        return kind(args)
    violated = _without_atom_ids(first.violated)
    if any(_without_atom_ids(a.violated) != violated for a in guards[1:]):
        return kind(args)
    inner = _nary(kind, tuple(a.holds for a in guards))
    return ast.Guard(first.theta, first.atom_id, inner, first.violated, first.op)


def _without_atom_ids(tree: ast.Robustness) -> ast.Robustness:
    """`tree` with every atom id -1: the same values, whichever atom they are read from."""

    def rewrite(node: ast.Node, results: tuple[ast.Node, ...]) -> ast.Node | None:
        if isinstance(node, ast.Leaf):
            return ast.Leaf(node.term, -1)
        if isinstance(node, ast.Guard):
            return ast.Guard(node.theta, -1, node.holds, node.violated, node.op)
        return None

    rewritten = transform(tree, rewrite, leaves=ast.TERM_TYPES)
    assert isinstance(rewritten, ast.ROBUSTNESS_TYPES)  # the same tree, its atom ids -1
    return rewritten


def _shifted(theta: ast.Term, shift: float | None) -> ast.Term:
    """θ + shift (θ itself without a tolerance)."""
    if not shift:
        return theta
    return ast.BinOp("+", theta, ast.Num(shift, repr(shift)))


def _atom(atom: ast.Atom, tolerance: float | None) -> Pair:
    """(Q(atom), −Q(atom))."""
    theta, minus = atom.theta, negate_term(atom.theta)
    if atom.op in (">=", ">"):
        return ast.Leaf(theta, atom.atom_id), ast.Leaf(minus, atom.atom_id)
    equality = _equality(atom, tolerance)
    if atom.op == "=":
        return equality, _negated_equality(atom, tolerance)
    # Q(θ ≠ 0) = max(θ − τ, −θ − τ) = −Q(θ = 0) with the sides in the other order
    return _negated_equality(atom, tolerance), equality


def _equality(atom: ast.Atom, tolerance: float | None) -> ast.Robustness:
    """Q(θ = 0) = min(θ, −θ) = −|θ| (with τ: min(θ + τ, −θ + τ) = τ − |θ|)."""
    return minimum(
        (
            ast.Leaf(_shifted(atom.theta, tolerance), atom.atom_id),
            ast.Leaf(_shifted(negate_term(atom.theta), tolerance), atom.atom_id),
        )
    )


def _negated_equality(atom: ast.Atom, tolerance: float | None) -> ast.Robustness:
    """−Q(θ = 0) = Q(θ ≠ 0) = max(θ, −θ) = |θ| (with τ: max(θ − τ, −θ − τ) = |θ| − τ)."""
    shift = -tolerance if tolerance else None
    return maximum(
        (
            ast.Leaf(_shifted(atom.theta, shift), atom.atom_id),
            ast.Leaf(_shifted(negate_term(atom.theta), shift), atom.atom_id),
        )
    )


def _conjunction(
    parts: tuple[ast.Formula, ...], pairs: Sequence[Pair], tolerance: float | None
) -> Pair:
    """(Q, −Q) of a conjunction whose equalities come first.

    Q(e1 ∧ ... ∧ ek ∧ ψ) = Q(e2 ∧ ... ∧ ψ) if e1 holds, else Q(e1), and so on; the last
    equality of a conjunction of equalities alone is its own Q (so all satisfied gives 0).
    A conjunct c that reads no state variable (`eps >= 0`) is guarded the same way, after the
    equalities: Q(c ∧ ψ) = Q(ψ) where c holds, Q(c) where it fails, so that a margin the same
    in every state does not cap Q (docs/semantics.md, "Conjuncts over constants").
    """
    first = [i for i, p in enumerate(parts) if is_equality(p)]
    first += [i for i, p in enumerate(parts) if is_constant_conjunct(p)]
    guarded = set(first)
    rest = [pairs[i] for i in range(len(parts)) if i not in guarded]
    if rest:
        positive, negative = minimum(p for p, _ in rest), maximum(n for _, n in rest)
        guards = first
    else:
        positive, negative = pairs[first[-1]]
        guards = first[:-1]
    for index in reversed(guards):
        atom, (guard_positive, guard_negative) = parts[index], pairs[index]
        assert isinstance(atom, ast.Atom)  # an equality or a constant conjunct
        positive = ast.Guard(atom.theta, atom.atom_id, positive, guard_positive, atom.op)
        negative = ast.Guard(atom.theta, atom.atom_id, negative, guard_negative, atom.op)
    return positive, negative
