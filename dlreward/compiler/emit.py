"""Pass 7, emit: a `Compiled` model -> the source of a standalone numba reward module.

Entry point: `module_source(compiled)`. The module layout lives in the jinja2 template
`dlreward/templates/module.py.j2`; this file writes the function bodies it fills in.

Every generated function evaluates the same straight-line *prelude*: one temporary per atom θ
(shared by verdict, Q and the deciding atom, so Lemma 1 holds in floating point: both read the
same θ values) and one per scaled leaf. A finiteness checksum `Σ (t − t)` over those temporaries
is 0.0 exactly when all are finite and NaN otherwise; a NaN checksum sends the call to a cold
`_check_*` function that names the offending argument, atom or scaling function. The hot path
thus pays one comparison for "no silent NaN" and stays branch-free for vectorisation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import jinja2

from . import COMPILER_VERSION, Compiled, ast
from .printing import PythonPrinter, show
from .resolve import free_symbols
from .rewards import scalings_used


class _SubstitutingPrinter(PythonPrinter):
    """Prints terms, replacing whole subterms that already have a temporary by its name."""

    def __init__(self, names: dict):
        self.names = names

    def doprint(self, node) -> str:
        name = self.names.get(node) if isinstance(node, ast.TERM_TYPES) else None
        return name if name is not None else super().doprint(node)


@dataclass
class Prelude:
    """The straight-line temporaries every function of one tree computes first."""

    tolerance: Optional[float]
    parameters: dict  # scaling name -> tuple of the parameters it takes
    lines: list = field(default_factory=list)
    checks: list = field(default_factory=list)  # (temporary, message) in evaluation order
    names: dict = field(default_factory=dict)  # term -> temporary
    scaled: dict = field(default_factory=dict)  # Scaled node -> temporary

    @property
    def printer(self) -> _SubstitutingPrinter:
        return _SubstitutingPrinter(self.names)

    def atom(self, theta: ast.Term, atom_id: int, text: str, owner: str) -> str:
        if theta in self.names:
            return self.names[theta]
        code = self.printer.doprint(theta)
        name = f"t{atom_id}"
        while name in self.names.values():
            name += "_"
        self.lines.append(f"{name} = {code}")
        self.names[theta] = name
        self.checks.append((name, f"{owner}: atom {atom_id} ({text}) is NaN or infinite"))
        return name

    def scale(self, node: ast.Scaled, owner: str) -> str:
        if node not in self.scaled:
            name = f"s{len(self.scaled)}"
            self.lines.append(f"{name} = {self.call(node.scaling, self.value(node.operand))}")
            self.scaled[node] = name
            self.checks.append((name, f"{owner}: scaling function {node.scaling} gave NaN "
                                      "or infinity"))
        return self.scaled[node]

    def call(self, scaling: str, argument: str) -> str:
        extra = "".join(", " + p for p in self.parameters[scaling])
        return f"_scaling_{scaling}({argument}{extra})"

    # -- expressions over the temporaries
    def holds(self, theta: ast.Term) -> str:
        """`θ = 0` holds: exact equality, or |θ| ≤ τ with a declared tolerance."""
        name = self.printer.doprint(theta)
        if self.tolerance:
            return f"abs({name}) <= {self.tolerance!r}"
        return f"{name} == 0.0"

    def value(self, tree) -> str:
        """Q as one expression (Def. 2), scaled leaves read from their temporaries."""
        if isinstance(tree, ast.Leaf):
            return self.printer.doprint(tree.term)
        if isinstance(tree, (ast.Min, ast.Max)):
            function = "min" if isinstance(tree, ast.Min) else "max"
            return f"{function}({', '.join(self.value(a) for a in tree.args)})"
        if isinstance(tree, ast.Guard):
            return (f"({self.value(tree.holds)} if {self.holds(tree.theta)} "
                    f"else {self.value(tree.violated)})")
        if isinstance(tree, ast.Infinity):
            return "math.inf" if tree.positive else "-math.inf"
        return self.scaled[tree]


def prelude_for(tree, normal, atoms: tuple, tolerance, scaling_parameters, owner) -> Prelude:
    """Temporaries for every atom of `normal` (and θ of guards) and every scaled node."""
    prelude = Prelude(tolerance, scaling_parameters)
    for atom in atoms_of(normal):
        prelude.atom(atom.theta, atom.atom_id, atoms[atom.atom_id], owner)
    for node in _scaled_nodes(tree):  # inner first, so operands have their temporaries
        prelude.scale(node, owner)
    return prelude


def atoms_of(formula):
    if isinstance(formula, ast.Atom):
        yield formula
    elif isinstance(formula, (ast.And, ast.Or)):
        for part in formula.parts:
            yield from atoms_of(part)
    elif isinstance(formula, ast.Not):
        yield from atoms_of(formula.operand)


def _scaled_nodes(tree):
    if isinstance(tree, ast.Scaled):
        yield from _scaled_nodes(tree.operand)
        yield tree
    elif isinstance(tree, (ast.Min, ast.Max)):
        for arg in tree.args:
            yield from _scaled_nodes(arg)
    elif isinstance(tree, ast.Guard):
        yield from _scaled_nodes(tree.holds)
        yield from _scaled_nodes(tree.violated)


# ------------------------------------------------------------------ verdict


def verdict_expression(formula, prelude: Prelude) -> str:
    """The Boolean monitor over the atom temporaries."""
    if isinstance(formula, ast.Atom):
        name = prelude.names[formula.theta]
        if formula.op == ">=":
            return f"{name} >= 0.0"
        if formula.op == ">":
            return f"{name} > 0.0"
        holds = prelude.holds(formula.theta)
        return holds if formula.op == "=" else f"not ({holds})"
    if isinstance(formula, ast.Truth):
        return "True" if formula.value else "False"
    if isinstance(formula, ast.Not):
        return f"not ({verdict_expression(formula.operand, prelude)})"
    joiner = " and " if isinstance(formula, ast.And) else " or "
    return "(" + joiner.join(verdict_expression(p, prelude) for p in formula.parts) + ")"


# ---------------------------------------------------------- deciding atom


class _DecidingAtom:
    """Statements that follow Q's choices and leave the deciding atom id in a variable.

    min and max keep the first of equal arguments; ±∞ (true/false) has id −1.
    """

    def __init__(self, prelude: Prelude):
        self.prelude = prelude
        self.lines: list = []
        self.count = 0

    def fresh(self) -> tuple:
        self.count += 1
        return f"_v{self.count}", f"_a{self.count}"

    def emit(self, tree, indent: str = "") -> tuple:
        if isinstance(tree, ast.Leaf):
            return self.prelude.printer.doprint(tree.term), str(tree.atom_id)
        if isinstance(tree, ast.Infinity):
            return ("math.inf" if tree.positive else "-math.inf"), "-1"
        if isinstance(tree, ast.Scaled):
            value, atom = self.emit(tree.operand, indent)
            return self.prelude.call(tree.scaling, value), atom
        v, a = self.fresh()
        if isinstance(tree, ast.Guard):
            self.lines.append(f"{indent}if {self.prelude.holds(tree.theta)}:")
            hv, ha = self.emit(tree.holds, indent + "    ")
            self.lines.append(f"{indent}    {v}, {a} = {hv}, {ha}")
            self.lines.append(f"{indent}else:")
            vv, va = self.emit(tree.violated, indent + "    ")
            self.lines.append(f"{indent}    {v}, {a} = {vv}, {va}")
            return v, a
        better = "<" if isinstance(tree, ast.Min) else ">"
        first, *rest = tree.args
        fv, fa = self.emit(first, indent)
        self.lines.append(f"{indent}{v}, {a} = {fv}, {fa}")
        for arg in rest:
            av, aa = self.emit(arg, indent)
            self.lines.append(f"{indent}if {av} {better} {v}:")
            self.lines.append(f"{indent}    {v}, {a} = {av}, {aa}")
        return v, a


def deciding_atom_lines(tree, prelude: Prelude) -> tuple:
    builder = _DecidingAtom(prelude)
    _, atom = builder.emit(tree)
    return builder.lines, atom


# ------------------------------------------------------------- functions


@dataclass
class Function:
    """One generated function family: scalar, batch kernel, batch wrapper, check."""

    name: str  # public name, e.g. slc_robustness
    owner: str  # the monitor, safety or reward it belongs to (for messages)
    doc: str
    arguments: tuple  # state arguments (pre, post)
    extra: tuple  # further float arguments (goal_reward, ...)
    parameters: tuple  # model parameters used
    result: str  # "float64" | "boolean" | "int64"
    prelude: Prelude
    body: list  # statements after the prelude
    value: str  # the returned expression

    @property
    def all_arguments(self) -> tuple:
        return self.arguments + self.extra

    @property
    def checks(self) -> list:
        """The prelude's temporaries, then the extra arguments (they enter the result too)."""
        return self.prelude.checks + [
            (argument, f"{self.owner}: argument {argument} is NaN or infinite")
            for argument in self.extra]

    def checksum(self) -> str:
        """`Σ (t − t)` over `checks`: 0.0 when all are finite, NaN otherwise."""
        return " + ".join(f"({name} - {name})" for name, _ in self.checks) or "0.0"


def _scaling_source(function: ast.ScalingFunction, parameters: tuple) -> list:
    printer = PythonPrinter()
    lines = []
    for piece in function.pieces:
        value = printer.doprint(piece.value)
        if piece.condition is None:
            lines.append(f"return {value}")
        else:
            lines.append(f"if {_condition(piece.condition, printer)}:")
            lines.append(f"    return {value}")
    return lines


def _condition(formula, printer) -> str:
    """A scaling function's case condition (unnormalised) as a Python Boolean."""
    if isinstance(formula, ast.Compare):
        op = {"=": "=="}.get(formula.op, formula.op)
        return f"{printer.doprint(formula.left)} {op} {printer.doprint(formula.right)}"
    if isinstance(formula, ast.Truth):
        return "True" if formula.value else "False"
    if isinstance(formula, ast.Not):
        return f"not ({_condition(formula.operand, printer)})"
    if isinstance(formula, ast.Implies):
        return (f"(not ({_condition(formula.left, printer)}) or "
                f"({_condition(formula.right, printer)}))")
    if isinstance(formula, ast.Iff):
        return (f"(({_condition(formula.left, printer)}) == "
                f"({_condition(formula.right, printer)}))")
    joiner = " and " if isinstance(formula, ast.And) else " or "
    return "(" + joiner.join(_condition(p, printer) for p in formula.parts) + ")"


def _scaling_parameters(function: ast.ScalingFunction, model) -> tuple:
    used = set()
    for piece in function.pieces:
        used |= _parameters_in(piece.value)
        if piece.condition is not None:
            used |= _parameters_in(piece.condition)
    return tuple(p for p in model.parameters if p in used)


def _parameters_in(node) -> set:
    return {name for name, post in free_symbols(node) if post is None}


def _functions(compiled: Compiled, scaling_parameters: dict) -> list:
    builder = _FunctionBuilder(compiled, scaling_parameters)
    functions = []
    for name, cm in compiled.monitors.items():
        functions += builder.monitor_functions(name, cm)
    for name, safety in compiled.safeties.items():
        functions += builder.safety_functions(name, safety)
    for name, reward in compiled.rewards.items():
        functions += builder.reward_functions(name, reward)
    return functions


class _FunctionBuilder:
    """The function families of one model; every family of a tree shares one prelude."""

    def __init__(self, compiled: Compiled, scaling_parameters: dict):
        self.compiled = compiled
        self.model = compiled.model
        self.scaling_parameters = scaling_parameters

    def prelude(self, tree, cm, owner) -> Prelude:
        return prelude_for(tree, cm.normal, cm.monitor.atoms, self.model.tolerance,
                           self.scaling_parameters, owner)

    def function(self, name, owner, doc, cm, tree, prelude, result, value, body=(),
                 extra=()) -> Function:
        used = set(cm.monitor.parameters)
        for scaling in scalings_used(tree):
            used |= set(self.scaling_parameters[scaling])
        parameters = tuple(p for p in self.model.parameters if p in used)
        return Function(name, owner, doc, cm.monitor.arguments, tuple(extra), parameters,
                        result, prelude, list(body), value)

    def monitor_functions(self, name, cm) -> list:
        tree = cm.robustness
        prelude = self.prelude(tree, cm, name)
        atom_lines, atom_value = deciding_atom_lines(tree, prelude)
        return [
            self.function(f"{name}_verdict", name, f"The monitor {name} holds on (s0, s1).",
                          cm, tree, prelude, "boolean", verdict_expression(cm.normal, prelude)),
            self.function(f"{name}_robustness", name, f"Q({name}) (Def. 2) = {show(tree)}",
                          cm, tree, prelude, "float64", prelude.value(tree)),
            self.function(f"{name}_deciding_atom", name,
                          f"Id of the atom that decides Q({name}); its text is "
                          f"{name}_ATOMS[id] (-1: true/false).", cm, tree, prelude, "int64",
                          atom_value, body=atom_lines),
        ]

    def safety_functions(self, name, safety) -> list:
        cm = self.compiled.monitors[safety.monitor]
        prelude = self.prelude(safety.tree, cm, name)
        return [self.function(name, name, f"The safety reward {name} = {show(safety.tree)}",
                              cm, safety.tree, prelude, "float64", prelude.value(safety.tree))]

    def reward_functions(self, name, reward) -> list:
        cm = self.compiled.monitors[reward.monitor]
        tree = reward.safety
        prelude = self.prelude(tree, cm, name)
        safety = prelude.value(tree)
        if reward.kind == "logical_constraint":
            penalty = _penalty(safety, reward)
            holds = verdict_expression(cm.normal, prelude)
            return [
                self.function(f"{name}_robustness", name, f"R_S = {show(tree)}", cm, tree,
                              prelude, "float64", safety),
                self.function(f"{name}_safety_reward", name,
                              f"What Def. 3 adds to R_G: 0 if {reward.monitor} holds, else "
                              f"{_penalty_text(reward)} with R_S = {show(tree)}.", cm, tree,
                              prelude, "float64", f"(0.0 if {holds} else {penalty})"),
                self.function(name, name, f"Logical constraint reward (Def. 3): "
                                          f"{reward.formula}.", cm, tree, prelude, "float64",
                              f"(goal_reward if {holds} else goal_reward + {penalty})",
                              extra=("goal_reward",)),
            ]
        return [
            self.function(f"{name}_potential", name,
                          f"The potential Φ = R_S(s0, s1) = {show(tree)} (Example 5).", cm,
                          tree, prelude, "float64", safety),
            self.function(name, name, f"Potential-based shaping (Example 5): {reward.formula}; "
                                      "pass Φ of the previous transition as previous_potential.",
                          cm, tree, prelude, "float64",
                          f"reward + {reward.gamma!r} * {safety} - previous_potential",
                          extra=("reward", "previous_potential")),
        ]


def _penalty(value: str, reward) -> str:
    """The R_S term of Def. 3: R_S itself, or the offset form min(R_S, 0) − |δ|."""
    if reward.delta is None:
        return value
    return f"(min({value}, 0.0) - {abs(reward.delta)!r})"


def _penalty_text(reward) -> str:
    return "R_S" if reward.delta is None else f"min(R_S, 0) - {abs(reward.delta):g}"


# ---------------------------------------------------------------- module


def template_environment() -> jinja2.Environment:
    environment = jinja2.Environment(
        loader=jinja2.PackageLoader("dlreward", "templates"), undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True, autoescape=False)
    environment.filters["repr"] = repr
    return environment


def module_source(compiled: Compiled) -> str:
    """The generated module's source text (deterministic: same input, same bytes)."""
    model = compiled.model
    scaling_parameters = {name: _scaling_parameters(f, model)
                          for name, f in model.scalings.items()}
    scalings = [dict(name=name, parameters=scaling_parameters[name],
                     lines=_scaling_source(f, scaling_parameters[name]),
                     text=_scaling_text(f), obligation=compiled.obligations.get(name))
                for name, f in model.scalings.items()]
    monitors = [dict(name=name, arguments=cm.monitor.arguments, pre=cm.monitor.pre,
                     post=tuple(v + "post" for v in cm.monitor.post),
                     parameters=cm.monitor.parameters, atoms=cm.monitor.atoms,
                     formula=show(cm.normal), robustness=show(cm.robustness))
                for name, cm in compiled.monitors.items()]
    rewards = [dict(name=name, kind=r.kind, monitor=r.monitor, formula=r.formula,
                    delta=r.delta, gamma=r.gamma, safety=show(r.safety))
               for name, r in compiled.rewards.items()]
    return template_environment().get_template("module.py.j2").render(
        version=COMPILER_VERSION, source_name=compiled.source_name,
        sha256=compiled.source_sha256, parameters=model.parameters,
        tolerance=model.tolerance, scalings=scalings, monitors=monitors, rewards=rewards,
        safeties={n: s.monitor for n, s in compiled.safeties.items()},
        functions=_functions(compiled, scaling_parameters))


def _scaling_text(function: ast.ScalingFunction) -> str:
    cases = [f"{show(p.value)} if {show(p.condition)}" if p.condition is not None
             else f"{show(p.value)} otherwise" for p in function.pieces]
    return f"{function.name}({function.variable}) = " + ", ".join(cases)

