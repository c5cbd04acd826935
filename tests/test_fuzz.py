"""A grammar-aware fuzz of the whole compiler (issue 11, "Keep it fixed").

For every input drawn by `mx_strategies` (from the grammar, then mutated):

* it compiles, or raises `MxError` (the project's user error), and nothing else;
* the compiled module's source is valid Python whose header is two comments and a docstring,
  with the file name only as data;
* the module imports and runs (numba replaced by plain Python, as in the compiler's own check,
  so that thousands of inputs fit in a minute), and at sampled states its verdict and Q lie
  where the exact reference says; every 25th input is also imported with numba for real.

Budget: `DLREWARD_FUZZ_EXAMPLES` examples (default 150, about a minute here); the long run is
`scripts/fuzz.sh MINUTES`.
"""

from __future__ import annotations

import ast as pyast
import io
import math
import os
import tokenize
from pathlib import Path

import numpy as np
from differential import reference_at
from hypothesis import HealthCheck, Phase, example, given, settings
from hypothesis import strategies as st
from mx_strategies import FILE_NAMES, mutated, sources

import dlreward
from dlreward.compiler import compile_text
from dlreward.compiler.backends.numba import module_source
from dlreward.compiler.backends.verify import plain_module
from dlreward.compiler.errors import MxError

# the suite's share; `bash scripts/fuzz.sh MINUTES` is the long run (2,000 per round there)
EXAMPLES = int(os.environ.get("DLREWARD_FUZZ_EXAMPLES", "100"))
NUMBA_EVERY = int(os.environ.get("DLREWARD_FUZZ_NUMBA_EVERY", "40"))
STATES = 8
COUNTER = {"inputs": 0}


def _header_is_data(text: str, filename: str) -> None:
    tokens = list(tokenize.generate_tokens(io.StringIO(text).readline))
    assert tokens[0].type == tokenize.COMMENT and tokens[0].start[0] == 1
    assert tokens[2].type == tokenize.COMMENT and tokens[2].start[0] == 2
    tree = pyast.parse(text)
    first = tree.body[0]
    assert isinstance(first, pyast.Expr) and isinstance(first.value, pyast.Constant)
    assert ascii(Path(filename).name) in tokens[0].string
    # nothing but imports follow the docstring before the tables
    assert isinstance(tree.body[1], pyast.Import) and isinstance(tree.body[2], pyast.Import)


def _check_values(namespace: dict, compiled, rng) -> None:
    for monitor, info in namespace["MONITORS"].items():
        functions = {role: namespace[name] for role, name in info["functions"].items()}
        arguments = info["arguments"]
        for _ in range(STATES):
            values = [
                float(rng.choice([rng.uniform(-5, 5), rng.integers(-3, 4), 0.5])) for _ in arguments
            ]
            reference = reference_at(compiled, monitor, dict(zip(arguments, values, strict=True)))
            try:
                verdict = functions["verdict"](*values)
                q = functions["robustness"](*values)
            except (ValueError, ArithmeticError):
                # the module raised: there is no exact value, or float64 may fail there
                assert (
                    reference == "undefined"
                    or reference[1].may_fail
                    or not all(math.isfinite(v) for v in values)
                ), (monitor, values)
                continue
            assert reference != "undefined", (monitor, values, "computed an undefined value")
            expected, interval = reference
            assert expected is None or bool(verdict) == expected, (monitor, values)
            assert interval.contains(float(q)), (monitor, values, q, interval)


def check_one(text: str, filename: str, seed: int) -> None:
    COUNTER["inputs"] += 1
    try:
        compiled = compile_text(text, filename)
        source = module_source(compiled)
    except MxError:
        return  # a user error, with its position: what bad input must give
    _header_is_data(source, filename)
    namespace = plain_module(source, filename)
    rng = np.random.default_rng(seed)
    _check_values(namespace, compiled, rng)
    COUNTER["compiled"] = COUNTER.get("compiled", 0) + 1
    if seed % NUMBA_EVERY == 0 and compiled.monitors:  # the real thing, now and then
        module = dlreward.compile_source(text, "fuzz_numba.mx")
        for monitor, info in module.MONITORS.items():
            values = [0.5] * len(info["arguments"])
            reference = reference_at(
                compiled, monitor, dict(zip(info["arguments"], values, strict=True))
            )
            try:
                q = getattr(module, info["functions"]["robustness"])(*values)
            except ValueError:  # the numba module raised: no exact value, or floats may fail
                assert reference == "undefined" or reference[1].may_fail, (monitor, values)
                continue
            assert reference != "undefined" and reference[1].contains(float(q)), (
                monitor,
                values,
                q,
                reference,
            )


# No shrinking: a failure is reported as drawn (shrinking compiles the input again thousands
# of times, minutes that CI does not have).
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=False,
    phases=[Phase.explicit, Phase.reuse, Phase.generate],
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
        HealthCheck.filter_too_much,
    ],
    database=None,
)


# An input the long fuzz found (min/max ordered a sympy power beyond 1e308 by its float).
FOUND_11411 = (
    "param A = 5e-324;\x0cparam e1 = 2.5e2;\x0cparam nan = A;\x0cstate def;\x0ctoleranc"
    "e 0.5;\x0cdef S = abs(abs(defpost_0));\x0cmonitor slc = ((((def)) ≠ (-nan)) → (tru"
    "e)) -> (min(A ^ def, max(zz(), A, 1e308, defpost()), (def), defpost_0) <= ((def)) "
    "| max((3), (def), (defpost)^(1/3)) != (zz()) | ((defpost)^1e20) = ((def)) | -def ≤"
    " (max(zz(), A, 1e308, defpost())) | true | -def ≤ (max(zz(), A, 1e308, defpost()))"
    ") | false;\x0cmonitor lambda = !(!((((((((((((((((((((((((((((((((((((((true))))))"
    ")))))))))))))))))))))))))))))))));\n"
)
EVIL_NAME = 'evil\nopen("PWNED", "w")\n#.mx'


@FUZZ
@given(text=st.one_of(sources(), mutated()), filename=FILE_NAMES, seed=st.integers(0, 2**31 - 1))
# inputs the long run found, replayed first every time (Phase.explicit)
@example(
    text="state s0; monitor MONITORS = !((-s0) = exp(-123456789012345678901234567890));\n",
    filename="fuzz.mx",
    seed=5,
)  # the exact bound of exp overflowed (math.expm1)
@example(
    text="param A = 5e-324;\nstate def;\nmonitor m = !(!(-(defpost_0) < (A) / -def));\n",
    filename="fuzz.mx",
    seed=965,
)  # 5e-324 / 2.56 underflows to 0: the bound had no TINY
@example(text=FOUND_11411, filename=EVIL_NAME, seed=11411)
@example(
    text="param class = 1e308;\nstate a;\nmonitor m = !(!(5e-324 < -5e-324 * class()));\n",
    filename="fuzz.mx",
    seed=0,
)  # the literal 5e-324 is 4.94e-324: its bound underflowed
def test_every_input_compiles_or_is_a_user_error(text, filename, seed):
    check_one(text, filename, seed)


def teardown_module(module):
    report = os.environ.get("DLREWARD_FUZZ_REPORT")
    if report:  # scripts/fuzz.sh adds the counts of its runs up
        with open(report, "a", encoding="utf-8") as file:
            file.write(f"{COUNTER['inputs']} {COUNTER.get('compiled', 0)}\n")
