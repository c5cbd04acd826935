"""Smoke test of the experiment harness (CI): all five agents trained for a few hundred steps by
`sweep` on two worker processes, one run resumed, then `evaluate` and `report`; asserts the run
folders, metrics, evaluation files, figures and table. Tiny sizes throughout: 300 steps,
100 warm-up steps, epochs of 50 steps, evaluation of 2 episodes of at most 100 steps (episodes
in training end there too: nothing here needs longer ones, and every evaluation plays them)."""

import csv
import importlib.util
import json
import os

import pytest

# the harness trains stable-baselines3's SAC by default: the `train` extra
pytest.importorskip("stable_baselines3", reason="needs the train extra (stable-baselines3)")

from dlreward.experiments.agents import AGENTS  # noqa: E402
from dlreward.experiments.commands import main  # noqa: E402

EPISODE_STEPS = 100  # the time limit of an episode
TINY = [
    "--steps",
    "300",
    "--learning-starts",
    "100",
    "--epoch-steps",
    "50",
    "--eval-every-epochs",
    "2",
    "--eval-episodes",
    "2",
    "--checkpoint-every-epochs",
    "4",
    "--buffer-size",
    "1000",
    "--batch-size",
    "32",
    "--max-episode-steps",
    str(EPISODE_STEPS),
]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def read_csv(path):
    with open(path, newline="") as file:
        return list(csv.DictReader(file))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("runs")
    assert (
        main(
            [
                "sweep",
                "--agents",
                *AGENTS,
                "--seeds",
                "0",
                "--out",
                str(folder),
                "--workers",
                "2",
                *TINY,
            ]
        )
        == 0
    )
    return folder


def test_sweep_trains_every_agent(runs):
    for name, agent in AGENTS.items():
        run = runs / f"{name}-seed0"
        config = json.loads((run / "config.json").read_text())
        assert config["agent"] == name and config["seed"] == 0 and config["steps"] == 300
        assert config["learning_rate"] == agent.learning_rate  # 1e-4 baseline, 1e-5 the others
        assert config["mapping"] == agent.mapping
        assert config["hidden_layers"] == [64, 64] and config["gamma"] == 0.99
        assert config["tau"] == 0.01 and config["target_entropy"] == -1.0
        training = json.loads((run / "training.json").read_text())
        assert training["steps"] == 300 and training["steps_per_second"] > 0
        if len(getattr(os, "sched_getaffinity", lambda _: ())(0)) >= 2:  # pinned: one CPU each
            assert len(training["cpus"]) == 1, training["cpus"]
        assert (run / "model.zip").stat().st_size > 10_000
        assert json.loads((run / "checkpoint" / "state.json").read_text())["step"] == 300
        assert (run / "checkpoint" / "replay_buffer.pkl").is_file()
        events = [p.name for p in (run / "tensorboard").iterdir()]
        assert any(name.startswith("events.out.tfevents") for name in events)

        rows = read_csv(run / "metrics.csv")
        assert [int(r["epoch"]) for r in rows] == [2, 4, 6]
        assert [int(r["step"]) for r in rows] == [100, 200, 300]
        for row in rows:
            # (2) is never positive
            assert -EPISODE_STEPS * 5 < float(row["eval_baseline_return"]) < 0
            assert 0 < float(row["eval_episode_steps"]) <= EPISODE_STEPS
            assert float(row["eval_monitor_violations"]) >= 0
            if name == "baseline":  # trained on (2): its training return is the baseline return
                assert float(row["eval_return"]) == pytest.approx(
                    float(row["eval_baseline_return"])
                )


def test_resume_continues_from_the_checkpoint(runs, capsys):
    run = runs / "lcr1-seed0"
    assert main(["train", "--out", str(run), "--agent", "lcr1"]) == 1
    assert "pass --resume" in capsys.readouterr().err
    assert main(["train", "--out", str(run), "--resume", "--batch-size", "64"]) == 1
    assert "cannot resume" in capsys.readouterr().err
    assert (
        main(["train", "--out", str(run), "--resume", "--steps", "400", "--no-progress-bar"]) == 0
    )
    rows = read_csv(run / "metrics.csv")
    assert [int(r["step"]) for r in rows] == [100, 200, 300, 400]
    assert json.loads((run / "checkpoint" / "state.json").read_text())["step"] == 400
    assert json.loads((run / "training.json").read_text())["session_steps"] == 100


def test_evaluate_and_report(runs):
    assert main(["evaluate", str(runs), "--episodes", "2"]) == 0
    for name in AGENTS:
        run = runs / f"{name}-seed0"
        evaluation = json.loads((run / "evaluation.json").read_text())
        mean = evaluation["mean"]
        assert evaluation["agent"] == name and len(evaluation["per_episode"]) == 2
        assert mean["baseline_return"] < 0 and 0 < mean["episode_steps"] <= EPISODE_STEPS
        assert mean["speeding_steps"] >= mean["speeding_events"] >= 0
        assert mean["max_kmh_over"] >= 0 and mean["monitor_violations"] >= 0
        # 3 evaluations (4 for the resumed lcr1): converged only if at least 3 lie in the
        # band at the end
        assert evaluation["evaluations"] == (4 if name == "lcr1" else 3)
        assert evaluation["epochs_until_convergence"] in (None, 2, 4)
        trajectory = read_csv(run / "evaluation_trajectory.csv")
        assert len(trajectory) == mean["episode_steps"]
        for row in trajectory[:5]:
            assert float(row["vdes_minus_v_kmh"]) == pytest.approx(
                float(row["speed_limit_kmh"]) - float(row["speed_kmh"]), abs=1e-3
            )
    per_run = read_csv(runs / "evaluation.csv")
    assert sorted(r["agent"] for r in per_run) == sorted(AGENTS)
    summary = json.loads((runs / "evaluation_summary.json").read_text())
    # lcr1 was resumed to 400 steps: the runs differ in `steps`, and every label says so
    labels = [f"{a.label} [steps={400 if a.name == 'lcr1' else 300}]" for a in AGENTS.values()]
    assert [row["label"] for row in summary] == labels

    assert main(["report", str(runs)]) == 0
    report = runs / "report"
    for figure in ("fig4_training_return.png", "fig5a_baseline_reward.png", "fig5b_speed_gap.png"):
        data = (report / figure).read_bytes()
        assert data.startswith(PNG_SIGNATURE) and len(data) > 10_000
    table = (report / "report.md").read_text()
    for label in labels:
        assert f"| {label} | 1 |" in table and f"- {label}: 1 run (seeds 0)" in table
    assert "n/a" not in table and "![fig4_training_return.png]" in table
    assert "**Mixed settings**: the groups were trained with different steps" in table


def test_ray_backend_without_ray(runs, capsys):
    if importlib.util.find_spec("ray") is not None:
        pytest.skip("Ray is installed")
    assert (
        main(["sweep", "--agents", "baseline", "--out", str(runs), "--backend", "ray", *TINY]) == 1
    )
    assert "pip install 'dlreward[ray]'" in capsys.readouterr().err


def test_ray_backend_runs_the_same_jobs(tmp_path):
    """With the `ray` extra installed, a sweep runs its jobs as Ray tasks on a local cluster."""
    pytest.importorskip("ray")
    out = tmp_path / "ray-runs"
    assert (
        main(
            [
                "sweep",
                "--agents",
                "baseline",
                "--seeds",
                "0",
                "--out",
                str(out),
                "--workers",
                "1",
                "--backend",
                "ray",
                *TINY,
            ]
        )
        == 0
    )
    metrics = read_csv(out / "baseline-seed0" / "metrics.csv")
    assert metrics and float(metrics[-1]["step"]) == 300


def test_a_run_that_cannot_learn_says_so(tmp_path, capsys):
    assert (
        main(
            [
                "train",
                "--out",
                str(tmp_path / "short"),
                "--agent",
                "baseline",
                *TINY[2:],
                "--steps",
                "60",
                "--no-progress-bar",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "warning: --steps 60 <= --learning-starts 100" in out and "never learns" in out
    assert "never evaluated" in out  # 60 < one evaluation interval of 100 steps
    assert "learning begins" not in out


def test_sbx_trains_resumes_and_evaluates_like_sb3(tmp_path, capsys, request):
    """`--library sbx`: the same harness (checkpoints, resume, evaluation) on SBX's SAC, also in
    a process that has turned JAX's 64-bit mode on (as dlreward's JAX target asks users to)."""
    pytest.importorskip("sbx")
    import jax

    previous = jax.config.jax_enable_x64
    jax.config.update("jax_enable_x64", True)
    request.addfinalizer(lambda: jax.config.update("jax_enable_x64", previous))
    run = tmp_path / "sbx"
    assert (
        main(
            [
                "train",
                "--out",
                str(run),
                "--agent",
                "lcr1",
                "--library",
                "sbx",
                *TINY,
                "--no-progress-bar",
            ]
        )
        == 0
    )
    assert (
        "step 101: 100 warm-up steps of random actions done, learning begins"
        in capsys.readouterr().out
    )
    training = json.loads((run / "training.json").read_text())
    assert training["library"] == "sbx" and "sbx" in training["versions"]
    assert [int(r["step"]) for r in read_csv(run / "metrics.csv")] == [100, 200, 300]
    assert (
        main(["train", "--out", str(run), "--resume", "--steps", "400", "--no-progress-bar"]) == 0
    )
    assert [int(r["step"]) for r in read_csv(run / "metrics.csv")] == [100, 200, 300, 400]
    assert main(["evaluate", str(run), "--episodes", "2"]) == 0
    evaluation = json.loads((run / "evaluation.json").read_text())
    assert evaluation["trained_steps"] == 400 and len(evaluation["per_episode"]) == 2
