"""Train two agents of the paper side by side, evaluate them and write a report, in minutes.

    .venv/bin/python examples/compare_two_agents.py        # baseline vs LCR(1)
    .venv/bin/python examples/compare_two_agents.py --agents lcr2 pbrs2 --steps 40000

A short version of the paper's experiment (Sect. 5) with the same code path as the full one
(`dlreward sweep`, `dlreward evaluate`, `dlreward report`, docs/experiments.md): 20,000 steps per
agent instead of 3,000,000, 2,000 warm-up steps instead of 100,000, an evaluation every 2 epochs
on 3 episodes. Both agents train at once, one per CPU core: 7 min on a 2-core AMD EPYC
virtual machine, under 3 min on a faster 2-core Xeon.

Both agents use the learning rate 1e-4 here: the paper's 1e-5 for the monitor rewards is meant for
its 3,000 epochs, and at 20 epochs an LCR(1) agent with it has not yet learned to leave the start
(`--paper-learning-rates` uses the agents' own rates). At this budget the baseline agent drives
the track but still speeds; LCR(1), whose safety reward comes from the monitor, drives it below
the limits. Read the result as a demonstration of the pipeline, not as the paper's numbers.

Output: `runs/example/<agent>-seed<seed>/` (config, metrics, TensorBoard logs, checkpoints,
evaluation) and `runs/example/report/report.md` with Fig. 4, 5a and 5b.
"""

import argparse
import dataclasses
import time
from pathlib import Path

from dlreward.experiments.agents import AGENTS
from dlreward.experiments.config import TrainConfig
from dlreward.experiments.evaluate import evaluate_runs
from dlreward.experiments.report import write_report
from dlreward.experiments.sweep import run_folder, sweep


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", nargs=2, default=["baseline", "lcr1"], choices=list(AGENTS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument(
        "--learning-rate",
        type=float,
        default=1e-4,
        help="one learning rate for both agents (default 1e-4)",
    )
    parser.add_argument(
        "--paper-learning-rates",
        action="store_true",
        help="use each agent's own rate (1e-4 baseline, 1e-5 monitor rewards)",
    )
    parser.add_argument("--out", default="runs/example")
    args = parser.parse_args()

    base = TrainConfig(
        steps=args.steps,
        learning_starts=min(2_000, args.steps // 10),
        epoch_steps=1_000,
        eval_every_epochs=2,
        eval_episodes=3,
        checkpoint_every_epochs=10,
        buffer_size=max(args.steps, 1_000),
        learning_rate=None if args.paper_learning_rates else args.learning_rate,
    )
    started = time.perf_counter()
    results = sweep(base, args.agents, [args.seed], args.out, workers=2)
    if not all(result["ok"] for result in results):
        raise SystemExit("training failed, see the messages above")
    runs = [run_folder(Path(args.out), agent, args.seed) for agent in args.agents]
    evaluate_runs(runs, out=Path(args.out), episodes=5)
    report = write_report(runs, out=Path(args.out) / "report")
    print(f"\n{report} written after {time.perf_counter() - started:.0f} s; the table:\n")
    print("\n".join(line for line in report.read_text().splitlines() if line.startswith("|")))
    print(
        "\nsettings:",
        {
            k: v
            for k, v in dataclasses.asdict(base).items()
            if k
            in ("steps", "learning_starts", "eval_every_epochs", "eval_episodes", "learning_rate")
        },
    )


if __name__ == "__main__":
    main()
