"""Every fold of the compiler refuses a node type it has no rule for (`traversal.Walker`).

A pass that met an unfamiliar node and treated it as some other type (an unknown connective
read as `<->` or as `|`) would compute a wrong verdict without a word. The test defines a node
type no pass knows, puts it into a formula, and asks every walker of the package to fold it.
"""

from __future__ import annotations

import importlib
import pkgutil

import pytest

import dlreward
from dlreward.compiler.language import ast
from dlreward.compiler.language.traversal import UnknownNode, Walker


@ast.node
class Mystery(ast.Node):
    """A node type that no pass of the compiler has a rule for."""


def _all_walkers() -> list:
    # Importing every module of the package registers every Walker subclass; modules that need
    # an optional extra (jax, torch, the train extra) are skipped when it is missing.
    for info in pkgutil.walk_packages(dlreward.__path__, "dlreward."):
        try:
            importlib.import_module(info.name)
        except ImportError:
            continue
    found, stack = [], list(Walker.__subclasses__())
    while stack:
        cls = stack.pop()
        found.append(cls)
        stack.extend(cls.__subclasses__())
    return sorted(set(found), key=lambda c: (c.__module__, c.__qualname__))


WALKERS = _all_walkers()


def test_the_walkers_of_every_pass_are_found():
    # A floor, not the list itself: the walkers that exist today must still be walkers (a pass
    # moved back to a hand-written dispatch would fall out of the test below silently).
    names = {f"{c.__module__}.{c.__qualname__}" for c in WALKERS}
    for expected in ("dlreward.compiler.passes.normalise._Normaliser",
                     "dlreward.compiler.passes.quantitative._Robustness",
                     "dlreward.compiler.language.terms.FloatValue",
                     "dlreward.compiler.checks.exact.TermValue",
                     "dlreward.compiler.passes.obligations._Holds",
                     "dlreward.compiler.checks.z3_printer.Z3Printer",
                     "dlreward.compiler.language.show.Printer",
                     "dlreward.compiler.backends.model.DecidingAtom",
                     "dlreward.compiler.backends.model.DecidingAtomArrays",
                     "dlreward.compiler.backends.python_printer.Condition",
                     "dlreward.compiler.backends.arrays.ArrayCondition",
                     # the controller-monitor synthesis: axioms, substitution, quantifiers
                     "dlreward.kyx.synthesis._Diamond", "dlreward.kyx.synthesis._Box",
                     "dlreward.kyx.synthesis._Expand", "dlreward.kyx.synthesis._Substitution",
                     "dlreward.kyx.synthesis._Replace", "dlreward.kyx.synthesis._Free",
                     "dlreward.kyx.synthesis._Negation",
                     "dlreward.kyx.synthesis._Instantiation", "dlreward.kyx.synthesis._Pins",
                     "dlreward.kyx.synthesis._Z3Elimination", "dlreward.kyx.synthesis._Prune",
                     "dlreward.kyx.synthesis._Factor", "dlreward.kyx.synthesis._Simplify"):
        assert expected in names


@pytest.mark.parametrize("walker", WALKERS, ids=lambda c: f"{c.__module__}.{c.__qualname__}")
def test_every_walker_refuses_a_node_it_does_not_know(walker):
    instance = object.__new__(walker)  # the rule table is the class's; no state is needed
    with pytest.raises(UnknownNode, match="Mystery"):
        instance.rule(Mystery())


@pytest.mark.parametrize("position", ["term", "formula"])
def test_an_unknown_node_inside_a_formula_stops_the_fold(position):
    from dlreward.compiler.language.terms import FloatValue

    x = ast.Var("x")
    if position == "term":
        tree = ast.BinOp("+", x, Mystery())
        walker = FloatValue({}, {"x": 1.0})
    else:
        from dlreward.compiler.passes.obligations import _Holds

        tree = ast.Or((ast.Compare(">=", x, ast.Num(0.0)), Mystery()))
        walker = _Holds({}, {"x": 1.0})
    with pytest.raises(UnknownNode):
        walker.walk(tree)



def test_the_deciding_atom_refuses_a_node_of_q_it_does_not_know():
    # the hand-written dispatch it replaced read any unknown node of Q as a max
    from dlreward.compiler.backends.model import DecidingAtom

    leaf = ast.Leaf(ast.Var("x"), 0)
    with pytest.raises(UnknownNode, match="Mystery"):
        DecidingAtom(linear=None).walk(ast.Min((Mystery(), leaf)))


def _synthesis_cases() -> list:
    """(name, call) for each walk of the synthesis, on a tree with a `Mystery` where that walk
    must look: a program position for the axioms, a formula or a term for the others."""
    from dlreward.compiler.errors import MxError
    from dlreward.kyx import dl, synthesis

    def error(message, span):
        return MxError(message)

    x, one = ast.Var("x"), ast.Num(1.0)
    atom = ast.Compare(">", x, one)
    post = ast.Compare("=", ast.Var("x", True), x)
    return [
        ("diamond", lambda: synthesis.diamond(
            dl.Compose(dl.Test(atom), dl.Choice(dl.Assign("x", one), Mystery())), post, error)),
        ("box", lambda: synthesis.box(dl.Compose(dl.Assign("x", one), Mystery()), post, error)),
        ("expand_modalities", lambda: synthesis.expand_modalities(
            ast.And((atom, dl.Modality("diamond", dl.Test(Mystery()), post))), error)),
        ("substitute", lambda: synthesis.substitute(
            dl.Quantifier("exists", "y", ast.Or((atom, Mystery()))), "x", one)),
        ("substitute in a term", lambda: synthesis.substitute(
            ast.Compare(">", ast.BinOp("+", x, Mystery()), one), "x", one)),
        ("free", lambda: synthesis.free(ast.Implies(atom, ast.Not(Mystery())))),
        ("nnf", lambda: synthesis.nnf(ast.Not(ast.And((atom, Mystery()))))),
        ("eliminate_quantifiers", lambda: synthesis.eliminate_quantifiers(
            dl.Quantifier("exists", "x", ast.And((ast.Compare("=", x, one), Mystery()))))),
        ("the pins", lambda: synthesis._pin(ast.Or((ast.Compare("=", x, one), Mystery())),
                                            "x")),
        ("z3_eliminate", lambda: synthesis.z3_eliminate(ast.Or((atom, Mystery())), None,
                                                        error)),
        ("prune_unsatisfiable", lambda: synthesis.prune_unsatisfiable(
            ast.Or((atom, Mystery())), {}, [], limit=0)),
        ("factor_common", lambda: synthesis.factor_common(ast.Or((atom, Mystery())))),
        ("simplify", lambda: synthesis.simplify(ast.And((atom, ast.Neg(Mystery()))))),
    ]


@pytest.mark.parametrize("call", [pytest.param(call, id=name)
                                  for name, call in _synthesis_cases()])
def test_every_walk_of_the_synthesis_refuses_a_node_it_does_not_know(call):
    """The walks that replaced the synthesis's hand-written recursions (`kind is dl.Compose`
    ...) stop at a node type they have no rule for, wherever it stands, instead of reading it
    as an atom or a program they know."""
    with pytest.raises(UnknownNode, match="Mystery"):
        call()


def test_walk_all_yields_each_node_of_several_trees_once():
    from dlreward.compiler.language.traversal import walk, walk_all
    x, y = ast.Var("x"), ast.Var("y")
    shared = ast.Atom(">=", ast.BinOp("+", x, y), 0)
    first = ast.And((shared, ast.Atom(">=", x, 1)))
    second = ast.Or((ast.Atom(">=", ast.BinOp("-", y, ast.Num(2.0)), 2), shared))
    found = [id(node) for node in walk_all([first, second])]
    assert len(found) == len(set(found))  # nothing twice, the shared atom's nodes included
    separate = {id(node) for root in (first, second) for node in walk(root)}
    assert set(found) == separate
    # the first root's pre-order comes first, as walk gives it
    assert found[:len(list(walk(first)))] == [id(node) for node in walk(first)]
