"""Publishing a study: a reproduction's run folders into one result folder, whole or not at all.

    dlreward publish runs/paper-3100000 --into docs/results/paper-3100000 \
        [--seeds 0 1 2 3 4] [--allow-incomplete] [--allow-mixed] [--readme docs/results/README.md]

A reproduction (`scripts/reproduce.sh`, `dlreward sweep`) trains, evaluates and reports into its
own folder under `runs/`; nothing there is committed. Publishing is the separate, explicit step
that turns its finished runs into a folder fit to commit:

1. **Checks, before anything is written.** The target must be new, or a folder this command made
   (it holds `PUBLISHED.json` saying so): a hand-written folder such as `docs/results/` itself
   is refused, and so is a target that holds, or lies inside, one of the run folders. Every run
   must be finished (its `training.json` reports the configured steps and the final model is
   there), and the study must be whole: every agent (`--agents`, default all five) with every
   seed (`--seeds`, default every seed found). `--allow-incomplete` publishes the finished runs
   and lists the rest in `PUBLISHED.json`, the report and `findings.md`. Runs whose settings
   differ beyond what the agents fix (a mixed study, e.g. a 12,000-step run beside 10^6-step
   ones) are refused unless `--allow-mixed`.
2. **Built beside the target.** A temporary folder next to it (`.NAME.publishing-*`) receives a
   copy of each run's small files (`config.json` with the model path made relative to the
   repository, `training.json`, `metrics.csv`, the final and best models; not the checkpoints
   or their replay buffers), `dlreward evaluate` of the copies (the run folders under `runs/`
   are only read), `dlreward report`, `findings.md` (`findings.document`) and `PUBLISHED.json`.
3. **Swapped in whole.** The old target (if any) is renamed aside, the new folder renamed into
   its place, and the old one deleted; if the second rename fails the old folder is renamed
   back. Any error before that removes the temporary folder and leaves the target untouched:
   there is never a half-replaced folder (a crash between the two renames leaves the old folder
   whole as `.NAME.replaced-*` beside an absent target, never a mix).
4. **The README's placeholder** (`--readme`): the block between `<!-- dlreward publish: NAME -->`
   and `<!-- /dlreward publish: NAME -->` is replaced with the study's state, verdicts and
   levels (`readme_section`), the file written to a temporary name and renamed over the old one.
   A README without that block is refused before anything is written.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from dlreward.experiments import findings
from dlreward.experiments.agents import AGENTS
from dlreward.experiments.config import ExperimentError, load_config
from dlreward.experiments.evaluate import evaluate_runs, find_runs
from dlreward.experiments.groups import differing_settings, group_runs, plural
from dlreward.experiments.report import write_report

MARKER = "PUBLISHED.json"
MADE_BY = "dlreward publish"
RUN_FILES = ("config.json", "training.json", "metrics.csv")
MODEL_FILES = ("model.npz", "model.zip", "best_model.npz")
REPOSITORY = Path(__file__).resolve().parents[2]
SHOWN_PROBLEMS = 12  # a refusal lists this many problems, then a count


@dataclass(frozen=True)
class RunState:
    run: Path
    agent: str
    seed: int
    finished: bool
    why: str = ""  # what is missing, for an unfinished run


def run_state(run: Path) -> RunState:
    """Whether a run folder holds a finished run, and if not why not."""
    config = load_config(run / "config.json")

    def state(why: str = "") -> RunState:
        return RunState(run, config.agent, config.seed, not why, why)

    training = run / "training.json"
    if not training.is_file():
        return state("still training or stopped (no training.json)")
    steps = json.loads(training.read_text("utf-8")).get("steps", 0)
    if steps < config.steps:
        return state(f"trained {steps:,} of {config.steps:,} steps")
    if not any((run / name).is_file() for name in ("model.npz", "model.zip")):
        return state("no final model (model.npz or model.zip)")
    if (
        config.steps >= config.epoch_origin + config.eval_every_steps
        and not (run / "metrics.csv").is_file()
    ):
        return state("no metrics.csv although it trained past its first evaluation")
    return state()


@dataclass
class Plan:
    """What a publish would do: the runs it copies, those it leaves out, and why."""

    runs: list  # RunState of the runs to publish
    skipped: list  # RunState of unfinished runs
    missing: list  # (agent, seed) of the grid without a finished run
    mixed: list  # settings that differ between the groups (or "agents in several groups")
    agents: list
    seeds: list

    @property
    def complete(self) -> bool:
        return not self.skipped and not self.missing


def make_plan(paths, seeds: list | None = None, agents: list | None = None) -> Plan:
    """The runs under `paths` against the study's grid (`agents` x `seeds`); reads only."""
    states = [run_state(run) for run in find_runs(paths)]
    names = [state.run.name for state in states]
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        raise ExperimentError(
            f"two run folders have the same name ({', '.join(twice)}): a "
            "study folder holds each run under its folder's name"
        )
    unknown = [a for a in (agents or []) if a not in AGENTS]
    if unknown:
        raise ExperimentError(f"unknown agents {', '.join(unknown)} (known: {', '.join(AGENTS)})")
    finished = [state for state in states if state.finished]
    agents = list(agents or AGENTS)
    seeds = sorted(set(seeds if seeds is not None else (state.seed for state in states)))
    have = {(state.agent, state.seed) for state in finished}
    missing = [(a, s) for a in agents for s in seeds if (a, s) not in have]
    mixed = []
    if finished:
        groups = group_runs([state.run for state in finished])
        mixed = differing_settings(groups)
        per_agent = [g.agent for g in groups]
        if not mixed and len(set(per_agent)) < len(per_agent):
            mixed = ["an agent's own settings (one agent in several groups)"]
    return Plan(
        finished, [state for state in states if not state.finished], missing, mixed, agents, seeds
    )


def _problems(plan: Plan) -> list:
    problems = [f"{state.run}: {state.why}" for state in plan.skipped]
    problems += [
        f"{AGENTS[a].label} seed {s}: no finished run"
        for a, s in plan.missing
        if not any(st.agent == a and st.seed == s for st in plan.skipped)
    ]
    return problems


def _listed(problems: list) -> str:
    shown = problems[:SHOWN_PROBLEMS]
    more = len(problems) - len(shown)
    return "; ".join(shown) + (f"; and {more} more" if more else "")


def check_target(target: Path, sources: list) -> None:
    """Refuse a target that this command did not make, or that holds or lies in a source."""
    resolved = target.resolve()
    for source in sources:
        source = Path(source).resolve()
        if resolved == source or resolved in source.parents or source in resolved.parents:
            raise ExperimentError(
                f"--into {target} and the run folder {source} overlap: "
                "publishing would replace its own input; publish from the "
                "reproduction's folder under runs/ into a folder of its own"
            )
    if not target.exists():
        return
    if not target.is_dir():
        raise ExperimentError(
            f"--into {target} is a file, not a study folder: refusing to replace it"
        )
    marker = target / MARKER
    made = None
    if marker.is_file():
        try:
            made = json.loads(marker.read_text("utf-8")).get("made_by")
        except (json.JSONDecodeError, AttributeError):
            made = None
    if made != MADE_BY:
        raise ExperimentError(
            f"--into {target} is not a study folder that `{MADE_BY}` made "
            f"(no {MARKER} naming it): refusing to replace it; publish into "
            f"a new folder, e.g. {target / 'NAME'}"
        )


def block_markers(name: str) -> tuple:
    return f"<!-- dlreward publish: {name} -->", f"<!-- /dlreward publish: {name} -->"


def _block(text: str, name: str, readme: Path) -> tuple:
    """(start, end) offsets of the text between the README's markers for `name`."""
    begin, end = block_markers(name)
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise ExperimentError(
            f"--readme {readme} has no placeholder for {name} (one line "
            f"'{begin}' and, after it, one line '{end}'): add it where the "
            "study's section belongs, or leave out --readme"
        )
    return text.index(begin) + len(begin), text.index(end)


def fill_readme(readme: Path, name: str, section: str) -> None:
    """Replace the README's block for `name` with `section`, atomically (temp file + rename)."""
    text = readme.read_text("utf-8")
    start, end = _block(text, name, readme)
    new = text[:start] + "\n" + section.strip("\n") + "\n" + text[end:]
    temporary = readme.with_name(f".{readme.name}.{uuid.uuid4().hex[:8]}")
    temporary.write_text(new, "utf-8")
    os.replace(temporary, readme)


def _relative_model(config: dict) -> dict:
    """The config with its model path relative to the repository where it lies inside it (a
    path of the machine that trained it means nothing on a clone)."""
    model = Path(config.get("model", ""))
    if model.is_absolute():
        try:
            config = config | {"model": model.resolve().relative_to(REPOSITORY).as_posix()}
        except ValueError:
            pass
    return config


def copy_run(run: Path, into: Path) -> None:
    """The small files of a finished run (no checkpoint, no replay buffer, no evaluation)."""
    into.mkdir(parents=True)
    for name in RUN_FILES + MODEL_FILES:
        if not (run / name).is_file():
            continue
        if name == "config.json":
            config = _relative_model(json.loads((run / name).read_text("utf-8")))
            (into / name).write_text(json.dumps(config, indent=2) + "\n", "utf-8")
        else:
            shutil.copy2(run / name, into / name)


def _shown(path: Path) -> str:
    """A path as the files record it: relative to the working directory where it lies in it."""
    try:
        return (
            Path(os.path.relpath(path.resolve(), Path.cwd().resolve())).as_posix()
            if path.resolve().is_relative_to(Path.cwd().resolve())
            else str(path.resolve())
        )
    except ValueError:
        return str(path)


def _replace(built: Path, target: Path) -> None:
    """Put `built` where `target` is, whole: rename the old aside, the new in, delete the old."""
    if not target.exists():
        os.rename(built, target)
        return
    old = target.with_name(f".{target.name}.replaced-{uuid.uuid4().hex[:8]}")
    os.rename(target, old)
    try:
        os.rename(built, target)
    except BaseException:
        os.rename(old, target)
        raise
    shutil.rmtree(old, ignore_errors=True)


def readme_section(study: Path, name: str, readme: Path) -> str:
    """The README's section of a published study: what it holds, its verdicts and levels."""
    marker = json.loads((study / MARKER).read_text("utf-8"))
    link = Path(os.path.relpath(study.resolve(), readme.resolve().parent)).as_posix()
    trainings = [
        json.loads((study / "runs" / run / "training.json").read_text("utf-8"))
        for run in marker["runs"]
    ]
    rates = [t["steps_per_second"] for t in trainings if t.get("steps_per_second")]
    steps = sorted({t["steps"] for t in trainings})
    lines = [
        f"*Filled in by `{MADE_BY}` from `{', '.join(marker['source'])}`; do not edit between "
        "the markers.*",
        "",
        f"**Published**: {marker['published_runs']} of {marker['grid_runs']} runs of the grid "
        f"({len(marker['agents'])} agents x seeds {' '.join(map(str, marker['seeds']))}), "
        f"{', '.join(f'{s:,}' for s in steps)} steps each"
        + (
            "."
            if marker["complete"]
            else f"; **incomplete**: {len(marker['not_published'])} runs not finished or not there "
            "yet, listed in `PUBLISHED.json`, and every verdict below is over the runs "
            "published so far."
        ),
    ]
    if rates:
        lines += [
            "",
            f"Training speed of the published runs (`training.json`, last session, "
            f"evaluations included): {min(rates):,.0f}-{max(rates):,.0f} steps/s per "
            "run.",
        ]
    lines += [
        "",
        f"Files: [`{link}/report.md`]({link}/report.md) (table and figures), "
        f"[`{link}/findings.md`]({link}/findings.md) (the rule, every comparison, "
        "per-run values).",
        "",
        findings.verdict_table([study / "runs"]),
        findings.levels_table([study / "runs"]),
    ]
    return "\n".join(lines)


def publish(
    paths,
    into,
    seeds: list | None = None,
    agents: list | None = None,
    allow_incomplete: bool = False,
    allow_mixed: bool = False,
    episodes: int = 5,
    readme: Path | None = None,
    evaluate: Callable | None = None,
    log=print,
) -> Path:
    """`dlreward publish` (module docstring). Returns the published folder."""
    if evaluate is None:
        evaluate = evaluate_runs
    target = Path(into)
    sources = [Path(path) for path in paths]
    check_target(target, sources)
    plan = make_plan(sources, seeds, agents)
    _refuse(plan, sources, allow_incomplete, allow_mixed)
    if readme is not None:
        _block(Path(readme).read_text("utf-8"), target.name, Path(readme))

    target.parent.mkdir(parents=True, exist_ok=True)
    built = Path(tempfile.mkdtemp(prefix=f".{target.name}.publishing-", dir=target.parent))
    try:
        _build(built, target, plan, sources, episodes, evaluate, log)
        umask = os.umask(0)  # mkdtemp's folder is private; the published one is not
        os.umask(umask)
        os.chmod(built, 0o777 & ~umask)
        _replace(built, target)
    except BaseException as error:
        shutil.rmtree(built, ignore_errors=True)
        if isinstance(error, Exception):
            raise ExperimentError(
                f"publishing into {target} failed, nothing was replaced "
                f"({type(error).__name__}: {error})"
            ) from error
        raise
    log(
        f"published {plural(len(plan.runs), 'run')} into {target}"
        + ("" if plan.complete else f" ({len(_problems(plan))} of the grid not yet)")
    )
    if readme is not None:
        fill_readme(Path(readme), target.name, readme_section(target, target.name, Path(readme)))
        log(f"filled its section of {readme}")
    return target


def _refuse(plan: Plan, sources: list, allow_incomplete: bool, allow_mixed: bool) -> None:
    """A user error for a study that must not be published as asked: nothing finished, an
    unfinished study or a mixed one (unless allowed)."""
    if not plan.runs:
        raise ExperimentError(
            f"nothing to publish: no finished run in "
            f"{', '.join(map(str, sources))} ({_listed(_problems(plan))})"
        )
    if not plan.complete and not allow_incomplete:
        raise ExperimentError(
            f"the study is incomplete: {_listed(_problems(plan))}. Publish "
            "when it is whole, or pass --allow-incomplete to publish the "
            f"{plural(len(plan.runs), 'finished run')} and list the rest"
        )
    if plan.mixed and not allow_mixed:
        raise ExperimentError(
            f"a mixed study: the runs differ in {', '.join(plan.mixed)}, so "
            "they are not seeds of one experiment; publish them apart, or "
            "pass --allow-mixed"
        )


def _build(
    built: Path, target: Path, plan: Plan, sources: list, episodes: int, evaluate: Callable, log
) -> None:
    """The study's folder, in `built` beside `target`: the runs copied, their evaluation
    (recorded under the target's name), the report, the findings and the marker."""
    for state in plan.runs:
        copy_run(state.run, built / "runs" / state.run.name)
    shown = _shown(target)
    evaluate(
        [built / "runs"],
        out=built,
        episodes=episodes,
        log=log,
        recorded_as=lambda run: f"{shown}/runs/{Path(run).name}",
    )
    write_report([built / "runs"], out=built)
    (built / "findings.md").write_text(findings.document([built / "runs"]), "utf-8")
    marker = {
        "made_by": MADE_BY,
        "source": [_shown(source) for source in sources],
        "agents": plan.agents,
        "seeds": plan.seeds,
        "grid_runs": len(plan.agents) * len(plan.seeds),
        "published_runs": len(plan.runs),
        "complete": plan.complete,
        "mixed": plan.mixed,
        "episodes": episodes,
        "runs": [state.run.name for state in plan.runs],
        "not_published": _problems(plan),
    }
    (built / MARKER).write_text(json.dumps(marker, indent=2) + "\n", "utf-8")
