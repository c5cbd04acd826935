"""Pass 7, emit: a `Compiled` model -> the source of a standalone numba reward module.

Entry point: `module_source(compiled)`. The module's layout lives in the jinja2 template
`dlreward/templates/module.py.j2`; this file fills it from the module model (`families`: one
family per robustness tree, its straight-line statements and public functions), the llvmlite
kernels of large monitors (`large_families`) and the scaling functions.

**Names.** Arguments and parameters are printed under their Python names (`names.python_name`);
everything the emitter invents starts with `_`, so no `.mx` name can collide with it. Public
names are checked for collisions by `names.public_names` before anything is emitted.

The output is checked before it is returned (`verify.check_module`): it parses, every identifier
in it is one the emitter allocated, user text occurs only inside string literals, and it imports
and runs with numba replaced by plain Python.
"""

from __future__ import annotations

from typing import Optional

import jinja2

from . import ast, toolchain
from .driver import Compiled
from .families import ModuleBuilder, doc_formula, share_atom_blocks, share_identical
from .large_families import LLVM_ATOMS, attach_llvm
from .names import monitor_functions, public_names, python_name, reward_functions
from .printing import Condition, PythonPrinter, show
from .resolve import free_symbols
from .verify import check_module
from .version import COMPILER_VERSION


# ---------------------------------------------------------------- scalings


def parameters_of_scaling(function: ast.ScalingFunction, model) -> tuple:
    used = set()
    for piece in function.pieces:
        for part in (piece.value, piece.condition):
            if part is not None:
                used |= {name for name, kind in free_symbols(part) if kind is None}
    return tuple(p for p in model.parameters if p in used)


def _scaling_lines(function: ast.ScalingFunction, printer: PythonPrinter) -> list:
    """The body of a piecewise scaling function: the first case whose condition holds."""
    lines = []
    for piece in function.pieces:
        value = printer.doprint(piece.value)
        if piece.condition is None:
            lines.append(f"return {value}")
        else:
            lines.append(f"if {_condition(piece.condition, printer)}:")
            lines.append(f"    return {value}")
    return lines


def _condition(formula, printer: PythonPrinter) -> str:
    """A scaling function's case condition (as written, unnormalised) as a Python Boolean."""
    return Condition(printer).walk(formula)


def scaling_text(function: ast.ScalingFunction) -> str:
    cases = [f"{show(p.value)} if {show(p.condition)}" if p.condition is not None
             else f"{show(p.value)} otherwise" for p in function.pieces]
    return f"{function.name}({function.variable}) = " + ", ".join(cases)


# ------------------------------------------------------------------- module


def namespace_of(model) -> dict:
    """.mx name -> Python name for every argument and parameter of the model."""
    namespace = {}
    for monitor in model.monitors.values():
        for argument in monitor.arguments:
            namespace[argument] = python_name(argument)
    for name in model.parameters:
        namespace[name] = python_name(name)
    for function in model.scalings.values():
        namespace[function.variable] = python_name(function.variable)
    return namespace


def template_environment() -> jinja2.Environment:
    environment = jinja2.Environment(
        loader=jinja2.PackageLoader("dlreward", "templates"), undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True, autoescape=False)
    environment.filters["repr"] = repr
    environment.filters["docstring"] = docstring
    environment.filters["comment"] = comment
    environment.filters["zip"] = lambda first, second: list(zip(first, second))
    environment.filters["floats"] = float_literal
    environment.globals["toolchain"] = toolchain.header_line()
    return environment


def module_source(compiled: Compiled, llvm_atoms: Optional[int] = LLVM_ATOMS) -> str:
    """The generated numba module's source text (deterministic: same input, same bytes),
    checked by `verify.check_module` before it is returned (`emit_arrays` writes the JAX and
    PyTorch ones). `llvm_atoms`: the families of a monitor with at least this many atoms are
    compiled with llvmlite (`attach_llvm`; 0 for every family, None for none)."""
    context = module_context(compiled, llvm_atoms)
    source = template_environment().get_template("module.py.j2").render(**context)
    check_module(source, context, compiled)
    return source


def module_context(compiled: Compiled, llvm_atoms: Optional[int] = LLVM_ATOMS) -> dict:
    """Everything the module template needs."""
    model = compiled.model
    public_names(model)  # refuse colliding declarations before anything is written
    namespace = namespace_of(model)
    scaling_parameters = {name: parameters_of_scaling(f, model)
                          for name, f in model.scalings.items()}
    builder = ModuleBuilder(compiled, namespace, scaling_parameters, llvm_atoms=llvm_atoms)
    for name, cm in compiled.monitors.items():
        builder.monitor(name, cm)
    for name, safety in compiled.safeties.items():
        builder.safety(name, safety)
    for name, reward in compiled.rewards.items():
        builder.reward(name, reward)
    share_identical(builder.functions)
    for index, family in enumerate(builder.families.values()):
        if family.large:
            attach_llvm(compiled, family, index, builder)
    share_atom_blocks(builder.families.values())
    scalings = []
    for name, function in model.scalings.items():
        names = dict(namespace)
        names[function.variable] = "_r"
        printer = PythonPrinter(names, model.tolerance, scaling_parameters)
        obligation = compiled.obligations.get(name)
        scalings.append(dict(
            name=name, public=python_name(name),
            parameters=tuple(namespace[p] for p in scaling_parameters[name]),
            defaults=tuple(model.parameters[p] for p in scaling_parameters[name]),
            lines=_scaling_lines(function, printer), text=scaling_text(function),
            status=obligation.status if obligation else "not checked"))
    parameters = {namespace[name]: value for name, value in model.parameters.items()}
    return dict(
        version=COMPILER_VERSION, source_name=compiled.source_name,
        sha256=compiled.source_sha256, doc=module_doc(compiled, builder, scalings),
        tables=module_tables(compiled, builder, namespace, scalings),
        parameters=parameters, scalings=scalings,
        families=list(builder.families.values()), functions=builder.functions,
        llvm=any(f.llvm for f in builder.families.values()))


def module_tables(compiled: Compiled, builder: ModuleBuilder, namespace: dict, scalings,
            numba: bool = True) -> list:
    """(name, Python literal) of the module's descriptive tables, in order."""
    model = compiled.model
    monitors = {}
    for name, cm in compiled.monitors.items():
        m = cm.monitor
        monitors[name] = {
            "arguments": m.arguments,
            "python_arguments": tuple(namespace[a] for a in m.arguments),
            "pre_state": m.pre, "post_state": tuple(v + "post" for v in m.post),
            "witnesses": tuple(f"{v}post_{i}" for v, i in m.witnesses),
            "constants": m.constants, "parameters": m.parameters, "atoms": m.atoms,
            "formula": builder.show(cm.normal),
            "functions": {role: python_name(f) for role, f in monitor_functions(name).items()
                          if role != "components" or numba},
        }
        family = builder.families[(name, cm.robustness)]
        if numba:
            monitors[name]["components"] = tuple(family.component_texts)
    rewards = {}
    by_name = {f.name: f for f in builder.functions}
    for name, reward in compiled.rewards.items():
        functions = {role: python_name(f) for role, f in
                     reward_functions(name, reward.kind).items()}
        rewards[name] = {"kind": reward.kind, "monitor": reward.monitor,
                         "delta": reward.delta, "gamma": reward.gamma,
                         "arguments": by_name[functions["reward"]].arguments,
                         "functions": functions}
    safeties = {name: s.monitor for name, s in compiled.safeties.items()}
    python_names = {name: python_name(name) for name in
                    list(namespace) + list(model.monitors) + list(model.safeties)
                    + list(model.rewards) + list(model.scalings)}
    tables = [("COMPILER_VERSION", COMPILER_VERSION), ("SOURCE", compiled.source_name),
              ("SOURCE_SHA256", compiled.source_sha256),
              ("STATE", tuple(model.state)),
              ("PARAMETERS", dict(model.parameters)), ("TOLERANCE", model.tolerance),
              ("MONITORS", monitors), ("SAFETY_REWARDS", safeties), ("REWARDS", rewards),
              ("SCALINGS", {s["name"]: {"definition": s["text"], "def4": s["status"]}
                            for s in scalings}),
              ("PYTHON_NAMES", python_names)]
    tables += [(python_name(f"{name}_ATOMS"), cm.monitor.atoms)
               for name, cm in compiled.monitors.items()]
    return [(name, _literal(value)) for name, value in tables]


def _literal(value) -> str:
    """A Python literal for tables: dicts one entry per line, everything else `repr`."""
    if isinstance(value, dict) and value and any(isinstance(v, dict) for v in value.values()):
        inner = ",\n".join(f"    {k!r}: {_literal(v)}" for k, v in value.items())
        return "{\n" + inner + ",\n}"
    return repr(value)


def module_doc(compiled: Compiled, builder: ModuleBuilder, scalings) -> str:
    model = compiled.model
    large = [f.monitor for f in builder.families.values() if f.llvm]
    needs = ("Needs only numpy and numba." if not large else
             "Needs only numpy, numba and llvmlite (numba's code generator, which compiles the "
             f"functions of {', '.join(dict.fromkeys(large))} from the LLVM IR embedded below, "
             "as vector code, on their first call).")
    lines = [f"Reward functions compiled from {compiled.source_name}.", "",
             f"{needs} Every function takes the monitor's arguments in this "
             "order: pre-state variables (s0), post-state variables (s1, `xpost`), witnesses "
             "(`xpost_0`), free constants (`A()` without `param`), then the extra arguments a "
             "reward names. Scalar functions take floats and use the parameter values below; "
             "`*_row` functions take one float64 array of those values; `*_batch` functions "
             "take 1-D arrays of N states (scalars broadcast) and accept the parameters as "
             "keywords.", ""]
    if model.parameters:
        lines.append("Parameters (defaults):")
        lines += [f"    {name} = {value!r}" for name, value in model.parameters.items()]
        lines.append("")
    if model.tolerance:
        lines += [f"Equality tolerance: {model.tolerance!r} (θ = 0 holds when |θ| <= "
                  "tolerance; verdict and Q agree).", ""]
    for name, cm in compiled.monitors.items():
        lines += [f"Monitor {name}({', '.join(cm.monitor.arguments)}):",
                  f"    {doc_formula(builder.show(cm.normal))}",
                  f"  Q({name}) = {doc_formula(builder.show(cm.robustness))}", ""]
    for name, reward in compiled.rewards.items():
        unscaled = reward.safety == compiled.monitors[reward.monitor].robustness
        safety = f"Q({reward.monitor})" if unscaled else doc_formula(builder.show(reward.safety))
        lines += [f"Reward {name} ({reward.kind}, monitor {reward.monitor}): {reward.formula}",
                  f"  R_S = {safety}", ""]
    for s in scalings:
        lines += [f"Scaling {s['text']}", f"  Def. 4: {s['status']}", ""]
    lines += ["A NaN or infinite argument, or an atom, subterm or scaling function that evaluates "
              "to NaN or infinity, raises ValueError naming the function and the culprit (and "
              "the row, for batch functions); so does a reward that would be infinite."]
    return "\n".join(lines)


def docstring(text: str) -> str:
    """A triple-quoted literal whose value is `text`; nothing in `text` can end it.

    Backslashes and double quotes are escaped, line feeds kept, every other character that is
    not printable (control characters, line separators, lone surrogates) written as an escape.
    """
    out = []
    for char in text:
        if char == "\\":
            out.append("\\\\")
        elif char == '"':
            out.append('\\"')
        elif char == "\n" or char.isprintable():
            out.append(char)
        else:
            out.append(char.encode("unicode_escape", "backslashreplace").decode("ascii"))
    return '"""' + "".join(out) + '"""'


def float_literal(value) -> str:
    """A (nested) list of floats as a Python literal, with `math.inf` for infinities."""
    if isinstance(value, (list, tuple)):
        inner = ", ".join(float_literal(v) for v in value)
        return f"({inner},)" if isinstance(value, tuple) and len(value) == 1 else (
            f"({inner})" if isinstance(value, tuple) else f"[{inner}]")
    value = float(value)
    if value != value:
        return "math.nan"
    if value in (float("inf"), float("-inf")):
        return "math.inf" if value > 0 else "-math.inf"
    return repr(value)


def comment(text: str) -> str:
    """Text for a `#` comment: `repr`-quoted, so that no line break can end the comment."""
    return ascii(text)
