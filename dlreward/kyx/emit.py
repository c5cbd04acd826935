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

from ..compiler import COMPILER_VERSION, ast
from ..compiler.printing import KeYmaeraXPrinter
from ..compiler.traversal import walk
from .synthesis import Synthesis

WIDTH = 96


def mx_source(synthesis: Synthesis, monitor_name: str = "ctrl") -> str:
    resolved = synthesis.resolved
    entry = resolved.entry
    monitor = synthesis.monitor
    used_variables = {n.name for n in walk(monitor) if isinstance(n, ast.Var)}
    used_parameters = {n.name for n in walk(monitor) if isinstance(n, ast.Param)}
    name = monitor_name if re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", monitor_name) else "ctrl"
    lines = [f"// Controller monitor synthesised by dlreward {COMPILER_VERSION} from "
             f"{ascii(entry.file.rsplit('/', 1)[-1])}, entry {ascii(entry.name)}:",
             f"// <ctrl> /\\ x = xpost over BV(ctrl) = {{{', '.join(synthesis.bound)}}}; "
             f"ctrl is {synthesis.origin}"
             + (f"; {synthesis.eliminated_by_z3} quantifier(s) eliminated by z3"
                if synthesis.eliminated_by_z3 else "") + ".", ""]
    printer = KeYmaeraXPrinter()
    for constant, definition in resolved.definitions.items():
        if constant in resolved.parameters and _needed(constant, used_parameters, resolved):
            lines.append(f"param {constant} = {printer.doprint(_bound(definition, resolved))};")
    state = [v for v in resolved.variables if v in used_variables]
    if state:
        lines.append(f"state {', '.join(state)};")
    lines.append("")
    lines.append(f"monitor {name} =")
    lines.append(_wrapped(printer, monitor) + ";")
    return "\n".join(lines) + "\n"


def _bound(definition, resolved):
    from .resolve import _Resolver

    return _Resolver(resolved.entry).bind(definition.body, {})


def _needed(constant: str, used: set, resolved) -> bool:
    """A constant the monitor reads, or one such a constant's value reads."""
    if constant in used:
        return True
    for other in used:
        definition = resolved.definitions.get(other)
        if definition is not None and definition.body is not None and any(
                isinstance(n, ast.Ref) and n.name == constant for n in walk(definition.body)):
            return True
    return False


def _wrapped(printer, monitor) -> str:
    """One disjunct per line for a disjunction, as KeYmaera X users read ModelPlex output."""
    if isinstance(monitor, ast.Or):
        parts = [printer.doprint(p) for p in monitor.parts]
        return "     " + "\n   | ".join(f"({p})" if isinstance(q, (ast.Implies, ast.Iff)) else p
                                        for p, q in zip(parts, monitor.parts))
    return "    " + printer.doprint(monitor)
