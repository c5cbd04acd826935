"""What a new user tripped over (issue 27, item 8): each point as the user met it.

Every expected text is written here by hand from what the command should say, not pasted from
its output; the commands run as a user runs them (`main`, or the installed entry point).
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest

from dlreward.cli import main
from dlreward.compiler import compile_text
from dlreward.compiler.errors import MxError

ROOT = Path(__file__).resolve().parents[1]
SLC = str(ROOT / "models" / "slc.mx")
COMMAND = [sys.executable, "-m", "dlreward.cli"]


def test_a_closed_pipe_ends_the_command_quietly():
    """`dlreward show ... | head -1` printed a BrokenPipeError traceback in about 1 of 5 runs
    (when head closed the pipe before the output was flushed). Closing our end before the
    command writes anything makes it happen every time."""
    process = subprocess.Popen(
        COMMAND + ["show", SLC, "--stage", "parsed"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    process.stdout.close()
    error = process.stderr.read().decode()
    assert process.wait(timeout=300) == 141  # as a command that SIGPIPE ended
    assert "Traceback" not in error and "BrokenPipe" not in error, error


# ------------------------------------------------------------------ scaling rules


SCALED = "state v, x;\nmonitor m = v+ > 0 & x > 1;\nscaling C(r) = r^3;\n"


def test_a_rule_that_scales_no_leaf_is_an_error_at_the_rule():
    """`with C on {v}` where the only leaf of v reads v+ scaled nothing, silently."""
    with pytest.raises(MxError) as raised:
        compile_text(SCALED + "safety s = Q(m) with C on {v};\n", "s.mx")
    message = str(raised.value)
    assert message.startswith("s.mx:4:22: error: 'C on {v}' scales no leaf")
    assert "its leaves read v+, x" in message
    with pytest.raises(MxError, match="'C on \\(x - 2\\)' scales no leaf"):
        compile_text(SCALED + "safety s = Q(m) with C on (x - 2);\n", "t.mx")
    # the second rule would scale x - 1, but the first took every leaf already
    with pytest.raises(MxError, match="'C on \\{x\\}' scales no leaf"):
        compile_text(SCALED + "safety s = Q(m) with C on {v+, x}, C on {x};\n", "u.mx")


@pytest.mark.parametrize("spelling", ["v+", "vpost"])
def test_a_rule_names_a_post_state_as_the_language_spells_it(spelling):
    """`on {v+}` was a syntax error, though v+ is the documented post-state spelling."""
    compiled = compile_text(SCALED + f"safety s = Q(m) with C on {{{spelling}}};\n", "s.mx")
    from dlreward.compiler.language.show import show

    assert show(compiled.safeties["s"].tree) == "min(C(v+), x - 1)"


# ----------------------------------------------------------------------- eval


def test_eval_takes_a_post_state_as_a_plus_and_a_whole_state(capsys):
    """By hand at this state: Q(slc) = A - a+ = 3 - 1 = 2 (the deciding atom a+ <= A). The
    state variable a is not read by the monitor (it reads a+), and is accepted all the same."""
    assert (
        main(
            ["eval", SLC, "--at", "p=0", "v=10", "vdes=13.89", "d=22.22", "e=250", "a+=1", "a=0.5"]
        )
        == 0
    )
    assert "slc: verdict True, Q = 2, deciding atom 3: a+ <= A" in capsys.readouterr().out
    assert (
        main(
            [
                "eval",
                SLC,
                "--at",
                "p=0",
                "v=10",
                "vdes=13.89",
                "d=22.22",
                "e=250",
                "apost=1",
                "speed=3",
            ]
        )
        == 1
    )
    error = capsys.readouterr().err
    assert "--at names no state variable or argument of the monitors: speed" in error
    assert "state: p, v, vdes, d, e, a;" in error


# --------------------------------------------------------------------- reading


def test_a_byte_order_mark_is_read_and_a_bad_byte_is_placed(tmp_path, capsys):
    marked = tmp_path / "marked.mx"
    marked.write_bytes(b"\xef\xbb\xbfstate x;\nmonitor m = x > 0;\n")
    assert main(["eval", str(marked), "--at", "x=2"]) == 0
    assert "m: verdict True, Q = 2" in capsys.readouterr().out
    latin = tmp_path / "latin.mx"
    latin.write_bytes(b"state x;\nmonitor m = x > 0; // caf\xe9\n")
    assert main(["compile", str(latin), "-o", str(tmp_path / "r.py")]) == 1
    error = capsys.readouterr().err
    # line 2, column 26: `monitor m = x > 0; // caf` is 25 characters
    assert error.startswith(f"{latin}:2:26: error: not UTF-8 text: byte b'\\xe9'")
    assert not (tmp_path / "r.py").exists()


def test_show_parsed_puts_one_bar_before_each_disjunct(capsys):
    """slc's third disjunct printed as `| | 0 <= v & ...` (the parser nests `|` rightwards)."""
    assert main(["show", SLC, "--stage", "parsed"]) == 0
    lines = capsys.readouterr().out.splitlines()
    formula = [line for line in lines[1:] if not line.lstrip().startswith("atom")]
    assert [line.lstrip()[:2] for line in formula] == ["0 ", "| ", "| "]
    assert formula[2].lstrip().startswith("| 0 <= v & a+ = -B")
    assert not any("| |" in line for line in lines)


@pytest.mark.parametrize(
    "names, verb",
    [
        (["Amx"], "has no 'param' declaration: it is an"),
        (["Amx", "Bmx"], "have no 'param' declaration: they are"),
    ],
)
def test_the_free_constant_note_agrees_in_number(tmp_path, capsys, names, verb):
    source = tmp_path / "free.mx"
    source.write_text(
        "state x;\nmonitor m = " + " & ".join(f"x > {n}()" for n in names) + ";\n", encoding="utf-8"
    )
    assert main(["compile", str(source), "-o", str(tmp_path / "r.py")]) == 0
    assert f"note: {', '.join(n + '()' for n in names)} {verb}" in capsys.readouterr().err


# ----------------------------------------------------------------------- compile


IMPORTS = 'import "scalings.mx";\nstate x;\nmonitor m = x > 0;\nscaling C(r) = r^3;\n'


def test_a_compile_reports_the_scalings_it_uses_and_q_silences_it(tmp_path, capsys):
    """The library brings strong_penalty, boundary_preference and distance_preference; this
    file uses strong_penalty only, so that one and its own C (unused, but written here) are
    reported, in the order they are declared; `-q` prints nothing at all."""
    source = tmp_path / "imports.mx"
    source.write_text(
        IMPORTS + "reward R = logical_constraint(strong_penalty(Q(m)));\n", encoding="utf-8"
    )
    assert main(["compile", str(source), "-o", str(tmp_path / "r.py")]) == 0
    out = capsys.readouterr().out
    assert [line.split(":")[0] for line in out.splitlines() if "Def. 4" in line] == [
        "scaling strong_penalty",
        "scaling C",
    ]
    assert main(["compile", str(source), "-o", str(tmp_path / "r.py"), "-q"]) == 0
    assert capsys.readouterr().out == ""


def test_a_long_sign_test_summary_has_one_note_per_line():
    from dlreward.compiler.checks.signtest import _summary

    data = {
        "name": "m",
        "states": [(1.0,)] * 5,
        "boundary": 1,
        "outside": [],
        "notes": ["z3 gave up on atom 3", "atom 4 reads exp: tested on random states"],
    }
    from dlreward.compiler.language import ast

    assert _summary(data, ast.Compare(">", ast.Var("x"), ast.Num(0.0))).splitlines() == [
        "sign test of m: 4 solver states kept, 1 boundary (rounding flips or leaves open the "
        "solver's verdict), 0 outside the domain",
        "  - z3 gave up on atom 3",
        "  - atom 4 reads exp: tested on random states",
    ]


def test_the_test_command_shows_why_tests_skip():
    command = (ROOT / "scripts" / "test.sh").read_text(encoding="utf-8")
    assert any(
        line.startswith(".venv/bin/python -m pytest") and " -rs" in line
        for line in command.splitlines()
    )


# ------------------------------------------------------------------ the example


def test_a_short_run_s_figure_4_is_drawn_to_its_own_epochs(tmp_path, monkeypatch):
    """The quick example trains 20 epochs; Fig. 4 was drawn to the paper's 3,000, squeezing
    them against the axis. A run that reaches the paper's epochs still gets them."""
    from dlreward.experiments import report
    from dlreward.experiments.config import TrainConfig, save_config
    from dlreward.experiments.groups import group_runs

    limits = []
    real_save = report._save

    def recording_save(plt, figure, axes, *args, **kwargs):
        limits.append(axes.get_xlim())
        return real_save(plt, figure, axes, *args, **kwargs)

    monkeypatch.setattr(report, "_save", recording_save)
    for name, epochs in (("short", 20), ("long", 1400)):
        run = tmp_path / name / "lcr1-seed0"
        run.mkdir(parents=True)
        save_config(TrainConfig(agent="lcr1", library="jax").resolved(), run / "config.json")
        with (run / "metrics.csv").open("w", newline="") as file:
            writer = csv.writer(file)
            writer.writerow(["epoch", "step", "eval_return"])
            for epoch in range(10, epochs + 1, 10):
                writer.writerow([epoch, 100_000 + 1000 * epoch, -float(epoch)])
        report.draw_training_return(group_runs([run]), tmp_path / f"{name}.png", 0.9)
    (short, long) = limits
    assert short[1] < 25  # 20 epochs and a margin
    assert long[1] >= 3000  # the paper's span, up to learning epoch 3,000


def test_the_quick_look_is_named_for_the_time_it_takes():
    text = (ROOT / "docs" / "experiments.md").read_text(encoding="utf-8")
    heading = next(line for line in text.splitlines() if line.startswith("## Quick look"))
    assert "three minutes" not in heading
