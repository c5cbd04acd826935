"""Controller-monitor synthesis: from a hybrid systems model to its ModelPlex controller monitor.

Entry point: `synthesise(resolved, controller=None, reduced=False) -> Synthesis`.

1. **What is monitored** (docs/semantics.md, "From a hybrid program to its monitor"): for
   `A -> [{body}*]S` the loop body, run once with its plant for duration 0 (each ODE
   `{x' = θ & Q}` becomes the test `?Q` of its evolution domain, the variables keep their
   values), with the frame `x = xpost` for every variable the body binds; a loop inside an
   initialisation's postcondition, `[init](A -> [{body}*]S)`, is found there (`_modality_chain`).
   For `A -> [α]S` without a loop, α itself. A problem `A -> <ctrl>(xpost = x & ...)` already
   is a monitor specification (KeYmaera X's ModelPlex case studies write them so);
   `controller=NAME` takes `HP NAME ::= {...}`. `reduced=True` is the weaker monitor of earlier
   releases: the controller before the plant only, with the frame over BV(ctrl) (it accepts
   transitions the model does not allow: a variable the controller leaves alone may change, the
   evolution domain is not checked).
2. **The dL axioms**, innermost program first: `<x := θ>P ≡ P[θ/x]`, `<?Q>P ≡ Q ∧ P`,
   `<α ∪ β>P ≡ <α>P ∨ <β>P`, `<α; β>P ≡ <α><β>P`, `<x := *>P ≡ ∃x P`, `<x' = θ & Q>P` at
   duration 0 `≡ Q ∧ P`, and for modalities inside tests the box axioms (`[x := θ]P ≡ P[θ/x]`,
   `[?Q]P ≡ Q → P`, `[α ∪ β]P ≡ [α]P ∧ [β]P`, `[α; β]P ≡ [α][β]P`, `[x := *]P ≡ ∀x P`).
3. **Quantifiers**: ModelPlex's instantiation: an existential whose variable the formula pins
   in every branch, `∃x (... x = θ ...)` with θ free of x (the frame equality `xpost = x` of a
   variable chosen by `x := *` is such a pin), is `P[θ/x]`; ∃ distributes over ∨, and
   conjuncts without x move out. What remains (a variable chosen by `:= *` and overwritten)
   goes to z3's quantifier elimination for real arithmetic, whose result is made readable:
   atoms in normal form (`A() + B() >= 0`), no disjunct unsatisfiable under the model's
   assumptions on its constants, no duplicates.
4. **Simplification** as a reader expects: `x = x` dropped, constants folded, no duplicate
   conjuncts or disjuncts, true and false absorbed.

The result is an ordinary quantifier-free `.mx` formula over pre-state variables `x`, post-state
variables `xpost` and constants; `monitor_text.mx_source` prints it in KeYmaera X syntax.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

from ..compiler.errors import MxError, error_at
from ..compiler.language import ast
from ..compiler.language.parse import literal_fraction
from ..compiler.language.terms import float_value, number
from ..compiler.language.traversal import (
    Descend,
    Descent,
    Walker,
    children,
    transform,
    walk,
    with_children,
)
from . import dl
from .elaborate import Resolved
from .polynomial import affine, normal_compare
from .z3_terms import encoder, from_z3, to_z3

MODELPLEX = "modelplex"  # the loop body, plant at duration 0, frame over BV(body)
REDUCED = "reduced"  # the controller before the plant, frame over BV(ctrl) (weaker)
SPECIFICATION = "specification"  # A -> <ctrl>(xpost = x & ...) as written
PROGRAM = "program"  # an HP definition named on the command line

# what a monitor checks (`synthesise(kind=...)`): the controller's choice (the plant for duration
# 0), or the model's whole transition with the plant evolving (model_monitor.py)
CONTROLLER = "controller"
MODEL = "model"  # <ctrl; plant>(x = xpost): did the world move as the model says it can?
PLANT = "plant"  # the same with the controller's choices free: did the plant move as modelled?
# kind -> its synthesiser (resolved, controller, reduced) -> Synthesis, registered by the module
# that implements it (model_monitor.py registers MODEL and PLANT when dlreward.kyx is imported)
MONITOR_KINDS: dict = {}


@dataclass(frozen=True)
class Synthesis:
    resolved: Resolved
    controller: ast.Node  # the monitored program (its ODEs run for duration 0)
    bound: tuple  # the frame: x = xpost for each of these variables
    monitor: ast.Formula  # the quantifier-free controller monitor
    origin: str  # how the monitored program was found
    eliminated_by_z3: int = 0
    kind: str = MODELPLEX
    assumptions: object = None  # A of A -> ..., or None
    post: object = None  # the postcondition of a specification <ctrl>P
    notes: tuple = ()  # how the problem was read, where a user should know (`Found.notes`)
    monitor_kind: str = CONTROLLER  # CONTROLLER, MODEL or PLANT


def synthesise(
    resolved: Resolved,
    controller: str | None = None,
    reduced: bool = False,
    kind: str = CONTROLLER,
) -> Synthesis:
    """The controller monitor of a resolved entry (module docstring, steps 1 to 4), or with
    `kind` MODEL or PLANT its model monitor (model_monitor.py). Every step walks on an
    explicit stack, so no nesting of programs or formulas is too deep."""
    if kind != CONTROLLER:
        if kind not in MONITOR_KINDS:
            known = ", ".join([CONTROLLER, *MONITOR_KINDS])
            raise MxError(f"no monitor kind {kind!r} (kinds: {known})")
        return MONITOR_KINDS[kind](resolved, controller, reduced)
    return monitor_from(resolved, find_controller(resolved, controller, reduced))


def monitor_from(
    resolved: Resolved, found: Found, ode=None, monitor_kind: str = CONTROLLER
) -> Synthesis:
    """Steps 2 to 4 for the program `found`: the axioms, the quantifiers, simplification.
    `ode(program, post, error)`, if given, is the reading of `<x' = θ & Q>post` (else the
    plant for duration 0)."""
    program, frame, post = found.program, found.frame, found.post
    if post is None:
        post = _conjunction([ast.Compare("=", ast.Var(x, True), ast.Var(x)) for x in frame])
    error = _Errors(resolved.entry)
    formula = diamond(program, post, error, ode)
    formula, remaining = eliminate_quantifiers(formula)
    eliminated = 0
    if remaining:
        formula, eliminated = z3_eliminate(
            formula, resolved, error, constant_assumptions(found.assumptions)
        )
        formula = eliminate_quantifiers(formula)[0]
    monitor = simplify(formula, resolved.parameters)
    monitor = prune_unsatisfiable(
        monitor, resolved.parameters, constant_assumptions(found.assumptions)
    )
    monitor = factor_common(monitor)
    return Synthesis(
        resolved,
        program,
        tuple(frame),
        monitor,
        found.origin,
        eliminated,
        found.kind,
        found.assumptions,
        found.post,
        found.notes,
        monitor_kind,
    )


class _Errors:
    def __init__(self, entry: dl.Entry):
        self.entry = entry

    def __call__(self, message: str, span) -> MxError:
        return error_at(message, span, self.entry.source)


# --------------------------------------------------------------------- the controller


@dataclass(frozen=True)
class Found:
    program: ast.Node
    frame: tuple
    post: ast.Node | None  # None: the frame equalities
    origin: str
    kind: str
    assumptions: ast.Node | None
    notes: tuple = ()  # what the user should know about how the program was read


def find_controller(
    resolved: Resolved, name: str | None, reduced: bool = False, kind: str = CONTROLLER
) -> Found:
    """What is monitored (see the module docstring, step 1); `kind` MODEL or PLANT takes a
    specification <ctrl; plant>P whose plant evolves."""
    entry = resolved.entry
    goal, assumptions, notes = _conclusion(resolved.problem)
    if name is not None:
        if name not in resolved.programs:
            known = ", ".join(resolved.programs) or "none"
            raise MxError(
                f"{entry.file}: entry '{entry.name}' defines no program {name!r} "
                f"(programs: {known})"
            )
        program = resolved.programs[name]
        return Found(
            program,
            ordered(bound_variables(program), resolved),
            None,
            f"the program {name}",
            PROGRAM,
            assumptions,
            notes,
        )
    if isinstance(goal, dl.Modality) and goal.kind == "diamond":
        program = goal.program
        while isinstance(goal.post, dl.Modality) and goal.post.kind == "diamond":
            goal = goal.post  # <α><β>P is <α; β>P
            program = dl.Compose(program, goal.program, getattr(program, "span", None))
        if kind == CONTROLLER:
            _no_plant_in_specification(program, entry)
        _no_modality_in(
            goal.post,
            entry,
            "the specification <α>P, whose P relates the state "
            "after α to the post-state (xpost = x & ...)",
        )
        post = _post_variables(goal.post, resolved)
        return Found(
            program,
            _frame_of(post),
            post,
            "the controller monitor specification <ctrl>(xpost = x & ...)",
            SPECIFICATION,
            assumptions,
            notes,
        )
    if isinstance(goal, dl.Modality) and goal.kind == "box":
        chain = _modality_chain(goal, entry)
        goal = chain.last
        loop, before = _the_loop(goal.program, entry)
        if loop is not None and chain.before:  # an initialisation: its premises are A's
            before = True
            assumptions = (
                _conjunction([a for a in (assumptions, *chain.initial) if a is not None])
                if chain.initial
                else assumptions
            )
        if reduced:
            if loop is None:
                raise error_at(
                    "--reduced needs the problem A -> [{ctrl; plant}*]S: this program has no loop",
                    getattr(goal.program, "span", None),
                    entry.source,
                )
            ctrl = _reduced_controller(loop, resolved)
            return Found(
                ctrl,
                bound_variables(ctrl),
                None,
                "the loop {ctrl; plant}*, controller only (--reduced: the frame over "
                "BV(ctrl), no plant)",
                REDUCED,
                assumptions,
                notes,
            )
        if loop is None:
            program = _compose(chain.before + [goal.program])
            return Found(
                program,
                ordered(bound_variables(program), resolved),
                None,
                "the program [α] (no loop)"
                if not chain.before
                else "the programs of the modalities [α](A -> [β]...) in sequence, "
                "[α; ?A; β; ...] (no loop)",
                MODELPLEX,
                assumptions,
                notes,
            )
        origin = "the loop {ctrl; plant}*" + (" after its initialisation" if before else "")
        return Found(
            loop.body,
            ordered(bound_variables(loop.body), resolved),
            None,
            origin,
            MODELPLEX,
            assumptions,
            notes,
        )
    message = (
        f"the problem of '{entry.name}' concludes {_shape(goal)}, which is neither "
        "A -> [{ctrl; plant}*]S nor A -> <ctrl>(xpost = x & ...): name the controller "
        "with --controller NAME (an HP definition)"
    )
    span = getattr(goal, "span", None)
    if span is None:
        raise MxError(f"{entry.file}: {message}")
    raise error_at(message, span, entry.source)


@dataclass(frozen=True)
class _Chain:
    """A box whose postcondition holds the next modality, `[α](A -> [β](B -> [γ]S))`, read as
    dL reads it, `[α; ?A; β; ?B; γ]S`: `last` is the innermost modality, `before` the programs
    and tests before it, `initial` the implications' premises A, B on the way."""

    last: dl.Modality
    before: list
    initial: list


def _modality_chain(goal, entry) -> _Chain:
    """Older models put the loop inside the postcondition of an initialisation,
    `[init](A -> [{ctrl; plant}*]S)` or `[init][{ctrl; plant}*]S`: ModelPlex monitors the
    loop body there too, and `init` and `A` are the initial condition. So a box without a loop
    is followed into its postcondition while that is a modality, after implications
    (`[α](A -> P)` is `[α; ?A]P`) and universal quantifiers (`[α]∀x P` is `[α; x := *]P`); a
    diamond is followed into a modality right after it. Where no loop comes, the programs in
    sequence are the monitored program. A postcondition that holds a modality in any other
    place is refused at that modality: monitoring α alone would monitor the wrong program."""
    before, initial = [], []
    while _the_loop(goal.program, entry)[0] is None:
        inner, premises = goal.post, None
        quantified: tuple[tuple[str, ast.Span | None], ...] = ()
        if goal.kind == "box":
            inner, premises, quantified = _premises(goal.post)
        if not isinstance(inner, dl.Modality):
            _no_modality_in(goal.post, entry)
            break
        before.append(goal.program)
        before += [dl.AssignAny(name, span) for name, span in quantified]
        if premises is not None:
            before.append(dl.Test(premises, premises.span))
            initial.append(premises)
        goal = inner
    return _Chain(goal, before, initial)


def _premises(formula) -> tuple:
    """(conclusion, premises or None, ((x, span) of each ∀x on the way)) of a postcondition
    `A -> ∀x (B -> C)`."""
    premises, quantified = [], []
    while isinstance(formula, ast.Implies) or (
        isinstance(formula, dl.Quantifier) and formula.kind == "forall"
    ):
        if isinstance(formula, ast.Implies):
            premises.append(formula.left)
            formula = formula.right
        else:
            quantified.append((formula.variable, formula.span))
            formula = formula.body
    return formula, _conjunction(premises) if premises else None, tuple(quantified)


def _no_modality_in(post, entry, where: str = "") -> None:
    """Refuse a postcondition of a program without a loop that holds a modality anywhere but
    at its conclusion (`[init](A -> [loop]S & B)`, `[init](B | [loop]S)`, `[init]<α>P`), or
    (`where`) a modality in the postcondition of a specification `<ctrl>P`."""
    for node in walk(post):
        if not isinstance(node, dl.Modality):
            continue
        if where:
            raise error_at(
                f"this {node.kind} modality sits in the postcondition of {where}: "
                "no controller monitor reads a program there",
                node.span,
                entry.source,
            )
        raise error_at(
            f"this {node.kind} modality sits in the postcondition of a program without a "
            "loop, but not as its conclusion: a monitor of the program before it would "
            "monitor the wrong program (dlreward follows a postcondition [β]P, A -> [β]P "
            "or \\forall x [β]P into β, as in [init](A -> [{ctrl; plant}*]S)); write the "
            "problem in that shape, or name the controller with --controller NAME",
            node.span,
            entry.source,
        )


def _no_plant_in_specification(program, entry) -> None:
    """In <ctrl>P an ODE evolves for some time: that is ModelPlex's model monitor (its
    `-mx.key` files), which needs the ODE's solution, not the controller monitor."""
    for node in walk(program):
        if isinstance(node, dl.ODE):
            raise error_at(
                "this specification <α>P lets an ODE evolve: a model monitor "
                "specification, which needs the ODE's solution: synthesise it with "
                "--kind model (or write the controller monitor's specification "
                "<ctrl>(xpost = x & ...) without the plant)",
                node.span,
                entry.source,
            )


def _conclusion(problem) -> tuple:
    """(conclusion, assumptions, notes) of `A1 -> A2 -> ... -> C` (assumptions None: there
    are none). A universal quantifier at the top, `\\forall x (A -> [α]S)`, is stripped with
    a note: the formula is valid iff it is with x free, and the monitor of [α] reads x as the
    state's value either way."""
    goal, assumptions, stripped = problem, [], []
    while isinstance(goal, ast.Implies) or (
        isinstance(goal, dl.Quantifier) and goal.kind == "forall"
    ):
        if isinstance(goal, ast.Implies):
            assumptions.append(goal.left)
            goal = goal.right
        else:
            stripped.append(goal.variable)
            goal = goal.body
    names = ", ".join(stripped)
    notes = (
        (
            f"the universal quantifier over {names} before the program is read as {names} "
            f"free (the formula is valid iff it is valid for every value of {names}; the "
            "monitor reads the state's value)",
        )
        if stripped
        else ()
    )
    return goal, _conjunction(assumptions) if assumptions else None, notes


def _shape(goal) -> str:
    if isinstance(goal, dl.Modality):
        return f"a {goal.kind} modality of {type(goal.program).__name__}"
    if isinstance(goal, (ast.And, ast.Or)):
        kinds = {type(p).__name__ for p in goal.parts}
        connective = "conjunction" if isinstance(goal, ast.And) else "disjunction"
        if any(isinstance(p, dl.Modality) for p in goal.parts):
            return f"a {connective} of modalities (one problem per modality is needed)"
        return f"a {connective} without a modality ({', '.join(sorted(kinds))})"
    if isinstance(goal, dl.Quantifier):
        return f"a quantified formula (\\{goal.kind} {goal.variable} ...)"
    if isinstance(goal, ast.Iff):
        return "an equivalence"
    return "a formula without a program (no [α] or <α>)"


def _the_loop(program, entry):
    """The loop of `[{body}*]` or of `[init; {body}*]` (and whether an initialisation comes
    first), or (None, False) for a program without a loop at its top level."""
    if isinstance(program, dl.Loop):
        return program, False
    statements = dl.statements(program) if isinstance(program, dl.Compose) else [program]
    loops = [k for k, s in enumerate(statements) if isinstance(s, dl.Loop)]
    if not loops:
        return None, False
    if len(loops) > 1 or loops[0] != len(statements) - 1:
        raise error_at(
            "a controller monitor needs one loop at the end of the program, "
            "[init; {ctrl; plant}*]S; this program has "
            + ("several loops" if len(loops) > 1 else "statements after its loop")
            + " (name the controller with --controller NAME)",
            statements[loops[-1]].span,
            entry.source,
        )
    return statements[-1], loops[0] > 0


def _reduced_controller(loop, resolved: Resolved):
    statements = dl.statements(loop.body)
    plant_start = _plant_start(statements, resolved)
    if plant_start == 0:
        raise error_at(
            "the loop body has no controller before its plant", loop.span, resolved.entry.source
        )
    return _compose(statements[:plant_start])


def _plant_start(statements: list, resolved: Resolved) -> int:
    """Where the plant begins (for --reduced): the ODE at the end and the resets `t := θ`
    just before it of variables that the ODE evolves (clocks)."""
    if not statements or not isinstance(statements[-1], dl.ODE):
        span = statements[-1].span if statements else None
        raise error_at(
            "--reduced needs a loop body that ends with its plant (an ODE "
            "{x' = ...}); without --reduced the whole body is monitored",
            span,
            resolved.entry.source,
        )
    evolved = set(statements[-1].variables)
    start = len(statements) - 1
    while (
        start > 0
        and isinstance(statements[start - 1], dl.Assign)
        and statements[start - 1].variable in evolved
    ):
        start -= 1
    return start


def post_state_name(name: str, variables) -> str | None:
    """The variable whose post-state `name` spells, as KeYmaera X writes it: `xpost`,
    `xpost()`, `x_post`, `x_post()` (None if it is none)."""
    for suffix in ("_post", "post"):
        if name.endswith(suffix) and name[: -len(suffix)] in variables:
            return name[: -len(suffix)]
    return None


def _post_variables(formula, resolved: Resolved):
    """In a monitor specification the post-state is written with program variables `xpost`
    declared beside `x`, or with constants `xpost()`, `x_post()`: they become the post-state
    of `x`."""
    variables = set(resolved.variables)

    def rewrite(node, children):
        if isinstance(node, ast.Var) and not node.post:
            stem = post_state_name(node.name, variables)
            if stem is not None:
                return ast.Var(stem, True, None, node.span)
        if isinstance(node, ast.Param):
            stem = post_state_name(node.name, variables)
            if stem is not None:
                return ast.Var(stem, True, None, node.span)
        return None

    return transform(formula, rewrite)


def _frame_of(post) -> tuple:
    """The variables x of a postcondition that is a conjunction of `xpost = x` (any order,
    either side), or () if it is anything else (then no executable semantics judges it)."""
    frame = []
    for part in flat_parts(ast.And, post):
        if not isinstance(part, ast.Compare) or part.op != "=":
            return ()
        left, right = part.left, part.right
        if not (isinstance(left, ast.Var) and isinstance(right, ast.Var)):
            return ()
        sides = (left, right)
        pre = [s for s in sides if not s.post]
        posts = [s for s in sides if s.post]
        if len(pre) != 1 or len(posts) != 1 or pre[0].name != posts[0].name:
            return ()
        frame.append(pre[0].name)
    return tuple(frame)


def _compose(statements: list):
    program = statements[-1]
    for statement in reversed(statements[:-1]):
        program = dl.Compose(statement, program, statement.span)
    return program


def bound_variables(program) -> tuple:
    """BV(α): the variables α assigns or evolves, in order of first binding."""
    found = []
    for node in walk(program):
        if isinstance(node, (dl.Assign, dl.AssignAny)) and node.variable not in found:
            found.append(node.variable)
        elif isinstance(node, dl.ODE):
            found += [v for v in node.variables if v not in found]
    return tuple(found)


def ordered(variables: tuple, resolved: Resolved) -> tuple:
    """`variables` in the order of the ProgramVariables declaration."""
    rank = {name: k for k, name in enumerate(resolved.variables)}
    return tuple(sorted(variables, key=lambda v: (rank.get(v, len(rank)), v)))


def constant_assumptions(assumptions) -> list:
    """The conjuncts of the assumptions that read constants only: they hold in every state
    of a run (a constant never changes), unlike those about variables, which hold initially."""
    if assumptions is None:
        return []
    found = []
    for part in flat_parts(ast.And, assumptions):
        nodes = list(walk(part))
        if any(isinstance(n, (ast.Var, dl.Modality, dl.Quantifier)) for n in nodes):
            continue
        if any(isinstance(n, ast.Param) for n in nodes):
            found.append(part)
    return found


# ------------------------------------------------------------------------- the axioms

# Every walk below is a `traversal.Walker` (bottom-up) or `Descent` (top-down, a context
# carried down), with a rule for each node type of a resolved dL formula it can meet (terms
# Num Var Param Neg BinOp Call; formulas Compare Truth Not And Or Implies Iff Quantifier
# Modality; programs Assign AssignAny Test Choice Compose Loop ODE Game) and `UnknownNode`
# for any other: no recursion on the nesting of formulas or programs.


def _first(values):
    return values[0]


def _sequence(statements: list, post) -> Descend:
    """<s1; ...; sn>P as <s1>(<s2>(... <sn>P)): the last statement first, each result the
    postcondition of the statement before it, one continuation per statement (on the
    walker's stack, not Python's)."""

    def then(k: int):
        def combine(values):
            if k < 0:
                return values[0]
            return Descend([(statements[k], values[0])], then(k - 1))

        return combine

    return Descend([(statements[-1], post)], then(len(statements) - 2))


class _Axioms(Descent):
    """The dL axioms over a hybrid program, one rule per program construct; the context of
    a program is its postcondition. A nested program is a further step on the walker's stack,
    so `{ { { ... } } }` nested thousands deep is no deeper for Python than one block."""

    def __init__(self, error):
        self.error = error


class _Diamond(_Axioms):
    """<α>P (module docstring, step 2; an ODE runs for duration 0)."""

    PREFIX = "diamond_"

    def __init__(self, error, ode=None):
        super().__init__(error)
        self.ode = ode  # the reading of an ODE that evolves (a model monitor's), else None

    def diamond_Compose(self, program, post):
        return _sequence(dl.statements(program), post)

    def diamond_Assign(self, program, post):
        return substitute(post, program.variable, program.value)

    def diamond_AssignAny(self, program, post):
        return dl.Quantifier("exists", program.variable, post, program.span)

    def diamond_Test(self, program, post):
        return _conjunction([expand_modalities(program.condition, self.error), post])

    def diamond_Choice(self, program, post):
        # a ++ b ++ c at once: a chain of n choices is one step, not n
        return Descend(
            [(p, post) for p in dl.alternatives(program)], lambda values: ast.Or(tuple(values))
        )

    def diamond_ODE(self, program, post):  # the plant for duration 0: its domain holds now
        if self.ode is not None:
            return self.ode(program, post, self.error)
        return _conjunction([expand_modalities(program.domain, self.error), post])

    def diamond_Game(self, program, post):
        raise self.error(
            f"{program.what} has no controller monitor: dlreward monitors hybrid "
            "programs (write the model without it)",
            program.span,
        )

    def diamond_Loop(self, program, post):
        raise self.error(
            "a loop {...}* inside the monitored loop body has no controller "
            "monitor by the axioms (ModelPlex would unroll it): monitor the inner "
            "loop's body with --controller NAME (an HP definition)",
            program.span,
        )


class _Box(_Axioms):
    """[α]P, for a modality inside a test of the controller."""

    PREFIX = "box_"

    def box_Compose(self, program, post):
        return _sequence(dl.statements(program), post)

    def box_Assign(self, program, post):
        return substitute(post, program.variable, program.value)

    def box_AssignAny(self, program, post):
        return dl.Quantifier("forall", program.variable, post, program.span)

    def box_Test(self, program, post):
        return ast.Or((nnf(expand_modalities(program.condition, self.error), True), post))

    def box_Choice(self, program, post):
        return Descend(
            [(p, post) for p in dl.alternatives(program)], lambda values: ast.And(tuple(values))
        )

    def box_ODE(self, program, post):
        raise self.error(
            "a box [x' = ...]P inside the controller needs the ODE's solution: "
            "no controller monitor follows from the axioms",
            program.span,
        )

    def box_Loop(self, program, post):
        raise self.error(
            "a box [{...}*]P inside the controller needs a loop invariant: no "
            "controller monitor follows from the axioms",
            program.span,
        )

    def box_Game(self, program, post):
        raise self.error("cannot expand [Game]", program.span)


def diamond(program, post, error, ode=None):
    """<program>post by the dL axioms (module docstring, step 2); `ode(program, post, error)`
    reads an ODE that evolves (default: for duration 0)."""
    return _Diamond(error, ode).walk(program, post)


def box(program, post, error):
    """[program]post by the dL axioms, for a modality inside a test of the controller."""
    return _Box(error).walk(program, post)


class _Rebuild(Walker):
    """Each node with its children's values in place, for every node type of a resolved dL
    formula (terms, formulas, programs): the base of the bottom-up rewrites below, which
    override the rules of the types they change."""

    def _same(self, node, results):
        return with_children(node, results) if results else node

    walk_Num = walk_Var = walk_Param = walk_Neg = walk_BinOp = walk_Call = _same
    walk_Compare = walk_Truth = walk_Not = walk_And = walk_Or = walk_Implies = _same
    walk_Iff = walk_Quantifier = walk_Modality = _same
    walk_Assign = walk_AssignAny = walk_Test = walk_Choice = walk_Compose = _same
    walk_Loop = walk_ODE = walk_Game = _same


class _Expand(_Rebuild):
    """Every modality replaced, innermost first, by what the axioms make of it: by the time
    a modality's rule runs, the modalities in its postcondition and in its program's tests
    are expanded already, so the axioms' own calls of `expand_modalities` find none (the
    Python stack stays two walks deep, however deep the modalities nest)."""

    def __init__(self, error):
        self.error = error

    def walk_Modality(self, node, results):
        rebuilt = with_children(node, results)
        if rebuilt.kind == "diamond":
            return diamond(rebuilt.program, rebuilt.post, self.error)
        return box(rebuilt.program, rebuilt.post, self.error)


def expand_modalities(formula, error):
    """`formula` with every modality [α]P, <α>P replaced by what the axioms make of it."""
    if not any(isinstance(n, dl.Modality) for n in walk(formula)):
        return formula
    return _Expand(error).walk(formula)


_fresh_counter = itertools.count()


class _Replace(_Rebuild):
    """term[value/variable] inside an atom (no binders below a comparison): every pre-state,
    non-witness `variable` replaced by `value`."""

    def __init__(self, variable: str, value):
        self.variable, self.value = variable, value

    def walk_Var(self, node, results):
        if node.name == self.variable and not node.post and node.witness is None:
            return self.value
        return node


class _Substitution(Descent):
    """formula[θ1/x1]...[θk/xk], capture-avoiding, top-down. The context is the tuple of
    substitutions (x, θ, the pre-state names of θ) still to apply, in order; a binder edits
    it for its scope: a quantifier over x drops [θ/x], a quantifier over a name of θ renames
    its variable to a fresh one (a substitution [fresh/y] put before [θ/x]), a modality whose
    program binds x or a name of θ is refused (`MxError`). An atom gets the substitutions one
    after the other (`_Replace`)."""

    def walk_Quantifier(self, node, passes):
        bound, inner = node.variable, []
        for variable, value, names in passes:
            if bound == variable:
                continue  # bound here: nothing free to replace
            if bound in names:  # rename the bound variable first
                fresh = f"{bound}_{next(_fresh_counter)}"
                inner.append((bound, ast.Var(fresh), frozenset((fresh,))))
                bound = fresh
            inner.append((variable, value, names))
        if not inner:
            return node
        return Descend(
            [(node.body, tuple(inner))],
            lambda values: dl.Quantifier(node.kind, bound, values[0], node.span),
        )

    def walk_And(self, node, passes):
        return Descend([(p, passes) for p in node.parts], lambda values: type(node)(tuple(values)))

    walk_Or = walk_And

    def walk_Not(self, node, passes):
        return Descend([(node.operand, passes)], lambda values: ast.Not(values[0]))

    def walk_Implies(self, node, passes):
        return Descend(
            [(node.left, passes), (node.right, passes)],
            lambda values: type(node)(values[0], values[1]),
        )

    walk_Iff = walk_Implies

    def _atom(self, node, passes):
        for variable, value, _ in passes:
            node = _Replace(variable, value).walk(node)
        return node

    walk_Compare = walk_Truth = _atom
    walk_Num = walk_Var = walk_Param = walk_Neg = walk_BinOp = walk_Call = _atom

    def walk_Modality(self, node, passes):
        bound = set(bound_variables(node.program))
        read = {n.name for n in walk(node) if isinstance(n, ast.Var) and not n.post}
        passes = tuple(p for p in passes if p[0] in read)  # the others replace nothing
        for variable, _value, names in passes:
            captured = bound & ({variable} | names)
            if captured:
                raise MxError(
                    f"cannot substitute for {variable} in a modality whose program "
                    f"binds {', '.join(sorted(captured))} (the axioms expand "
                    "modalities before they substitute)"
                )
        if not passes:
            return node
        return Descend(
            [(node.program, passes), (node.post, passes)],
            lambda values: dl.Modality(node.kind, values[0], values[1], node.span),
        )

    def walk_Assign(self, node, passes):
        return Descend(
            [(node.value, passes)], lambda values: dl.Assign(node.variable, values[0], node.span)
        )

    def walk_AssignAny(self, node, passes):
        return node

    def _program(self, node, passes):
        kids = children(node)
        return Descend(
            [(k, passes) for k in kids], lambda values: with_children(node, tuple(values))
        )

    walk_Test = walk_Choice = walk_Compose = walk_Loop = walk_ODE = walk_Game = _program


def substitute(formula, variable: str, value):
    """formula[value/variable]: every free pre-state `variable` replaced, avoiding capture by
    the quantifiers (the bound variable renamed where `value` reads it) and by the modalities
    whose programs bind `variable` or a variable of `value` (refused)."""
    names = frozenset(n.name for n in walk(value) if isinstance(n, ast.Var) and not n.post)
    return _Substitution().walk(formula, ((variable, value, names),))


# ------------------------------------------------------------------------ quantifiers

_NONE: frozenset[str] = frozenset()


class _Free(Walker):
    """(name, post) of the free variables, bottom-up: a quantifier binds its pre-state name;
    a modality's program is read as binding nothing (an over-approximation: a variable
    reported free may be bound, which only keeps a quantifier or a pin that could go)."""

    def _union(self, node, results):
        if not results:
            return _NONE
        return results[0] if len(results) == 1 else _NONE.union(*results)

    walk_Num = walk_Param = walk_Neg = walk_BinOp = walk_Call = _union
    walk_Compare = walk_Truth = walk_Not = walk_And = walk_Or = walk_Implies = _union
    walk_Iff = walk_Modality = _union
    walk_Assign = walk_AssignAny = walk_Test = walk_Choice = walk_Compose = _union
    walk_Loop = walk_ODE = walk_Game = _union

    def walk_Var(self, node, results):
        return frozenset(((node.name, node.post),))

    def walk_Quantifier(self, node, results):
        return results[0] - {(node.variable, False)}


def free(formula) -> frozenset:
    """(name, post) of the free variables (quantifiers bind pre-state names)."""
    return _Free().walk(formula)


_NEGATED = {"=": "!=", "!=": "=", "<": ">=", "<=": ">", ">": "<=", ">=": "<"}


class _Negation(Descent):
    """Negation normal form, top-down: the context is whether the node stands under an odd
    number of negations (its polarity), which the connectives pass on and the atoms apply."""

    def walk_Not(self, node, negated):
        return Descend([(node.operand, not negated)], _first)

    def walk_And(self, node, negated):
        kind = type(node)
        flipped = (ast.Or if kind is ast.And else ast.And) if negated else kind
        return Descend([(p, negated) for p in node.parts], lambda values: flipped(tuple(values)))

    walk_Or = walk_And

    def walk_Implies(self, node, negated):
        if negated:
            return Descend(
                [(node.left, False), (node.right, True)], lambda values: ast.And(tuple(values))
            )
        return Descend(
            [(node.left, True), (node.right, False)], lambda values: ast.Or(tuple(values))
        )

    def walk_Iff(self, node, negated):
        left, right = node.left, node.right
        if negated:
            wanted = [(left, False), (right, True), (left, True), (right, False)]
        else:
            wanted = [(left, False), (right, False), (left, True), (right, True)]
        return Descend(wanted, lambda v: ast.Or((ast.And((v[0], v[1])), ast.And((v[2], v[3])))))

    def walk_Compare(self, node, negated):
        return ast.Compare(_NEGATED[node.op], node.left, node.right, node.span) if negated else node

    def walk_Truth(self, node, negated):
        return ast.Truth(node.value != negated)

    def walk_Quantifier(self, node, negated):
        other = {"exists": "forall", "forall": "exists"}[node.kind]
        return Descend(
            [(node.body, negated)],
            lambda values: dl.Quantifier(
                other if negated else node.kind, node.variable, values[0], node.span
            ),
        )

    def walk_Modality(self, node, negated):
        return ast.Not(node) if negated else node


def nnf(formula, negated: bool = False):
    """`formula` (or its negation) with negations pushed to the atoms."""
    return _Negation().walk(formula, negated)


class _Exists:
    """A job for `_Instantiation`: ∃variable body, the body's quantifiers eliminated already
    (step 3)."""

    __slots__ = ("variable", "body", "span")

    def __init__(self, variable: str, body, span):
        self.variable, self.body, self.span = variable, body, span


def _joined(kind, results: list) -> tuple:
    return kind(tuple(r[0] for r in results)), any(r[1] for r in results)


class _Instantiation(Descent):
    """ModelPlex's instantiation (step 3) as one walk: a formula's value is (formula,
    whether quantifiers remain). The rules per node type rebuild the connectives around
    their parts' values; a quantifier, once its body is done, becomes an `_Exists` job
    (∀x P as ¬∃x ¬P), whose rule tries the ways out of ∃ in turn: x not free, a pin (then the
    instance is walked again), distribution over ∨, a solvable comparison, Gauss, else the
    quantifier stays for z3. The jobs a job makes (one per disjunct, the degenerate case of
    Gauss) are walked on the same stack."""

    def walk_Quantifier(self, node, context):
        def then(values):
            body = values[0][0]
            if node.kind == "exists":
                return Descend([(_Exists(node.variable, body, node.span), None)], _first)
            job = _Exists(node.variable, nnf(body, True), node.span)  # ∀x P ≡ ¬∃x ¬P
            return Descend(
                [(job, None)],
                lambda values: (
                    nnf(values[0][0], True) if not values[0][1] else ast.Not(values[0][0]),
                    values[0][1],
                ),
            )

        return Descend([(node.body, None)], then)

    def walk_And(self, node, context):
        kind = type(node)
        return Descend([(p, None) for p in node.parts], lambda values: _joined(kind, values))

    walk_Or = walk_And

    def walk_Not(self, node, context):
        return Descend([(node.operand, None)], lambda values: (ast.Not(values[0][0]), values[0][1]))

    def walk_Implies(self, node, context):
        return Descend(
            [(node.left, None), (node.right, None)],
            lambda values: (type(node)(values[0][0], values[1][0]), values[0][1] or values[1][1]),
        )

    walk_Iff = walk_Implies

    def _atom(self, node, context):
        return node, False

    walk_Compare = walk_Truth = walk_Modality = _atom

    def walk__Exists(self, job, context):
        variable, body, span = job.variable, job.body, job.span
        if (variable, False) not in free(body):
            return body, False
        value = _pin(body, variable)
        if value is not None:
            return Descend([(substitute(body, variable, value), None)], _first)
        if isinstance(body, ast.Or):
            return Descend(
                [(_Exists(variable, p, span), None) for p in body.parts],
                lambda values: _joined(ast.Or, values),
            )
        parts = flat_parts(ast.And, body)
        outside = [p for p in parts if (variable, False) not in free(p)]
        inside = [p for p in parts if (variable, False) in free(p)]
        choices = [p for p in inside if isinstance(p, ast.Or)]
        if choices and len(choices[0].parts) <= MAX_DISTRIBUTED:
            # ∃x (P ∧ (Q ∨ R)) ≡ ∃x (P ∧ Q) ∨ ∃x (P ∧ R): each branch may pin x on its own
            first = choices[0]
            rest = [p for p in inside if p is not first]
            jobs = [(_Exists(variable, _conjunction(rest + [q]), span), None) for q in first.parts]
            return Descend(jobs, lambda values: _with_outside(outside, _joined(ast.Or, values)))
        if len(inside) == 1:
            solved = _solvable(inside[0], variable)
            if solved is not None:
                return _conjunction(outside + [solved]), False
        solved = _gauss(inside, variable, span)
        if isinstance(solved, Descend):
            finish = solved.combine
            return Descend(solved.children, lambda values: _with_outside(outside, finish(values)))
        if solved is not None:
            return _with_outside(outside, solved)
        remaining = dl.Quantifier("exists", variable, _conjunction(inside), span)
        return _conjunction(outside + [remaining]), True


def _with_outside(outside: list, result: tuple) -> tuple:
    formula, remaining = result
    return _conjunction(outside + [formula]), remaining


def eliminate_quantifiers(formula) -> tuple:
    """(formula, whether quantifiers remain) after ModelPlex's instantiation (step 3)."""
    return _Instantiation().walk(formula, None)


MAX_DISTRIBUTED = 256  # disjuncts ∃ may be distributed over before z3 takes the rest


def _gauss(inside: list, variable: str, span):
    """∃x (c·x + d = 0 ∧ ⋀ a_i·x + e_i ~ 0), everything affine in x with c, d, a_i, e_i free
    of x: x = -d/c where c != 0, without dividing: each a_i·x + e_i ~ 0 times c² > 0 is
    -a_i·d·c + e_i·c² ~ 0; where c = 0, d = 0 and x stays free (virtual substitution for an
    equation, division-free). None if `inside` is not of that form; (formula, whether a
    quantifier remains) if x = -d/c is exact; else a `Descend` whose job is ∃x over the other
    comparisons where c = 0 (for `_Instantiation`'s stack)."""
    forms = []
    for part in inside:
        if not isinstance(part, ast.Compare):
            return None
        parts = affine(ast.BinOp("-", part.left, part.right), ast.Var(variable))
        if parts is None:
            return None
        forms.append((part, parts))
    equations = [k for k, (part, _) in enumerate(forms) if part.op == "="]
    if not equations:
        return None
    pivot = equations[0]
    c, d = forms[pivot][1]
    zero = number(Fraction(0))
    constant = _value(c)
    substituted = []
    for k, (part, (a, e)) in enumerate(forms):
        if k == pivot:
            continue
        if constant is not None:  # x = -d/c exactly
            value = ast.BinOp("/", ast.Neg(d), c)
            term = ast.BinOp("+", ast.BinOp("*", a, value), e)
        else:
            term = ast.BinOp(
                "+",
                ast.BinOp("*", ast.Neg(ast.BinOp("*", a, d)), c),
                ast.BinOp("*", e, ast.BinOp("*", c, c)),
            )
        atom = ast.Compare(part.op, term, zero)
        substituted.append(normal_compare(atom) or atom)
    if constant is not None:
        return (simplify(_conjunction(substituted)), False) if constant != 0 else None
    nonzero = ast.Compare("!=", c, zero)
    solved = _conjunction([normal_compare(nonzero) or nonzero] + substituted)
    rest = [p for k, (p, _) in enumerate(forms) if k != pivot]

    def degenerate(values):  # c = 0 and d = 0: ∃x over the other comparisons
        inner, remaining = values[0] if values else (ast.Truth(True), False)
        flat = [ast.Compare("=", c, zero), ast.Compare("=", d, zero)]
        flat = [normal_compare(f) or f for f in flat]
        return simplify(ast.Or((solved, _conjunction(flat + [inner])))), remaining

    jobs: list[tuple[object, object]] = (
        [(_Exists(variable, _conjunction(rest), span), None)] if rest else []
    )
    return Descend(jobs, degenerate)


def _solvable(formula, variable: str):
    """∃x (c·x + d ~ 0) for c, d free of x, x in no other conjunct: `c != 0 | d ~ 0` (an
    affine function of x takes every value unless it is constant). None if `formula` is no
    such comparison."""
    if not isinstance(formula, ast.Compare):
        return None
    parts = affine(ast.BinOp("-", formula.left, formula.right), ast.Var(variable))
    if parts is None:
        return None
    coefficient, rest = parts
    zero = number(Fraction(0))
    cases = [ast.Compare("!=", coefficient, zero), ast.Compare(formula.op, rest, zero)]
    return simplify(ast.Or(tuple(normal_compare(c) or c for c in cases)))


def _pin(formula, variable: str):
    """θ (free of x) such that `formula` implies x = θ in every branch, found syntactically
    (ModelPlex's instantiation), or None."""
    pins = _Pins().walk(formula, variable)
    return pins[0] if pins else None


class _Pins(Descent):
    """The values θ that `formula` pins its variable (the context) to, x = θ, in every
    branch: a conjunction pins what any conjunct pins, a disjunction what every disjunct
    pins (its disjuncts walked one after the other, stopping at the first that leaves none
    in common), nothing below a negation, a quantifier or a modality."""

    def walk_Compare(self, node, variable):
        value = _pinned(node, variable)
        return [] if value is None else [value]

    def walk_And(self, node, variable):
        return Descend(
            [(p, variable) for p in node.parts],
            lambda values: [v for found in values for v in found],
        )

    def walk_Or(self, node, variable):
        parts = node.parts

        def after(k: int, common):
            def combine(values):
                found = values[0]
                kept = found if common is None else [v for v in common if v in found]
                if not kept or k + 1 == len(parts):
                    return kept
                return Descend([(parts[k + 1], variable)], after(k + 1, kept))

            return combine

        return Descend([(parts[0], variable)], after(0, None)) if parts else []

    def _nothing(self, node, variable):
        return []

    walk_Not = walk_Truth = walk_Implies = walk_Iff = walk_Quantifier = _nothing
    walk_Modality = _nothing


def _pinned(formula, variable: str):
    """θ when `formula` is `x = θ` or `θ = x` with x not in θ."""
    if not isinstance(formula, ast.Compare) or formula.op != "=":
        return None
    for side, other in ((formula.left, formula.right), (formula.right, formula.left)):
        if (
            isinstance(side, ast.Var)
            and side.name == variable
            and not side.post
            and side.witness is None
            and (variable, False) not in free(other)
        ):
            return other
    return None


def flat_parts(kind, formula) -> list:
    """The operands of `formula` as one n-ary `kind` (And or Or), nested ones flattened, in
    order (an explicit stack: a chain of nested conjunctions is no recursion)."""
    found, stack = [], [formula]
    while stack:
        current = stack.pop()
        if isinstance(current, kind):
            stack.extend(reversed(current.parts))
        else:
            found.append(current)
    return found


def _conjunction(parts: list):
    parts = [q for p in parts for q in flat_parts(ast.And, p)]
    if not parts:
        return ast.Truth(True)
    return parts[0] if len(parts) == 1 else ast.And(tuple(parts))


class _Z3Elimination(Walker):
    """Each quantifier, innermost first, replaced by what `_qe` makes of it; the connectives
    rebuilt around their parts, the atoms (comparisons, truth values) left as written. Every
    occurrence counts (a quantifier shared by two branches is eliminated twice)."""

    LEAVES = (ast.Compare, ast.Truth, dl.Modality)
    SHARED = False

    def __init__(self, resolved: Resolved, error, assumptions: Sequence):
        self.resolved, self.error, self.assumptions = resolved, error, assumptions
        self.count = 0

    def leaf(self, node):
        return node

    def walk_Quantifier(self, node, results):
        self.count += 1
        return _qe(
            dl.Quantifier(node.kind, node.variable, results[0], node.span),
            self.resolved,
            self.error,
            self.assumptions,
        )

    def walk_And(self, node, results):
        return type(node)(tuple(results))

    walk_Or = walk_And

    def walk_Not(self, node, results):
        return ast.Not(results[0])

    def walk_Implies(self, node, results):
        return type(node)(results[0], results[1])

    walk_Iff = walk_Implies


def z3_eliminate(formula, resolved: Resolved, error, assumptions: Sequence = ()) -> tuple:
    """Each remaining quantifier replaced by what z3's quantifier elimination (the `qe`
    tactic, deterministic) makes of it, made readable (`readable`); the rest of the formula
    is left as written. (formula, the number of quantifiers eliminated)."""
    walker = _Z3Elimination(resolved, error, assumptions)
    formula = walker.walk(formula)
    return formula, walker.count


def _qe(quantified, resolved: Resolved, error, assumptions: Sequence):
    import z3  # a native library: loaded only where a query is made

    names: dict = {}
    ctx = z3.Context()  # its own, so that the result does not depend on earlier queries
    goal = z3.Goal(ctx=ctx)
    goal.add(to_z3(quantified, resolved.parameters, names, error, ctx))
    tactic = z3.Then(
        *(z3.Tactic(name, ctx) for name in ("qe", "simplify", "propagate-values")), ctx=ctx
    )
    try:
        result = tactic(goal)
    except z3.Z3Exception as reason:
        raise error(
            f"z3 could not eliminate the quantifier over {quantified.variable} ({reason})",
            quantified.span,
        ) from None
    disjuncts = []
    for subgoal in result:
        conjuncts = list(subgoal)
        if any(z3.is_quantifier(c) for c in conjuncts):
            raise error(
                f"z3 could not eliminate the quantifier over {quantified.variable}", quantified.span
            )
        try:
            disjuncts.append(_conjunction([from_z3(c, names) for c in conjuncts]))
        except ValueError as reason:
            raise error(
                f"z3's quantifier elimination over {quantified.variable} gave "
                f"what a monitor cannot hold ({reason})",
                quantified.span,
            ) from None
    formula = disjuncts[0] if len(disjuncts) == 1 else ast.Or(tuple(disjuncts))
    return readable(formula, resolved.parameters, assumptions)


# ------------------------------------------------------------------ readable QE output


def readable(formula, parameters: dict, assumptions: Sequence = ()):
    """What z3 returns, as a reader writes it: every comparison over polynomials in normal
    form with positive coefficients on both sides (`A() + B() >= 0`, not `(-1) * B() + (-1) *
    A() <= 0`), negated comparisons flipped, and, in disjunctive normal form, no disjunct that
    is unsatisfiable under the constant assumptions, no conjunct that the others imply, no
    duplicate."""
    formula = nnf(formula)
    formula = transform(
        formula,
        lambda node, children: normal_compare(node) if isinstance(node, ast.Compare) else None,
    )
    formula = simplify(formula)
    return _prune(formula, parameters, assumptions)


PRUNE_LIMIT = 64  # disjuncts or conjuncts the pruning asks z3 about
PRUNE_RLIMIT = 2_000_000


def _prune(formula, parameters: dict, assumptions: Sequence):
    import z3  # a native library: loaded only where a query is made

    disjuncts = flat_parts(ast.Or, formula)
    if len(disjuncts) > PRUNE_LIMIT:
        return formula
    names: dict = {}
    ctx = z3.Context()
    try:
        background = [to_z3(a, parameters, names, ctx=ctx) for a in assumptions]

        def unsat(parts) -> bool:
            solver = z3.Solver(ctx=ctx)
            solver.set("rlimit", PRUNE_RLIMIT)
            solver.add(*background, *parts)
            return solver.check() == z3.unsat

        kept = []
        for disjunct in disjuncts:
            conjuncts = flat_parts(ast.And, disjunct)
            encoded = [to_z3(c, parameters, names, ctx=ctx) for c in conjuncts]
            if unsat(encoded):
                continue
            needed = list(range(len(conjuncts)))
            if len(conjuncts) <= PRUNE_LIMIT:
                for k in range(len(conjuncts)):
                    others = [encoded[j] for j in needed if j != k]
                    if unsat(others + [z3.Not(encoded[k], ctx)]):
                        needed.remove(k)
            kept.append(_conjunction([conjuncts[j] for j in needed]))
    except ValueError:  # something z3 cannot take: leave the formula as it is
        return formula
    if not kept:
        return ast.Truth(False)
    return simplify(kept[0] if len(kept) == 1 else ast.Or(tuple(kept)))


def prune_unsatisfiable(formula, parameters: dict, assumptions: Sequence, limit: int = PRUNE_LIMIT):
    """`formula` without the disjuncts (at any depth) that cannot hold together with the
    conjuncts around them and the constant assumptions (z3 says unsat, within a deterministic
    work limit; at most `limit` questions, then the rest is kept as it is)."""
    import z3  # a native library: loaded only where a query is made

    if not any(isinstance(n, ast.Or) for n in walk(formula)):
        return formula
    names: dict = {}
    ctx = z3.Context()
    budget = [limit]
    try:
        background = [to_z3(a, parameters, names, ctx=ctx) for a in assumptions]
    except ValueError:
        return formula

    encode = encoder(parameters, names, ctx=ctx)  # the queries share the formula's subtrees

    def unsat(context: list, part) -> bool:
        if budget[0] <= 0:
            return False
        budget[0] -= 1
        try:
            encoded = [encode(p) for p in context + [part]]
        except ValueError:
            return False
        solver = z3.Solver(ctx=ctx)
        solver.set("rlimit", PRUNE_RLIMIT)
        solver.add(*background, *encoded)
        return solver.check() == z3.unsat

    return simplify(_Prune(unsat).walk(formula, []), parameters)


class _Prune(Descent):
    """`prune_unsatisfiable`'s walk, top-down: the context is the list of conjuncts around a
    node (the plain ones of each conjunction above it); a disjunction keeps the disjuncts
    that `unsat(context, disjunct)` does not refute, all of them asked before any is walked,
    as the queries' budget is spent in that order. Other formulas are kept as they are."""

    def __init__(self, unsat):
        self.unsat = unsat

    def walk_Or(self, node, context):
        kept = [p for p in node.parts if not self.unsat(context, p)]
        return Descend(
            [(p, context) for p in kept],
            lambda values: (
                ast.Truth(False)
                if not values
                else values[0]
                if len(values) == 1
                else ast.Or(tuple(values))
            ),
        )

    def walk_And(self, node, context):
        parts = node.parts
        inner = context + [p for p in parts if not isinstance(p, ast.Or)]
        choices = [(p, inner) for p in parts if isinstance(p, ast.Or)]

        def combine(values):
            walked = iter(values)
            return ast.And(tuple(next(walked) if isinstance(p, ast.Or) else p for p in parts))

        return Descend(choices, combine)

    def _kept(self, node, context):
        return node

    walk_Compare = walk_Truth = walk_Not = walk_Implies = walk_Iff = _kept
    walk_Quantifier = walk_Modality = _kept


class _Factor(_Rebuild):
    """(C ∧ A) ∨ (C ∧ B) as C ∧ (A ∨ B), bottom-up: at each disjunction, the conjuncts C that
    every disjunct has move out, and again in what remains, as long as some are common."""

    def walk_Or(self, node, results):
        rebuilt = with_children(node, results)
        outer = []  # the conjuncts moved out so far
        while isinstance(rebuilt, ast.Or):
            parts = [flat_parts(ast.And, p) for p in flat_parts(ast.Or, rebuilt)]
            common = [c for c in parts[0] if all(c in p for p in parts[1:])]
            if not common:
                break
            rests = [[c for c in p if c not in common] for p in parts]
            if any(not rest for rest in rests):  # C ∨ (C ∧ B) is C
                return _conjunction(outer + common)
            outer += common
            rebuilt = ast.Or(tuple(_conjunction(rest) for rest in rests))
        return _conjunction(outer + [rebuilt]) if outer else rebuilt


def factor_common(formula):
    """(C ∧ A) ∨ (C ∧ B) as C ∧ (A ∨ B), for the conjuncts C that every disjunct has (the
    frame equalities the branches share): the same formula, fewer atoms to read and compile."""
    return simplify(_Factor().walk(formula))


# ------------------------------------------------------------------------ simplify


class _Simplify(_Rebuild):
    """`simplify`'s rules, bottom-up, on each node with its simplified children in place."""

    def __init__(self, parameters: dict | None):
        self.parameters = parameters

    def walk_BinOp(self, node, results):
        return _fold_binary(with_children(node, results))

    def walk_Neg(self, node, results):
        rebuilt = with_children(node, results)
        return rebuilt.operand.operand if isinstance(rebuilt.operand, ast.Neg) else rebuilt

    def walk_Compare(self, node, results):
        folded = _fold_compare(with_children(node, results))
        if self.parameters and isinstance(folded, ast.Compare):
            return _decide_constant(folded, self.parameters)
        return folded

    def walk_Not(self, node, results):
        rebuilt = with_children(node, results)
        if isinstance(rebuilt.operand, ast.Truth):
            return ast.Truth(not rebuilt.operand.value)
        return rebuilt

    def walk_And(self, node, results):
        return _fold_connective(with_children(node, results) if results else node)

    walk_Or = walk_And


def simplify(formula, parameters: dict | None = None):
    """`x = x` dropped, constants folded, true/false absorbed, duplicate conjuncts removed;
    with `parameters`, a comparison of constants with values decided (`0 <= ep()` with
    ep = 0.1) where float arithmetic leaves no doubt."""
    return _Simplify(parameters).walk(formula)


def _value(term) -> Fraction | None:
    """The exact value of a literal (or a negated one), else None."""
    if isinstance(term, ast.Num):
        return literal_fraction(term.text) if term.text else Fraction(term.value)
    if isinstance(term, ast.Neg) and isinstance(term.operand, ast.Num):
        inner = _value(term.operand)
        return -inner if inner is not None else None
    return None


def _fold_binary(node: ast.BinOp):
    left, right = _value(node.left), _value(node.right)
    if left is not None and right is not None and node.op != "^":
        if node.op == "/" and right == 0:
            return node
        result = {
            "+": left + right,
            "-": left - right,
            "*": left * right,
            "/": left / right,  # right != 0: returned above
        }[node.op]
        return number(result)
    if node.op == "+" and right == 0 or node.op == "-" and right == 0:
        return node.left
    if node.op == "+" and left == 0:
        return node.right
    if node.op in "*/" and right == 1 or node.op == "*" and left == 1:
        return node.left if right == 1 else node.right
    return node


def _fold_compare(node: ast.Compare):
    if node.left == node.right:
        return ast.Truth(node.op in ("=", "<=", ">="))
    left, right = _value(node.left), _value(node.right)
    if left is not None and right is not None:
        return ast.Truth(ast.COMPARE[node.op](left, right))
    return node


def _decide_constant(node: ast.Compare, parameters: dict):
    """A comparison over numbers and constants with values, decided if its sides differ by
    more than rounding could explain (else left as written)."""
    for side in (node.left, node.right):
        for sub in walk(side):
            if (
                isinstance(sub, (ast.Var, ast.Ref))
                or isinstance(sub, ast.Param)
                and (sub.free or sub.name not in parameters)
            ):
                return node
            if not isinstance(sub, (ast.Num, ast.Param, ast.Neg, ast.BinOp)):
                return node
    try:
        left, right = (
            float_value(node.left, parameters, {}),
            float_value(node.right, parameters, {}),
        )
    except (ArithmeticError, ValueError, KeyError):
        return node
    if not all(abs(v) < 1e300 for v in (left, right)):
        return node
    if abs(left - right) <= 1e-9 * (1 + abs(left) + abs(right)):
        return node
    return ast.Truth(ast.COMPARE[node.op](left, right))


def _fold_connective(node):
    kind = type(node)
    unit, zero = (True, False) if kind is ast.And else (False, True)
    parts, seen = [], set()
    for part in flat_parts(kind, node):
        if isinstance(part, ast.Truth):
            if part.value is zero:
                return ast.Truth(zero)
            continue
        if part not in seen:
            seen.add(part)
            parts.append(part)
    # absorption: P & (P | Q) is P, P | (P & Q) is P
    dual = ast.Or if kind is ast.And else ast.And
    parts = [
        p
        for p in parts
        if not (isinstance(p, dual) and any(q in seen for q in flat_parts(dual, p)))
    ]
    if not parts:
        return ast.Truth(unit)
    return parts[0] if len(parts) == 1 else kind(tuple(parts))


def constant_renames(monitor, resolved) -> dict:
    """{constant: its name in the .mx monitor} for each constant that shares its name with a
    variable of the monitor. In a KeYmaera 3 file `a` (a variable) and `a()` (a constant) are
    different symbols; `.mx` has one namespace, so such a constant gets a fresh name (`a_c`).
    The emitter prints the monitor with these names; the sign test's oracle maps them back
    before it runs the model's program, which reads the constant by its own name."""
    variables = {n.name for n in walk(monitor) if isinstance(n, ast.Var)}
    taken = variables | set(resolved.definitions) | set(resolved.variables)
    renamed = {}
    for node in walk(monitor):
        if isinstance(node, ast.Param) and node.name in variables and node.name not in renamed:
            fresh, k = f"{node.name}_c", 2
            while fresh in taken:
                fresh, k = f"{node.name}_c{k}", k + 1
            taken.add(fresh)
            renamed[node.name] = fresh
    return renamed
