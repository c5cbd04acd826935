"""The LLVM back end for large monitors: the llvmlite kernels of a family, embedded in the
generated numba module.

Entry point: `LARGE_FAMILIES` (`LargeFamilies`), which the numba back end hands its emitter:
the atom count from which a monitor's families come here (`LLVM_ATOMS`), `attach_llvm(compiled,
family, index, builder)` for each of them, and the checks of their kernels (`check.py`).

**Large families.** numba's compile time grows with a family (about 0.1 s per atom), so the
families of a monitor with at least `LLVM_ATOMS` atoms go through llvmlite instead
(`attach_llvm`): `emit_llvm.emit_drivers` lowers the family once into vector IR drivers (the
outputs a function reads, `LLVM_DRIVERS`, and the checksum), the module embeds that IR and
compiles it on first use; its scalar, row and batch functions keep the numba functions'
signatures, results and messages (the cold check runs as plain Python on numpy float64, its
statements printed by `printing.CheckPrinter`). Smaller families stay numba's.
"""

from __future__ import annotations

import base64
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ...driver import Compiled
from ..model import Family, Function, ModuleBuilder, build_family
from . import check as kernel_check
from . import emit as emit_llvm

LLVM_ATOMS = 64  # a monitor of this many atoms or more: its families go through llvmlite
# (README "Large monitors": numba needs about 9 s to make a 64-atom monitor callable, llvmlite
# about 1 s, and the batch functions are as fast as numba's there, faster above)
IR_LINE = 96  # characters per line of a family's embedded (compressed) IR


# The llvmlite drivers a large family may have: name -> the outputs before the checksum, as
# (role, walk, which tree: the monitor's normal formula or the family's tree), and the
# variables a function reads from them.
LLVM_DRIVERS = {
    "values": ((("verdict", "verdict", "normal"), ("q", "q", "tree")), "_verdict, _q, _c"),
    "robustness": ((("q", "q", "tree"),), "_q, _c"),
    "verdict": ((("verdict", "verdict", "normal"),), "_verdict, _c"),
    "deciding": ((("atom", "deciding", "tree"),), "_atom, _c"),
}
_LLVM_KINDS = {"verdict": "b", "q": "f", "atom": "i"}


def llvm_driver(function: Function) -> str:
    """The driver a function of a large family reads: the fewest outputs it needs."""
    if function.deciding:
        return "deciding"
    reads = function.value + " " + function.array_value
    verdict, q = "_verdict" in reads, "_q" in reads
    return "values" if verdict and q else "robustness" if q else "verdict"


def attach_llvm(compiled: Compiled, family: Family, index: int, builder: ModuleBuilder) -> None:
    """Give a large family its llvmlite kernels (`emit_llvm.emit_drivers`), all in one LLVM
    module whose IR the generated module embeds (zlib-compressed, base64) and compiles on the
    first call of a function of the family (or reads back from its object cache): for every
    row, the outputs one of `LLVM_DRIVERS` names (verdict as i8, Q or R_S, deciding atom) and
    the checksum, for the drivers the family's functions read (`llvm_driver`); a monitor's
    own family also gets `components` (Q of each top-level disjunct and conjunct, then the
    checksum).

    A family the LLVM back end cannot lower (`Unsupported`) stays numba's: its statements are
    printed again for numba (the large family's printer spells the cold check for numpy)."""
    cm = compiled.monitors[family.monitor]
    assert family.tree is not None  # set by `build_family`
    prefix = f"dlreward_f{index}"
    trees = {"normal": cm.normal, "tree": family.tree}
    used = {}
    for function in builder.functions:
        if function.family is family and not function.shared:
            function.driver = llvm_driver(function)
            used[function.driver] = True
    names = [name for name in LLVM_DRIVERS if name in used]
    drivers: dict[str, emit_llvm.Wanted] = {
        f"{prefix}_{name}": [
            (role, walk, trees[tree]) for role, walk, tree in LLVM_DRIVERS[name][0]
        ]
        for name in names
    }
    if family.deciding:
        drivers[f"{prefix}_components"] = [
            (f"k{k}", "q", q) for k, q in enumerate(family.component_trees)
        ]
    width = emit_llvm.WIDE  # not the host's choice (`default_width`): the module's bytes
    # must not depend on where it was compiled; without AVX-512 LLVM splits each vector in two
    try:
        text, programs = emit_llvm.emit_drivers(
            compiled, family.monitor, family.tree, drivers, width
        )
    except emit_llvm.Unsupported:
        numba = build_family(
            family.name,
            family.owner,
            cm,
            family.tree,
            compiled.model,
            builder.namespace,
            builder.scaling_parameters,
            builder.dialect,
        )
        for name in (
            "statements",
            "verdict",
            "value",
            "atom_lines",
            "atom",
            "components",
            "checksum_lines",
            "atom_statements",
            "atom_checksum",
        ):
            setattr(family, name, getattr(numba, name))
        family.large = False
        return
    packed = base64.b64encode(zlib.compress(text.encode("ascii"), 1)).decode("ascii")
    listed = []
    for name in names:
        kinds = "".join(_LLVM_KINDS[role] for role, _, _ in LLVM_DRIVERS[name][0]) + "f"
        listed.append(
            dict(
                name=name,
                symbol=f"{prefix}_{name}",
                kinds=kinds,
                unpack=LLVM_DRIVERS[name][1],
                dtypes="("
                + "".join(
                    {"b": "_np.bool_, ", "f": "_np.float64, ", "i": "_np.int64, "}[k] for k in kinds
                )
                + ")",
                convert=", ".join(
                    f"_bool(_v[{k}])" if kind == "b" else f"_v[{k}]" for k, kind in enumerate(kinds)
                ),
            )
        )
    family.llvm = dict(
        variable=f"{family.name}_llvm",
        symbols=tuple(drivers),
        drivers=listed,
        unpack={name: LLVM_DRIVERS[name][1] for name in names},
        lines=[packed[i : i + IR_LINE] for i in range(0, len(packed), IR_LINE)],
        components=f"{prefix}_components" if family.deciding else "",
        count=len(family.component_trees),
        width=width,
        text=text,
        programs=programs,
    )  # for the self-check (`verify`), not the template


@dataclass(frozen=True)
class LargeFamilies:
    """What the numba emitter is given for monitors of many atoms: from how many atoms
    (`atoms`; 0 for every monitor), how a family gets its kernels (`attach`), the names the
    template's llvmlite path adds (`template_names`), the check of their IR (`check`) and the
    loader that interprets them in the compiler's own check (`loader`)."""

    atoms: int
    attach: Callable[[Compiled, Family, int, ModuleBuilder], None] = attach_llvm
    template_names: frozenset[str] = kernel_check.LLVM_TEMPLATE_NAMES
    check: Callable[[dict[str, Any]], None] = kernel_check.check_ir
    loader: Callable[[dict[str, Any]], Any] = kernel_check.interpreting_loader


LARGE_FAMILIES = LargeFamilies(LLVM_ATOMS)
