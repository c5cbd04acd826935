"""From hybrid systems models to monitors (issues 8, 20): KeYmaera X archives, controller-monitor
synthesis by the dL axioms, z3's quantifier elimination, and the shipped models. The ModelPlex
monitor itself (frame over the loop body, plant for duration 0) is tested in
test_kyx_monitor.py, the archive syntax in test_kyx_parse.py."""

from __future__ import annotations

from pathlib import Path

import pytest

import dlreward
from dlreward.build import import_path
from dlreward.cli import main
from dlreward.compiler import compile_file
from dlreward.compiler.errors import MxError
from dlreward.compiler.language import ast
from dlreward.compiler.language.show import KeYmaeraXPrinter, show
from dlreward.compiler.language.traversal import transform
from dlreward.kyx import monitor_of, parse_archive, resolve_entry, synthesise
from dlreward.kyx.semantics import accepts
from dlreward.kyx.z3_terms import equivalent

ROOT = Path(__file__).resolve().parents[1]


def synthesised_monitor(problem: str, definitions: str = "", variables: str = "x, y, a, c, t"):
    """The monitor synthesised from an archive of one entry with this problem."""
    text = (
        f'ArchiveEntry "t"\n Definitions {definitions} End.\n'
        f" ProgramVariables Real {variables}; End.\n Problem {problem} End.\nEnd.\n"
    )
    return synthesise(resolve_entry(parse_archive(text, "t.kyx")[0])).monitor


def synthesised(problem: str, definitions: str = "", variables: str = "x, y, a, c, t") -> str:
    return show(synthesised_monitor(problem, definitions, variables))


PLANT = "t := 0; {x' = y, t' = 1 & t <= 1}"
# What PLANT adds to a monitor over the variables x, y, a, c, t: the frame of the variables it
# binds (x, t; t reset to 0) and its domain at duration 0 (`0 <= 1`, true). Derived by hand.
FRAME = "x+ = x & t+ = 0"


# -------------------------------------------------------------------------- parsing


def test_both_syntaxes_give_the_same_entry():
    new = (
        'ArchiveEntry "tank"\n Definitions Real m; Real ep; End.\n'
        " ProgramVariables Real f, x, t; End.\n"
        " Problem x >= 0 -> [{f := *; ?-1 <= f & f <= (m-x)/ep; t := 0; "
        "{x' = f, t' = 1 & t <= ep}}*] x >= 0 End.\n Tactic \"t\" master End.\nEnd.\n"
    )
    old = (
        "Functions.\n  R m().\n  R ep.\nEnd.\n\nProgramVariables.\n  R f.\n  R x.\n  R t.\n"
        "End.\n\nProblem.\n x >= 0 -> [{f := *; ?-1 <= f & f <= (m()-x)/ep(); t := 0; "
        "{x' = f, t' = 1 & t <= ep()}}*] x >= 0\nEnd.\n"
    )
    first, second = (
        synthesise(resolve_entry(parse_archive(t, "w.kyx")[0])).monitor for t in (new, old)
    )
    assert first == second
    # ModelPlex's monitor: f pinned to f+, the domain t <= ep at t = 0, x unchanged, t reset
    assert show(first) == "-1 <= f+ & f+ <= (m() - x) / ep() & 0 <= ep() & x+ = x & t+ = 0"


def test_syntax_errors_have_positions():
    with pytest.raises(
        MxError, match=r"bad.kyx:3:26: error: syntax error: unexpected ';'; expected .*'\['"
    ):
        parse_archive(
            'ArchiveEntry "e"\n ProgramVariables Real x; End.\n Problem x >= 0 -> '
            "[x := ;]x > 0 End.\nEnd.\n",
            "bad.kyx",
        )


def test_an_ode_keeps_its_rates_and_its_evolution_domain():
    """`{x' = y, t' = 1 & t <= 1}`: the rate of t is the term 1 and the domain t <= 1 (the
    `&` must not be read into the last rate)."""
    from dlreward.kyx import dl

    entry = parse_archive(
        'ArchiveEntry "o"\n ProgramVariables Real x, y, t; End.\n Problem '
        f"x > 0 -> [{{y := 1; {PLANT}}}*] x > 0 End.\nEnd.\n",
        "o.kyx",
    )[0]
    ode = dl.statements(entry.problem.right.program.body)[-1]
    assert isinstance(ode, dl.ODE) and ode.variables == ("x", "t")
    assert [show(rate) for rate in ode.rates] == ["y", "1"]
    assert show(ode.domain) == "t <= 1"


def test_definitions_are_expanded_and_undefined_names_reported():
    definitions = (
        "Real k = 2; Real f(Real u) = (u*k); Bool big(Real u) <-> u > f(3); "
        "HP ctrl ::= { ?big(x); a := f(x); ++ a := 0; };"
    )
    assert (
        synthesised(f"x > 0 -> [{{ctrl; {PLANT}}}*] x > 0", definitions)
        == "x+ = x & t+ = 0 & (x > 3 * k & a+ = x * k | a+ = 0)"
    )  # the shared frame factored out
    with pytest.raises(MxError, match="undefined symbol 'z'"):
        synthesised(f"x > 0 -> [{{a := z; {PLANT}}}*] x > 0")
    with pytest.raises(MxError, match=r"t.kyx:4:26: error: function g has no definition"):
        synthesised(f"x > 0 -> [{{a := g(x); {PLANT}}}*] x > 0", "Real g(Real u);")


# ------------------------------------------------------------------- the dL axioms


@pytest.mark.parametrize(
    "ctrl, monitor",
    [
        ("a := x + 1;", "a+ = x + 1"),  # <x := θ>P ≡ P[θ/x]
        ("?x > 0; a := 1;", "x > 0 & a+ = 1"),  # <?Q>P ≡ Q ∧ P
        ("{a := 1; ++ a := 2;}", "a+ = 1 | a+ = 2"),  # <α ∪ β>P
        ("a := x; a := a * 2;", "a+ = x * 2"),  # <α; β>P ≡ <α><β>P
        ("a := *; ?a >= y;", "a+ >= y"),  # ∃a pinned by a = a+
        (
            "c := *; ?0 <= c & c <= 1; a := 2 * c; c := 0;",  # ∃c not pinned: z3's QE
            "c+ = 0 & a+ >= 0 & a+ <= 2",
        ),
        ("a := y; y := y;", "y+ = y & a+ = y"),  # y is bound: y+ = y
        ("?x > 1 + 2; ?x > 3; a := 0;", "x > 3 & a+ = 0"),  # folded, no duplicates
    ],
)
def test_the_axioms_by_hand(ctrl, monitor):
    """A loop without a plant: the monitor is <ctrl> with the frame over what ctrl binds."""
    assert synthesised(f"x > 0 -> [{{{ctrl}}}*] x > 0") == monitor


def test_a_problem_that_already_is_a_monitor_specification():
    """KeYmaera X's ModelPlex case studies write <ctrl>(xpost = x & ...) with xpost declared."""
    text = (
        "Functions.\n R m.\n R ep.\nEnd.\nProgramVariables.\n R f.\n R x.\n R t.\n R fpost.\n"
        " R xpost.\n R tpost.\nEnd.\nProblem.\n < f :=*; ?-1 <= f & f <= (m-x)/ep; t := 0; >"
        "(fpost = f & xpost = x & tpost = t)\nEnd.\n"
    )
    monitor = synthesise(resolve_entry(parse_archive(text, "watertank-ctrl.key")[0])).monitor
    # as KeYmaera X prints it: (-1<=fpost&fpost<=(m()-x)/ep())&xpost=x&tpost=0
    assert show(monitor) == "-1 <= f+ & f+ <= (m() - x) / ep() & x+ = x & t+ = 0"


def test_loops_inside_the_loop_body_are_errors_with_positions_and_odes_take_no_time():
    # two ODEs in one body: each runs for duration 0 (its domain, true here, holds now)
    assert (
        synthesised("x > 0 -> [{a := 1; {x' = 1}; {x' = 2}}*] x > 0", variables="x, a")
        == "x+ = x & a+ = 1"
    )
    with pytest.raises(
        MxError,
        match=r"t.kyx:4:22: error: a loop \{...\}\* inside the "
        r"monitored loop body",
    ):
        synthesised(f"x > 0 -> [{{{{a := 1;}}* {PLANT}}}*] x > 0")
    with pytest.raises(MxError, match="neither A -> \\[\\{ctrl; plant\\}\\*\\]S"):
        synthesised("x > 0 -> x >= 0")


def test_the_controller_can_be_named(tmp_path):
    text = (
        'ArchiveEntry "e"\n Definitions HP ctrl ::= { a := 1; }; HP other ::= '
        "{ a := 2; }; End.\n ProgramVariables Real x, a; End.\n Problem x > 0 End.\nEnd.\n"
    )
    mx, synthesis = monitor_of(text, "e.kyx", controller="other")
    assert show(synthesis.monitor) == "a+ = 2" and "monitor other =" in mx
    with pytest.raises(MxError, match="defines no program 'nope'"):
        monitor_of(text, "e.kyx", controller="nope")


def test_the_printed_monitor_reads_back_in_keymaera_x():
    """The `.mx` monitor is KeYmaera X syntax: parsed back as a Problem (post variables declared
    as program variables, as ModelPlex writes them), it is the same formula."""
    mx, synthesis = monitor_of((ROOT / "models" / "acc.kyx").read_text(), "acc.kyx")
    printed = KeYmaeraXPrinter().doprint(synthesis.monitor)
    variables = ", ".join(f"{v}, {v}post" for v in synthesis.resolved.variables)
    definitions = " ".join(f"Real {p};" for p in synthesis.resolved.parameters)
    text = (
        f'ArchiveEntry "back"\n Definitions {definitions} End.\n ProgramVariables Real '
        f"{variables}; End.\n Problem {printed} End.\nEnd.\n"
    )
    back = resolve_entry(parse_archive(text, "back.kyx")[0]).problem

    def post_of(node, children):
        if isinstance(node, ast.Var) and node.name.endswith("post"):
            return ast.Var(node.name[:-4], True)
        if isinstance(node, ast.Param):
            return ast.Param(node.name, False)
        if isinstance(node, (ast.And, ast.Or)):  # the parser reads `A | B | C` as binary
            return type(node)(
                tuple(
                    p
                    for part in node.parts
                    for p in (part.parts if type(part) is type(node) else (part,))
                )
            )
        return None

    assert transform(back, post_of) == transform(synthesis.monitor, post_of)


# ------------------------------------------------------------------- shipped models


def test_slc_kyx_synthesises_formula_1_with_the_frame():
    """The paper's model in normal form gives formula (1) and ModelPlex's frame: the monitor is
    equivalent (for z3, as quantifier-free formulas over the reals) to formula (1) ∧ p+ = p ∧
    v+ = v ∧ t+ = 0. By hand: the loop body binds p, v, a, t; the plant's domain at duration
    0 is v >= 0 & 0 <= eps, which every branch of formula (1) already implies (0 <= v, or
    0 <= vdes <= v; eps = 0.1); a is pinned by a+ (formula (1)'s own atoms), p and v stay, t is
    reset. The reduced monitor (--reduced) is formula (1) itself."""
    text = (ROOT / "models" / "slc.kyx").read_text()
    parameters = {"A": 3.0, "B": 3.0, "eps": 0.1}
    synthesis = monitor_of(text, "slc.kyx")[1]
    formula_1 = compile_file(ROOT / "models" / "slc.mx").monitors["slc"].monitor.formula
    frame = ast.And(
        tuple(
            ast.Compare("=", ast.Var(x, True), value)
            for x, value in (("p", ast.Var("p")), ("v", ast.Var("v")), ("t", ast.Num(0.0, "0")))
        )
    )
    assert equivalent(synthesis.monitor, ast.And((formula_1, frame)), parameters) is True
    assert (
        equivalent(monitor_of(text, "slc.kyx", reduced=True)[1].monitor, formula_1, parameters)
        is True
    )
    # and the check can fail: without the frame, or slightly changed, it is not equivalent
    assert equivalent(synthesis.monitor, formula_1, parameters) is False
    altered = ast.And((synthesis.monitor, ast.Compare("<", ast.Var("v"), ast.Num(100.0, "100"))))
    assert equivalent(altered, ast.And((formula_1, frame)), parameters) is False


@pytest.mark.parametrize("model", ["slc", "water_tank", "acc"])
def test_shipped_models_compile_and_their_monitor_is_the_controller(model):
    path = ROOT / "models" / f"{model}.kyx"
    compiled = compile_file(path)
    synthesis = compiled.controllers["ctrl"]
    module = dlreward.load(path)
    arguments = module.MONITORS["ctrl"]["arguments"]
    # the solver's states, judged by the executable semantics and by the module
    from dlreward.compiler.checks.solver import solver_states

    cm = compiled.monitors["ctrl"]
    checked = 0
    for state in solver_states(cm, compiled.model.parameters).states:
        values = dict(zip(arguments, state.values, strict=True))
        pre = {x: v for x, v in values.items() if not x.endswith("post")}
        post = {x[:-4]: v for x, v in values.items() if x.endswith("post")}
        oracle = accepts(
            synthesis.controller, pre, post, synthesis.bound, compiled.model.parameters
        )
        if oracle is not None:
            assert module.ctrl_verdict(*state.values) == oracle, (model, values)
            checked += 1
    assert checked >= 5


def test_the_command_line_from_model_to_monitor_and_reward(tmp_path, capsys):
    model = ROOT / "models" / "slc.kyx"
    assert main(["monitor", str(model), "-o", str(tmp_path / "slc_monitor.mx")]) == 0
    written = (tmp_path / "slc_monitor.mx").read_text()
    assert written.startswith("// Controller monitor synthesised by dlreward")
    assert "state p, v, vdes, d, e, a, t;" in written and "apost = -B()" in written
    assert main(["compile", str(model), "-o", str(tmp_path / "slc_kyx.py")]) == 0
    module = import_path(tmp_path / "slc_kyx.py")
    # (p, v, vdes, d, e, ppost, vpost, apost, tpost): the frame holds, so Q is formula (1)'s
    state = (0.0, 10.0, 13.89, 22.22, 250.0, 0.0, 10.0, 1.0, 0.0)
    assert tuple(module.MONITORS["ctrl"]["arguments"]) == (
        "p",
        "v",
        "vdes",
        "d",
        "e",
        "ppost",
        "vpost",
        "apost",
        "tpost",
    )
    assert module.ctrl_verdict(*state) is True
    assert module.ctrl_robustness(*state) == 2.0  # as formula (1)
    moved = state[:5] + (1.0,) + state[6:]  # the car jumped: p+ != p
    assert module.ctrl_verdict(*moved) is False


def test_an_mx_file_adds_rewards_to_a_synthesised_monitor(tmp_path):
    (tmp_path / "slc.kyx").write_text((ROOT / "models" / "slc.kyx").read_text())
    (tmp_path / "rewards.mx").write_text(
        'import "slc.kyx";\nreward LCR = logical_constraint(Q(ctrl), delta = 1);\n'
    )
    module = dlreward.load(tmp_path / "rewards.mx")
    # frame satisfied (p+ = p, v+ = v, t+ = 0): Q is formula (1)'s, -0.5 from a+ <= 0
    assert (
        module.LCR(100.0, 15.0, 13.89, 22.22, 250.0, 100.0, 15.0, 0.5, 0.0, -0.2)
        == -0.2 - 0.5 - 1.0
    )


def test_long_choices_are_flat():
    """A choice of 2,000 branches is walked flat (no recursion per branch)."""
    branches = " ++ ".join(f"a := {k};" for k in range(2000))
    monitor = synthesise(
        resolve_entry(
            parse_archive(
                f'ArchiveEntry "w"\n ProgramVariables Real x, a, t; End.\n Problem x > 0 -> '
                f"[{{{{ {branches} }} {PLANT}}}*] x > 0 End.\nEnd.\n".replace("x' = y", "x' = a"),
                "w.kyx",
            )[0]
        )
    ).monitor
    frame_x, frame_t, choice = monitor.parts  # the frame all branches share, factored out
    assert show(ast.And((frame_x, frame_t))) == "x+ = x & t+ = 0"
    assert isinstance(choice, ast.Or) and len(choice.parts) == 2000
    assert show(choice.parts[1999]) == "a+ = 1999"


def test_substitution_avoids_capture_by_quantifiers_and_modalities():
    """P[θ/x] replaces the free x only: a quantifier over x keeps its body, a quantifier over
    a variable of θ is renamed first (a fresh y_N), a modality's program and postcondition
    get θ when the program binds neither x nor a variable of θ, and otherwise the
    substitution is refused rather than capturing."""
    from dlreward.kyx import dl
    from dlreward.kyx.synthesis import substitute

    x, y, one, two = ast.Var("x"), ast.Var("y"), ast.Num(1.0), ast.Num(2.0)
    y_plus_1 = ast.BinOp("+", y, one)
    renamed = substitute(dl.Quantifier("exists", "y", ast.Compare("<", x, y)), "x", y_plus_1)
    fresh = renamed.variable
    assert fresh.startswith("y_") and renamed.kind == "exists"
    assert renamed.body == ast.Compare("<", y_plus_1, ast.Var(fresh))
    shadowed = dl.Quantifier("forall", "x", ast.Compare("<", x, y))
    assert substitute(shadowed, "x", two) is shadowed
    both = substitute(
        ast.And((ast.Compare(">", x, one), dl.Quantifier("forall", "y", ast.Compare(">", y, x)))),
        "x",
        y,
    )
    assert both.parts[0] == ast.Compare(">", y, one)
    inner = both.parts[1]
    assert inner.variable not in ("x", "y") and inner.body == ast.Compare(
        ">", ast.Var(inner.variable), y
    )
    tested = dl.Modality("diamond", dl.Test(ast.Compare(">", x, one)), ast.Compare("=", x, y))
    assert substitute(tested, "x", two) == dl.Modality(
        "diamond", dl.Test(ast.Compare(">", two, one)), ast.Compare("=", two, y)
    )
    untouched = dl.Modality("box", dl.Assign("y", one), ast.Compare(">", y, one))
    assert substitute(untouched, "x", two) is untouched
    with pytest.raises(MxError, match="binds x"):
        substitute(dl.Modality("box", dl.Assign("x", one), ast.Compare(">", x, one)), "x", two)
    with pytest.raises(MxError, match="binds y"):
        substitute(dl.Modality("box", dl.Assign("y", one), ast.Compare(">", x, y)), "x", y)


def _nested_blocks(n: int) -> str:
    """N_0 = `a := 0;`, N_k+1 = `{?x > k; {a := k; ++ N_k}}`: 2n blocks nested."""
    nested = "a := 0;"
    for k in range(n):
        nested = f"{{?x > {k}; {{a := {k}; ++ {nested}}}}}"
    return nested


def test_programs_nested_thousands_deep_are_synthesised():
    """By the axioms, with P the plant's part (x+ = x & a+ = a & t+ = 0, the domain 0 <= 1
    true): <N_0>P is P[0/a], <N_k+1>P is x > k & (P[k/a] | <N_k>P). The frame x+ = x, t+ = 0
    that both disjuncts have moves out of each disjunction (<N_1>P: both disjuncts are
    P[0/a], one is left), so for n >= 2 the monitor is x > n-1 & x+ = x & t+ = 0 & D_n-1
    with D_0 = `a+ = 0`, D_k = (a+ = k | x > k-1 & D_k-1). Checked as written for n = 1..3
    and by that induction, level by level, for 3,000 levels (6,000 nested blocks, which the
    recursive axioms refused)."""
    problem = "x > 0 -> [{{{} {}}}*] x > 0"
    assert (
        synthesised(problem.format(_nested_blocks(1), PLANT)) == "x > 0 & x+ = x & a+ = 0 & t+ = 0"
    )
    assert (
        synthesised(problem.format(_nested_blocks(2), PLANT))
        == "x > 1 & x+ = x & t+ = 0 & (a+ = 1 | x > 0 & a+ = 0)"
    )
    assert (
        synthesised(problem.format(_nested_blocks(3), PLANT))
        == "x > 2 & x+ = x & t+ = 0 & (a+ = 2 | x > 1 & (a+ = 1 | x > 0 & a+ = 0))"
    )
    n = 3000
    monitor = synthesised_monitor(problem.format(_nested_blocks(n), PLANT))
    assert isinstance(monitor, ast.And) and len(monitor.parts) == 4
    assert show(ast.And(monitor.parts[:3])) == f"x > {n - 1} & x+ = x & t+ = 0"
    d = monitor.parts[3]
    for k in range(n - 1, 0, -1):  # D_k = (a+ = k | x > k-1 & D_k-1)
        assert isinstance(d, ast.Or) and len(d.parts) == 2, k
        assert show(d.parts[0]) == f"a+ = {k}"
        rest = d.parts[1]
        assert isinstance(rest, ast.And) and len(rest.parts) == 2, k
        assert show(rest.parts[0]) == f"x > {k - 1}"
        d = rest.parts[1]
    assert show(d) == "a+ = 0"


def _nested_formula(n: int) -> str:
    """H_0 = `c > 0`, H_k = `(c > k | y > k & H_k-1)`: 2n connectives nested."""
    formula = "c > 0"
    for k in range(1, n + 1):
        formula = f"(c > {k} | y > {k} & {formula})"
    return formula


def test_formulas_nested_thousands_deep_are_synthesised():
    """A test `?[?H_n;]a > 0` after `c := x`: the box axiom makes it !H_n | a > 0, whose
    negation normal form is N_n | a > 0 with N_0 = `c <= 0`, N_k = c <= k & (y <= k | N_k-1)
    (De Morgan at each level), and `c := x` puts x for c there and in the frame c+ = c. So the
    monitor is (N_n[x/c] | a > 0) & x+ = x & c+ = x & t+ = 0: checked as written for n = 0..2
    and by that induction for a formula 6,000 connectives deep (expansion of the modality,
    negation normal form, substitution, instantiation, simplification and pruning all walk
    it)."""
    problem = "x > 0 -> [{{c := x; ?[?{};]a > 0; {}}}*] x > 0"
    frame = " & x+ = x & c+ = x & t+ = 0"
    assert synthesised(problem.format(_nested_formula(0), PLANT)) == "(x <= 0 | a > 0)" + frame
    assert (
        synthesised(problem.format(_nested_formula(1), PLANT))
        == "(x <= 1 & (y <= 1 | x <= 0) | a > 0)" + frame
    )
    assert (
        synthesised(problem.format(_nested_formula(2), PLANT))
        == "(x <= 2 & (y <= 2 | x <= 1 & (y <= 1 | x <= 0)) | a > 0)" + frame
    )
    n = 3000
    monitor = synthesised_monitor(problem.format(_nested_formula(n), PLANT))
    assert isinstance(monitor, ast.And) and len(monitor.parts) == 4
    assert " & " + show(ast.And(monitor.parts[1:])) == frame
    test = monitor.parts[0]
    assert isinstance(test, ast.Or) and show(test.parts[1]) == "a > 0"
    negated = test.parts[0]
    for k in range(n, 0, -1):  # N_k = x <= k & (y <= k | N_k-1)
        assert isinstance(negated, ast.And) and len(negated.parts) == 2, k
        assert show(negated.parts[0]) == f"x <= {k}"
        choice = negated.parts[1]
        assert isinstance(choice, ast.Or) and len(choice.parts) == 2, k
        assert show(choice.parts[0]) == f"y <= {k}"
        negated = choice.parts[1]
    assert show(negated) == "x <= 0"


def _nested_quantified(n: int) -> str:
    """E_0 = `\\exists z (z = c & z > 0)`, E_k = `(c > k | y > k & E_k-1)`."""
    formula = "\\exists z (z = c & z > 0)"
    for k in range(1, n + 1):
        formula = f"(c > {k} | y > {k} & {formula})"
    return formula


def test_a_quantifier_nested_thousands_deep_is_bound_and_eliminated():
    """Resolving binds z in the body of its quantifier, wherever it stands: at the bottom of a
    formula 6,000 connectives deep. z = c pins z, so E_0 is c > 0, and c := x makes the test
    M_n = x > n | y > n & M_n-1 with M_0 = x > 0 (derived by hand, checked as written for
    n = 0..2 and by that induction for n = 3,000)."""
    problem = "x > 0 -> [{{c := x; ?{}; {}}}*] x > 0"
    frame = " & x+ = x & c+ = x & t+ = 0"
    assert synthesised(problem.format(_nested_quantified(0), PLANT)) == "x > 0" + frame
    assert (
        synthesised(problem.format(_nested_quantified(1), PLANT))
        == "(x > 1 | y > 1 & x > 0)" + frame
    )
    assert (
        synthesised(problem.format(_nested_quantified(2), PLANT))
        == "(x > 2 | y > 2 & (x > 1 | y > 1 & x > 0))" + frame
    )
    n = 3000
    monitor = synthesised_monitor(problem.format(_nested_quantified(n), PLANT))
    assert isinstance(monitor, ast.And) and " & " + show(ast.And(monitor.parts[1:])) == frame
    test = monitor.parts[0]
    for k in range(n, 0, -1):  # M_k = x > k | y > k & M_k-1
        assert isinstance(test, ast.Or) and len(test.parts) == 2, k
        assert show(test.parts[0]) == f"x > {k}"
        conjunction = test.parts[1]
        assert isinstance(conjunction, ast.And) and len(conjunction.parts) == 2, k
        assert show(conjunction.parts[0]) == f"y > {k}"
        test = conjunction.parts[1]
    assert show(test) == "x > 0"


def test_the_semantics_walks_long_choices_and_refuses_too_many_paths():
    """2,000 alternatives are 2,000 paths (no recursion per branch); a product of choices with
    more paths than the semantics enumerates is undecided (None), never a silent False."""
    long_choice = resolve_entry(
        parse_archive(
            'ArchiveEntry "w"\n ProgramVariables Real x, a; End.\n Problem <'
            + " ++ ".join(f"a := {k};" for k in range(2000))
            + "> apost = a End.\nEnd.\n".replace("apost", "a"),
            "w.kyx",
        )[0]
    )
    program = long_choice.problem.program
    assert accepts(program, {"x": 0, "a": 5}, {"a": 1999}, ("a",), {}) is True
    assert accepts(program, {"x": 0, "a": 5}, {"a": 2000}, ("a",), {}) is False
    wide = " ".join("{a := a + 1; ++ a := a + 2;}" for _ in range(13))  # 2^13 paths
    product = resolve_entry(
        parse_archive(
            f'ArchiveEntry "p"\n ProgramVariables Real x, a; End.\n Problem <{wide}> a = a '
            "End.\nEnd.\n",
            "p.kyx",
        )[0]
    ).problem.program
    assert accepts(product, {"x": 0, "a": 0}, {"a": 13}, ("a",), {}) is None


def test_the_cache_key_covers_the_front_end_of_every_registered_kind():
    # dlreward.load(model.kyx) caches the module it compiled: a changed synthesis (or oracle,
    # which shapes the sign test) must not hand out the module the old one made
    import sys

    from dlreward.build import fingerprinted_files
    from dlreward.compiler import frontends

    files = fingerprinted_files()
    for front_end in frontends.REGISTERED.values():
        for function in (front_end.translate, front_end.oracle):
            package = Path(sys.modules[function.__module__].__file__).resolve().parent
            assert sorted(package.glob("*.py")) == [f for f in files if f.parent == package]
