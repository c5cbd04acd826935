"""One way to walk any tree of `ast` nodes: iterative, post-order, children's results passed in.

This is pySMT's DAG walker in small (`walkers/dag.py`, `_compute_node_result`): `fold(root,
visit)` calls `visit(node, results)` once per distinct node, bottom-up, where `results` are the
values `visit` returned for the node's children (`ast.Node.CHILDREN`, in order). An explicit
stack instead of recursion, so a sum of 10^4 terms or a chain of 10^4 conjunctions cannot
exhaust Python's recursion limit, and a memo by identity, so a subtree shared by several parents
(an expanded definition) is visited once.

Every pass and every printer is a `fold` with one small function per node type.
"""

from __future__ import annotations

from typing import Callable, Iterator

from .ast import Node


def children(node) -> tuple:
    """The sub-nodes of `node` in field order (tuple fields flattened)."""
    found = []
    for name in type(node).CHILDREN:
        value = getattr(node, name)
        if isinstance(value, tuple):
            found.extend(value)
        elif value is not None:
            found.append(value)
    return tuple(found)


def with_children(node, new: tuple):
    """`node` with its children replaced by `new` (same shape as `children(node)`)."""
    if not type(node).CHILDREN:
        return node
    changes = {}
    position = 0
    for name in type(node).CHILDREN:
        value = getattr(node, name)
        if isinstance(value, tuple):
            replacement = tuple(new[position:position + len(value)])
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
    kwargs = {f: getattr(node, f) for f in node.__dataclass_fields__}
    kwargs.update(changes)
    return type(node)(**kwargs)


def fold(root, visit: Callable, memo: dict = None, leaves: tuple = (), shared: bool = True,
         expand: Callable = None):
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
    results = []
    stack = [(root, None)]
    while stack:
        current, kids = stack.pop()
        if kids is None:
            if shared and id(current) in memo:
                results.append(memo[id(current)])
                continue
            kids = expand(current) if isinstance(current, Node) and not isinstance(
                current, leaves) else ()
            if kids:
                stack.append((current, kids))
                stack.extend((k, None) for k in reversed(kids))
                continue
            arguments = ()
        else:
            arguments = tuple(results[len(results) - len(kids):])
            del results[len(results) - len(kids):]
        value = visit(current, arguments)
        results.append(value)
        if shared:
            memo[id(current)] = value
            keep.append(current)
    return results[0]


def transform(root, rewrite: Callable, leaves: tuple = (), shared: bool = True):
    """Rebuild the tree bottom-up: `rewrite(node, new_children)` returns the replacement.

    `rewrite` gets the node with its already rewritten children in place; returning None keeps
    it as it is.
    """

    def visit(node, results):
        rebuilt = node if isinstance(node, leaves) else with_children(node, results)
        replacement = rewrite(rebuilt, results)
        return rebuilt if replacement is None else replacement

    return fold(root, visit, leaves=leaves, shared=shared)


def walk(root, leaves: tuple = ()) -> Iterator:
    """Every distinct node of the tree, pre-order (parents before children, left to right)."""
    seen = set()
    stack = [root]
    while stack:
        current = stack.pop()
        if id(current) in seen:
            continue
        seen.add(id(current))
        yield current
        if isinstance(current, Node) and not isinstance(current, leaves):
            stack.extend(reversed(children(current)))


def size(root) -> int:
    """The number of distinct nodes (a bound on the work a pass does on the tree)."""
    return sum(1 for _ in walk(root))
