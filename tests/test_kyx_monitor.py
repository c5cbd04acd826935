"""ModelPlex's controller monitor (issue 20): the loop body with its plant for duration 0, the
frame `x = xpost` over every variable the body binds, ModelPlex's instantiation before z3,
readable QE output, the post-state spellings of monitor specifications, the executable
semantics that follows the same definition, and the states a sign test is generated with.
Every expected monitor is derived by hand from the axioms (docs/semantics.md); the models are
our own, written after the shapes of KeYmaera X's case studies."""

from __future__ import annotations

import subprocess
import sys

import pytest

from dlreward.compiler import compile_text
from dlreward.compiler.errors import MxError
from dlreward.compiler.language import ast
from dlreward.compiler.language.show import show
from dlreward.kyx import monitor_of, parse_archive, resolve_entry, synthesise
from dlreward.kyx.polynomial import normal_compare
from dlreward.kyx.semantics import accepts
from dlreward.kyx.synthesis import readable
from dlreward.kyx.z3_terms import equivalent
from dlreward.tools.differential import reference_formula

# A cart that must stop before S: the shape of the ModelPlex stop-sign case study.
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


def synthesis_of(text: str, name: str = "m.kyx", **options):
    return synthesise(resolve_entry(parse_archive(text, name)[0]), **options)


def same(synthesis, keymaera_x_text: str, under=None) -> bool:
    """z3: the monitor is equivalent to a formula written in KeYmaera X syntax."""
    expected = reference_formula(keymaera_x_text, synthesis.resolved)
    monitor = synthesis.monitor
    if under is not None:
        assumption = reference_formula(under, synthesis.resolved)
        monitor, expected = (ast.And((assumption, f)) for f in (monitor, expected))
    return equivalent(monitor, expected, synthesis.resolved.parameters)


def test_the_monitor_frames_every_variable_the_body_binds_and_checks_the_domain_at_time_0():
    """By hand: BV(body) = {x, v, a, t}; each branch leaves x and v alone (x+ = x, v+ = v),
    t := 0 gives t+ = 0, and the domain v >= 0 & t <= ep holds at t = 0: v >= 0 & 0 <= ep."""
    synthesis = synthesis_of(CART)
    assert synthesis.bound == ("x", "v", "a", "t")
    # what the three branches share comes first (factored out), then the branches
    *shared, branches = synthesis.monitor.parts
    assert show(ast.And(tuple(shared))) == "v >= 0 & 0 <= ep() & x+ = x & v+ = v & t+ = 0"
    assert [show(b) for b in branches.parts][1:] == ["v = 0 & a+ = 0", "a+ = -b()"]
    assert (
        same(
            synthesis,
            "S-x>=v^2/(2*b)+(A/b+1)*(A/2*ep^2+ep*v)&(v>=0&0<=ep)&xpost=x&vpost=v"
            "&apost=A&tpost=0 | v=0&0<=ep&xpost=x&vpost=0&apost=0&tpost=0"
            " | (v>=0&0<=ep)&xpost=x&vpost=v&apost=-b&tpost=0",
        )
        is True
    )
    # and the check can fail: without the domain the formula is another one
    assert (
        same(
            synthesis,
            "S-x>=v^2/(2*b)+(A/b+1)*(A/2*ep^2+ep*v)&xpost=x&vpost=v&apost=A&"
            "tpost=0 | v=0&xpost=x&vpost=0&apost=0&tpost=0 | "
            "xpost=x&vpost=v&apost=-b&tpost=0",
        )
        is False
    )


def test_the_reduced_monitor_is_explicit_and_weaker():
    full = synthesis_of(CART)
    reduced = synthesis_of(CART, reduced=True)
    assert reduced.bound == ("a",)
    assert (
        same(reduced, "S-x>=v^2/(2*b)+(A/b+1)*(A/2*ep^2+ep*v)&apost=A | v=0&apost=0 | apost=-b")
        is True
    )
    # it accepts a jump of the cart that the model does not allow
    jump = {"x": 0, "v": 1, "a": 0, "t": 0, "xpost": 5, "vpost": 1, "apost": -1, "tpost": 0}
    from dlreward.kyx.semantics import holds

    constants = {"A": 1, "b": 1, "ep": 1, "S": 10}
    assert holds(reduced.monitor, jump, constants) is True
    assert holds(full.monitor, jump, constants) is False
    mx, _ = monitor_of(CART, "cart.kyx", reduced=True)
    assert "REDUCED monitor (weaker than ModelPlex's)" in mx


def test_a_nondeterministic_choice_is_instantiated_by_its_post_state_before_z3():
    """The robix obstacle: vxo := * and then vxo+ = vxo pins it in every branch, so no
    quantifier is left for z3 (this was 'z3 could not eliminate the quantifier over vxo')."""
    text = """ArchiveEntry "obstacle"
 Definitions Real V; Real b; Real A; Real ep; End.
 ProgramVariables Real x, v, a, xo, vxo, t; End.
 Problem v >= 0 -> [{ vxo := *; ?vxo^2 <= V^2; {a := -b; ++ a := A;} t := 0;
                      {x' = v, v' = a, xo' = vxo, t' = 1 & t <= ep & v >= 0} }*] true
 End.
End.
"""
    synthesis = synthesis_of(text)
    assert synthesis.eliminated_by_z3 == 0
    assert (
        same(
            synthesis,
            "vxopost^2<=V^2 & 0<=ep & v>=0 & xpost=x & vpost=v & xopost=xo & "
            "tpost=0 & (apost=-b | apost=A)",
        )
        is True
    )


def test_a_test_with_a_modality_inside_the_controller():
    """`?[a := A;]a >= 0` is A >= 0 by [x := θ]P ≡ P[θ/x] (was `KeYmaeraXPrinter cannot print
    Assign`), `?<a := b + 1;>a > b` is b + 1 > b by <x := θ>P ≡ P[θ/x], `?<a := *;>a > b` is
    true (∃a a > b, by z3)."""
    text = """ArchiveEntry "mpc"
 Definitions Real A; Real b; End.
 ProgramVariables Real a, x; End.
 Problem true -> [{ {?[a := A;]a >= 0; a := A; ++ ?<a := b + 1;>a > b; a := -b;} }*] true End.
End.
"""
    synthesis = synthesis_of(text)
    assert show(synthesis.monitor) == "A() >= 0 & a+ = A() | b() + 1 > b() & a+ = -b()"
    chosen = synthesis_of(text.replace("?<a := b + 1;>a > b", "?<a := *;>a > b"))
    assert show(chosen.monitor) == "A() >= 0 & a+ = A() | a+ = -b()"
    program = synthesis.controller
    assert accepts(program, {"a": 0}, {"a": 2}, ("a",), {"A": 2, "b": 1}) is True
    assert accepts(program, {"a": 0}, {"a": -2}, ("a",), {"A": -2, "b": 1}) is False
    with pytest.raises(
        MxError,
        match=r"m.kyx:4:25: error: a box \[x' = ...\]P inside the "
        r"controller needs the ODE's solution",
    ):
        synthesis_of(text.replace("?[a := A;]a >= 0", "?[{x' = 1}]x >= 0"))


def test_what_z3_eliminates_is_made_readable():
    """A fraction c chosen and forgotten: ∃c (0 <= c <= 1 ∧ a+ = c·A) is 0 <= a+ <= A where
    A > 0 (the model's assumption on its constant), in normal form, no (-1) * A(). z3's
    quantifier elimination cannot take c·A (nonlinear); ModelPlex's instantiation by the
    equation can (c = a+/A where A != 0, multiplied out)."""
    text = """ArchiveEntry "fraction"
 Definitions Real A; End.
 ProgramVariables Real a, c; End.
 Problem A > 0 -> [{ c := *; ?0 <= c & c <= 1; a := c*A; c := 0; }*] true End.
End.
"""
    synthesis = synthesis_of(text)  # z3 alone: "could not eliminate the quantifier over c"
    printed = show(synthesis.monitor)
    assert "(-1)" not in printed and "-1 *" not in printed
    assert same(synthesis, "cpost=0 & 0<=apost & apost<=A", under="A>0") is True
    assert same(synthesis, "cpost=0 & 0<=apost & apost<A", under="A>0") is False


def test_normal_form_of_comparisons_and_pruned_disjuncts():
    a, b = ast.Param("A", True), ast.Param("B", True)
    minus_one = ast.Neg(ast.Num(1.0, "1"))
    z3_style = ast.Compare(
        "<=",
        ast.BinOp("+", ast.BinOp("*", minus_one, b), ast.BinOp("*", minus_one, a)),
        ast.Num(0.0, "0"),
    )
    assert show(normal_compare(z3_style)) == "A() + B() >= 0"
    post = ast.Var("a", True)
    unsatisfiable = ast.And((ast.Compare("<", post, a), ast.Compare(">=", post, a)))
    formula = ast.Or(
        (
            unsatisfiable,
            ast.Compare("=", post, ast.Num(1.0, "1")),
            ast.Compare("=", ast.Num(1.0, "1"), post),
        )
    )
    assert show(readable(formula, {})) == "a+ = 1"  # the duplicate mirrored too


def test_every_post_state_spelling_of_a_specification():
    """`xpost` (a program variable), `ypost()` and `z_post()` (constants), as KeYmaera X's
    ModelPlex case studies write them, are the post-states of x, y, z."""
    text = (
        "Functions.\n  R ypost().\n  R z_post().\nEnd.\nProgramVariables.\n  R x.\n  R y.\n"
        "  R z.\n  R xpost.\nEnd.\nProblem.\n  <x := x + 1; y := y;>(xpost = x & "
        "ypost() = y & z_post() = z)\nEnd.\n"
    )
    synthesis = synthesis_of(text, "spec.key")
    assert show(synthesis.monitor) == "x+ = x + 1 & y+ = y & z+ = z"
    assert synthesis.bound == ("x", "y", "z")


def test_a_choice_only_solvable_is_eliminated_without_z3():
    """∃w (w·r = v) is r != 0 | v = 0: an affine function of w takes every value unless
    its slope is 0."""
    text = (
        "ProgramVariables.\n  R w.\n  R r.\n  R v.\n  R a.\n  R apost.\nEnd.\nProblem.\n"
        "  <w := *; ?w*r = v; a := 1;>(apost = a)\nEnd.\n"
    )
    synthesis = synthesis_of(text, "w.key")
    assert synthesis.eliminated_by_z3 == 0
    assert show(synthesis.monitor) == "a+ = 1 & (r != 0 | v = 0)"


def test_a_specification_that_lets_time_pass_is_a_model_monitor_and_refused():
    text = (
        "ProgramVariables.\n  R x.\n  R xpost.\nEnd.\nProblem.\n"
        "  <x := 1; {x' = 2}>(xpost = x)\nEnd.\n"
    )
    with pytest.raises(
        MxError,
        match=r"m.key:6:13: error: this specification <α>P lets an ODE "
        "evolve: a model monitor specification",
    ):
        synthesis_of(text, "m.key")


def test_the_semantics_runs_the_plant_for_duration_0_and_compares_the_whole_frame():
    synthesis = synthesis_of(CART)
    constants = {"A": 1, "b": 1, "ep": 1, "S": 100}
    pre = {"x": 0, "v": 1, "a": 0, "t": 5}
    brake = {"x": 0, "v": 1, "a": -1, "t": 0}
    assert accepts(synthesis.controller, pre, brake, synthesis.bound, constants) is True
    moved = dict(brake, x=1)  # the frame: x does not move in no time
    assert accepts(synthesis.controller, pre, moved, synthesis.bound, constants) is False
    backwards = {"x": 0, "v": -1, "a": 0, "t": 5}  # the domain v >= 0 fails at time 0
    assert (
        accepts(synthesis.controller, backwards, dict(brake, v=-1), synthesis.bound, constants)
        is False
    )


# ------------------------------------------------------------------- the sign test's states


def test_sign_test_states_are_inside_the_constant_assumptions_with_both_verdicts():
    from dlreward.kyx.oracle import oracle_states

    text = CART.replace(
        "Real A; Real b; Real ep; Real S;", "Real A = 1; Real b = 2; Real ep; Real S = 50;"
    )
    compiled = compile_text(text, "cart.kyx")
    cm = compiled.monitors["ctrl"]
    states, verdicts, notes = oracle_states(compiled.controllers["ctrl"], cm, compiled.model, [])
    arguments = cm.monitor.arguments
    assert 1 in verdicts and 0 in verdicts and len(states) == len(verdicts) == len(notes)
    assert all(
        dict(zip(arguments, s, strict=True))["ep"] > 0 for s in states
    )  # the assumption ep > 0
    accepted = notes[verdicts.index(1)]
    assert accepted.startswith("branch ") and "reaches it" in accepted
    assert notes[verdicts.index(0)].startswith("no branch reaches it (branch 1: ")


def test_a_sign_test_that_decides_no_state_is_a_compile_time_error(monkeypatch):
    from dlreward.kyx import semantics

    monkeypatch.setattr(semantics, "MAX_BRANCHES", 1)  # every program has too many branches
    with pytest.raises(MxError, match="would decide no state against the model's semantics"):
        from dlreward.compiler.checks.signtest import monitor_data

        compiled = compile_text(CART.replace("Real A;", "Real A = 1;"), "cart.kyx")
        monitor_data(compiled, "ctrl")


def test_a_monitor_without_arguments_gets_a_sign_test_that_passes(tmp_path):
    """`<x := 1;> 1 = 1` (KeYmaera X's dia.key shape) is the monitor `true`."""
    from dlreward.build import write_all
    from dlreward.compiler.backends.numba import module_source
    from dlreward.compiler.checks.signtest import sign_test_files

    text = (
        'ArchiveEntry "dia"\n ProgramVariables Real x; End.\n Problem <x := 1;> 1 = 1 End.\nEnd.\n'
    )
    compiled = compile_text(text, "dia.kyx")
    assert compiled.monitors["ctrl"].monitor.arguments == ()
    module, test = tmp_path / "dia_reward.py", tmp_path / "test_dia_reward.py"
    write_all({module: module_source(compiled), **sign_test_files(compiled, module, test)})
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-n0", "-p", "no:cacheprovider", "-rs", str(test)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout[-2000:]
    # it passes, but says that its checks over states had nothing to test
    assert (
        "ctrl is the constant true and reads no state: this check has nothing to test"
        in done.stdout
    )
    assert "has no arguments" not in done.stdout


@pytest.mark.parametrize(
    "problem, value",
    [("<x := 1;> 1 = 1", "true"), ("x >= 0 -> [{?1 > 2; x := x + 1;}*] x >= 0", "false")],
)
def test_a_true_or_false_monitor_is_a_warning_at_monitor_and_compile(tmp_path, problem, value):
    """A monitor that is `false` is a model whose controller can never act; `true` constrains
    nothing. Both commands say so, and the compile summary says the sign test tests nothing."""
    model = tmp_path / "constant.kyx"
    model.write_text(
        f'ArchiveEntry "c"\n ProgramVariables Real x; End.\n Problem {problem} End.\nEnd.\n',
        encoding="utf-8",
    )
    command = [sys.executable, "-m", "dlreward.cli"]
    done = subprocess.run(
        command + ["monitor", str(model)], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0 and f"monitor ctrl =\n    {value};" in done.stdout
    assert f"warning: {model}: monitor ctrl is {value}:" in done.stderr
    assert ("can never act" in done.stderr) == (value == "false")
    done = subprocess.run(
        command
        + [
            "compile",
            str(model),
            "-o",
            str(tmp_path / "r.py"),
            "--test",
            str(tmp_path / "test_r.py"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert f"warning: {model}: monitor ctrl is {value}:" in done.stderr
    assert f"the monitor is the constant {value} and reads no state" in done.stdout
    # a monitor that reads a state draws no such warning
    model.write_text(CART, encoding="utf-8")
    done = subprocess.run(
        command + ["monitor", str(model)], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0 and "warning" not in done.stderr


def test_a_constant_named_like_a_variable_is_read_by_its_own_name_in_the_semantics():
    # KeYmaera 3 keeps `a` (a variable) and `a()` (a constant) apart; the .mx monitor calls the
    # constant `a_c()`. The model's program must still read it as `a()`: a transition exists
    # exactly when apost is V or -V, equals the constant, and x stays (the frame).
    from dlreward.kyx.oracle import oracle_states

    text = (
        "Functions.\n  R V.\n  R a().\nEnd.\n\nProgramVariables.\n  R x.\n  R a.\nEnd.\n\n"
        "Problem.\n  V > 0 -> [{ {a := V; ++ a := -V;}; ?a() = a; {x' = a} }*] x = x\n"
        "End.\n"
    )
    compiled = compile_text(text, "car.key")
    cm = compiled.monitors["ctrl"]
    assert "a_c" in cm.monitor.constants
    states, verdicts, _ = oracle_states(compiled.controllers["ctrl"], cm, compiled.model, [])
    by_hand = []
    for values in states:
        s = dict(zip(cm.monitor.arguments, values, strict=True))
        by_hand.append(
            int(s["apost"] in (s["V"], -s["V"]) and s["apost"] == s["a_c"] and s["xpost"] == s["x"])
        )
    decided = [(v, h) for v, h in zip(verdicts, by_hand, strict=True) if v >= 0]
    assert len(decided) > 20 and {h for _, h in decided} == {0, 1}
    assert [v for v, _ in decided] == [h for _, h in decided]
