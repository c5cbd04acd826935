"""The llvmlite path of the generated module (issue 19, `large_families.attach_llvm`) against the
numba path of the same source.

`llvm_atoms=0` forces every family through llvmlite, so the shipped models (small) exercise
it; the numba module (`llvm_atoms=None`) is the reference. Every public function, in scalar,
`_row` and `_batch` form, must return the same values **to 0 ulp** (bit patterns: -0.0 and
0.0 differ) on random states that mix ties, zeros of both signs and copies of other columns,
and raise the same ValueError (function, row, culprit) on rows with a NaN or an infinity.
"""

from __future__ import annotations

import inspect
import math
import struct
import sys
from pathlib import Path

import numpy as np
import pytest

import dlreward
from dlreward.compiler.backends.llvm.attach import LLVM_ATOMS, LargeFamilies
from dlreward.compiler.backends.numba import module_source
from dlreward.compiler.backends.numba.emit import module_context

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from bench_compiler import synthetic_text  # noqa: E402

ROWS = 67  # not a multiple of the vector width: the padded tail block runs too


def sources() -> dict:
    found = {
        name: (ROOT / "models" / name).read_text(encoding="utf-8")
        for name in ("slc.mx", "robot_obstacle.mx", "water_tank.mx")
    }
    found["synthetic40.mx"] = synthetic_text(40)
    return found


@pytest.fixture(scope="module", params=sorted(sources()))
def pair(request):
    """(numba module, llvm module) of one source."""
    text = sources()[request.param]
    numba = dlreward.compile_source(text, request.param, llvm_atoms=None)
    llvm = dlreward.compile_source(text, request.param, llvm_atoms=0)
    return numba, llvm


def public_functions(module) -> list:
    """(name, positional argument count, has a batch form) of every public function with
    scalar, `_row` and `_batch` forms (components, scalar only, has a test of its own)."""
    names = []
    for monitor in module.MONITORS.values():
        names += [f for role, f in monitor["functions"].items() if role != "components"]
    for reward in module.REWARDS.values():
        names += list(reward["functions"].values())
    names += list(module.SAFETY_REWARDS)
    found = []
    for name in dict.fromkeys(names):
        function = getattr(module, name)
        positional = [
            p
            for p in inspect.signature(function).parameters.values()
            if p.kind is inspect.Parameter.POSITIONAL_OR_KEYWORD
        ]
        found.append((name, len(positional), hasattr(module, name + "_batch")))
    return found


def states(count: int, rows: int, seed: int) -> list:
    rng = np.random.default_rng(seed)
    columns = [rng.uniform(-10.0, 10.0, rows) for _ in range(count)]
    for j, column in enumerate(columns):
        small = rng.random(rows) < 0.3
        column[small] = rng.integers(-3, 4, small.sum())
        column[rng.random(rows) < 0.05] = -0.0
        if j:
            copy = np.nonzero(rng.random(rows) < 0.3)[0]
            source = rng.integers(0, j, copy.size)
            column[copy] = [columns[s][i] for s, i in zip(source, copy, strict=True)]
    return [np.ascontiguousarray(c) for c in columns]


def bits(value):
    """A value's identity for 0-ulp comparison: type and bit pattern."""
    if isinstance(value, np.ndarray):
        return (value.dtype.str, value.view(np.uint8).tobytes())
    if isinstance(value, float):
        return ("float", struct.pack("<d", value))
    return (type(value).__name__, value)


def outcome(function, *arguments, **keywords):
    """The bits of `function(*arguments, **keywords)`, or the text of its ValueError."""
    try:
        return ("value", bits(function(*arguments, **keywords)))
    except ValueError as error:
        return ("error", str(error))


def test_the_llvm_module_takes_the_llvm_path(pair):
    numba, llvm = pair
    assert "_LLVM_ENGINES" in vars(llvm) and "_LLVM_ENGINES" not in vars(numba)
    for name, _, batch in public_functions(llvm):
        if batch:
            kernel = getattr(llvm, f"_{name}_kernel", None)
            if kernel is not None:  # a function sharing another's code has none of its own
                assert not hasattr(kernel, "py_func"), f"{name}: a numba kernel"


def test_every_form_equals_numba_to_0_ulp(pair):
    numba, llvm = pair
    functions = public_functions(numba)
    assert [f[0] for f in functions] == [f[0] for f in public_functions(llvm)]
    for index, (name, count, batch) in enumerate(functions):
        columns = states(count, ROWS, seed=index)
        if count:  # NaN and infinity in a few rows, after some good ones
            columns[index % count][[40, 50]] = [math.nan, math.inf]
        for row in range(ROWS):
            values = [float(c[row]) for c in columns]
            for suffix, arguments in (("", values), ("_row", [np.array(values, dtype=np.float64)])):
                expected = outcome(getattr(numba, name + suffix), *arguments)
                got = outcome(getattr(llvm, name + suffix), *arguments)
                assert got == expected, f"{name}{suffix} row {row}: {got} != {expected}"
        if not batch:
            continue
        good = [c[:40] for c in columns]
        for chosen in (good, columns, [c[:3] for c in good], [c[:0] for c in good]):
            if not count and chosen is not good:
                continue
            arguments, keywords = (chosen, {}) if count else ((), {"size": 40})
            expected = outcome(getattr(numba, name + "_batch"), *arguments, **keywords)
            got = outcome(getattr(llvm, name + "_batch"), *arguments, **keywords)
            assert got == expected, f"{name}_batch: {got} != {expected}"


def test_out_and_parameters(pair):
    numba, llvm = pair
    parameters = list(numba.PARAMETERS)
    for index, (name, count, batch) in enumerate(public_functions(numba)):
        if not batch or not count:
            continue
        columns = states(count, 9, seed=100 + index)
        expected = getattr(numba, name + "_batch")(*columns)
        out = np.empty_like(expected)
        returned = getattr(llvm, name + "_batch")(*columns, out=out)
        assert returned is out and bits(out) == bits(expected)
        wrong = np.empty(9, dtype=np.float32)
        assert outcome(getattr(llvm, name + "_batch"), *columns, out=wrong) == outcome(
            getattr(numba, name + "_batch"), *columns, out=wrong
        )
        batch_parameters = [
            p
            for p in inspect.signature(getattr(numba, name + "_batch")).parameters
            if p in [numba.PYTHON_NAMES.get(q, q) for q in parameters]
        ]
        for parameter in batch_parameters:
            for value in (math.nan, 2.5):
                keywords = {parameter: value}
                expected = outcome(getattr(numba, name + "_batch"), *columns, **keywords)
                got = outcome(getattr(llvm, name + "_batch"), *columns, **keywords)
                assert got == expected, f"{name}_batch({parameter}={value}): {got}"


def test_components_and_their_parameters(pair):
    numba, llvm = pair
    for monitor in numba.MONITORS.values():
        name = monitor["functions"]["components"]
        count = len(monitor["arguments"])
        columns = states(count, 30, seed=7)
        if count:
            columns[0][[5]] = math.nan
        for row in range(30):
            values = [float(c[row]) for c in columns]
            expected = outcome(getattr(numba, name), *values)
            assert outcome(getattr(llvm, name), *values) == expected, (name, row)
        for parameter in monitor["parameters"]:
            keywords = {numba.PYTHON_NAMES[parameter]: 0.5}
            values = [float(c[1]) for c in columns]
            assert outcome(getattr(llvm, name), *values, **keywords) == outcome(
                getattr(numba, name), *values, **keywords
            )


def test_a_large_monitor_takes_the_llvm_path_by_default():
    """Structure, not timing: a monitor of 10^3 atoms compiled by the default
    `dlreward.compile_source` gets llvmlite kernels; a small one keeps numba's code."""
    assert LLVM_ATOMS <= 1000
    module = dlreward.compile_source(synthetic_text(1000), "big1000.mx")
    assert "_LLVM_ENGINES" in vars(module) and "llvmlite" in module.__doc__
    for name in module.MONITORS["m"]["functions"].values():
        kernel = getattr(module, f"_{name}_kernel", None)
        assert kernel is None or not hasattr(kernel, "py_func"), name
    assert not hasattr(module._m_robustness_jit, "py_func")
    columns = [np.full(5, 1.0)] * 20
    assert module.m_robustness_batch(*columns).tolist() == [module.m_robustness(*[1.0] * 20)] * 5
    small = dlreward.compile_source(synthetic_text(10), "small10.mx")
    assert "_LLVM_ENGINES" not in vars(small)
    assert hasattr(small._m_robustness_kernel, "py_func")  # a numba dispatcher


def test_a_family_llvm_cannot_lower_stays_numba(monkeypatch):
    """`Unsupported` from the LLVM back end: that family's code is exactly numba's."""
    from dlreward.compiler import compile_file
    from dlreward.compiler.backends.llvm import emit as emit_llvm

    def refuse(*arguments, **keywords):
        raise emit_llvm.Unsupported("refused for the test")

    compiled = compile_file(ROOT / "models" / "slc.mx")
    numba = module_source(compiled, llvm_atoms=None)
    monkeypatch.setattr(emit_llvm, "emit_drivers", refuse)
    assert module_source(compiled, llvm_atoms=0) == numba


def test_small_chunks_and_output_groups(tmp_path, monkeypatch):
    """Values crossing chunk functions through the scratch buffer, outputs stored by several
    functions: forced on a 40-atom monitor by tiny chunks and groups, against numba."""
    from dlreward.build import import_path
    from dlreward.compiler import compile_text
    from dlreward.compiler.backends.llvm import emit as emit_llvm

    text = synthetic_text(40)
    numba = dlreward.compile_source(text, "synthetic40.mx", llvm_atoms=None)
    monkeypatch.setattr(emit_llvm, "CHUNK_OPS", 37)
    monkeypatch.setattr(emit_llvm, "MANY_OUTPUTS_CHUNK_OPS", 23)
    monkeypatch.setattr(emit_llvm, "OUTPUT_GROUP", 3)
    context = module_context(compile_text(text, "synthetic40.mx"), LargeFamilies(0))
    assert all(
        len(
            [
                line
                for line in f.llvm["text"].splitlines()
                if ".c" in line and line.startswith("define")
            ]
        )
        > 10
        for f in context["families"]
    )
    path = tmp_path / "chunked40.py"
    path.write_text(module_source(compile_text(text, "synthetic40.mx"), 0), encoding="utf-8")
    llvm = import_path(path)
    columns = states(20, 83, seed=3)
    for name in numba.MONITORS["m"]["functions"].values():
        if name.endswith("components"):
            for row in range(0, 83, 7):
                values = [float(c[row]) for c in columns]
                assert bits(getattr(llvm, name)(*values)) == bits(getattr(numba, name)(*values))
            continue
        expected = getattr(numba, name + "_batch")(*columns)
        assert bits(getattr(llvm, name + "_batch")(*columns)) == bits(expected), name
