"""Controller-monitor synthesis: from a hybrid systems model to its ModelPlex controller monitor.

Entry point: `synthesise(resolved, controller=None, reduced=False) -> Synthesis`.

1. **What is monitored** (docs/semantics.md, "From a hybrid program to its monitor"): for
   `A -> [{body}*]S` the loop body, run once with its plant for duration 0 (each ODE
   `{x' = θ & Q}` becomes the test `?Q` of its evolution domain, the variables keep their
   values), with the frame `x = xpost` for every variable the body binds. For `A -> [α]S`
   without a loop, α itself. A problem `A -> <ctrl>(xpost = x & ...)` already is a monitor
   specification (KeYmaera X's ModelPlex case studies write them so); `controller=NAME` takes
   `HP NAME ::= {...}`. `reduced=True` is the weaker monitor of earlier releases: the
   controller before the plant only, with the frame over BV(ctrl) (it accepts transitions the
   model does not allow: a variable the controller leaves alone may change, the evolution
   domain is not checked).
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
variables `xpost` and constants; `emit.mx_source` prints it in KeYmaera X syntax.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from fractions import Fraction
from typing import Optional

from ..compiler import ast
from ..compiler.errors import MxError, error_at
from ..compiler.parse import literal_fraction
from ..compiler.terms import evaluate, number
from ..compiler.traversal import fold, transform, walk, with_children
from . import dl
from .polynomial import affine, normal_compare
from .resolve import Resolved
from .z3_terms import from_z3, to_z3

MODELPLEX = "modelplex"  # the loop body, plant at duration 0, frame over BV(body)
REDUCED = "reduced"  # the controller before the plant, frame over BV(ctrl) (weaker)
SPECIFICATION = "specification"  # A -> <ctrl>(xpost = x & ...) as written
PROGRAM = "program"  # an HP definition named on the command line


@dataclass(frozen=True)
class Synthesis:
    resolved: Resolved
    controller: object  # the monitored program (its ODEs run for duration 0)
    bound: tuple  # the frame: x = xpost for each of these variables
    monitor: object  # the quantifier-free controller monitor
    origin: str  # how the monitored program was found
    eliminated_by_z3: int = 0
    kind: str = MODELPLEX
    assumptions: object = None  # A of A -> ..., or None
    post: object = None  # the postcondition of a specification <ctrl>P


def synthesise(resolved: Resolved, controller: Optional[str] = None,
               reduced: bool = False) -> Synthesis:
    found = find_controller(resolved, controller, reduced)
    program, frame, post = found.program, found.frame, found.post
    if post is None:
        post = _conjunction([ast.Compare("=", ast.Var(x, True), ast.Var(x)) for x in frame])
    error = _Errors(resolved.entry)
    try:
        formula = diamond(program, post, error)
        formula, remaining = eliminate_quantifiers(formula)
        eliminated = 0
        if remaining:
            formula, eliminated = z3_eliminate(formula, resolved, error,
                                               constant_assumptions(found.assumptions))
            formula = eliminate_quantifiers(formula)[0]
        monitor = simplify(formula, resolved.parameters)
        monitor = prune_unsatisfiable(monitor, resolved.parameters,
                                      constant_assumptions(found.assumptions))
        monitor = factor_common(monitor)
    except RecursionError:
        # The axioms recurse on the nesting of the program ({...} in {...}, not the length
        # of a sequence or a choice, which are walked flat): refuse rather than crash.
        raise MxError(f"{resolved.entry.file}: the controller of '{resolved.entry.name}' "
                      "nests its programs too deeply to synthesise a monitor (flatten the "
                      "nested {...} blocks)") from None
    return Synthesis(resolved, program, tuple(frame), monitor, found.origin, eliminated,
                     found.kind, found.assumptions, found.post)


class _Errors:
    def __init__(self, entry: dl.Entry):
        self.entry = entry

    def __call__(self, message: str, span) -> MxError:
        return error_at(message, span, self.entry.source)


# --------------------------------------------------------------------- the controller


@dataclass(frozen=True)
class Found:
    program: object
    frame: tuple
    post: object  # None: the frame equalities
    origin: str
    kind: str
    assumptions: object


def find_controller(resolved: Resolved, name: Optional[str], reduced: bool = False) -> Found:
    """What is monitored (see the module docstring, step 1)."""
    entry = resolved.entry
    goal, assumptions = _conclusion(resolved.problem)
    if name is not None:
        if name not in resolved.programs:
            known = ", ".join(resolved.programs) or "none"
            raise MxError(f"{entry.file}: entry '{entry.name}' defines no program {name!r} "
                          f"(programs: {known})")
        program = resolved.programs[name]
        return Found(program, ordered(bound_variables(program), resolved), None,
                     f"the program {name}", PROGRAM, assumptions)
    if isinstance(goal, dl.Modality) and goal.kind == "diamond":
        program = goal.program
        while isinstance(goal.post, dl.Modality) and goal.post.kind == "diamond":
            goal = goal.post  # <α><β>P is <α; β>P
            program = dl.Compose(program, goal.program, program.span)
        _no_plant_in_specification(program, entry)
        post = _post_variables(goal.post, resolved)
        return Found(program, _frame_of(post), post,
                     "the controller monitor specification <ctrl>(xpost = x & ...)",
                     SPECIFICATION, assumptions)
    if isinstance(goal, dl.Modality) and goal.kind == "box":
        loop, before = _the_loop(goal.program, entry)
        if reduced:
            if loop is None:
                raise error_at("--reduced needs the problem A -> [{ctrl; plant}*]S: this "
                               "program has no loop", goal.program.span, entry.source)
            ctrl = _reduced_controller(loop, resolved)
            return Found(ctrl, bound_variables(ctrl), None,
                         "the loop {ctrl; plant}*, controller only (--reduced: the frame over "
                         "BV(ctrl), no plant)", REDUCED, assumptions)
        if loop is None:
            return Found(goal.program, ordered(bound_variables(goal.program), resolved), None,
                         "the program [α] (no loop)", MODELPLEX, assumptions)
        origin = "the loop {ctrl; plant}*" + (" after its initialisation" if before else "")
        return Found(loop.body, ordered(bound_variables(loop.body), resolved), None, origin,
                     MODELPLEX, assumptions)
    message = (f"the problem of '{entry.name}' concludes {_shape(goal)}, which is neither "
               "A -> [{ctrl; plant}*]S nor A -> <ctrl>(xpost = x & ...): name the controller "
               "with --controller NAME (an HP definition)")
    span = getattr(goal, "span", None)
    if span is None:
        raise MxError(f"{entry.file}: {message}")
    raise error_at(message, span, entry.source)


def _no_plant_in_specification(program, entry) -> None:
    """In <ctrl>P an ODE evolves for some time: that is ModelPlex's model monitor (its
    `-mx.key` files), which needs the ODE's solution, not the controller monitor."""
    for node in walk(program):
        if isinstance(node, dl.ODE):
            raise error_at("this specification <α>P lets an ODE evolve: a model monitor "
                           "specification, which needs the ODE's solution; dlreward "
                           "synthesises controller monitors (write the model as A -> "
                           "[{ctrl; plant}*]S, or the specification <ctrl>(xpost = x & ...) "
                           "without the plant)", node.span, entry.source)


def _conclusion(problem) -> tuple:
    """(conclusion, assumptions) of `A1 -> A2 -> ... -> C` (None: no assumption)."""
    goal, assumptions = problem, []
    while isinstance(goal, ast.Implies):
        assumptions.append(goal.left)
        goal = goal.right
    return goal, _conjunction(assumptions) if assumptions else None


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
        raise error_at("a controller monitor needs one loop at the end of the program, "
                       "[init; {ctrl; plant}*]S; this program has "
                       + ("several loops" if len(loops) > 1 else "statements after its loop")
                       + " (name the controller with --controller NAME)",
                       statements[loops[-1]].span, entry.source)
    return statements[-1], loops[0] > 0


def _reduced_controller(loop, resolved: Resolved):
    statements = dl.statements(loop.body)
    plant_start = _plant_start(statements, resolved)
    if plant_start == 0:
        raise error_at("the loop body has no controller before its plant", loop.span,
                       resolved.entry.source)
    return _compose(statements[:plant_start])


def _plant_start(statements: list, resolved: Resolved) -> int:
    """Where the plant begins (for --reduced): the ODE at the end and the resets `t := θ`
    just before it of variables that the ODE evolves (clocks)."""
    if not statements or not isinstance(statements[-1], dl.ODE):
        span = statements[-1].span if statements else None
        raise error_at("--reduced needs a loop body that ends with its plant (an ODE "
                       "{x' = ...}); without --reduced the whole body is monitored", span,
                       resolved.entry.source)
    evolved = set(statements[-1].variables)
    start = len(statements) - 1
    while start > 0 and isinstance(statements[start - 1], dl.Assign) and \
            statements[start - 1].variable in evolved:
        start -= 1
    return start


def post_state_name(name: str, variables) -> Optional[str]:
    """The variable whose post-state `name` spells, as KeYmaera X writes it: `xpost`,
    `xpost()`, `x_post`, `x_post()` (None if it is none)."""
    for suffix in ("_post", "post"):
        if name.endswith(suffix) and name[:-len(suffix)] in variables:
            return name[:-len(suffix)]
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
        sides = (part.left, part.right)
        if not all(isinstance(s, ast.Var) for s in sides):
            return ()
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


def diamond(program, post, error):
    """<program>post by the dL axioms (module docstring, step 2)."""
    kind = type(program)
    if kind is dl.Compose:
        for statement in reversed(dl.statements(program)):
            post = diamond(statement, post, error)
        return post
    if kind is dl.Assign:
        return substitute(post, program.variable, program.value)
    if kind is dl.AssignAny:
        return dl.Quantifier("exists", program.variable, post, program.span)
    if kind is dl.Test:
        return _conjunction([expand_modalities(program.condition, error), post])
    if kind is dl.Choice:  # a ++ b ++ c at once: a chain of n choices is not n frames deep
        return ast.Or(tuple(diamond(p, post, error) for p in dl.alternatives(program)))
    if kind is dl.ODE:  # the plant for duration 0: its evolution domain holds now
        return _conjunction([expand_modalities(program.domain, error), post])
    if kind is dl.Game:
        raise error(f"{program.what} has no controller monitor: dlreward monitors hybrid "
                    "programs (write the model without it)", program.span)
    if kind is dl.Loop:
        raise error("a loop {...}* inside the monitored loop body has no controller monitor "
                    "by the axioms (ModelPlex would unroll it): monitor the inner loop's body "
                    "with --controller NAME (an HP definition)", program.span)
    raise error(f"cannot monitor the program construct {kind.__name__}", program.span)


def box(program, post, error):
    """[program]post by the dL axioms, for a modality inside a test of the controller."""
    kind = type(program)
    if kind is dl.Compose:
        for statement in reversed(dl.statements(program)):
            post = box(statement, post, error)
        return post
    if kind is dl.Assign:
        return substitute(post, program.variable, program.value)
    if kind is dl.AssignAny:
        return dl.Quantifier("forall", program.variable, post, program.span)
    if kind is dl.Test:
        return ast.Or((nnf(expand_modalities(program.condition, error), True), post))
    if kind is dl.Choice:
        return ast.And(tuple(box(p, post, error) for p in dl.alternatives(program)))
    if kind is dl.ODE:
        raise error("a box [x' = ...]P inside the controller needs the ODE's solution: no "
                    "controller monitor follows from the axioms", program.span)
    if kind is dl.Loop:
        raise error("a box [{...}*]P inside the controller needs a loop invariant: no "
                    "controller monitor follows from the axioms", program.span)
    raise error(f"cannot expand [{kind.__name__}]", program.span)


def expand_modalities(formula, error):
    """`formula` with every modality [α]P, <α>P replaced by what the axioms make of it."""
    if not any(isinstance(n, dl.Modality) for n in walk(formula)):
        return formula

    def rewrite(node, children):
        if isinstance(node, dl.Modality):
            if node.kind == "diamond":
                return diamond(node.program, node.post, error)
            return box(node.program, node.post, error)
        return None

    return transform(formula, rewrite)


_fresh_counter = itertools.count()


def substitute(formula, variable: str, value):
    """formula[value/variable]: every pre-state `variable` replaced, avoiding capture by the
    quantifiers the axioms introduced."""
    free_in_value = {n.name for n in walk(value) if isinstance(n, ast.Var) and not n.post}
    if isinstance(formula, dl.Quantifier):
        if formula.variable == variable:
            return formula  # bound here: nothing free to replace
        body = formula.body
        bound = formula.variable
        if bound in free_in_value:  # rename the bound variable first
            fresh = f"{bound}_{next(_fresh_counter)}"
            body = substitute(body, bound, ast.Var(fresh))
            bound = fresh
        return dl.Quantifier(formula.kind, bound, substitute(body, variable, value),
                             formula.span)
    if isinstance(formula, (ast.And, ast.Or)):
        return type(formula)(tuple(substitute(p, variable, value) for p in formula.parts))
    if isinstance(formula, ast.Not):
        return ast.Not(substitute(formula.operand, variable, value))
    if isinstance(formula, (ast.Implies, ast.Iff)):
        return type(formula)(substitute(formula.left, variable, value),
                             substitute(formula.right, variable, value))

    def rewrite(node, children):
        if isinstance(node, ast.Var) and node.name == variable and not node.post and \
                node.witness is None:
            return value
        return None

    return transform(formula, rewrite)


# ------------------------------------------------------------------------ quantifiers


def free(formula) -> set:
    """(name, post) of the free variables (quantifiers bind pre-state names)."""
    if isinstance(formula, dl.Quantifier):
        return free(formula.body) - {(formula.variable, False)}
    if isinstance(formula, (ast.And, ast.Or)):
        return set().union(*(free(p) for p in formula.parts))
    if isinstance(formula, ast.Not):
        return free(formula.operand)
    if isinstance(formula, (ast.Implies, ast.Iff)):
        return free(formula.left) | free(formula.right)
    return {(n.name, n.post) for n in walk(formula) if isinstance(n, ast.Var)}


_NEGATED = {"=": "!=", "!=": "=", "<": ">=", "<=": ">", ">": "<=", ">=": "<"}


def nnf(formula, negated: bool = False):
    """`formula` (or its negation) with negations pushed to the atoms."""
    kind = type(formula)
    if kind is ast.Not:
        return nnf(formula.operand, not negated)
    if kind in (ast.And, ast.Or):
        flipped = (ast.Or if kind is ast.And else ast.And) if negated else kind
        return flipped(tuple(nnf(p, negated) for p in formula.parts))
    if kind is ast.Implies:
        if negated:
            return ast.And((nnf(formula.left), nnf(formula.right, True)))
        return ast.Or((nnf(formula.left, True), nnf(formula.right)))
    if kind is ast.Iff:
        left, right = formula.left, formula.right
        if negated:
            return ast.Or((ast.And((nnf(left), nnf(right, True))),
                           ast.And((nnf(left, True), nnf(right)))))
        return ast.Or((ast.And((nnf(left), nnf(right))),
                       ast.And((nnf(left, True), nnf(right, True)))))
    if kind is ast.Compare:
        return ast.Compare(_NEGATED[formula.op], formula.left, formula.right,
                           formula.span) if negated else formula
    if kind is ast.Truth:
        return ast.Truth(formula.value != negated)
    if kind is dl.Quantifier:
        other = {"exists": "forall", "forall": "exists"}[formula.kind]
        return dl.Quantifier(other if negated else formula.kind, formula.variable,
                             nnf(formula.body, negated), formula.span)
    return ast.Not(formula) if negated else formula


def eliminate_quantifiers(formula) -> tuple:
    """(formula, whether quantifiers remain) after ModelPlex's instantiation (step 3)."""
    if isinstance(formula, dl.Quantifier):
        body = eliminate_quantifiers(formula.body)[0]
        if formula.kind == "exists":
            return _exists(formula.variable, body, formula.span)
        inner, remaining = _exists(formula.variable, nnf(body, True),  # ∀x P ≡ ¬∃x ¬P
                                   formula.span)
        return nnf(inner, True) if not remaining else ast.Not(inner), remaining
    if isinstance(formula, (ast.And, ast.Or)):
        results = [eliminate_quantifiers(p) for p in formula.parts]
        return type(formula)(tuple(r[0] for r in results)), any(r[1] for r in results)
    if isinstance(formula, ast.Not):
        inner, remaining = eliminate_quantifiers(formula.operand)
        return ast.Not(inner), remaining
    if isinstance(formula, (ast.Implies, ast.Iff)):
        left, l_remaining = eliminate_quantifiers(formula.left)
        right, r_remaining = eliminate_quantifiers(formula.right)
        return type(formula)(left, right), l_remaining or r_remaining
    return formula, False


MAX_DISTRIBUTED = 256  # disjuncts ∃ may be distributed over before z3 takes the rest


def _exists(variable: str, body, span=None) -> tuple:
    if (variable, False) not in free(body):
        return body, False
    value = _pin(body, variable)
    if value is not None:
        return eliminate_quantifiers(substitute(body, variable, value))
    if isinstance(body, ast.Or):
        results = [_exists(variable, p, span) for p in body.parts]
        return ast.Or(tuple(r[0] for r in results)), any(r[1] for r in results)
    parts = flat_parts(ast.And, body)
    outside = [p for p in parts if (variable, False) not in free(p)]
    inside = [p for p in parts if (variable, False) in free(p)]
    choices = [p for p in inside if isinstance(p, ast.Or)]
    if choices and len(choices[0].parts) <= MAX_DISTRIBUTED:
        # ∃x (P ∧ (Q ∨ R)) ≡ ∃x (P ∧ Q) ∨ ∃x (P ∧ R): each branch may pin x on its own
        first = choices[0]
        rest = [p for p in inside if p is not first]
        results = [_exists(variable, _conjunction(rest + [q]), span) for q in first.parts]
        return _conjunction(outside + [ast.Or(tuple(r[0] for r in results))]), \
            any(r[1] for r in results)
    if len(inside) == 1:
        solved = _solvable(inside[0], variable)
        if solved is not None:
            return _conjunction(outside + [solved]), False
    solved = _gauss(inside, variable, span)
    if solved is not None:
        formula, remaining = solved
        return _conjunction(outside + [formula]), remaining
    remaining = dl.Quantifier("exists", variable, _conjunction(inside), span)
    return _conjunction(outside + [remaining]), True


def _gauss(inside: list, variable: str, span):
    """∃x (c·x + d = 0 ∧ ⋀ a_i·x + e_i ~ 0), everything affine in x with c, d, a_i, e_i free
    of x: x = -d/c where c != 0, without dividing: each a_i·x + e_i ~ 0 times c² > 0 is
    -a_i·d·c + e_i·c² ~ 0; where c = 0, d = 0 and x stays free (virtual substitution for an
    equation, division-free). None if `inside` is not of that form."""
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
            term = ast.BinOp("+", ast.BinOp("*", ast.Neg(ast.BinOp("*", a, d)), c),
                             ast.BinOp("*", e, ast.BinOp("*", c, c)))
        atom = ast.Compare(part.op, term, zero)
        substituted.append(normal_compare(atom) or atom)
    if constant is not None:
        return (simplify(_conjunction(substituted)), False) if constant != 0 else None
    nonzero = ast.Compare("!=", c, zero)
    solved = _conjunction([normal_compare(nonzero) or nonzero] + substituted)
    rest = [p for k, (p, _) in enumerate(forms) if k != pivot]
    degenerate, remaining = _exists(variable, _conjunction(rest), span) if rest else (
        ast.Truth(True), False)
    flat = [ast.Compare("=", c, zero), ast.Compare("=", d, zero)]
    flat = [normal_compare(f) or f for f in flat]
    return simplify(ast.Or((solved, _conjunction(flat + [degenerate])))), remaining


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
    pins = _pins(formula, variable)
    return pins[0] if pins else None


def _pins(formula, variable: str) -> list:
    if isinstance(formula, ast.Compare):
        value = _pinned(formula, variable)
        return [] if value is None else [value]
    if isinstance(formula, ast.And):
        return [v for p in formula.parts for v in _pins(p, variable)]
    if isinstance(formula, ast.Or):
        common = None
        for part in formula.parts:
            found = _pins(part, variable)
            common = found if common is None else [v for v in common if v in found]
            if not common:
                return []
        return common or []
    return []  # not below a negation or a quantifier


def _pinned(formula, variable: str):
    """θ when `formula` is `x = θ` or `θ = x` with x not in θ."""
    if not isinstance(formula, ast.Compare) or formula.op != "=":
        return None
    for side, other in ((formula.left, formula.right), (formula.right, formula.left)):
        if isinstance(side, ast.Var) and side.name == variable and not side.post and \
                side.witness is None and (variable, False) not in free(other):
            return other
    return None


def flat_parts(kind, formula) -> list:
    if isinstance(formula, kind):
        return [q for p in formula.parts for q in flat_parts(kind, p)]
    return [formula]


def _conjunction(parts: list):
    parts = [q for p in parts for q in flat_parts(ast.And, p)]
    if not parts:
        return ast.Truth(True)
    return parts[0] if len(parts) == 1 else ast.And(tuple(parts))


def z3_eliminate(formula, resolved: Resolved, error, assumptions: list = ()) -> tuple:
    """Each remaining quantifier replaced by what z3's quantifier elimination (the `qe`
    tactic, deterministic) makes of it, made readable (`readable`); the rest of the formula
    is left as written."""
    count = 0

    def eliminate(node):
        nonlocal count
        if isinstance(node, dl.Quantifier):
            count += 1
            return _qe(dl.Quantifier(node.kind, node.variable, eliminate(node.body),
                                     node.span), resolved, error, assumptions)
        if isinstance(node, (ast.And, ast.Or)):
            return type(node)(tuple(eliminate(p) for p in node.parts))
        if isinstance(node, ast.Not):
            return ast.Not(eliminate(node.operand))
        if isinstance(node, (ast.Implies, ast.Iff)):
            return type(node)(eliminate(node.left), eliminate(node.right))
        return node

    return eliminate(formula), count


def _qe(quantified, resolved: Resolved, error, assumptions: list):
    import z3  # a native library: loaded only where a query is made

    names: dict = {}
    ctx = z3.Context()  # its own, so that the result does not depend on earlier queries
    goal = z3.Goal(ctx=ctx)
    goal.add(to_z3(quantified, resolved.parameters, names, error, ctx))
    tactic = z3.Then(*(z3.Tactic(name, ctx) for name in ("qe", "simplify",
                                                          "propagate-values")), ctx=ctx)
    try:
        result = tactic(goal)
    except z3.Z3Exception as reason:
        raise error(f"z3 could not eliminate the quantifier over {quantified.variable} "
                    f"({reason})", quantified.span) from None
    disjuncts = []
    for subgoal in result:
        conjuncts = list(subgoal)
        if any(z3.is_quantifier(c) for c in conjuncts):
            raise error(f"z3 could not eliminate the quantifier over {quantified.variable}",
                        quantified.span)
        try:
            disjuncts.append(_conjunction([from_z3(c, names) for c in conjuncts]))
        except ValueError as reason:
            raise error(f"z3's quantifier elimination over {quantified.variable} gave "
                        f"what a monitor cannot hold ({reason})", quantified.span) from None
    formula = disjuncts[0] if len(disjuncts) == 1 else ast.Or(tuple(disjuncts))
    return readable(formula, resolved.parameters, assumptions)


# ------------------------------------------------------------------ readable QE output


def readable(formula, parameters: dict, assumptions: list = ()):
    """What z3 returns, as a reader writes it: every comparison over polynomials in normal
    form with positive coefficients on both sides (`A() + B() >= 0`, not `(-1) * B() + (-1) *
    A() <= 0`), negated comparisons flipped, and, in disjunctive normal form, no disjunct that
    is unsatisfiable under the constant assumptions, no conjunct that the others imply, no
    duplicate."""
    formula = nnf(formula)
    formula = transform(formula, lambda node, children: normal_compare(node)
                        if isinstance(node, ast.Compare) else None)
    formula = simplify(formula)
    return _prune(formula, parameters, assumptions)


PRUNE_LIMIT = 64  # disjuncts or conjuncts the pruning asks z3 about
PRUNE_RLIMIT = 2_000_000


def _prune(formula, parameters: dict, assumptions: list):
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


def prune_unsatisfiable(formula, parameters: dict, assumptions: list,
                        limit: int = PRUNE_LIMIT):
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

    def unsat(parts) -> bool:
        if budget[0] <= 0:
            return False
        budget[0] -= 1
        try:
            encoded = [to_z3(p, parameters, names, ctx=ctx) for p in parts]
        except ValueError:
            return False
        solver = z3.Solver(ctx=ctx)
        solver.set("rlimit", PRUNE_RLIMIT)
        solver.add(*background, *encoded)
        return solver.check() == z3.unsat

    def visit(node, context: list):
        if isinstance(node, ast.Or):
            kept = [p for p in node.parts if not unsat(context + [p])]
            kept = [visit(p, context) for p in kept]
            return ast.Truth(False) if not kept else kept[0] if len(kept) == 1 else \
                ast.Or(tuple(kept))
        if isinstance(node, ast.And):
            parts = list(node.parts)
            plain = [p for p in parts if not isinstance(p, ast.Or)]
            return ast.And(tuple(visit(p, context + plain) if isinstance(p, ast.Or) else p
                                 for p in parts))
        return node

    return simplify(visit(formula, []), parameters)


def factor_common(formula):
    """(C ∧ A) ∨ (C ∧ B) as C ∧ (A ∨ B), for the conjuncts C that every disjunct has (the
    frame equalities the branches share): the same formula, fewer atoms to read and compile."""

    def visit(node, children):
        rebuilt = _rebuild(node, children)
        if not isinstance(rebuilt, ast.Or):
            return rebuilt
        parts = [flat_parts(ast.And, p) for p in flat_parts(ast.Or, rebuilt)]
        common = [c for c in parts[0] if all(c in p for p in parts[1:])]
        if not common:
            return rebuilt
        rests = [[c for c in p if c not in common] for p in parts]
        if any(not rest for rest in rests):  # C ∨ (C ∧ B) is C
            return _conjunction(common)
        inner = ast.Or(tuple(_conjunction(rest) for rest in rests))
        return _conjunction(common + [visit(inner, ())])

    return simplify(fold(formula, visit))


# ------------------------------------------------------------------------ simplify


def simplify(formula, parameters: Optional[dict] = None):
    """`x = x` dropped, constants folded, true/false absorbed, duplicate conjuncts removed;
    with `parameters`, a comparison of constants with values decided (`0 <= ep()` with
    ep = 0.1) where float arithmetic leaves no doubt."""

    def visit(node, children):
        rebuilt = _rebuild(node, children)
        kind = type(rebuilt)
        if kind is ast.BinOp:
            return _fold_binary(rebuilt)
        if kind is ast.Neg and isinstance(rebuilt.operand, ast.Neg):
            return rebuilt.operand.operand
        if kind is ast.Compare:
            folded = _fold_compare(rebuilt)
            return _decide_constant(folded, parameters) if parameters and isinstance(
                folded, ast.Compare) else folded
        if kind is ast.Not and isinstance(rebuilt.operand, ast.Truth):
            return ast.Truth(not rebuilt.operand.value)
        if kind in (ast.And, ast.Or):
            return _fold_connective(rebuilt)
        return rebuilt

    return fold(formula, visit)


def _rebuild(node, children):
    return with_children(node, children) if children else node


def _value(term) -> Optional[Fraction]:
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
        result = {"+": left + right, "-": left - right, "*": left * right,
                  "/": left / right if right else None}[node.op]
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
            if isinstance(sub, (ast.Var, ast.Ref)) or isinstance(sub, ast.Param) and (
                    sub.free or sub.name not in parameters):
                return node
            if not isinstance(sub, (ast.Num, ast.Param, ast.Neg, ast.BinOp)):
                return node
    try:
        left, right = evaluate(node.left, parameters, {}), evaluate(node.right, parameters, {})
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
    parts = [p for p in parts if not (isinstance(p, dual) and any(
        q in seen for q in flat_parts(dual, p)))]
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
