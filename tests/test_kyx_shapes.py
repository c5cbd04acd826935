"""Where the monitored program sits in a KeYmaera X problem (issue 27, item 1).

Older models put the loop inside the postcondition of an initialisation,
`[init](A -> [{ctrl; plant}*]S)` or `[init][{ctrl; plant}*]S`. ModelPlex monitors the loop
body there as it does in `A -> [init; {ctrl; plant}*]S`; the initialisation and `A` are the
initial condition (docs/semantics.md, "What is monitored"). Each shape is checked against its
twin written in the plain shape `A -> [{body}*]S`, whose monitor is derived by hand. A program
whose postcondition still holds a modality is never monitored as if it had none: either the
modality is followed or the problem is refused at it.
"""

from __future__ import annotations

import itertools

import pytest

from dlreward.compiler.errors import MxError
from dlreward.compiler.language.show import show
from dlreward.kyx import monitor_of

VARIABLES = "ProgramVariables Real x, v, a, s; End."
BODY = "{{a := -1; ++ ?x + v < 10; a := 1;} {x' = v, v' = a & v >= 0}}*"
# The twin: the loop body, its plant for duration 0, the frame over BV(body) = {x, v, a}. By
# hand: both branches keep x and v (the ODE at duration 0), require its domain v >= 0, and set
# a+ to -1, or to 1 where x + v < 10.
TWIN_MONITOR = "v >= 0 & x+ = x & v+ = v & (a+ = -1 | x + v < 10 & a+ = 1)"


def archive(problem: str, variables: str = VARIABLES) -> str:
    return f'ArchiveEntry "shape"\n{variables}\nProblem\n  {problem}\nEnd.\nEnd.\n'


def synthesis(problem: str, variables: str = VARIABLES):
    return monitor_of(archive(problem, variables), "shape.kyx")[1]


def test_the_twin_is_the_loop_body_by_hand():
    twin = synthesis(f"v >= 0 -> [{BODY}] x <= 10")
    assert show(twin.monitor) == TWIN_MONITOR
    assert twin.bound == ("x", "v", "a")


# (the problem, how the origin reads) for every shape with the loop inside
LOOP_SHAPES = {
    # the example: before the fix this gave `monitor ctrl = spost = 0;`, exit 0
    "init box, then A -> loop": f"[s := 0;](v >= 0 -> [{BODY}] x <= 10)",
    "init box, then the loop": f"v >= 0 -> [s := 0;][{BODY}] x <= 10",
    "init ; loop (one box)": f"v >= 0 -> [s := 0; {BODY}] x <= 10",
    "two init boxes with premises": f"[s := 0;](v >= 0 -> [x := x;](s = 0 -> [{BODY}] x <= 10))",
    "premise, init box, premise": f"v >= 0 -> [s := 1;](s > 0 -> [{BODY}] x <= 10)",
    "universal quantifier on top": f"\\forall s (v >= 0 -> [{BODY}] x <= 10)",
    "quantifier after the init": f"[s := 0;]\\forall x (v >= 0 -> [{BODY}] x <= 10)",
}


@pytest.mark.parametrize("shape", sorted(LOOP_SHAPES))
def test_the_loop_is_found_inside_an_initialisation_s_postcondition(shape):
    found = synthesis(LOOP_SHAPES[shape])
    assert show(found.monitor) == TWIN_MONITOR, shape
    assert found.bound == ("x", "v", "a")
    assert found.origin.startswith("the loop {ctrl; plant}*")
    assert ("after its initialisation" in found.origin) == ("init" in shape)


def test_a_universal_quantifier_on_top_is_stripped_with_a_note():
    found = synthesis(f"\\forall s \\forall x (v >= 0 -> [{BODY}] x <= 10)")
    assert show(found.monitor) == TWIN_MONITOR
    (note,) = found.notes
    assert "universal quantifier over s, x" in note and "free" in note
    assert synthesis(f"v >= 0 -> [{BODY}] x <= 10").notes == ()


def test_the_initialisation_s_premises_on_constants_are_constant_assumptions():
    """`[init](b > 0 -> [loop]S)`: b > 0 reads a constant only, so it holds in every state of
    a run and the sign test judges states inside it, as for a premise before the program."""
    found = synthesis(
        f"[s := 0;](b > 0 & v >= 0 -> [{BODY}] x <= 10)", "Definitions Real b; End.\n" + VARIABLES
    )
    assert show(found.assumptions) == "b() > 0 & v >= 0"


def test_boxes_without_a_loop_in_sequence_are_one_program():
    """`[α](A -> [β]P)` is `[α; ?A; β]P`: with no loop anywhere, the monitored program is the
    sequence, so the monitor reads both assignments and the test between them."""
    chained = synthesis("[s := x;](s > 0 -> [x := s + 1;] x > 1)")
    written = synthesis("[s := x; ?s > 0; x := s + 1;] x > 1")
    assert show(chained.monitor) == show(written.monitor) == "x > 0 & x+ = x + 1 & s+ = x"
    assert "in sequence" in chained.origin


@pytest.mark.parametrize(
    "problem, at",
    [
        # a modality that is not the postcondition's conclusion: refused where it stands
        (f"[s := 0;](v >= 0 -> [{BODY}] x <= 10 & s = 0)", f"[{BODY}]"),
        (f"[s := 0;](s = 1 | [{BODY}] x <= 10)", f"[{BODY}]"),
        (f"[s := 0;]([{BODY}] x <= 10 <-> v >= 0)", f"[{BODY}]"),
        ("[s := 0;](v >= 0 -> \\exists a [x := a;] x > 0)", "[x := a;]"),
        ("[s := 0;](!<x := 1;> x > 0)", "<x := 1;>"),
    ],
)
def test_a_modality_elsewhere_in_a_postcondition_is_refused_at_its_position(problem, at):
    with pytest.raises(MxError) as raised:
        synthesis(problem)
    message = str(raised.value)
    column = 3 + problem.index(at)  # the problem starts at column 3 of line 4
    assert f"shape.kyx:4:{column}:" in message
    assert "wrong program" in message


# Every way of wrapping the loop that the reader follows, and some it must refuse: whatever the
# wrapping, the result is the loop body's monitor or a positioned refusal, never a monitor of
# the initialisation alone (`s+ = 0` and nothing about a+).
WRAPPERS = [
    "{}",
    "v >= 0 -> {}",
    "[s := 0;]({})",
    "[s := 0;]{}",
    "\\forall s ({})",
    "[s := 0;](v >= 0 -> {})",
    "[s := 0;]({} & v >= 0)",
    "[s := 0;](v >= 0 | {})",
    "[s := 0;](!!{})",
    "[s := 0;](v >= 0 <-> {})",
    "[s := 0;]\\forall x ({})",
]


@pytest.mark.parametrize("outer, inner", list(itertools.product(WRAPPERS, repeat=2)))
def test_a_monitor_of_the_initialisation_alone_is_impossible(outer, inner):
    problem = outer.format(inner.format(f"[{BODY}] x <= 10"))
    try:
        found = synthesis(problem)
    except MxError as error:
        assert "shape.kyx:4:" in str(error) and "modality" in str(error)
        return
    assert show(found.monitor) == TWIN_MONITOR, problem


def test_the_command_line_says_how_it_read_the_quantifier(tmp_path, capsys):
    from dlreward.cli import main

    model = tmp_path / "forall.kyx"
    model.write_text(archive(f"\\forall s (v >= 0 -> [{BODY}] x <= 10)"), encoding="utf-8")
    assert main(["monitor", str(model)]) == 0
    captured = capsys.readouterr()
    assert f"note: {model}: the universal quantifier over s before the program" in captured.err
    assert "after its initialisation" not in captured.out


def test_a_specification_whose_postcondition_holds_a_program_is_refused_at_it():
    """`<ctrl>(xpost = x & <α>P)` reached z3 with the modality still in it (a traceback)."""
    problem = "<x := 1;>(xpost = x & <v := 2;> v > 0)"
    with pytest.raises(MxError) as raised:
        synthesis(problem, "ProgramVariables Real x, v, xpost; End.")
    message = str(raised.value)
    assert f"shape.kyx:4:{3 + problem.index('<v := 2;>')}:" in message
    assert "postcondition of the specification" in message
