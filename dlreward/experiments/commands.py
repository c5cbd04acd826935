"""The experiment subcommands of the `dlreward` command line: train, evaluate, report,
findings, publish, sweep.

`dlreward/cli.py` calls `add_parsers(subparsers)` and then `args.handler(args)`, which returns the
exit code (0 on success, 1 for a user error, reported as one line on stderr, as in
`dlreward/cli.py`). The training code
(torch, stable-baselines3, matplotlib) is imported only when a command runs, so `dlreward --help`
stays fast.

    dlreward train --agent lcr1 --seed 0 --steps 3000000 --out runs/lcr1-seed0 [--resume]
    dlreward sweep --agents baseline lcr1 --seeds 0 1 --steps 3000000 --out runs --workers 2
    dlreward evaluate runs [--episodes 5]
    dlreward report runs [--out runs/report]
    dlreward findings runs [--out runs/report/findings.md]
    dlreward publish runs/paper-3100000 --into docs/results/paper-3100000 [--allow-incomplete]

Every `TrainConfig` field is an option of `train` and `sweep` (`--learning-rate`, `--batch-size`,
`--learning-starts`, `--epoch-steps`, ...); see `dlreward train --help`.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import sys
from pathlib import Path

from dlreward.compiler.errors import MxError
from dlreward.experiments.agents import AGENTS
from dlreward.experiments.config import (
    ExperimentError,
    TrainConfig,
    add_config_arguments,
    config_overrides,
    load_config,
)
from dlreward.experiments.evaluate import (
    DEFAULT_CONVERGENCE_BAND,
    DEFAULT_SMOOTHING,
    REFERENCE_MAPPING,
    REFERENCE_MODEL,
    Reference,
    evaluate_runs,
)
from dlreward.experiments.sweep import sweep
from dlreward.experiments.train import train
from dlreward.mappings import MappingError


def _reports_user_errors(command: str):
    """Turn the errors a user can cause into one message on stderr and exit code 1."""

    def decorate(handler):
        @functools.wraps(handler)
        def run(args) -> int:
            try:
                return handler(args)
            except (ExperimentError, MappingError, MxError) as error:
                print(f"dlreward {command}: error: {error}", file=sys.stderr)
                return 1

        return run

    return decorate


@_reports_user_errors("train")
def train_command(args) -> int:
    overrides = config_overrides(args)
    saved = Path(args.out) / "config.json"
    if args.resume and not saved.is_file():
        # a typo in --out must not start hours of training under a name the user trusts
        raise ExperimentError(
            f"--resume: {args.out} holds no run to resume (no config.json); "
            "leave out --resume to start a new run there"
        )
    base = load_config(saved) if args.resume else TrainConfig()
    train(dataclasses.replace(base, **overrides), args.out, resume=args.resume)
    return 0


@_reports_user_errors("sweep")
def sweep_command(args) -> int:
    base = TrainConfig(**config_overrides(args))
    results = sweep(
        base,
        args.agents,
        args.seeds,
        args.out,
        workers=args.workers,
        backend=args.backend,
        ray_address=args.ray_address,
        seeds_together=args.seeds_together,
    )
    failed = [r["run"] for r in results if not r["ok"]]
    if failed:
        print(
            f"dlreward sweep: {len(failed)} of {len(results)} runs failed: {', '.join(failed)}",
            file=sys.stderr,
        )
        return 1
    return 0


@_reports_user_errors("evaluate")
def evaluate_command(args) -> int:
    evaluate_runs(
        args.runs,
        out=args.out,
        episodes=args.episodes,
        seed=args.seed,
        smoothing=args.smoothing,
        band=args.convergence_band,
        reference=Reference(args.reference_model, args.reference_mapping),
    )
    return 0


@_reports_user_errors("report")
def report_command(args) -> int:
    from dlreward.experiments.report import write_report

    path = write_report(
        args.runs, out=args.out, smoothing=args.smoothing, band=args.convergence_band
    )
    print(f"wrote {path} and its figures")
    return 0


@_reports_user_errors("findings")
def findings_command(args) -> int:
    from dlreward.experiments.findings import document

    text = document(args.runs)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text, "utf-8")
        print(f"wrote {args.out}")
    else:
        print(text)
    return 0


@_reports_user_errors("publish")
def publish_command(args) -> int:
    from dlreward.experiments.publish import publish

    publish(
        args.runs,
        args.into,
        seeds=args.seeds,
        agents=args.agents,
        allow_incomplete=args.allow_incomplete,
        allow_mixed=args.allow_mixed,
        episodes=args.episodes,
        readme=args.readme,
    )
    return 0


def _add_curve_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--smoothing",
        type=float,
        default=DEFAULT_SMOOTHING,
        help=f"weight w of the exponential moving average of Fig. 4 (default {DEFAULT_SMOOTHING})",
    )
    parser.add_argument(
        "--convergence-band",
        type=float,
        default=DEFAULT_CONVERGENCE_BAND,
        help="converged once the smoothed return stays within this fraction of "
        "its range around the final value "
        f"(default {DEFAULT_CONVERGENCE_BAND})",
    )


def add_parsers(subparsers) -> None:
    """Add `train`, `evaluate`, `report`, `findings`, `publish` and `sweep` to an argparse
    subparsers object."""
    _add_train(subparsers)
    _add_evaluate(subparsers)
    _add_report(subparsers)
    _add_findings(subparsers)
    _add_publish(subparsers)
    _add_sweep(subparsers)


def _add_train(subparsers) -> None:
    """`dlreward train`: train one agent into a run folder."""
    parser = subparsers.add_parser(
        "train",
        help="train one agent with SAC (Sect. 5)",
        description="Train one agent of the paper with SAC into a run folder.",
    )
    parser.add_argument("--out", required=True, help="run folder, e.g. runs/lcr1-seed0")
    parser.add_argument(
        "--resume", action="store_true", help="continue the run in --out from its last checkpoint"
    )
    add_config_arguments(parser)
    parser.set_defaults(handler=train_command)


def _add_evaluate(subparsers) -> None:
    """`dlreward evaluate`: score the runs' final policies."""
    parser = subparsers.add_parser(
        "evaluate",
        help="score trained agents (baseline reward, violations, convergence)",
        description="Evaluate the final policy of each run folder and tabulate the metrics.",
    )
    parser.add_argument("runs", nargs="+", help="run folders or folders of runs")
    parser.add_argument(
        "--episodes", type=int, default=5, help="evaluation episodes per run (default 5, as Fig. 5)"
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of the evaluation episodes (default: each run's seed)",
    )
    parser.add_argument(
        "--out",
        default=None,
        help="folder for evaluation.csv and evaluation_summary.* (default: the first path)",
    )
    parser.add_argument(
        "--reference-model",
        default=REFERENCE_MODEL,
        help="model of the reference monitor that judges every agent alike "
        f"(default {REFERENCE_MODEL})",
    )
    parser.add_argument(
        "--reference-mapping",
        default=REFERENCE_MAPPING,
        help="its mapping, the same for every agent (default "
        f"{REFERENCE_MAPPING}: the monitor of the paper's finding "
        "'LCR(2) and PBRS(2) do not violate the monitor')",
    )
    _add_curve_options(parser)
    parser.set_defaults(handler=evaluate_command)


def _add_report(subparsers) -> None:
    """`dlreward report`: draw the figures and the table."""
    parser = subparsers.add_parser(
        "report",
        help="draw Fig. 4, 5a, 5b and the metrics table",
        description="Draw the paper's figures and a Markdown table from run folders.",
    )
    parser.add_argument("runs", nargs="+", help="run folders or folders of runs")
    parser.add_argument("--out", default=None, help="output folder (default: <first path>/report)")
    _add_curve_options(parser)
    parser.set_defaults(handler=report_command)


def _add_findings(subparsers) -> None:
    """`dlreward findings`: judge the paper's findings."""
    parser = subparsers.add_parser(
        "findings",
        help="the paper's findings, each with its test and verdict",
        description="Judge the paper's Sect. 5 findings on evaluated run folders by the rule "
        "fixed in dlreward/experiments/findings.py (exact permutation tests over "
        "seeds at p < 0.05, bootstrap intervals).",
    )
    parser.add_argument("runs", nargs="+", help="evaluated run folders or folders of runs")
    parser.add_argument("--out", default=None, help="write the Markdown here (default: print)")
    parser.set_defaults(handler=findings_command)


def _add_publish(subparsers) -> None:
    """`dlreward publish`: publish a finished study."""
    parser = subparsers.add_parser(
        "publish",
        help="copy a finished study into a result folder, whole or not at all",
        description="Publish the finished runs of a reproduction (runs/...) into a result "
        "folder to commit (e.g. docs/results/NAME): copied, evaluated, reported "
        "and written beside the target, then swapped in whole. Refuses a target "
        "it did not make, an incomplete or mixed study unless asked.",
    )
    parser.add_argument("runs", nargs="+", help="run folders or folders of runs (read only)")
    parser.add_argument(
        "--into",
        required=True,
        help="the study folder to create or replace, e.g. docs/results/paper-3100000",
    )
    parser.add_argument(
        "--seeds",
        nargs="+",
        type=int,
        default=None,
        help="the study's seeds (default: every seed among the runs); a "
        "missing one makes the study incomplete",
    )
    parser.add_argument(
        "--agents",
        nargs="+",
        choices=list(AGENTS),
        default=None,
        help="the study's agents (default: all five)",
    )
    parser.add_argument(
        "--allow-incomplete",
        action="store_true",
        help="publish the finished runs of an unfinished study, listing the rest",
    )
    parser.add_argument(
        "--allow-mixed",
        action="store_true",
        help="publish runs whose settings differ (not seeds of one experiment)",
    )
    parser.add_argument(
        "--episodes", type=int, default=5, help="evaluation episodes per run (default 5)"
    )
    parser.add_argument(
        "--readme",
        type=Path,
        default=None,
        help="also fill this README's placeholder block for the study",
    )
    parser.set_defaults(handler=publish_command)


def _add_sweep(subparsers) -> None:
    """`dlreward sweep`: train agents x seeds in parallel."""
    parser = subparsers.add_parser(
        "sweep",
        help="train agents x seeds in parallel (local processes or Ray)",
        description="Train every agent for every seed into <out>/<agent>-seed<seed>, resuming "
        "unfinished runs.",
    )
    parser.add_argument(
        "--agents",
        nargs="+",
        choices=list(AGENTS),
        default=list(AGENTS),
        help="agents to train (default: all five)",
    )
    parser.add_argument("--seeds", nargs="+", type=int, default=[0], help="seeds (default: 0)")
    parser.add_argument("--out", required=True, help="folder of the run folders")
    parser.add_argument(
        "--workers", type=int, default=2, help="parallel runs with the local backend (default 2)"
    )
    parser.add_argument(
        "--seeds-together",
        type=int,
        default=1,
        metavar="K",
        help="--library jax: train up to K seeds of an agent in one process, "
        "stepped together by jax.vmap (default 1)",
    )
    parser.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local processes (default) or Ray (optional extra)",
    )
    parser.add_argument(
        "--ray-address",
        default=None,
        help="Ray cluster address (default: start or join a local Ray)",
    )
    add_config_arguments(parser, exclude=("agent", "seed", "progress_bar"))
    parser.set_defaults(handler=sweep_command)


def main(argv=None) -> int:
    """Run the experiment subcommands on their own (`python -m dlreward.experiments.commands`)."""
    parser = argparse.ArgumentParser(prog="dlreward")
    add_parsers(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main())
