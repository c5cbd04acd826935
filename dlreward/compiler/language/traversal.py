"""One way to walk any tree of `ast` nodes: iterative, post-order, children's results passed in.

This is pySMT's DAG walker in small (`walkers/dag.py`, `_compute_node_result`): `fold(root,
visit)` calls `visit(node, results)` once per distinct node, bottom-up, where `results` are the
values `visit` returned for the node's children (`ast.Node.CHILDREN`, in order). An explicit
stack instead of recursion, so a sum of 10^4 terms or a chain of 10^4 conjunctions cannot
exhaust Python's recursion limit, and a memo by identity, so a subtree shared by several parents
(an expanded definition) is visited once.

`Walker` is the one base of every fold that dispatches on the node's type, as pySMT's walkers
and sympy's printers do: one method per node type, found in a table built once per class, and
a node type without a method is refused (`UnknownNode`), never treated as some other type.
`Plan` puts a tree's distinct nodes in post-order once, for walkers that run over the same tree
at many states (the exact reference). `Descent` is the same dispatch for a walk that carries a
context down to the children (a binder environment, a polarity) and may go on from a node's
value with a continuation (`Descend`): top-down passes such as capture-avoiding substitution,
on an explicit stack too.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, ClassVar, Generic, TypeVar

from .ast import TERM_TYPES, Atom, Node, Param, Var

R = TypeVar("R")  # what a fold or a walker computes per node
N = TypeVar("N", bound=Node)


class UnknownNode(TypeError):
    """A walker met a node type it has no rule for (a compiler bug: every pass must say what
    each node means to it)."""


def children(node: Node) -> tuple[Node, ...]:
    """The sub-nodes of `node` in field order (tuple fields flattened)."""
    found: list[Node] = []
    for name in type(node).CHILDREN:
        value = getattr(node, name)
        if isinstance(value, tuple):
            found.extend(value)
        elif value is not None:
            found.append(value)
    return tuple(found)


def with_children(node: N, new: Sequence[Node]) -> N:
    """`node` with its children replaced by `new` (same shape as `children(node)`)."""
    if not type(node).CHILDREN:
        return node
    changes: dict[str, object] = {}
    position = 0
    for name in type(node).CHILDREN:
        value = getattr(node, name)
        replacement: object
        if isinstance(value, tuple):
            replacement = tuple(new[position : position + len(value)])
            position += len(value)
        elif value is None:
            continue
        else:
            replacement = new[position]
            position += 1
        if replacement is not value:
            changes[name] = replacement
    if not changes:
        return node
    return dataclasses.replace(node, **changes)


def fold(
    root: object,
    visit: Callable[[Any, tuple[R, ...]], R],
    memo: dict[int, R] | None = None,
    leaves: tuple[type, ...] = (),
    shared: bool = True,
    expand: Callable[[Any], tuple[object, ...]] | None = None,
) -> R:
    """`visit(node, child_results)` bottom-up over the tree at `root`; its value at the root.

    Nodes of the types in `leaves` are visited without descending into them (a pass over a
    robustness tree can leave the terms in its `Leaf`s alone). With `shared` (the default) a
    node object that occurs several times is visited once and `memo` (node id -> result) holds
    the results, and may be shared between folds; with `shared=False` every occurrence is
    visited (numbering atoms in source order needs that). `expand(node)` replaces `children`
    where a pass sees the tree differently (`normalise` sees a chain of binary conjunctions as
    one n-ary conjunction).
    """
    expand = expand or children
    memo = {} if memo is None else memo
    keep = []  # keeps visited nodes alive, so that an id in `memo` is never reused
    results: list[R] = []
    stack: list[tuple[object, tuple[object, ...] | None]] = [(root, None)]
    while stack:
        current, kids = stack.pop()
        if kids is None:
            if shared and id(current) in memo:
                results.append(memo[id(current)])
                continue
            kids = (
                expand(current)
                if isinstance(current, Node) and not isinstance(current, leaves)
                else ()
            )
            if kids:
                stack.append((current, kids))
                stack.extend((k, None) for k in reversed(kids))
                continue
            arguments: tuple[R, ...] = ()
        else:
            arguments = tuple(results[len(results) - len(kids) :])
            del results[len(results) - len(kids) :]
        value = visit(current, arguments)
        results.append(value)
        if shared:
            memo[id(current)] = value
            keep.append(current)
    return results[0]


def transform(
    root: Node,
    rewrite: Callable[[Any, tuple[Any, ...]], Node | None],
    leaves: tuple[type, ...] = (),
    shared: bool = True,
) -> Node:
    """Rebuild the tree bottom-up: `rewrite(node, new_children)` returns the replacement.

    `rewrite` gets the node with its already rewritten children in place; returning None keeps
    it as it is.
    """

    def visit(node: Node, results: tuple[Node, ...]) -> Node:
        rebuilt = node if isinstance(node, leaves) else with_children(node, results)
        replacement = rewrite(rebuilt, results)
        return rebuilt if replacement is None else replacement

    return fold(root, visit, leaves=leaves, shared=shared)


def walk(root: object, leaves: tuple[type, ...] = ()) -> Iterator[Any]:
    """Every distinct node of the tree, pre-order (parents before children, left to right)."""
    return walk_all((root,), leaves)


def walk_all(roots: Iterable[object], leaves: tuple[type, ...] = ()) -> Iterator[Any]:
    """Every distinct node of several trees, each once (a subtree they share included), in
    the pre-order of the first root that reaches it."""
    seen: set[int] = set()
    stack = list(reversed(list(roots)))
    while stack:
        current = stack.pop()
        if id(current) in seen:
            continue
        seen.add(id(current))
        yield current
        if isinstance(current, Node) and not isinstance(current, leaves):
            stack.extend(reversed(children(current)))


def free_symbols(node: object) -> set[tuple[str, object]]:
    """{(var, post)} for state variables, {(var, ("witness", index))} for witnesses,
    {(param, None)} for parameters and {(constant, "free")} for free constants under `node`:
    the one query of which names a tree reads."""
    found: set[tuple[str, object]] = set()
    for sub in walk(node):
        if isinstance(sub, Var):
            kind = ("witness", sub.witness) if sub.witness is not None else sub.post
            found.add((sub.name, kind))
        elif isinstance(sub, Param):
            found.add((sub.name, "free" if sub.free else None))
    return found


def state_arguments(node: object) -> frozenset[str]:
    """FV of Def. 5: the state variables a tree reads (pre, post, witnesses), by argument name
    (`apost` for a+); empty for a tree over constants only."""
    return frozenset(sub.argument for sub in walk(node) if isinstance(sub, Var))


def distinct_atoms(formula: object) -> list[Atom]:
    """The atoms of a normalised formula, one per atom id, in id order."""
    atoms: list[Atom] = []
    seen: set[int] = set()
    for node in walk(formula, leaves=TERM_TYPES):
        if isinstance(node, Atom) and node.atom_id not in seen:
            seen.add(node.atom_id)
            atoms.append(node)
    return sorted(atoms, key=lambda a: a.atom_id)


def size(root: object) -> int:
    """The number of distinct nodes (a bound on the work a pass does on the tree)."""
    return sum(1 for _ in walk(root))


class Walker(Generic[R]):
    """A post-order fold with one method per node type (pySMT's `DagWalker` in small).

    A subclass defines `<PREFIX><Type>(self, node, results)` for the node types it knows, e.g.
    `walk_BinOp(self, node, results)` where `results` are its children's values in order; its
    dispatch table is built once, when the class is created, from its methods and its bases'.
    `walk(root)` folds the tree (`fold`: iterative, each shared subtree once; pass `memo` to
    share results between calls); `dispatch(node, results)` applies one rule (to run a
    `Plan`). A node of a type without a rule raises `UnknownNode`. Nodes of `LEAVES` types are
    not descended into; they go to their own rule if there is one, else to `leaf` (None).
    """

    PREFIX: ClassVar[str] = "walk_"
    LEAVES: ClassVar[tuple[type, ...]] = ()
    SHARED: ClassVar[bool] = True
    _rules: ClassVar[dict[str, Callable[..., Any]]] = {}

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls._rules = {}
        for klass in reversed(cls.__mro__):
            for name, method in vars(klass).items():
                if name.startswith(cls.PREFIX) and callable(method):
                    cls._rules[name[len(cls.PREFIX) :]] = method

    def walk(self, root: object, memo: dict[int, R] | None = None) -> R:
        return fold(
            root,
            self.dispatch,
            memo=memo,
            leaves=self.LEAVES,
            shared=self.SHARED,
            expand=self.expand,
        )

    def expand(self, node: Node) -> tuple[Node, ...]:
        """The children this walker descends into (`children`, unless a walker sees the tree
        differently)."""
        return children(node)

    def rule(self, node: object) -> Callable[..., R] | None:
        """The method for `node`'s type; `UnknownNode` if there is none."""
        rule = self._rules.get(type(node).__name__)
        if rule is None and not isinstance(node, self.LEAVES):
            raise UnknownNode(f"{type(self).__name__} has no rule for a {type(node).__name__} node")
        return rule

    def dispatch(self, node: object, results: Sequence[R]) -> R:
        rule = self.rule(node)
        value: R = self.leaf(node) if rule is None else rule(self, node, results)
        return value

    def leaf(self, node: object) -> Any:
        """The value of a node of a `LEAVES` type without a rule of its own."""
        return None


class Descend:
    """What a `Descent` rule returns to go on below its node: `children`, a list of (child,
    context) to walk in order, and `combine(values)`, which makes the node's value from the
    children's values; `combine` may itself return a `Descend` (a continuation: the next step
    needs the values so far, as a sequence threads each statement's result to the next)."""

    __slots__ = ("children", "combine")

    def __init__(
        self, children: list[tuple[object, object]], combine: Callable[[list[Any]], Any]
    ) -> None:
        self.children = children
        self.combine = combine


class Descent(Walker[R]):
    """A walk that carries a context from a node down to its children (a binder environment,
    a polarity, the conjuncts around a disjunction) on an explicit stack, with `Walker`'s
    dispatch table: one method `<PREFIX><Type>(self, node, context)` per node type, a node
    type without one refused (`UnknownNode`).

    `walk(root, context)` calls the rule of `root`; a rule returns the node's value, or a
    `Descend` that names the children to walk next, each with its own context, and how their
    values combine. The children are walked depth-first, left to right, each completely
    before the next, so that rules with side effects (fresh names, a budget of solver
    queries) run in the order a recursive function would run them; no Python recursion, so
    the nesting depth of the tree is not bounded by the interpreter's stack. Nothing is
    memoised: the same node in two contexts has two values.
    """

    def walk(self, root: object, context: object = None) -> R:
        values: list[Any] = []
        stack: list[tuple[Any, object, Callable[[list[Any]], Any] | None]] = [(root, context, None)]
        while stack:
            node, here, combine = stack.pop()
            if combine is None:
                rule = self.rule(node)
                result = self.leaf(node) if rule is None else rule(self, node, here)
            else:  # `node` is the number of values the continuation takes
                start = len(values) - node
                result = combine(values[start:])
                del values[start:]
            if isinstance(result, Descend):
                stack.append((len(result.children), None, result.combine))
                stack.extend((child, inner, None) for child, inner in reversed(result.children))
            else:
                values.append(result)
        value: R = values[0]
        return value


class Plan:
    """The distinct nodes of some trees in post-order, each with the positions of its
    children: `run(walker)` applies the walker's rules in that order and returns every node's
    value (a list in plan order; `position[node]` finds one). Building it walks the trees once,
    so that a walker that evaluates them at 10^4 states pays only for the rules."""

    def __init__(self, roots: Iterable[Node], leaves: tuple[type, ...] = ()) -> None:
        self.position: dict[Node, int] = {}  # node (structural) -> index into `steps`
        self.steps: list[tuple[Node, tuple[int, ...]]] = []  # (node, its children's positions)
        for root in roots:
            stack = [(root, False)]
            while stack:
                node, expanded = stack.pop()
                if node in self.position:
                    continue
                kids = children(node) if not isinstance(node, leaves) else ()
                if expanded or not kids:
                    self.position[node] = len(self.steps)
                    self.steps.append((node, tuple(self.position[k] for k in kids)))
                    continue
                stack.append((node, True))
                stack.extend((k, False) for k in reversed(kids) if k not in self.position)

    def run(self, walker: Walker[R]) -> list[R]:
        values: list[R] = []
        dispatch = walker.dispatch
        for node, kids in self.steps:
            values.append(dispatch(node, [values[k] for k in kids]))
        return values
