"""Every identifier KeYmaera X admits is accepted as written (issue 7, "Names").

The generated code keeps `.mx` names apart from its own: Python keywords and builtins, the
numpy/numba/math names the template uses, and every name the emitter generates (or used to:
`t0`, `s0`, `out`, `columns`) are compiled as state variables, parameters and declaration names,
and the module's values are compared with the exact reference.
"""

from __future__ import annotations

import builtins
import inspect
import re

import numpy as np
import pytest
from differential import disagreements, random_columns

import dlreward
from dlreward.compiler import compile_text
from dlreward.compiler.backends.names import RESERVED, python_name
from dlreward.compiler.backends.verify import TEMPLATE_NAMES

KEYMAERA_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")

# What the emitter generates, or generated before names were kept apart (issue 7's repro).
EMITTER_NAMES = [
    "t0",
    "t1",
    "t4",
    "s0",
    "s1",
    "u0",
    "r0",
    "b0",
    "v0",
    "a0",
    "x0",
    "c",
    "i",
    "q",
    "out",
    "columns",
    "parameters",
    "row",
    "checksum",
    "values",
    "result",
    "verdict",
    "atom",
    "size",
    "entry",
    "core",
    "kernel",
    "jit",
    "r",
    "cols",
    "params",
]
LIBRARY_NAMES = [
    "np",
    "numpy",
    "math",
    "numba",
    "njit",
    "isfinite",
    "cbrt",
    "exp",
    "inf",
    "nan",
    "pow",
    "float64",
    "int64",
    "boolean",
    "prange",
    "jit",
    "vectorize",
]


def _all_names() -> list:
    names = set(RESERVED) | set(EMITTER_NAMES) | set(LIBRARY_NAMES)
    names |= {n for n in TEMPLATE_NAMES if KEYMAERA_NAME.match(n)}
    names |= {n for n in dir(builtins) if KEYMAERA_NAME.match(n)}
    names |= {"lambda_", "x_", "x__", "in_"}  # the renaming must stay injective
    return sorted(n for n in names if KEYMAERA_NAME.match(n) and n not in ("true", "false"))


NAMES = _all_names()
CHUNK = 24


def _formula(names: list) -> str:
    """A monitor over `names` with every kind of atom, nested & and |."""
    atoms = []
    for k, name in enumerate(names):
        other = names[(k + 1) % len(names)]
        atoms.append(
            [
                f"{name} - 2*{other} >= 1",
                f"{name} + {other} > 0",
                f"{name}*{other} <= 3",
                f"{name} = {other}",
            ][k % 4]
        )
    groups = [" & ".join(atoms[i : i + 3]) for i in range(0, len(atoms), 3)]
    return " | ".join(f"({g})" for g in groups)


def _chunks() -> list:
    return [NAMES[i : i + CHUNK] for i in range(0, len(NAMES), CHUNK)]


ISSUE_NAMES = (
    "lambda",
    "def",
    "class",
    "import",
    "in",
    "if",
    "with",
    "None",
    "True",
    "np",
    "min",
    "max",
    "out",
    "range",
    "columns",
    "float",
    "t0",
    "s0",
    "s1",
)


def test_the_names_the_issue_names_compute_what_a_hand_computation_gives():
    """Each of the issue's names as a state variable of `m = x_0 >= 0 & x_1 >= 1 & ...`, whose
    Q (Def. 2) is min_k (x_k - k) by hand."""
    atoms = " & ".join(f"{name} >= {k}" for k, name in enumerate(ISSUE_NAMES))
    module = dlreward.compile_source(
        f"state {', '.join(ISSUE_NAMES)};\nmonitor m = {atoms};\n", "issue_names.mx"
    )
    values = [k + (k % 5) + 0.25 for k in range(len(ISSUE_NAMES))]  # x_k - k >= 0.25
    assert module.m_robustness(*values) == 0.25 and module.m_verdict(*values)
    values[7] = 7 - 2.0  # `None` two below its bound
    by_name = {python_name(n): v for n, v in zip(ISSUE_NAMES, values, strict=True)}
    assert module.m_robustness(**by_name) == -2.0 and not module.m_verdict(**by_name)
    assert module.m_ATOMS[module.m_deciding_atom(*values)] == "None >= 7"


def test_python_name_is_injective_and_never_reserved():
    mapped = [python_name(n) for n in NAMES]
    assert len(set(mapped)) == len(NAMES)
    assert not set(mapped) & RESERVED
    assert all(m.isidentifier() and not m.startswith("_") for m in mapped)


@pytest.mark.parametrize("index", range(len(_chunks())))
def test_any_name_as_a_state_variable(index):
    names = _chunks()[index]
    source = f"state {', '.join(names)};\nmonitor m = {_formula(names)};\n"
    compiled = compile_text(source, f"names{index}.mx")
    module = dlreward.compile_source(source, f"names{index}.mx")
    assert module.MONITORS["m"]["arguments"] == tuple(names)
    assert module.MONITORS["m"]["python_arguments"] == tuple(python_name(n) for n in names)
    columns = random_columns(np.random.default_rng(index), len(names), 400)
    columns += []
    # ties on purpose: equal neighbours make the equalities hold
    columns[1][:100] = columns[0][:100]
    assert disagreements(module, compiled, "m", columns) == []


def test_any_name_as_a_parameter_and_a_declaration():
    params = [n for n in NAMES if n not in ("r",)][:40]
    body = " + ".join(params)
    source = "".join(f"param {p} = {k % 7 + 1};\n" for k, p in enumerate(params))
    source += "state x;\n"
    source += f"monitor lambda = x - ({body}) > 0 | x = 1;\n"
    source += "reward class = logical_constraint(Q(lambda), delta = 1);\n"
    source += "reward float = potential_shaping(Q(lambda), gamma = 0.5);\n"
    source += "scaling None(r) = r^3;\nsafety out = None(Q(lambda));\n"
    module = dlreward.compile_source(source, "declarations.mx")
    total = sum(k % 7 + 1 for k in range(len(params)))
    assert module.lambda_robustness(total + 2.0) == 2.0
    assert module.lambda_verdict(1.0) and not module.lambda_verdict(0.5)
    assert module.class_(0.0, -0.2) == -0.2 - 1.0 - min(total, 1.0)  # Q = max(-total, -1)
    assert module.out(total + 2.0) == 8.0
    assert module.None_(2.0) == 8.0
    assert module.float(total + 2.0, 1.0, 0.5) == 1.0 + 0.5 * 2.0 - 0.5  # not reserved
    keywords = {python_name(p): 0.0 for p in params}
    # parameters 0 by keyword: Q = max(x - 0, -|x - 1|) = 0.25 at x = 0.25
    assert module.lambda_robustness_batch([0.25], **keywords)[0] == 0.25


def test_issue_reproducer_names_that_collided_with_temporaries():
    module = dlreward.compile_source("state t0, y;\nmonitor m = y - t0 >= 0 | t0 > 3;\n", "t0.mx")
    assert module.m_verdict(5.0, 0.0) is True
    assert module.m_robustness(5.0, 0.0) == 2.0


def test_keymaera_x_spellings():
    """`xpost()` is the post-state, `fpost_0` a witness, `x_0` an indexed name, `A()` without
    `param` a free constant: all are arguments, in this order."""
    source = "state f, x, x_0;\nmonitor m = fpost_0 > 0 & xpost() = x & x_0 >= 0 & f < A();\n"
    module = dlreward.compile_source(source, "spellings.mx")
    info = module.MONITORS["m"]
    assert info["arguments"] == ("f", "x", "x_0", "xpost", "fpost_0", "A")
    assert info["witnesses"] == ("fpost_0",) and info["constants"] == ("A",)
    assert module.m_verdict(f=1.0, x=2.0, x_0=0.0, xpost=2.0, fpost_0=0.5, A=3.0)
    assert not module.m_verdict(f=1.0, x=2.0, x_0=0.0, xpost=2.0, fpost_0=0.5, A=0.5)


def test_scalar_functions_have_signatures_docstrings_and_keywords():
    module = dlreward.load("models/slc.mx")
    signature = inspect.signature(module.slc_robustness)
    assert list(signature.parameters) == ["p", "v", "vdes", "d", "e", "apost"]
    assert "Def. 2" in module.slc_robustness.__doc__
    assert list(inspect.signature(module.LCR).parameters)[-1] == "goal_reward"
    by_keyword = module.LCR(
        apost=1.0, e=250.0, d=22.22, vdes=13.89, v=10.0, p=0.0, goal_reward=-0.2
    )
    assert by_keyword == module.LCR(0.0, 10.0, 13.89, 22.22, 250.0, 1.0, -0.2) == -0.2
    with pytest.raises(TypeError):
        module.slc_robustness("1", 10.0, 13.89, 22.22, 250.0, 1.0)


def test_extra_arguments_step_aside_for_a_state_variable_of_the_same_name():
    source = (
        "state goal_reward, reward;\nmonitor m = goal_reward > reward;\n"
        "reward R = logical_constraint(Q(m), delta = 1);\n"
        "reward P = potential_shaping(Q(m));\n"
    )
    module = dlreward.compile_source(source, "extras.mx")
    assert module.REWARDS["R"]["arguments"] == ("goal_reward", "reward", "goal_reward_")
    assert module.R(2.0, 1.0, -0.5) == -0.5
    assert module.R(1.0, 2.0, -0.5) == -0.5 + min(-1.0, 0.0) - 1.0
    assert module.REWARDS["P"]["arguments"] == (
        "goal_reward",
        "reward",
        "reward_",
        "previous_potential",
    )
    assert module.P(2.0, 1.0, 0.25, 0.5) == 0.25 + 1.0 - 0.5
