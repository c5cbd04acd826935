"""The PyTorch back end: functions of tensors of any device and dtype, broadcast over a batch,
raising ValueError as the numba module does unless called with `check=False` (the array
emitter `../arrays.py`, template `module_array.py.j2`)."""

from __future__ import annotations

from functools import partial

from .. import BackEnd, register
from ..arrays import ArrayDialect, array_module_source
from ..python_printer import ArrayPrinter


class TorchPrinter(ArrayPrinter):
    """PyTorch tensors of any device and dtype, broadcast over the batch."""

    LIB = "_torch"


class TorchDialect(ArrayDialect):
    name = "torch"
    printer = TorchPrinter
    lib = "_torch"
    note = (
        "\n\nPyTorch target: functions of tensors of any device and dtype, broadcast "
        "over the batch. They raise ValueError where the numba module would, unless "
        "called with check=False (which avoids the device synchronisation); "
        "m_defined gives the mask of valid rows."
    )

    @staticmethod
    def negative_part(value: str) -> str:
        return f"_torch.clamp({value}, max=0.0)"


BACK_END = BackEnd(
    "torch",
    "functions of tensors (any device, float32 or float64)",
    partial(array_module_source, dialect=TorchDialect),
    needs=("torch",),
)
register(BACK_END)
