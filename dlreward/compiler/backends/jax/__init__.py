"""The JAX back end: pure `jax.numpy` functions, safe under `jit`, `vmap` and `grad`; every
function has a `_checked` twin returning `(value, valid)`, since nothing raises inside `jit`
(the array emitter `../arrays.py`, template `module_array.py.j2`)."""

from __future__ import annotations

from functools import partial

from .. import BackEnd, register
from ..arrays import ArrayDialect, array_module_source
from ..python_printer import ArrayPrinter


class JaxPrinter(ArrayPrinter):
    """jax.numpy, pure functions: safe under `jit`, `vmap` and `grad`."""

    LIB = "_jnp"


class JaxDialect(ArrayDialect):
    name = "jax"
    printer = JaxPrinter
    lib = "_jnp"
    note = (
        "\n\nJAX target: pure jax.numpy functions, safe under jit, vmap and grad; "
        "parameters are keyword arguments (traceable). Nothing raises inside jit: each "
        "function NAME has a NAME_checked twin returning (value, valid), valid being False "
        "where the numba module would raise. Enable jax_enable_x64 for float64."
    )

    @staticmethod
    def negative_part(value: str) -> str:
        return f"_jnp.minimum({value}, 0.0)"


BACK_END = BackEnd(
    "jax",
    "pure jax.numpy functions (jit, vmap, grad)",
    partial(array_module_source, dialect=JaxDialect),
    needs=("jax",),
)
register(BACK_END)
