"""What the module of every back end starts with: its docstring (`module_doc`), its tables
(`module_tables`: MONITORS, REWARDS, STATE, PARAMETERS, ...), the Python names of the model's
arguments and parameters (`namespace_of`) and the scaling functions' parameters and text."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..driver import Compiled
from ..language import ast
from ..language.resolve import Model
from ..language.show import show
from ..language.traversal import free_symbols
from ..reward_kinds import tabled
from ..version import COMPILER_VERSION
from .model import ModuleBuilder, Namespace, doc_formula
from .names import monitor_functions, python_name, reward_functions


def parameters_of_scaling(function: ast.ScalingFunction, model: Model) -> tuple[str, ...]:
    used: set[str] = set()
    for piece in function.pieces:
        for part in (piece.value, piece.condition):
            if part is not None:
                used |= {name for name, kind in free_symbols(part) if kind is None}
    return tuple(p for p in model.parameters if p in used)


def scaling_text(function: ast.ScalingFunction) -> str:
    cases = [
        f"{show(p.value)} if {show(p.condition)}"
        if p.condition is not None
        else f"{show(p.value)} otherwise"
        for p in function.pieces
    ]
    return f"{function.name}({function.variable}) = " + ", ".join(cases)


def namespace_of(model: Model) -> dict[str, str]:
    """.mx name -> Python name for every argument and parameter of the model."""
    namespace: dict[str, str] = {}
    for monitor in model.monitors.values():
        for argument in monitor.arguments:
            namespace[argument] = python_name(argument)
    for name in model.parameters:
        namespace[name] = python_name(name)
    for function in model.scalings.values():
        namespace[function.variable] = python_name(function.variable)
    return namespace


def module_tables(
    compiled: Compiled,
    builder: ModuleBuilder,
    namespace: Namespace,
    scalings: Sequence[dict[str, Any]],
    numba: bool = True,
) -> list[tuple[str, str]]:
    """(name, Python literal) of the module's descriptive tables, in order."""
    model = compiled.model
    monitors: dict[str, dict[str, object]] = {}
    for name, cm in compiled.monitors.items():
        m = cm.monitor
        monitors[name] = {
            "arguments": m.arguments,
            "python_arguments": tuple(namespace[a] for a in m.arguments),
            "pre_state": m.pre,
            "post_state": tuple(v + "post" for v in m.post),
            "witnesses": tuple(f"{v}post_{i}" for v, i in m.witnesses),
            "constants": m.constants,
            "parameters": m.parameters,
            "atoms": m.atoms,
            "formula": builder.show(cm.normal),
            "functions": {
                role: python_name(f)
                for role, f in monitor_functions(name).items()
                if role != "components" or numba
            },
        }
        family = builder.families[(name, cm.robustness)]
        if numba:
            monitors[name]["components"] = tuple(family.component_texts)
    rewards: dict[str, dict[str, object]] = {}
    by_name = {f.name: f for f in builder.functions}
    for name, reward in compiled.rewards.items():
        functions = {
            role: python_name(f) for role, f in reward_functions(name, reward.kind).items()
        }
        rewards[name] = {
            "kind": reward.kind,
            "monitor": reward.monitor,
            **tabled(reward.kind, reward.settings),
            "arguments": by_name[functions["reward"]].arguments,
            "functions": functions,
        }
    safeties = {name: s.monitor for name, s in compiled.safeties.items()}
    python_names = {
        name: python_name(name)
        for name in list(namespace)
        + list(model.monitors)
        + list(model.safeties)
        + list(model.rewards)
        + list(model.scalings)
    }
    tables: list[tuple[str, object]] = [
        ("COMPILER_VERSION", COMPILER_VERSION),
        ("SOURCE", compiled.source_name),
        ("SOURCE_SHA256", compiled.source_sha256),
        ("STATE", tuple(model.state)),
        ("PARAMETERS", dict(model.parameters)),
        ("TOLERANCE", model.tolerance),
        ("MONITORS", monitors),
        ("SAFETY_REWARDS", safeties),
        ("REWARDS", rewards),
        ("SCALINGS", {s["name"]: {"definition": s["text"], "def4": s["status"]} for s in scalings}),
        ("PYTHON_NAMES", python_names),
    ]
    tables += [
        (python_name(f"{name}_ATOMS"), cm.monitor.atoms) for name, cm in compiled.monitors.items()
    ]
    return [(name, _literal(value)) for name, value in tables]


def _literal(value: object) -> str:
    """A Python literal for tables: dicts one entry per line, everything else `repr`."""
    if isinstance(value, dict) and value and any(isinstance(v, dict) for v in value.values()):
        inner = ",\n".join(f"    {k!r}: {_literal(v)}" for k, v in value.items())
        return "{\n" + inner + ",\n}"
    return repr(value)


def module_doc(
    compiled: Compiled, builder: ModuleBuilder, scalings: Sequence[dict[str, Any]]
) -> str:
    model = compiled.model
    large = [f.monitor for f in builder.families.values() if f.llvm]
    needs = (
        "Needs only numpy and numba."
        if not large
        else "Needs only numpy, numba and llvmlite (numba's code generator, which compiles the "
        f"functions of {', '.join(dict.fromkeys(large))} from the LLVM IR embedded below, "
        "as vector code, on their first call)."
    )
    lines = [
        f"Reward functions compiled from {compiled.source_name}.",
        "",
        f"{needs} Every function takes the monitor's arguments in this "
        "order: pre-state variables (s0), post-state variables (s1, `xpost`), witnesses "
        "(`xpost_0`), free constants (`A()` without `param`), then the extra arguments a "
        "reward names. Scalar functions take floats and use the parameter values below; "
        "`*_row` functions take one float64 array of those values; `*_batch` functions "
        "take 1-D arrays of N states (scalars broadcast) and accept the parameters as "
        "keywords.",
        "",
    ]
    if model.parameters:
        lines.append("Parameters (defaults):")
        lines += [f"    {name} = {value!r}" for name, value in model.parameters.items()]
        lines.append("")
    if model.tolerance:
        lines += [
            f"Equality tolerance: {model.tolerance!r} (θ = 0 holds when |θ| <= "
            "tolerance; verdict and Q agree).",
            "",
        ]
    for name, cm in compiled.monitors.items():
        lines += [
            f"Monitor {name}({', '.join(cm.monitor.arguments)}):",
            f"    {doc_formula(builder.show(cm.normal))}",
            f"  Q({name}) = {doc_formula(builder.show(cm.robustness))}",
            "",
        ]
    for name, reward in compiled.rewards.items():
        unscaled = reward.safety == compiled.monitors[reward.monitor].robustness
        safety = f"Q({reward.monitor})" if unscaled else doc_formula(builder.show(reward.safety))
        lines += [
            f"Reward {name} ({reward.kind}, monitor {reward.monitor}): {reward.formula}",
            f"  R_S = {safety}",
            "",
        ]
    for s in scalings:
        lines += [f"Scaling {s['text']}", f"  Def. 4: {s['status']}", ""]
    lines += [
        "A NaN or infinite argument, or an atom, subterm or scaling function that evaluates "
        "to NaN or infinity, raises ValueError naming the function and the culprit (and "
        "the row, for batch functions); so does a reward that would be infinite."
    ]
    return "\n".join(lines)
