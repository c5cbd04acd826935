"""Model monitors (issue 30): `<ctrl; plant>(x = xpost)`, each ODE by its solution for a
duration t_ >= 0 with its evolution domain along the way. Every expected monitor, solution
and verdict here is derived by hand from the ODE's solution (written out in each test); z3
checks equivalence with the hand-written formula, and the independent semantics
(`evolution.py`) and the differential comparison are each shown to catch a wrong monitor.
The models are our own, written after the shapes of KeYmaera X's case studies."""

from __future__ import annotations

import re
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from dlreward.compiler.errors import MxError
from dlreward.compiler.language import ast
from dlreward.compiler.language.traversal import transform, walk
from dlreward.kyx import evolution, monitor_of, parse_archive, resolve_entry, synthesise
from dlreward.kyx.model_monitor import along, solve
from dlreward.kyx.semantics import holds
from dlreward.kyx.z3_terms import equivalent
from dlreward.tools.differential import compare_monitors, reference_formula

# The stop-sign cart of ModelPlex's PLDI'16 case study, in our own words.
CART = """ArchiveEntry "cart"
 Definitions Real A; Real b; Real ep; Real S; End.
 ProgramVariables Real x, v, a, t; End.
 Problem A >= 0 & b > 0 & ep > 0 & v >= 0 & x <= S
   -> [{ {  ?S - x >= v^2/(2*b) + (A/b + 1)*(A/2*ep^2 + ep*v); a := A;
         ++ ?v = 0; a := 0;
         ++ a := -b; }
         t := 0; {x' = v, v' = a, t' = 1 & v >= 0 & t <= ep} }*] x <= S
 End.
End.
"""

# By hand: t := 0, so the clock t(s) = s pins the duration, t_ = tpost; x(s) = x + v*s +
# a*s^2/2 and v(s) = v + a*s; the domain v(s) >= 0 & s <= ep is linear in s, so along [0, t_]
# it is its two ends: v >= 0, v + a*tpost >= 0, 0 <= ep, tpost <= ep; and t_ >= 0.
CART_MODEL_MONITOR = (
    "tpost>=0 & v>=0 & 0<=ep & tpost<=ep & ("
    "  S-x>=v^2/(2*b)+(A/b+1)*(A/2*ep^2+ep*v) & v+A*tpost>=0"
    "    & xpost=x+v*tpost+A*tpost^2/2 & vpost=v+A*tpost & apost=A"
    "| v=0 & xpost=x+v*tpost & vpost=v & apost=0"
    "| v-b*tpost>=0 & xpost=x+v*tpost-b*tpost^2/2 & vpost=v-b*tpost & apost=-b)"
)

CONSTANTS = {"A": 1, "b": 1, "ep": 1, "S": 100}


def synthesis_of(text: str, name: str = "m.kyx", **options):
    return synthesise(resolve_entry(parse_archive(text, name)[0]), **options)


def same(synthesis, keymaera_x_text: str) -> bool:
    """z3: the monitor is equivalent to a formula written in KeYmaera X syntax."""
    expected = reference_formula(keymaera_x_text, synthesis.resolved)
    return equivalent(synthesis.monitor, expected, synthesis.resolved.parameters)


def test_the_model_monitor_lets_the_plant_evolve_by_its_solution():
    synthesis = synthesis_of(CART, kind="model")
    assert synthesis.bound == ("x", "v", "a", "t")
    assert synthesis.eliminated_by_z3 == 0  # the clock pins the duration: no quantifier left
    assert same(synthesis, CART_MODEL_MONITOR) is True
    # the domain only where the flow starts is another formula: braking past v = 0
    assert same(synthesis, CART_MODEL_MONITOR.replace("v-b*tpost>=0 &", "")) is False
    # and the controller monitor (duration 0) is yet another one
    assert same(synthesis_of(CART), CART_MODEL_MONITOR) is False


def test_the_printed_model_monitor_says_what_it_is():
    mx, synthesis = monitor_of(CART, "cart.kyx", kind="model", tolerance=1e-9)
    assert mx.startswith("// Model monitor synthesised by dlreward")
    assert "ModelPlex model monitor <body> /\\ x = xpost over {x, v, a, t}" in mx
    assert "tolerance 1e-09;" in mx
    assert "xpost = 0.5 * A() * tpost^2 + tpost * v + x" in mx  # the solution, readable


def test_the_plant_monitor_leaves_the_controllers_choice_free():
    """--kind plant: a := * instead of the controller, pinned by apost: the plant's relation
    alone, whatever acceleration was chosen."""
    synthesis = synthesis_of(CART, kind="plant")
    assert (
        same(
            synthesis,
            "tpost>=0 & v>=0 & v+apost*tpost>=0 & 0<=ep & tpost<=ep & "
            "xpost=x+v*tpost+apost*tpost^2/2 & vpost=v+apost*tpost",
        )
        is True
    )


def test_a_model_monitor_specification_as_in_the_mx_key_files():
    """The water tank's `-mx.key` shape, in our own words: f := *; the level l(s) = l + f*s
    and the clock c(s) = s; the domain 0 <= l(s) & c(s) <= ep along [0, cpost] is its ends."""
    text = (
        "Functions.\n  R m.\n  R ep.\nEnd.\nProgramVariables.\n  R f.\n  R l.\n  R c.\n"
        "  R fpost.\n  R lpost.\n  R cpost.\nEnd.\nProblem.\n  0 <= l & l <= m & 0 < ep ->"
        " <f := *; ?-1 <= f & f <= (m-l)/ep; c := 0; {l' = f, c' = 1 & 0 <= l & c <= ep}>"
        "(fpost = f & lpost = l & cpost = c)\nEnd.\n"
    )
    synthesis = synthesis_of(text, "tank.key", kind="model")
    assert synthesis.bound == ("f", "l", "c")
    assert (
        same(
            synthesis,
            "-1<=fpost & fpost<=(m-l)/ep & cpost>=0 & l>=0 & l+fpost*cpost>=0 "
            "& 0<=ep & cpost<=ep & lpost=l+fpost*cpost",
        )
        is True
    )
    with pytest.raises(
        MxError,
        match="lets an ODE evolve: a model monitor specification, "
        "which needs the ODE's solution: synthesise it with "
        "--kind model",
    ):
        synthesis_of(text, "tank.key")


# ------------------------------------------------------------------- the ODE's solution


def ode_of(text: str):
    """The ODE of the problem `[{text}]true` over the variables it names."""
    names = sorted(set(re.findall(r"[A-Za-z][A-Za-z0-9_]*", text)))
    archive = (
        f'ArchiveEntry "o"\n ProgramVariables Real {", ".join(names)}; End.\n'
        f" Problem [{text}]true End.\nEnd.\n"
    )
    resolved = resolve_entry(parse_archive(archive, "o.kyx")[0])
    return next(n for n in walk(resolved.problem) if type(n).__name__ == "ODE"), resolved


def solution_is(ode_text: str, variable: str, hand: str) -> bool:
    ode, resolved = ode_of(ode_text)
    solution = solve(ode, "T", lambda message, span: MxError(message))
    names = " ".join(resolved.variables)
    expected = reference_formula(
        f"{variable}post = {hand}",
        resolve_entry(
            parse_archive(
                f'ArchiveEntry "o"\n ProgramVariables Real {names.replace(" ", ", ")}, T; End.\n'
                " Problem true End.\nEnd.\n",
                "o.kyx",
            )[0]
        ),
    )
    ours = ast.Compare("=", ast.Var(variable, True), solution.terms[variable])
    return equivalent(ours, expected, {}) is True


@pytest.mark.parametrize(
    "ode_text, variable, hand",
    [
        ("{x' = v, v' = a, t' = 1}", "x", "x + v*T + a*T^2/2"),
        ("{x' = v, v' = a, t' = 1}", "t", "t + T"),
        ("{t' = 1, v' = a, x' = v}", "x", "x + v*T + a*T^2/2"),  # any order of the equations
        ("{x' = v, v' = a, a' = j}", "x", "x + v*T + a*T^2/2 + j*T^3/6"),  # a nilpotent chain
        ("{x' = t, t' = 1}", "x", "x + t*T + T^2/2"),  # a polynomial of time: ∫(t + s) ds
        ("{x' = v^2, v' = a}", "x", "x + v^2*T + v*a*T^2 + a^2*T^3/3"),  # ∫(v + a*s)^2 ds
        ("{x' = 2*y - 3, y' = 4}", "x", "x + (2*y - 3)*T + 4*T^2"),  # ∫(2*(y + 4s) - 3) ds
    ],
)
def test_odes_whose_variables_integrate_one_after_another_are_solved(ode_text, variable, hand):
    assert solution_is(ode_text, variable, hand)


def test_a_wrong_solution_is_told_apart():
    assert not solution_is("{x' = v, v' = a}", "x", "x + v*T + a*T^2")


@pytest.mark.parametrize(
    "ode_text, why",
    [
        ("{x' = x}", "the rate of x reads x itself (its solution is an exponential)"),
        ("{x' = y, y' = -x}", "the rates of x, y read each other"),
        ("{x' = 1/v, v' = a}", "the rate of x, 1 / v, is no polynomial in time"),
    ],
)
def test_an_ode_without_a_polynomial_solution_is_refused_at_its_position(ode_text, why):
    text = (
        f'ArchiveEntry "e"\n ProgramVariables Real x, y, v, a; End.\n'
        f" Problem [{{ {ode_text} }}*]true End.\nEnd.\n"
    )
    with pytest.raises(MxError) as raised:
        synthesis_of(text, "e.kyx", kind="model")
    message = str(raised.value)
    assert message.startswith("e.kyx:3:")
    assert "the ODE {x' = " in message and why in message
    synthesis_of(text, "e.kyx")  # the controller monitor needs no solution (duration 0)


def test_a_differential_inequality_is_refused_by_name_with_the_reason():
    text = (
        'ArchiveEntry "di"\n ProgramVariables Real x, v, t; End.\n'
        " Problem [{x' = v, v' <= 2, t' = 1 & v >= 0}]x >= 0 End.\nEnd.\n"
    )
    with pytest.raises(
        MxError,
        match=r"di.kyx:3:20: error: the differential inequality "
        r"v' <= 2 in an ODE: dlreward reads ODEs x' = θ, as "
        r"KeYmaera X's parser does",
    ):
        parse_archive(text, "di.kyx")


# ------------------------------------------------------------- the domain along the flow


def along_is(op: str, hand: str) -> bool:
    """∀s∈[0, T] c0 + c1*s + c2*s^2 op 0, closed by `along`, equivalent to z3's elimination of
    the quantifier (independent of the closed form), for T >= 0."""
    import z3

    s = ast.Var("s")
    p = ast.BinOp(
        "+",
        ast.BinOp("+", ast.Var("c0"), ast.BinOp("*", ast.Var("c1"), s)),
        ast.BinOp("*", ast.Var("c2"), ast.BinOp("^", s, ast.Num(2.0, "2"))),
    )
    closed = along(
        ast.Compare(op, p, ast.Num(0.0, "0")),
        ast.Compare(op, p, ast.Num(0.0, "0")),
        "s",
        ast.Var("T"),
    )
    assert not any(type(n).__name__ == "Quantifier" for n in walk(closed))
    from dlreward.kyx.z3_terms import to_z3

    names: dict = {}
    ctx = z3.Context()
    ours = to_z3(closed, {}, names, ctx=ctx)
    c0, c1, c2, T, sv = (z3.Real(n, ctx) for n in ("c0", "c1", "c2", "T", "s"))
    poly = c0 + c1 * sv + c2 * sv * sv
    atom = {
        ">=": poly >= 0,
        ">": poly > 0,
        "<=": poly <= 0,
        "<": poly < 0,
        "=": poly == 0,
        "!=": poly != 0,
    }[op]
    quantified = z3.ForAll([sv], z3.Implies(z3.And(0 <= sv, sv <= T), atom))
    goal = z3.Goal(ctx=ctx)
    goal.add(T >= 0, z3.Not(ours == quantified, ctx))
    eliminated = z3.Tactic("qe", ctx)(goal).as_expr()
    solver = z3.Solver(ctx=ctx)
    solver.add(eliminated)
    return (solver.check() == z3.unsat) == (hand == "exact")


@pytest.mark.parametrize("op", [">=", ">", "<=", "<", "=", "!="])
def test_the_closed_form_along_a_parabola_is_exact(op):
    assert along_is(op, "exact")


def test_the_closed_form_of_a_dip_between_the_ends():
    """x(s) = -2s + s^2 (x = 0, v = -2, a = 2): x(0) = x(2) = 0, but x(1) = -1. So the domain
    x >= -1/2 fails on the way to t = 2, x >= -1 holds (touching at s = 1), x > -1 fails."""
    text = (
        'ArchiveEntry "dip"\n Definitions Real L; End.\n ProgramVariables Real x, v, a, '
        "t; End.\n Problem [{t := 0; {x' = v, v' = a, t' = 1 & x >= L}}*]true End.\nEnd.\n"
    )
    post = {"x": 0, "v": -2, "a": 2, "t": 0, "xpost": 0, "vpost": 2, "apost": 2, "tpost": 2}
    for domain, bound, expected in (
        (">=", Fraction(-1, 2), False),
        (">=", -1, True),
        (">", -1, False),
    ):
        synthesis = synthesis_of(text.replace("x >= L", f"x {domain} L"), "dip.kyx", kind="model")
        assert holds(synthesis.monitor, post, {"L": bound}) is expected, (domain, bound)
        pre = {k: post[k] for k in ("x", "v", "a", "t")}
        after = {k: post[k + "post"] for k in ("x", "v", "a", "t")}
        assert (
            evolution.accepts(synthesis.controller, pre, after, synthesis.bound, {"L": bound})
            is expected
        ), (domain, bound)


# -------------------------------------------------------------- the independent semantics


def test_the_semantics_lets_the_plant_evolve():
    """Braking from v = 2 with b = 1 for t = 1/2: v = 3/2, x = 2*(1/2) - (1/2)^2/2 = 7/8."""
    synthesis = synthesis_of(CART, kind="model")
    program, frame = synthesis.controller, synthesis.bound
    pre = {"x": 0, "v": 2, "a": 0, "t": 5}
    brake = {"x": Fraction(7, 8), "v": Fraction(3, 2), "a": -1, "t": Fraction(1, 2)}
    assert evolution.accepts(program, pre, brake, frame, CONSTANTS) is True
    # the clock says 1 s, which the position and speed do not match
    assert evolution.accepts(program, pre, dict(brake, t=1), frame, CONSTANTS) is False
    # one second more than ep = 1: the domain t <= ep fails at the end
    late = {"x": 2, "v": 0, "a": -1, "t": 2}
    assert evolution.accepts(program, pre, late, frame, CONSTANTS) is False
    assert evolution.accepts(program, pre, late, frame, dict(CONSTANTS, ep=5)) is True
    # braking for 3 s would take v through 0 to -1: the domain v >= 0 fails on the way
    assert (
        evolution.accepts(
            program,
            pre,
            {"x": Fraction(3, 2), "v": -1, "a": -1, "t": 3},
            frame,
            dict(CONSTANTS, ep=5),
        )
        is False
    )


def test_the_semantics_decides_an_irrational_duration_with_z3():
    """No clock: x(t) = t^2/2 = 1 at t = sqrt(2), which no rational candidate reaches."""
    ode, _ = ode_of("{x' = v, v' = a}")
    assert evolution.accepts(ode, {"x": 0, "v": 0, "a": 1}, {"x": 1}, ("x",), {}) is True
    assert evolution.accepts(ode, {"x": 0, "v": 0, "a": -1}, {"x": 1}, ("x",), {}) is False


def swapped(monitor):
    """The monitor with its atom `ep() >= tpost` (the cycle ends by ep) turned around."""
    done = []

    def rewrite(node, children):
        if (
            isinstance(node, ast.Compare)
            and node.op == ">="
            and node.left == ast.Param("ep", True)
            and node.right == ast.Var("t", True)
            and not done
        ):
            done.append(node)
            return ast.Compare("<=", node.left, node.right)
        return None

    result = transform(monitor, rewrite)
    assert done, "no atom ep() >= tpost"
    return result


def test_the_sign_test_oracle_agrees_with_the_model_monitor_and_not_with_a_swapped_one():
    from dlreward.compiler import compile_text
    from dlreward.kyx.oracle import oracle_states

    compiled = compile_text(CART, "cart.kyx", kind="model")
    synthesis = compiled.controllers["ctrl"]
    cm = compiled.monitors["ctrl"]
    states, verdicts, notes = oracle_states(synthesis, cm, compiled.model, [])
    decided = [
        (dict(zip(cm.monitor.arguments, s, strict=True)), v)
        for s, v in zip(states, verdicts, strict=True)
        if v != -1
    ]
    assert sum(v for _, v in decided) >= 5 and sum(1 - v for _, v in decided) >= 5
    parameters = {c: s[c] for s, _ in decided[:1] for c in cm.monitor.constants}
    wrong = swapped(synthesis.monitor)

    def verdicts_of(monitor):
        return [
            holds(monitor, state, {c: state[c] for c in cm.monitor.constants})
            for state, _ in decided
        ]

    assert verdicts_of(synthesis.monitor) == [bool(v) for _, v in decided]
    assert verdicts_of(wrong) != [bool(v) for _, v in decided]
    assert parameters is not None


def test_a_model_monitor_compiles_and_its_sign_test_passes(tmp_path: Path):
    model = tmp_path / "cart.kyx"
    model.write_text(CART)
    from dlreward.cli import main

    assert (
        main(
            [
                "compile",
                str(model),
                "--kind",
                "model",
                "--tolerance",
                "1e-9",
                "-o",
                str(tmp_path / "cart_reward.py"),
                "--test",
                str(tmp_path / "test_cart_reward.py"),
                "-q",
            ]
        )
        == 0
    )
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            str(tmp_path / "test_cart_reward.py"),
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert run.returncode == 0, run.stdout[-3000:]
    assert " passed" in run.stdout


# ------------------------------------------------------------- the differential check


def test_the_differential_comparison_finds_a_swapped_sign():
    """compare_monitors, the work of scripts/keymaerax-monitors.sh, on our cart against the
    hand-derived formula: no mismatch and z3's equivalence; with one comparison turned around
    (the clock past ep accepted), mismatches and z3's 'NOT equivalent'."""
    synthesis = synthesis_of(CART, kind="model")
    expected = reference_formula(CART_MODEL_MONITOR, synthesis.resolved)
    right = compare_monitors("cart", synthesis.monitor, expected, synthesis, count=1500)
    assert right.states == 1500 and right.mismatches == 0 and right.accepted > 50
    assert right.equivalent == "equivalent"
    wrong = compare_monitors("cart", swapped(synthesis.monitor), expected, synthesis, count=1500)
    assert wrong.mismatches > 0 and wrong.equivalent == "NOT equivalent"


# ------------------------------------------------------------------------- tolerance


def test_the_tolerance_reads_the_frame_equalities_within_eps():
    """With tolerance 1e-9: a position 1e-12 off the solution is accepted, 1e-6 off is not,
    and Q is then eps - |θ| of that equality (docs/semantics.md, "Atoms")."""
    import dlreward

    mx, _ = monitor_of(CART, "cart.kyx", kind="plant", tolerance=1e-9)
    module = dlreward.compile_source(
        mx.replace(
            "state x, v, a, t;",
            "state x, v, a, t;\nparam A = 1; param b = 1; param ep = 0.5;\nparam S = 100;",
        )
    )
    arguments = module.MONITORS["ctrl"]["arguments"]
    # x = 0, v = 2, apost = -1 for 0.5 s: xpost = 1 - 0.125 = 0.875, vpost = 1.5
    state = {"x": 0.0, "v": 2.0, "xpost": 0.875, "vpost": 1.5, "apost": -1.0, "tpost": 0.5}
    assert set(arguments) == set(state)

    def call(name, **moved):
        values = dict(state, **moved)
        return getattr(module, name)(*[values[a] for a in arguments])

    assert call("ctrl_verdict") and call("ctrl_verdict", xpost=0.875 + 1e-12)
    assert not call("ctrl_verdict", xpost=0.875 + 1e-6)
    assert call("ctrl_robustness", xpost=0.875 + 1e-6) == pytest.approx(1e-9 - 1e-6, rel=1e-6)


# ------------------------------------------------------------------------- use in RL

PLANT_STATE = {"x": 0.0, "v": 2.0, "xpost": 0.875, "vpost": 1.5, "apost": -1.0, "tpost": 0.5}


def plant_source(epsilon: float = 1e-9) -> str:
    mx, _ = monitor_of(CART, "cart.kyx", kind="plant", tolerance=epsilon)
    return mx.replace("state x, v, a, t;", "state x, v, a, t;\nparam ep = 0.5;")


@pytest.mark.parametrize("target", ["numba", "jax", "torch"])
def test_model_compliance_over_a_batch_in_every_target(target):
    """Three transitions by hand: braking from v = 2 at -1 for 0.5 s (x 0.875, v 1.5) is the
    plant's; x 1e-6 off is not (ε = 1e-9); braking at -4 drives v(s) = 1 - 4s below 0 after
    s = 1/4, so v+ = -1 at 0.5 s breaks the domain although both equations hold."""
    import dlreward
    from dlreward.safety import model_compliance

    if target != "numba":
        pytest.importorskip(target)
    module = dlreward.compile_source(plant_source(), "cart_plant.mx", target=target)
    arguments = module.MONITORS["ctrl"]["arguments"]
    rows = [
        PLANT_STATE,
        dict(PLANT_STATE, xpost=0.875 + 1e-6),
        {"x": 0.0, "v": 1.0, "xpost": 0.0, "vpost": -1.0, "apost": -4.0, "tpost": 0.5},
    ]
    columns = [np.array([row[a] for row in rows]) for a in arguments]
    if target == "jax":
        import jax
        import jax.numpy as jnp

        jax.config.update("jax_enable_x64", True)
        columns = [jnp.asarray(c) for c in columns]
    elif target == "torch":
        import torch

        columns = [torch.tensor(c, dtype=torch.float64) for c in columns]
    result = model_compliance(module, *columns)
    assert [bool(v) for v in result["model_violation"]] == [False, True, True]
    assert float(result["model_violation_rate"]) == pytest.approx(2 / 3)
    robustness = [float(q) for q in result["model_robustness"]]
    assert robustness[1] == pytest.approx(1e-9 - 1e-6, rel=1e-6)  # the deviation, less ε
    assert robustness[2] == pytest.approx(-1.0)  # v + apost*tpost = -1, the domain's margin


def test_the_model_compliance_wrapper_flags_the_step_the_world_leaves_the_plant():
    """LongiControl integrates p' = v, v' = a exactly (docs/longicontrol.md): no step violates
    the plant monitor of models/slc.kyx at ε = 1e-9. A wrapper below that reports the
    position 1 mm off after step 5 makes two violations by hand: step 5 (after is 1 mm ahead of
    the plant's) and step 6 (before is the reported state, the environment went on from the
    true one), each with Q = ε - 1e-3; the running rate is 2 / steps."""
    import gymnasium as gym

    import dlreward
    import dlreward.envs  # noqa: F401
    from dlreward.kyx import monitor_of as synthesised
    from dlreward.safety import ModelCompliance

    text = Path(__file__).resolve().parents[1].joinpath("models", "slc.kyx").read_text()
    mx, _ = synthesised(text, "slc.kyx", kind="plant", tolerance=1e-9)
    module = dlreward.compile_source(mx, "slc_plant.mx")

    class Shifted(gym.Wrapper):
        steps = 0

        def step(self, action):
            observation, reward, terminated, truncated, info = self.env.step(action)
            Shifted.steps += 1
            if Shifted.steps == 5:
                info = dict(info, position=info["position"] + 1e-3)
            return observation, reward, terminated, truncated, info

    env = ModelCompliance(
        Shifted(gym.make("dlreward/LongiControl-v0")), module, "longicontrol_plant"
    )
    env.reset(seed=0)
    flagged, rates, robustness = [], [], []
    for _ in range(20):
        _, _, _, _, info = env.step(np.array([0.8], dtype=np.float32))
        flagged.append(info["model_violation"])
        rates.append(info["model_violation_rate"])
        robustness.append(info["model_robustness"])
    assert [k + 1 for k, f in enumerate(flagged) if f] == [5, 6]
    assert rates[-1] == pytest.approx(2 / 20) and env.violations == 2 and env.steps == 20
    assert robustness[4] == pytest.approx(1e-9 - 1e-3, rel=1e-6)
    assert robustness[5] == pytest.approx(1e-9 - 1e-3, rel=1e-6)


def test_the_compliance_report_measures_the_deviation_exactly():
    """dlreward/experiments/compliance.py's deviation: from p = 1, v = 2 with a = 1 for
    dt = 0.1, the plant gives p = 1.205, v = 2.1; the floats 1.205 and 2.1 are off by their
    own rounding only (below 1e-15), a position 1e-3 further is off by 1e-3."""
    from dlreward.experiments.compliance import deviation

    before = {"position": 1.0, "speed": 2.0}
    after = {"position": 1.205, "speed": 2.1, "acceleration": 1.0}
    p_off, v_off = deviation(before, after)
    assert p_off < 1e-15 and v_off < 1e-15
    p_off, _ = deviation(before, dict(after, position=1.206))
    assert abs(float(p_off) - 1e-3) < 1e-12


def test_the_kinds_and_their_refusals():
    with pytest.raises(
        MxError, match="no monitor kind 'plan' \\(kinds: controller, model, plant\\)"
    ):
        synthesis_of(CART, kind="plan")
    with pytest.raises(MxError, match="--reduced is a controller monitor's option"):
        synthesis_of(CART, kind="model", reduced=True)
    text = CART.replace("t := 0; {x' = v, v' = a, t' = 1 & v >= 0 & t <= ep}", "t := 0;")
    with pytest.raises(MxError, match="--kind plant needs a program that ends with its plant"):
        synthesis_of(text, kind="plant")


def test_a_domain_without_a_closed_form_goes_to_z3():
    """A disjunction in the domain: v(s) >= 0 | a >= 0 with v(s) = v + a*s, along [0, t], is by
    hand a >= 0 or v + a*t >= 0 (for a < 0 the least v(s) is at s = t, and v >= 0 follows);
    z3's quantifier elimination gives it. Behind an initialisation, as older models write it:
    a := 1 comes before the loop, so a is no frame variable."""
    text = (
        'ArchiveEntry "or"\n ProgramVariables Real x, v, a, t; End.\n'
        " Problem [a := 1;](v >= 0 -> [{t := 0; {x' = v, v' = a, t' = 1 & "
        "v >= 0 | a >= 0}}*]true) End.\nEnd.\n"
    )
    synthesis = synthesis_of(text, "or.kyx", kind="model")
    assert synthesis.bound == ("x", "v", "t") and synthesis.eliminated_by_z3 == 1
    assert (
        same(
            synthesis,
            "tpost>=0 & (a>=0 | v+a*tpost>=0) & xpost=x+v*tpost+a*tpost^2/2 & vpost=v+a*tpost",
        )
        is True
    )
    assert (
        same(synthesis, "tpost>=0 & (a>=0 | v>=0) & xpost=x+v*tpost+a*tpost^2/2 & vpost=v+a*tpost")
        is False
    )
