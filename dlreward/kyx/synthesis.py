"""Controller-monitor synthesis: from a hybrid systems model to its ModelPlex controller monitor.

Entry point: `synthesise(resolved, controller=None) -> Synthesis`.

1. **Find the controller** (Def. 1): a problem `A -> [{ctrl; plant}*]S` has the loop body
   `ctrl; plant`, the plant being the ODE at its end and the assignments right before it to
   variables the ODE evolves (`t := 0;`); a problem `A -> <ctrl>(xpost = x & ...)` already
   is a controller monitor specification (KeYmaera X's ModelPlex case studies write them so,
   with the post variables declared as program variables); `controller=NAME` takes
   `HP NAME ::= {...}`.
2. **The specification** `<ctrl> ⋀_{x ∈ BV(ctrl)} x = xpost` (Sect. 2.2).
3. **The dL axioms**, innermost program first: `<x := θ>P ≡ P[θ/x]`, `<?Q>P ≡ Q ∧ P`,
   `<α ∪ β>P ≡ <α>P ∨ <β>P`, `<α; β>P ≡ <α><β>P`, `<x := *>P ≡ ∃x P`. Loops and ODEs have no
   place in a controller: a clear error names them.
4. **Quantifiers**: ModelPlex's first optimisation, an existential whose variable is pinned by
   an equality (`∃a (a = apost ∧ P)` is `P[apost/a]`), after distributing ∃ over ∨ and moving
   conjuncts that do not mention the variable out; what remains (a variable chosen by `:= *`
   and then overwritten) goes to z3's quantifier elimination for real arithmetic.
5. **Simplification** as a reader expects: `x = x` dropped, constants folded, no duplicate
   conjuncts, true and false absorbed.

The result is an ordinary quantifier-free `.mx` formula over pre-state variables `x`, post-state
variables `xpost` and constants; `emit.mx_source` prints it in KeYmaera X syntax. The readings
are those of docs/semantics.md, "From a hybrid program to its monitor".
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from fractions import Fraction
from typing import Optional

from ..compiler import ast
from ..compiler.errors import MxError, error_at
from ..compiler.parse import literal_fraction
from ..compiler.traversal import fold, transform, walk
from . import dl
from .resolve import Resolved


@dataclass(frozen=True)
class Synthesis:
    resolved: Resolved
    controller: object  # the controller program
    bound: tuple  # BV(ctrl), in order of first assignment
    monitor: object  # the quantifier-free controller monitor
    origin: str  # how the controller was found
    eliminated_by_z3: int = 0


def synthesise(resolved: Resolved, controller: Optional[str] = None) -> Synthesis:
    ctrl, post, origin = find_controller(resolved, controller)
    bound = bound_variables(ctrl)
    if post is None:
        post = _conjunction([ast.Compare("=", ast.Var(x, True), ast.Var(x)) for x in bound])
    error = _Errors(resolved.entry)
    try:
        formula = diamond(ctrl, post, error)
        formula, remaining = eliminate_quantifiers(formula)
        eliminated = 0
        if remaining:
            formula, eliminated = z3_eliminate(formula, resolved, error)
            formula = eliminate_quantifiers(formula)[0]
        monitor = simplify(formula)
    except RecursionError:
        # The axioms recurse on the nesting of the program ({...} in {...}, not the length
        # of a sequence or a choice, which are walked flat): refuse rather than crash.
        raise MxError(f"{resolved.entry.file}: the controller of '{resolved.entry.name}' "
                      "nests its programs too deeply to synthesise a monitor (flatten the "
                      "nested {...} blocks)") from None
    return Synthesis(resolved, ctrl, bound, monitor, origin, eliminated)


class _Errors:
    def __init__(self, entry: dl.Entry):
        self.entry = entry

    def __call__(self, message: str, span) -> MxError:
        return error_at(message, span, self.entry.source)


# --------------------------------------------------------------------- the controller


def find_controller(resolved: Resolved, name: Optional[str]):
    """(ctrl, post or None, origin) of the problem (see the module docstring)."""
    entry = resolved.entry
    if name is not None:
        if name not in resolved.programs:
            known = ", ".join(resolved.programs) or "none"
            raise MxError(f"{entry.file}: entry '{entry.name}' defines no program {name!r} "
                          f"(programs: {known})")
        return resolved.programs[name], None, f"the program {name}"
    goal = resolved.problem
    while isinstance(goal, ast.Implies):  # A -> ... : the assumptions do not matter here
        goal = goal.right
    if isinstance(goal, dl.Modality) and goal.kind == "diamond":
        return goal.program, _post_variables(goal.post, resolved), \
            "the controller monitor specification <ctrl>(xpost = x & ...)"
    if isinstance(goal, dl.Modality) and goal.kind == "box" and isinstance(goal.program,
                                                                           dl.Loop):
        statements = dl.statements(goal.program.body)
        plant_start = _plant_start(statements, resolved)
        if plant_start == 0:
            raise error_at("the loop body has no controller before its plant",
                           goal.program.span, entry.source)
        return _compose(statements[:plant_start]), None, "the loop {ctrl; plant}*"
    raise MxError(f"{entry.file}: the problem of '{entry.name}' is neither A -> "
                  "[{ctrl; plant}*]S nor A -> <ctrl>(xpost = x & ...): name the controller "
                  "with --controller NAME (an HP definition)")


def _plant_start(statements: list, resolved: Resolved) -> int:
    """Where the plant begins: the ODE at the end and the resets `t := θ` just before it of
    variables that the ODE evolves (clocks); an assignment to any other variable is a control
    choice and belongs to the controller, whatever its position."""
    if not statements or not isinstance(statements[-1], dl.ODE):
        span = statements[-1].span if statements else None
        raise error_at("the loop body does not end with a plant (an ODE {x' = ...})", span,
                       resolved.entry.source)
    evolved = set(statements[-1].variables)
    start = len(statements) - 1
    while start > 0 and isinstance(statements[start - 1], dl.Assign) and \
            statements[start - 1].variable in evolved:
        start -= 1
    return start


def _post_variables(formula, resolved: Resolved):
    """In a monitor specification the post-state is written with program variables `xpost`
    (declared beside `x`): they become the post-state of `x`."""
    variables = set(resolved.variables)

    def rewrite(node, children):
        if isinstance(node, ast.Var) and node.name.endswith("post") and not node.post and \
                node.name[:-4] in variables:
            return ast.Var(node.name[:-4], True, None, node.span)
        return None

    return transform(formula, rewrite)


def _compose(statements: list):
    program = statements[-1]
    for statement in reversed(statements[:-1]):
        program = dl.Compose(statement, program, statement.span)
    return program


def bound_variables(program) -> tuple:
    """BV(α): the variables α assigns, in order of first assignment."""
    found = []
    for node in walk(program):
        if isinstance(node, (dl.Assign, dl.AssignAny)) and node.variable not in found:
            found.append(node.variable)
        elif isinstance(node, dl.ODE):
            found += [v for v in node.variables if v not in found]
    return tuple(found)


# ------------------------------------------------------------------------- the axioms


def diamond(program, post, error):
    """<program>post by the dL axioms (module docstring, step 3)."""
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
        return _conjunction([program.condition, post])
    if kind is dl.Choice:  # a ++ b ++ c at once: a chain of n choices is not n frames deep
        return ast.Or(tuple(diamond(p, post, error) for p in dl.alternatives(program)))
    if kind is dl.Loop:
        raise error("a controller cannot contain a loop {...}*: it is the plant's business "
                    "(only the discrete program before the plant is monitored)", program.span)
    if kind is dl.ODE:
        raise error("a controller cannot contain an ODE {x' = ...}: split the model as "
                    "{ctrl; plant}* with the plant's ODE last", program.span)
    raise error(f"cannot monitor the program construct {kind.__name__}", program.span)


_fresh_counter = itertools.count()


def substitute(formula, variable: str, value):
    """formula[value/variable]: every pre-state `variable` replaced, avoiding capture by the
    existentials the axioms introduced."""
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
    """(name, post) of the free variables (existentials bind pre-state names)."""
    if isinstance(formula, dl.Quantifier):
        return free(formula.body) - {(formula.variable, False)}
    if isinstance(formula, (ast.And, ast.Or)):
        return set().union(*(free(p) for p in formula.parts))
    if isinstance(formula, ast.Not):
        return free(formula.operand)
    if isinstance(formula, (ast.Implies, ast.Iff)):
        return free(formula.left) | free(formula.right)
    return {(n.name, n.post) for n in walk(formula) if isinstance(n, ast.Var)}


def eliminate_quantifiers(formula) -> tuple:
    """(formula, whether existentials remain) after ModelPlex's instantiation (step 4)."""
    if isinstance(formula, dl.Quantifier):
        return _exists(formula.variable, eliminate_quantifiers(formula.body)[0])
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


def _exists(variable: str, body) -> tuple:
    if (variable, False) not in free(body):
        return body, False
    if isinstance(body, ast.Or):
        results = [_exists(variable, p) for p in body.parts]
        return ast.Or(tuple(r[0] for r in results)), any(r[1] for r in results)
    parts = _flat(ast.And, body)
    outside = [p for p in parts if (variable, False) not in free(p)]
    inside = [p for p in parts if (variable, False) in free(p)]
    for index, part in enumerate(inside):
        value = _pinned(part, variable)
        if value is not None:
            rest = [substitute(p, variable, value) for k, p in enumerate(inside) if k != index]
            return eliminate_quantifiers(_conjunction(outside + rest))
    remaining = dl.Quantifier("exists", variable, _conjunction(inside))
    return _conjunction(outside + [remaining]), True


def _pinned(formula, variable: str):
    """θ when `formula` is `x = θ` or `θ = x` with x not in θ (ModelPlex's instantiation)."""
    if not isinstance(formula, ast.Compare) or formula.op != "=":
        return None
    for side, other in ((formula.left, formula.right), (formula.right, formula.left)):
        if isinstance(side, ast.Var) and side.name == variable and not side.post and \
                side.witness is None and (variable, False) not in free(other):
            return other
    return None


def _flat(kind, formula) -> list:
    if isinstance(formula, kind):
        return [q for p in formula.parts for q in _flat(kind, p)]
    return [formula]


def _conjunction(parts: list):
    parts = [q for p in parts for q in _flat(ast.And, p)]
    if not parts:
        return ast.Truth(True)
    return parts[0] if len(parts) == 1 else ast.And(tuple(parts))


def z3_eliminate(formula, resolved: Resolved, error) -> tuple:
    """Each remaining existential replaced by what z3's quantifier elimination (the `qe`
    tactic, deterministic) makes of it; the rest of the formula is left as written."""
    count = 0

    def eliminate(node):
        nonlocal count
        if isinstance(node, dl.Quantifier):
            count += 1
            return _qe(dl.Quantifier(node.kind, node.variable, eliminate(node.body)),
                       resolved, error)
        if isinstance(node, (ast.And, ast.Or)):
            return type(node)(tuple(eliminate(p) for p in node.parts))
        if isinstance(node, ast.Not):
            return ast.Not(eliminate(node.operand))
        if isinstance(node, (ast.Implies, ast.Iff)):
            return type(node)(eliminate(node.left), eliminate(node.right))
        return node

    return eliminate(formula), count


def _qe(quantified, resolved: Resolved, error):
    import z3

    from .z3_terms import from_z3, to_z3

    names: dict = {}
    ctx = z3.Context()  # its own, so that the result does not depend on earlier queries
    goal = z3.Goal(ctx=ctx)
    goal.add(to_z3(quantified, resolved.parameters, names, error, ctx))
    result = z3.Then(*(z3.Tactic(name, ctx) for name in ("qe", "simplify", "propagate-values")),
                     ctx=ctx)(goal)
    disjuncts = []
    for subgoal in result:
        conjuncts = list(subgoal)
        if any(z3.is_quantifier(c) for c in conjuncts):
            raise error(f"z3 could not eliminate the quantifier over {quantified.variable}",
                        quantified.span)
        disjuncts.append(_conjunction([from_z3(c, names) for c in conjuncts]))
    return disjuncts[0] if len(disjuncts) == 1 else ast.Or(tuple(disjuncts))


def _quantifiers(formula):
    if isinstance(formula, dl.Quantifier):
        yield formula
        yield from _quantifiers(formula.body)
    elif isinstance(formula, (ast.And, ast.Or)):
        for p in formula.parts:
            yield from _quantifiers(p)
    elif isinstance(formula, ast.Not):
        yield from _quantifiers(formula.operand)
    elif isinstance(formula, (ast.Implies, ast.Iff)):
        yield from _quantifiers(formula.left)
        yield from _quantifiers(formula.right)


# ------------------------------------------------------------------------ simplify


def simplify(formula):
    """`x = x` dropped, constants folded, true/false absorbed, duplicate conjuncts removed."""

    def visit(node, children):
        rebuilt = _rebuild(node, children)
        kind = type(rebuilt)
        if kind is ast.BinOp:
            return _fold_binary(rebuilt)
        if kind is ast.Neg and isinstance(rebuilt.operand, ast.Neg):
            return rebuilt.operand.operand
        if kind is ast.Compare:
            return _fold_compare(rebuilt)
        if kind is ast.Not and isinstance(rebuilt.operand, ast.Truth):
            return ast.Truth(not rebuilt.operand.value)
        if kind in (ast.And, ast.Or):
            return _fold_connective(rebuilt)
        return rebuilt

    return fold(formula, visit)


def _rebuild(node, children):
    from ..compiler.traversal import with_children

    return with_children(node, children) if children else node


def _value(term) -> Optional[Fraction]:
    """The exact value of a literal (or a negated one), else None."""
    if isinstance(term, ast.Num):
        return literal_fraction(term.text) if term.text else Fraction(term.value)
    if isinstance(term, ast.Neg) and isinstance(term.operand, ast.Num):
        inner = _value(term.operand)
        return -inner if inner is not None else None
    return None


def number(value: Fraction):
    """A literal for an exact rational: `3`, `0.25`, or `1/3` (KeYmaera X has no `e`)."""
    if value < 0:
        return ast.Neg(number(-value))
    if value.denominator == 1:
        return ast.Num(float(value), str(value.numerator))
    decimal = _decimal(value)
    if decimal is not None:
        return ast.Num(float(value), decimal)
    return ast.BinOp("/", number(Fraction(value.numerator)), number(Fraction(value.denominator)))


def _decimal(value: Fraction) -> Optional[str]:
    denominator, twos, fives = value.denominator, 0, 0
    while denominator % 2 == 0:
        denominator //= 2
        twos += 1
    while denominator % 5 == 0:
        denominator //= 5
        fives += 1
    if denominator != 1:
        return None
    digits = max(twos, fives)
    scaled = value.numerator * 10 ** digits // value.denominator
    text = str(scaled).rjust(digits + 1, "0")
    return f"{text[:-digits]}.{text[-digits:]}".rstrip("0").rstrip(".") if digits else text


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


def _fold_connective(node):
    kind = type(node)
    unit, zero = (True, False) if kind is ast.And else (False, True)
    parts, seen = [], set()
    for part in _flat(kind, node):
        if isinstance(part, ast.Truth):
            if part.value is zero:
                return ast.Truth(zero)
            continue
        if part not in seen:
            seen.add(part)
            parts.append(part)
    if not parts:
        return ast.Truth(unit)
    return parts[0] if len(parts) == 1 else kind(tuple(parts))
