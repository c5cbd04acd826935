"""The numba back end, the default target: a standalone module of scalar, `_row` and `_batch`
functions (`emit`, template `module.py.j2`, checked by `verify.check_module`). The families of
a monitor of `llvm.attach.LLVM_ATOMS` atoms or more go through the LLVM back end, wired in
here: the emitter itself knows nothing of it."""

from __future__ import annotations

from ...driver import Compiled
from .. import BackEnd, register
from ..llvm.attach import LARGE_FAMILIES, LLVM_ATOMS, LargeFamilies
from .emit import render_module


def module_source(compiled: Compiled, llvm_atoms: int | None = LLVM_ATOMS) -> str:
    """The numba module of `compiled`. `llvm_atoms`: the families of a monitor with at least
    this many atoms are compiled with llvmlite (0 for every family, None for none)."""
    large = (
        None
        if llvm_atoms is None
        else (LARGE_FAMILIES if llvm_atoms == LLVM_ATOMS else LargeFamilies(llvm_atoms))
    )
    return render_module(compiled, large)


BACK_END = BackEnd(
    "numba",
    "scalar, _row and _batch functions, jitted by numba (the default)",
    module_source,
    needs=("numba",),
)
register(BACK_END)
