"""The numba back end's emitter: a `Compiled` model -> the source of a standalone numba reward
module.

Entry point: `render_module(compiled, large)`; the back end (`numba/__init__.py`) calls it with
the LLVM back end's `large` families (`llvm/attach.py`), which this file never imports: without
them every family is numba's. The module's layout lives in the jinja2 template
`dlreward/templates/module.py.j2`; this file fills it from the module model (`model`: one
family per robustness tree, its straight-line statements and public functions), the header
(`header`: docstring and tables), the large families' kernels and the scaling functions.

**Names.** Arguments and parameters are printed under their Python names (`names.python_name`);
everything the emitter invents starts with `_`, so no `.mx` name can collide with it. Public
names are checked for collisions by `names.public_names` before anything is emitted.

The output is checked before it is returned (`verify.check_module`): it parses, every identifier
in it is one the emitter allocated, user text occurs only inside string literals, and it imports
and runs with numba replaced by plain Python.
"""

from __future__ import annotations

from typing import Any, Protocol

from ...driver import Compiled
from ...language import ast
from ...rendering import template_environment
from ...version import COMPILER_VERSION
from ..header import module_doc, module_tables, namespace_of, parameters_of_scaling, scaling_text
from ..model import Family, ModuleBuilder, share_atom_blocks, share_identical
from ..names import public_names, python_name
from ..python_printer import Condition, PythonPrinter
from ..verify import Context, check_module


class LargePath(Protocol):
    """How the families of monitors of many atoms are compiled instead of by numba
    (`llvm.attach.LargeFamilies`; the emitter knows no more of it than this)."""

    @property
    def atoms(self) -> int:
        """From how many atoms a monitor's families take this path."""
        ...

    @property
    def template_names(self) -> frozenset[str]:
        """The names the template's code for them adds."""
        ...

    def attach(
        self, compiled: Compiled, family: Family, index: int, builder: ModuleBuilder
    ) -> None:
        """Give `family` its kernels (or leave it numba's)."""

    def check(self, context: Context) -> None:
        """Check the kernels of a rendered module."""

    def loader(self, context: Context) -> Any:
        """What loads the kernels in the compiler's own check of the module."""


# ---------------------------------------------------------------- scalings


def _scaling_lines(function: ast.ScalingFunction, printer: PythonPrinter) -> list[str]:
    """The body of a piecewise scaling function: the first case whose condition holds."""
    lines: list[str] = []
    for piece in function.pieces:
        value = printer.doprint(piece.value)
        if piece.condition is None:
            lines.append(f"return {value}")
        else:
            lines.append(f"if {_condition(piece.condition, printer)}:")
            lines.append(f"    return {value}")
    return lines


def _condition(formula: ast.Formula, printer: PythonPrinter) -> str:
    """A scaling function's case condition (as written, unnormalised) as a Python Boolean."""
    return Condition(printer).walk(formula)


# ------------------------------------------------------------------- module


def render_module(compiled: Compiled, large: LargePath | None = None) -> str:
    """The generated numba module's source text (deterministic: same input, same bytes),
    checked by `verify.check_module` before it is returned. `large`: how the families of
    monitors of many atoms are compiled instead (`llvm.attach.LargeFamilies`: the atom count,
    the attaching and the checks of its kernels), None for numba everywhere."""
    context = module_context(compiled, large)
    source = template_environment().get_template("module.py.j2").render(**context)
    check_module(source, context, compiled)
    return source


def module_context(compiled: Compiled, large: LargePath | None = None) -> Context:
    """Everything the module template needs."""
    model = compiled.model
    public_names(model)  # refuse colliding declarations before anything is written
    namespace = namespace_of(model)
    scaling_parameters = {
        name: parameters_of_scaling(f, model) for name, f in model.scalings.items()
    }
    builder = ModuleBuilder(
        compiled,
        namespace,
        scaling_parameters,
        llvm_atoms=large.atoms if large is not None else None,
    )
    for name, cm in compiled.monitors.items():
        builder.monitor(name, cm)
    for name, safety in compiled.safeties.items():
        builder.safety(name, safety)
    for name, reward in compiled.rewards.items():
        builder.reward(name, reward)
    share_identical(builder.functions)
    for index, family in enumerate(builder.families.values()):
        if family.large:
            assert large is not None  # a family is large only where `large` says
            large.attach(compiled, family, index, builder)
    share_atom_blocks(builder.families.values())
    scalings: list[dict[str, Any]] = []
    for name, function in model.scalings.items():
        names = dict(namespace)
        names[function.variable] = "_r"
        printer = PythonPrinter(names, model.tolerance, scaling_parameters)
        obligation = compiled.obligations.get(name)
        scalings.append(
            dict(
                name=name,
                public=python_name(name),
                parameters=tuple(namespace[p] for p in scaling_parameters[name]),
                defaults=tuple(model.parameters[p] for p in scaling_parameters[name]),
                lines=_scaling_lines(function, printer),
                text=scaling_text(function),
                status=obligation.status if obligation else "not checked",
            )
        )
    parameters = {namespace[name]: value for name, value in model.parameters.items()}
    return dict(
        version=COMPILER_VERSION,
        source_name=compiled.source_name,
        sha256=compiled.source_sha256,
        doc=module_doc(compiled, builder, scalings),
        tables=module_tables(compiled, builder, namespace, scalings),
        parameters=parameters,
        scalings=scalings,
        families=list(builder.families.values()),
        functions=builder.functions,
        llvm=large if any(f.llvm for f in builder.families.values()) else None,
    )
