"""Every fold of the compiler refuses a node type it has no rule for (`traversal.Walker`).

A pass that met an unfamiliar node and treated it as some other type (an unknown connective
read as `<->` or as `|`) would compute a wrong verdict without a word. The test defines a node
type no pass knows, puts it into a formula, and asks every walker of the package to fold it.
"""

from __future__ import annotations

import importlib
import pkgutil
from types import SimpleNamespace
from typing import Any, cast

import pytest

import dlreward
from dlreward.compiler.language import ast
from dlreward.compiler.language.traversal import UnknownNode, Walker


@ast.node
class Mystery(ast.Node):
    """A node type that no pass of the compiler has a rule for."""


def mystery() -> Any:
    """A `Mystery` where a tree's field wants a term or a formula: the trees below are
    ill-typed on purpose, so it is typed Any."""
    return Mystery()


# the optional extras a module of the package may need (jax, torch, the train extra): only a
# module that misses one of these is left out; any other ImportError fails the test
OPTIONAL = {
    "jax",
    "jaxlib",
    "optax",
    "flax",
    "torch",
    "stable_baselines3",
    "sbx",
    "ray",
    "tensorboard",
    "tqdm",
    "rich",
}


def _all_walkers() -> list:
    # Importing every module of the package registers every Walker subclass.
    for info in pkgutil.walk_packages(dlreward.__path__, "dlreward."):
        try:
            importlib.import_module(info.name)
        except ImportError as error:
            if (error.name or "").split(".")[0] not in OPTIONAL:
                raise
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
    for expected in (
        "dlreward.compiler.passes.normalise._Normaliser",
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
        "dlreward.kyx.synthesis._Diamond",
        "dlreward.kyx.synthesis._Box",
        "dlreward.kyx.synthesis._Expand",
        "dlreward.kyx.synthesis._Substitution",
        "dlreward.kyx.synthesis._Replace",
        "dlreward.kyx.synthesis._Free",
        "dlreward.kyx.synthesis._Negation",
        "dlreward.kyx.synthesis._Instantiation",
        "dlreward.kyx.synthesis._Pins",
        "dlreward.kyx.synthesis._Z3Elimination",
        "dlreward.kyx.synthesis._Prune",
        "dlreward.kyx.synthesis._Factor",
        "dlreward.kyx.synthesis._Simplify",
    ):
        assert expected in names


@pytest.mark.parametrize("walker", WALKERS, ids=lambda c: f"{c.__module__}.{c.__qualname__}")
def test_every_walker_refuses_a_node_it_does_not_know(walker):
    instance = object.__new__(walker)  # the rule table is the class's; no state is needed
    with pytest.raises(UnknownNode, match="Mystery"):
        instance.rule(mystery())


@pytest.mark.parametrize("position", ["term", "formula"])
def test_an_unknown_node_inside_a_formula_stops_the_fold(position):
    from dlreward.compiler.language.terms import FloatValue

    x = ast.Var("x")
    if position == "term":
        tree = ast.BinOp("+", x, mystery())
        walker = FloatValue({}, {"x": 1.0})
    else:
        from dlreward.compiler.passes.obligations import _Holds

        tree = ast.Or((ast.Compare(">=", x, ast.Num(0.0)), mystery()))
        walker = _Holds({}, {"x": 1.0})
    with pytest.raises(UnknownNode):
        walker.walk(tree)


def _pass_entries() -> list:
    """(name, call) for the real entry point of each pass, check and printer of the compiler,
    on a tree with a `Mystery` where that pass must look."""
    from dlreward.compiler.backends.python_printer import PythonPrinter
    from dlreward.compiler.checks import exact
    from dlreward.compiler.checks.solver import solver_states
    from dlreward.compiler.language.show import show
    from dlreward.compiler.language.terms import float_value
    from dlreward.compiler.passes.normalise import normalise
    from dlreward.compiler.passes.obligations import discharge
    from dlreward.compiler.passes.quantitative import robustness
    from dlreward.compiler.passes.scaling import componentwise

    x = ast.Var("x")
    atom = ast.Atom(">=", x, 0)
    scaling = ast.ScalingFunction(
        "C", "r", (ast.Piece(ast.BinOp("*", ast.Var("r"), mystery()), None),)
    )
    return [
        (
            "normalise",
            lambda: normalise(
                ast.Or((ast.Compare(">=", x, ast.Num(0.0)), mystery())), ("x >= 0", "?")
            ),
        ),
        ("Q (Def. 2)", lambda: robustness(ast.Or((atom, mystery())))),
        (
            "component-wise scaling",
            lambda: componentwise(
                ast.Min((ast.Leaf(x, 0), mystery())),
                (ast.ScaleRule("C", variables=frozenset("x")),),
            ),
        ),
        ("Def. 4 obligations", lambda: discharge(scaling, {})),
        ("float evaluation", lambda: float_value(ast.BinOp("+", x, mystery()), {}, {"x": 1.0})),
        ("the exact reference", lambda: exact.evaluate(ast.BinOp("+", x, mystery()), {"x": 1.0})),
        (
            "the solver's states",
            lambda: solver_states(
                cast(  # a stand-in for a CompiledMonitor: the walk reads these two fields
                    Any,
                    SimpleNamespace(
                        normal=ast.Or((atom, mystery())), monitor=SimpleNamespace(arguments=("x",))
                    ),
                ),
                {},
            ),
        ),
        ("readable math", lambda: show(ast.And((atom, mystery())))),
        ("numba's printer", lambda: PythonPrinter({"x": "x"}).doprint(ast.Or((atom, mystery())))),
    ]


PASSES = _pass_entries()


@pytest.mark.parametrize("name, call", PASSES, ids=[name for name, _ in PASSES])
def test_every_pass_refuses_an_unknown_node_through_its_entry_point(name, call):
    """Through the entry point a caller uses, not the base class's `rule`: a pass that
    overrode the dispatch to read an unknown node as `|` would fail here."""
    with pytest.raises(UnknownNode, match="Mystery"):
        call()


def test_the_deciding_atom_refuses_a_node_of_q_it_does_not_know():
    # the hand-written dispatch it replaced read any unknown node of Q as a max
    from dlreward.compiler.backends.model import DecidingAtom

    leaf = ast.Leaf(ast.Var("x"), 0)
    with pytest.raises(UnknownNode, match="Mystery"):
        DecidingAtom(linear=None).walk(ast.Min((mystery(), leaf)))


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
        (
            "diamond",
            lambda: synthesis.diamond(
                dl.Compose(dl.Test(atom), dl.Choice(dl.Assign("x", one), mystery())), post, error
            ),
        ),
        ("box", lambda: synthesis.box(dl.Compose(dl.Assign("x", one), mystery()), post, error)),
        (
            "expand_modalities",
            lambda: synthesis.expand_modalities(
                # a dL modality in a conjunction, as the KeYmaera X front end builds: no ast.Formula
                ast.And((atom, cast(Any, dl.Modality("diamond", dl.Test(mystery()), post)))),
                error,
            ),
        ),
        (
            "substitute",
            lambda: synthesis.substitute(
                dl.Quantifier("exists", "y", ast.Or((atom, mystery()))), "x", one
            ),
        ),
        (
            "substitute in a term",
            lambda: synthesis.substitute(
                ast.Compare(">", ast.BinOp("+", x, mystery()), one), "x", one
            ),
        ),
        ("free", lambda: synthesis.free(ast.Implies(atom, ast.Not(mystery())))),
        ("nnf", lambda: synthesis.nnf(ast.Not(ast.And((atom, mystery()))))),
        (
            "eliminate_quantifiers",
            lambda: synthesis.eliminate_quantifiers(
                dl.Quantifier("exists", "x", ast.And((ast.Compare("=", x, one), mystery())))
            ),
        ),
        ("the pins", lambda: synthesis._pin(ast.Or((ast.Compare("=", x, one), mystery())), "x")),
        (
            "z3_eliminate",
            lambda: synthesis.z3_eliminate(ast.Or((atom, mystery())), cast(Any, None), error),
        ),
        (
            "prune_unsatisfiable",
            lambda: synthesis.prune_unsatisfiable(ast.Or((atom, mystery())), {}, [], limit=0),
        ),
        ("factor_common", lambda: synthesis.factor_common(ast.Or((atom, mystery())))),
        ("simplify", lambda: synthesis.simplify(ast.And((atom, cast(Any, ast.Neg(mystery())))))),
    ]


@pytest.mark.parametrize("call", [pytest.param(call, id=name) for name, call in _synthesis_cases()])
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
    assert found[: len(list(walk(first)))] == [id(node) for node in walk(first)]
