"""A synthesised controller monitor as `.mx` text, the formula in KeYmaera X syntax.

Entry point: `mx_source(synthesis, monitor_name)`. The constants with values become `param`
declarations (in the order of the Definitions), the program variables the monitor reads become
the `state` declaration (in the order of ProgramVariables), constants without a value stay
`A()`, which `.mx` reads as free constants (arguments of the generated functions, as in
KeYmaera X's own generated monitors). Reward and scaling declarations can follow, or live in
another `.mx` file that says `import "model.kyx";`.
"""

from __future__ import annotations

import re

from ..compiler import toolchain
from ..compiler.errors import MxError
from ..compiler.language import ast
from ..compiler.language.show import KeYmaeraXPrinter
from ..compiler.language.traversal import transform, walk
from ..compiler.version import COMPILER_VERSION
from .elaborate import bind_in
from .synthesis import CONTROLLER, PLANT, REDUCED, SPECIFICATION, Synthesis, constant_renames

WIDTH = 96


def mx_source(synthesis: Synthesis, monitor_name: str = "ctrl", tolerance=None) -> str:
    """The `.mx` text; `tolerance` (a number) adds `tolerance ε;`, which reads every equality
    as |θ| <= ε (a model monitor's frame equalities compare measured states)."""
    resolved = synthesis.resolved
    entry = resolved.entry
    monitor = synthesis.monitor
    used_variables = {n.name for n in walk(monitor) if isinstance(n, ast.Var)}
    monitor, renamed = _distinct_constants(monitor, resolved)
    used_parameters = {n.name for n in walk(monitor) if isinstance(n, ast.Param)}
    name = monitor_name if re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", monitor_name) else "ctrl"
    what = (
        "Controller"
        if synthesis.monitor_kind == CONTROLLER
        else ("Plant" if synthesis.monitor_kind == PLANT else "Model")
    )
    lines = [
        f"// {what} monitor synthesised by dlreward {COMPILER_VERSION} from "
        f"{ascii(entry.file.rsplit('/', 1)[-1])}, entry {ascii(entry.name)}:",
        "//" + toolchain.header_line()[1:],
        f"// {_definition(synthesis)}; from {synthesis.origin}"
        + (
            f"; {synthesis.eliminated_by_z3} quantifier(s) eliminated by z3"
            if synthesis.eliminated_by_z3
            else ""
        )
        + ".",
    ]
    lines += [
        f"// the constant {old}() is {new}() here: {old} is also a variable"
        for old, new in renamed.items()
    ]
    lines.append("")
    printer = KeYmaeraXPrinter()
    for constant, definition in resolved.definitions.items():
        if constant in resolved.parameters and _needed(constant, used_parameters, resolved):
            lines.append(f"param {constant} = {printer.doprint(_bound(definition, resolved))};")
    state = [v for v in resolved.variables if v in used_variables]
    if state:
        lines.append(f"state {', '.join(state)};")
    if tolerance is not None:
        lines.append(f"tolerance {_number_text(tolerance)};")
    lines.append("")
    lines.append(f"monitor {name} =")
    lines.append(_wrapped(printer, monitor) + ";")
    return "\n".join(lines) + "\n"


def _distinct_constants(monitor, resolved) -> tuple:
    """The monitor with each constant that shares a variable's name renamed
    (`constant_renames`), and the renaming."""
    renamed = constant_renames(monitor, resolved)
    if not renamed:
        return monitor, renamed
    return transform(
        monitor,
        lambda node, children: (
            ast.Param(renamed[node.name], node.free, node.span)
            if isinstance(node, ast.Param) and node.name in renamed
            else None
        ),
    ), renamed


def _number_text(value) -> str:
    number = float(value)
    if not number >= 0 or number == float("inf"):
        raise MxError(f"a tolerance is a finite number >= 0, not {value!r}")
    return repr(number)


def _definition(synthesis: Synthesis) -> str:
    """The monitor's definition, in one comment line (docs/semantics.md)."""
    frame = "{" + ", ".join(synthesis.bound) + "}"
    if synthesis.monitor_kind != CONTROLLER:
        what = "program" if synthesis.kind == SPECIFICATION else "body"
        return (
            f"ModelPlex {synthesis.monitor_kind} monitor <{what}> /\\ x = xpost over "
            f"{frame}, each ODE by its solution for a duration t_ >= 0 with its domain "
            "along the way"
        )
    if synthesis.kind == SPECIFICATION:
        return "the specification <ctrl>P as written"
    if synthesis.kind == REDUCED:
        return (
            f"REDUCED monitor (weaker than ModelPlex's): <ctrl> /\\ x = xpost over "
            f"BV(ctrl) = {frame}, no plant"
        )
    return (
        f"ModelPlex controller monitor <body, plant for duration 0> /\\ x = xpost over "
        f"BV(body) = {frame}"
    )


def _bound(definition, resolved):
    return bind_in(resolved.entry, definition.body)


def _needed(constant: str, used: set, resolved) -> bool:
    """A constant the monitor reads, or one such a constant's value reads."""
    if constant in used:
        return True
    for other in used:
        definition = resolved.definitions.get(other)
        if (
            definition is not None
            and definition.body is not None
            and any(isinstance(n, ast.Ref) and n.name == constant for n in walk(definition.body))
        ):
            return True
    return False


def _wrapped(printer, monitor) -> str:
    """One disjunct per line for a disjunction, as KeYmaera X users read ModelPlex output;
    `C & (A | B)` (the conjuncts every branch shares, then the branches) as C, then one branch
    per line."""
    if isinstance(monitor, ast.Or):
        return "     " + _disjuncts(printer, monitor, "\n   | ")
    if isinstance(monitor, ast.And) and isinstance(monitor.parts[-1], ast.Or):
        common = " & ".join(_operand(printer, p) for p in monitor.parts[:-1])
        return f"    {common}\n  & (  " + _disjuncts(printer, monitor.parts[-1], "\n     | ") + ")"
    return "    " + printer.doprint(monitor)


def _disjuncts(printer, disjunction, separator: str) -> str:
    return separator.join(_operand(printer, p) for p in disjunction.parts)


def _operand(printer, part) -> str:
    text = printer.doprint(part)
    return f"({text})" if isinstance(part, (ast.Implies, ast.Iff, ast.Or)) else text
