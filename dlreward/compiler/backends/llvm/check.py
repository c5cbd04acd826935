"""The compiler's own check of a module's large families (`verify.check_module` runs it where
a module has them): every family's LLVM module parses and passes LLVM's verifier, and the
module runs with kernels that interpret each driver's program over numpy arrays instead of
compiled machine code, as numba's functions run as plain Python there."""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from ...errors import CompilerBug
from ..verify import Context
from .emit import LoweredFamily, interpret

if TYPE_CHECKING:
    import numpy

# a driver's stand-in: (column pointers, parameter pointer, rows, output pointers) -> 0
Kernel = Callable[[Any, Any, int, Any], int]

# What the template's llvmlite path adds (`large_families.attach_llvm`): allowed only in a module
# that has a family compiled that way.
LLVM_TEMPLATE_NAMES = frozenset(
    """
CFUNCTYPE IndexError OSError Target _IndexError _LLVM_ENGINES _OSError _bool _finite_float
_llvm_buffers _llvm_directory _llvm_load _llvm_row _llvm_run _open _repr _rows _str _v add
addressof append b64decode base base64 binding bool buffer buffers c_double c_int64 c_int8
c_void_p call count count_nonzero cpu create_mcjit_compiler create_target_machine ctypes d data
data_layout decode decompress dirname dtypes encode engine environ errstate expanduser family
features finalize_object flatten from_default_triple get get_function_address
get_host_cpu_features get_host_cpu_name getpid given handle hashlib hexdigest
initialize_native_asmprinter initialize_native_target k kernels key kinds llvm
llvm_version_info llvmlite.binding machine makedirs module o open os outputs parse_assembly
partial path places pointers pool pop prototype replace repr s set_object_cache setdefault
sha256 store stored str stream symbol target_data text triple types where write zlib power
W_OK abspath access configured here
""".split()
)  # `power`: `_np.power` in a check


def check_ir(context: Context) -> None:
    """Every large family's LLVM module parses and passes LLVM's verifier."""
    import llvmlite.binding as llvm

    for family in context["families"]:
        if family.llvm:
            try:
                llvm.parse_assembly(family.llvm["text"]).verify()
            except RuntimeError as error:
                raise CompilerBug(f"the LLVM IR of {family.owner} is not valid: {error}") from None


def interpreting_loader(context: Context) -> Callable[[dict[str, Any]], dict[str, Kernel]]:
    """A stand-in for the module's `_llvm_load`: kernels that interpret each driver's program
    over numpy arrays (`emit.interpret`) instead of compiling it, as numba's functions
    run as plain Python here; called with the addresses the module passes to the real ones."""
    import numpy

    programs: dict[str, LoweredFamily] = {}
    for family in context["families"]:
        if family.llvm:
            programs.update(family.llvm["programs"])
    dtypes = {"f": numpy.float64, "b": numpy.int8, "i": numpy.int64}
    memo: dict[tuple[Any, ...], dict[str, Any]] = {}  # (symbol, rows, columns, parameters) ->

    def address(pointer: int | ctypes._CData) -> int:
        return pointer if isinstance(pointer, int) else ctypes.addressof(pointer)

    def array(at: int | None, dtype: Any, rows: int) -> numpy.ndarray:
        if rows == 0:
            return numpy.empty(0, dtype=dtype)
        assert at is not None  # a NULL pointer only where there are no rows
        buffer = (ctypes.c_char * (rows * numpy.dtype(dtype).itemsize)).from_address(at)
        return numpy.frombuffer(buffer, dtype=dtype)

    def pointer_at(base: int, k: int) -> int | None:
        return ctypes.c_void_p.from_address(base + 8 * k).value

    def kernel_of(symbol: str) -> Kernel:
        family = programs[symbol]

        def kernel(columns: Any, parameters: Any, rows: int, outputs: Any) -> int:
            columns, parameters, outputs = address(columns), address(parameters), address(outputs)
            arrays = [
                array(pointer_at(columns, j), numpy.float64, rows).copy()
                for j in range(len(family.arguments))
            ]
            values = array(parameters, numpy.float64, len(family.parameters)).tolist()
            key = (symbol, rows, tuple(a.tobytes() for a in arrays), tuple(values))
            if key not in memo:
                memo[key] = interpret(family, arrays, values)
            for k, (role, result) in enumerate(memo[key].items()):
                kind = family.program.types[family.outputs[role]]
                array(pointer_at(outputs, k), dtypes[kind], rows)[:] = result
            return 0

        return kernel

    def load(family: dict[str, Any]) -> dict[str, Kernel]:
        kernels = {symbol: kernel_of(symbol) for symbol in family["symbols"]}
        family["kernels"] = kernels
        return kernels

    return load
