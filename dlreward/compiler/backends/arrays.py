"""Pass 7, emit, for the array targets: a `Compiled` model -> a JAX or a PyTorch module.

Entry point: `array_module_source(compiled, target)` with target "jax" or "torch". The same
families, functions and names as the numba module (`families.py`), written by an `ArrayPrinter`
instead of the scalar one, into `templates/module_array.py.j2`:

* **JAX**: pure `jax.numpy` functions, safe under `jit`, `vmap` and `grad`; parameters are
  keyword arguments, so they can be traced. JAX cannot raise inside `jit`, so nothing raises:
  every function has a `_checked` twin returning `(value, valid)`, where `valid` says that the
  arguments and every checked subterm were finite (what makes the numba module raise).
* **PyTorch**: functions of tensors of any device and dtype (float32 or float64), broadcast over
  a batch dimension. They raise ValueError like the numba module (naming the first bad row and
  the culprit) unless called with `check=False`, which saves the device synchronisation.

Scaling functions are piecewise: each case is evaluated on an input moved to a point of its own
region where it is not selected, so that no unselected case can put a NaN into a gradient
(`jnp.where`'s well-known trap: `1/r` at r = 0 behind `r > 0`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from ..driver import Compiled
from ..language import ast
from ..language.resolve import Model
from ..language.terms import float_value
from ..rendering import template_environment
from ..version import COMPILER_VERSION
from .header import module_doc, module_tables, namespace_of, parameters_of_scaling, scaling_text
from .model import Dialect, Family, ModuleBuilder, Namespace, ScalingParameters, chunked
from .names import public_names, python_name
from .python_printer import ArrayPrinter, Condition, balanced
from .verify import Context, check_array_module

SAFE_CANDIDATES = (
    1.0,
    -1.0,
    0.5,
    -0.5,
    2.0,
    -2.0,
    10.0,
    -10.0,
    0.1,
    -0.1,
    100.0,
    -100.0,
    1e-3,
    -1e-3,
)


class ArrayDialect(Dialect):
    """How a function's result is written over arrays; each array back end (`jax/`, `torch/`)
    names its printer, its library alias, its negative part and a note for the docstring."""

    name = ""
    printer: type[ArrayPrinter] = ArrayPrinter  # each back end names its own
    valid = "_valid"
    lib = ""
    note = ""

    @classmethod
    def select(cls, condition: str, then: str, otherwise: str) -> str:
        return f"{cls.lib}.where({condition}, {then}, {otherwise})"

    @staticmethod
    def negative_part(value: str) -> str:
        raise NotImplementedError


def array_module_source(compiled: Compiled, dialect: type[ArrayDialect]) -> str:
    """The generated module of an array back end (`dialect`: its `ArrayDialect`), checked by
    `verify.check_array_module`."""
    context = array_module_context(compiled, dialect)
    source = template_environment().get_template("module_array.py.j2").render(**context)
    check_array_module(source, context)
    return source


def array_module_context(compiled: Compiled, dialect: type[ArrayDialect]) -> Context:
    model = compiled.model
    public_names(model)
    namespace = namespace_of(model)
    target = dialect.name
    scaling_parameters = {
        name: parameters_of_scaling(f, model) for name, f in model.scalings.items()
    }
    builder = ModuleBuilder(compiled, namespace, scaling_parameters, dialect)
    for name, cm in compiled.monitors.items():
        builder.monitor(name, cm)
    for name, safety in compiled.safeties.items():
        builder.safety(name, safety)
    for name, reward in compiled.rewards.items():
        builder.reward(name, reward)
    constant = dialect.printer(namespace).constant
    validity = {family.name: _validity(family, constant) for family in builder.families.values()}
    scalings = [
        _scaling(name, function, model, namespace, scaling_parameters, dialect)
        for name, function in model.scalings.items()
    ]
    for scaling in scalings:
        obligation = compiled.obligations.get(scaling["name"])
        scaling["status"] = obligation.status if obligation else "not checked"
    parameters = {namespace[name]: value for name, value in model.parameters.items()}
    return dict(
        target=target,
        lib=dialect.lib,
        version=COMPILER_VERSION,
        source_name=compiled.source_name,
        sha256=compiled.source_sha256,
        doc=module_doc(compiled, builder, scalings).replace(
            "Needs only numpy and numba.", f"Needs only numpy and {target}."
        )
        + dialect.note,
        tables=module_tables(compiled, builder, namespace, scalings, numba=False),
        parameters=parameters,
        scalings=scalings,
        families=list(builder.families.values()),
        validity=validity,
        functions=builder.functions,
    )


def _validity(family: Family, constant: Callable[[ast.Node], bool]) -> list[str]:
    """`_valid = _finite(a) & ...`: every argument and checked subterm of `family` finite (a
    constant subterm broadcast to the batch, `_zero + c`)."""
    checked = [
        f"(_zero + {s.target})" if constant(s.node) else s.target
        for s in family.statements
        if s.check is not None and s.node is not None
    ]
    return chunked(
        "_valid", [f"_finite({n})" for n in list(family.arguments) + checked], "&", "_true"
    )


# ----------------------------------------------------------------- scaling functions


def _scaling(
    name: str,
    function: ast.ScalingFunction,
    model: Model,
    namespace: Namespace,
    scaling_parameters: ScalingParameters,
    dialect: type[ArrayDialect],
) -> dict[str, Any]:
    """A piecewise scaling function, elementwise, each case on a safe input."""
    parameters = scaling_parameters[name]
    lines: list[str] = []
    selected_before: str | None = None
    results: list[int] = []
    for index, piece in enumerate(function.pieces):
        names = dict(namespace)
        names[function.variable] = "_r"
        printer = dialect.printer(names, model.tolerance, scaling_parameters)
        if piece.condition is None:
            condition = "_true" if selected_before is None else f"~{selected_before}"
        else:
            own = _condition(piece.condition, printer)
            condition = own if selected_before is None else f"(~{selected_before} & {own})"
        lines.append(f"_c{index} = _zero_bool | {condition}")
        selected_before = (
            f"_c{index}" if selected_before is None else f"({selected_before} | _c{index})"
        )
        safe = _safe_point(function, index, model.parameters)
        lines.append(f"_r{index} = {dialect.lib}.where(_c{index}, _r, {safe!r})")
        names[function.variable] = f"_r{index}"
        value_printer = dialect.printer(names, model.tolerance, scaling_parameters)
        lines.append(f"_p{index} = _zero + {value_printer.doprint(piece.value)}")
        results.append(index)
    expression = f"_p{results[-1]}"
    for index in reversed(results[:-1]):
        expression = f"{dialect.lib}.where(_c{index}, _p{index}, {expression})"
    lines.append(f"return {expression}")
    return dict(
        name=name,
        public=python_name(name),
        parameters=tuple(namespace[p] for p in parameters),
        defaults=tuple(model.parameters[p] for p in parameters),
        lines=lines,
        text=scaling_text(function),
        status="",
    )


def _condition(formula: ast.Formula, printer: ArrayPrinter) -> str:
    """A case condition (as written) elementwise: comparisons of arrays, `&`, `|`, `~`."""
    return ArrayCondition(printer).walk(formula)


class ArrayCondition(Condition):
    """`python_printer.Condition` spelt for arrays: elementwise comparisons and `&`, `|`, `~`."""

    printer: ArrayPrinter

    def __init__(self, printer: ArrayPrinter) -> None:
        super().__init__(printer)

    def walk_Compare(self, node: ast.Compare, results: Sequence[str]) -> str:
        op = {"=": "=="}.get(node.op, node.op)
        left = self.printer.array(self.printer.fold(node.left), node.left)
        return f"({left} {op} {self.printer.doprint(node.right)})"

    def walk_Truth(self, node: ast.Truth, results: Sequence[str]) -> str:
        return "_true" if node.value else "_false"

    def walk_Not(self, node: ast.Not, results: Sequence[str]) -> str:
        return f"~{results[0]}"

    def walk_Implies(self, node: ast.Implies, results: Sequence[str]) -> str:
        return f"(~{results[0]} | {results[1]})"

    def walk_Iff(self, node: ast.Iff, results: Sequence[str]) -> str:
        return f"({results[0]} == {results[1]})"

    def walk_And(self, node: ast.And, results: Sequence[str]) -> str:
        return "(" + balanced("&", list(results)) + ")"

    def walk_Or(self, node: ast.Or, results: Sequence[str]) -> str:
        return "(" + balanced("|", list(results)) + ")"


def _safe_point(
    function: ast.ScalingFunction, index: int, parameters: Mapping[str, float]
) -> float:
    """A point where case `index` applies and its value is finite nearby: what the case is
    evaluated at where it is not selected."""
    piece = function.pieces[index]

    def finite_around(r: float) -> bool:
        try:
            values = [
                float_value(piece.value, parameters, {function.variable: x})
                for x in (r, r * (1 + 1e-6), r * (1 - 1e-6))
            ]
        except (KeyError, ArithmeticError, ValueError):
            return False
        return all(math.isfinite(v) for v in values)

    from ..passes.obligations import case_at

    for r in SAFE_CANDIDATES:
        if case_at(function, r, parameters) is piece and finite_around(r):
            return r
    for r in SAFE_CANDIDATES:
        if finite_around(r):
            return r
    return 1.0


__all__ = ["array_module_source", "ArrayDialect"]
