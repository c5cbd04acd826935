"""The paper's Sect. 5 findings, measured on evaluated run folders, with a verdict for each.

    python -m dlreward.experiments.findings RUNS... [--out findings.md]

RUNS are run folders (or folders of them) that `dlreward evaluate` has written
`evaluation.json` and `evaluation_trajectory.csv` into. Runs are grouped as `dlreward report`
groups them (one agent, one training configuration); verdicts need one group per agent.

**What is measured, per run** (`run_findings`):

- the final policy's accumulated baseline reward (2);
- its monitor violations per episode under one reference monitor for every agent,
  Configuration 2's slc (`evaluate.REFERENCE_MAPPING`), and, as a second column, under the
  agent's own training mapping (the baseline's: Configuration 1, which it does not train on);
- epochs until convergence of the evaluation return (`evaluate.epochs_until_convergence`);
- in the deterministic track's 80 km/h zone (250-500 m) the top speed and the position at which
  the car first drives at least 95% of 80 km/h; in the 40 km/h zone after it (500-750 m) the
  most km/h over its limit. The zones are read from `dlreward.envs.track`, not restated here.

**The claims and the rule that judges them** are `CLAIMS` and `significance.py`, fixed before
any number of a study was read: each claim names the paper's sentence, the per-seed statistic,
the agents it is about and the direction the paper states. A comparison claim is judged by
exact one-sided permutation tests over seeds at p < 0.05 (`significance.comparison_verdict`:
reproduced / contradicted / consistent, not established / not seen), shown with the
percentile-bootstrap interval of the difference of means; the absolute claim (no violations)
by a count (`significance.zero_verdict`). Missing values are censored as `CENSORING` says (a
run that never converges counts as converging one evaluation after its last; a car that never
reaches 95% of 80 km/h as reaching it at the zone's end), never dropped.

**Converged levels**: the paper's levels of Fig. 4 (`PAPER_LEVELS`) beside each agent's final
smoothed evaluation return and, where the run kept one, its best model's.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dlreward.envs.track import DETERMINISTIC_LIMITS_KMH, DETERMINISTIC_SIGN_POSITIONS_M
from dlreward.experiments.agents import AGENTS
from dlreward.experiments.config import load_config
from dlreward.experiments.evaluate import (
    DEFAULT_SMOOTHING,
    REFERENCE_MAPPING,
    epochs_until_convergence,
    exponential_moving_average,
    find_runs,
    read_metrics,
    read_trajectory,
)
from dlreward.experiments.groups import group_runs
from dlreward.experiments.significance import (
    ALPHA,
    closest,
    compare,
    comparison_verdict,
    intersection_p_value,
    p_text,
    zero_verdict,
)

REACHED = 0.95  # "reaches the limit": drives at least this fraction of it

# per-run statistics (column titles of the per-run table)
REWARD = "baseline reward (2)"
REFERENCE = "violations of Configuration 2's slc"
OWN = "violations of its own training monitor"
CONVERGENCE = "epochs until convergence"
TOP_80 = "top km/h in the 80 km/h zone"
FIRST_95 = "first at 95% of 80 km/h (m)"
OVER_40 = "most km/h over in the 40 km/h zone"
COLUMNS = (REWARD, REFERENCE, OWN, CONVERGENCE, TOP_80, FIRST_95, OVER_40)

ZONE_80_END = DETERMINISTIC_SIGN_POSITIONS_M[DETERMINISTIC_LIMITS_KMH.index(80.0) + 1]
CENSORING = {
    CONVERGENCE: "a run that has not converged counts as converging one evaluation interval "
    "after its last evaluation",
    FIRST_95: f"a run that never drives 95% of 80 km/h in the zone counts as reaching it at "
    f"the zone's end, {ZONE_80_END:.0f} m",
    OVER_40: "a run that never enters the 40 km/h zone counts as 0 km/h over",
}

# The paper's converged levels and epochs (Sect. 5, "Results", read off its Fig. 4: "For the
# baseline reward function, we see that the reward converges to around -200 at 3000 epochs. The
# logical constraint reward using Configuration 1 converges to -300 at 1250 epochs. The
# following experiments using Configuration 2 converge to -325 at 1750 epochs for the logical
# constraint reward, -310 at 3000 epochs for logical constraint reward scaling, and -300 at
# 2250 epochs for potential-based reward shaping"). Levels are of each agent's own training
# reward (Fig. 4's evaluation return), epochs are learning epochs (after the warm-up).
PAPER_LEVELS = {
    "baseline": (-200.0, 3000),
    "lcr1": (-300.0, 1250),
    "lcr2": (-325.0, 1750),
    "lcrs2": (-310.0, 3000),
    "pbrs2": (-300.0, 2250),
}
PAPER_LEVELS_SOURCE = (
    'the paper, Sect. 5 ("Results"), its reading of Fig. 4: each agent\'s '
    "smoothed evaluation return under its own training reward, and the "
    "learning epoch where it converges"
)


@dataclass(frozen=True)
class Claim:
    """One finding of the paper as a test on one per-seed statistic, fixed before reading."""

    key: str
    paper: str  # the paper's sentence (or what it implies, then said so)
    statistic: str  # a column of `run_findings`
    subjects: tuple  # the agents the claim is about
    others: tuple = ()  # compared against (each, or pooled); () for an absolute claim
    direction: str = "greater"  # the subjects' values "greater" / "less" than the others', or
    # "zero": every run of every subject has the value 0
    pooled: bool = False  # subjects' runs pooled against the others' runs pooled

    def rule(self) -> str:
        subjects = _labels(self.subjects)
        if self.direction == "zero":
            return f"every run of {subjects}: 0 (a count over the runs; no test)"
        word = "higher" if self.direction == "greater" else "lower"
        if self.pooled:
            return (
                f"{subjects} (pooled) {word} than {_labels(self.others)} (pooled): exact "
                "one-sided permutation test over the runs, p < 0.05"
            )
        return (
            f"{subjects} {word} than each of {_labels(self.others)}: exact one-sided "
            f"permutation test over seeds, p < 0.05 in each of the {len(self.others)}"
        )


OTHERS = tuple(AGENTS)
CLAIMS = (
    Claim(
        "1",
        "The baseline agent has the highest accumulated reward (2) (Fig. 5a).",
        REWARD,
        ("baseline",),
        ("lcr1", "lcr2", "lcrs2", "pbrs2"),
    ),
    Claim(
        "2",
        "LCR(2) and PBRS(2) did not violate safety defined by the monitor (Configuration 2's slc).",
        REFERENCE,
        ("lcr2", "pbrs2"),
        direction="zero",
    ),
    Claim(
        "2'",
        "Implied by 2, which sets them apart: the other agents violate that monitor "
        "more (the paper names LCRS(2) as violating it; the baseline and LCR(1) do "
        "not train on it).",
        REFERENCE,
        ("baseline", "lcr1", "lcrs2"),
        ("lcr2", "pbrs2"),
        pooled=True,
    ),
    Claim(
        "3",
        "LCR(1) converges faster.",
        CONVERGENCE,
        ("lcr1",),
        ("baseline", "lcr2", "lcrs2", "pbrs2"),
        direction="less",
    ),
    Claim(
        "4a",
        "LCRS(2) reaches 80 km/h late, at the end of the 80 km/h zone (500 m) (Fig. 5b).",
        FIRST_95,
        ("lcrs2",),
        ("baseline", "lcr1", "lcr2", "pbrs2"),
    ),
    Claim(
        "4b",
        "... and carries its speed into the 40 km/h zone that follows.",
        OVER_40,
        ("lcrs2",),
        ("baseline", "lcr1", "lcr2", "pbrs2"),
    ),
    Claim(
        "4c",
        '... "violating the monitor when passing into the subsequent 40 km/h speed limit".',
        REFERENCE,
        ("lcrs2",),
        ("baseline", "lcr1", "lcr2", "pbrs2"),
    ),
)


def _labels(agents) -> str:
    names = [AGENTS[agent].label for agent in agents]
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


# --- per run ------------------------------------------------------------------------------------
def in_zone(trajectory: dict, limit_kmh: float) -> np.ndarray:
    """The steps of `trajectory` inside the deterministic track's first zone with this limit."""
    k = DETERMINISTIC_LIMITS_KMH.index(limit_kmh)
    end = (
        DETERMINISTIC_SIGN_POSITIONS_M[k + 1]
        if k + 1 < len(DETERMINISTIC_SIGN_POSITIONS_M)
        else math.inf
    )
    position = trajectory["position"]
    return (position >= DETERMINISTIC_SIGN_POSITIONS_M[k]) & (position < end)


def first_position_reaching(trajectory: dict, limit_kmh: float) -> float:
    """Where in the zone of `limit_kmh` the car first drives >= REACHED of it (nan: never)."""
    reached = in_zone(trajectory, limit_kmh) & (trajectory["speed_kmh"] >= REACHED * limit_kmh)
    return float(trajectory["position"][reached][0]) if reached.any() else math.nan


def top_speed_in(trajectory: dict, limit_kmh: float) -> float:
    """The highest speed in km/h inside the zone of `limit_kmh` (nan: never there)."""
    inside = in_zone(trajectory, limit_kmh)
    return float(trajectory["speed_kmh"][inside].max()) if inside.any() else math.nan


def most_over_in(trajectory: dict, limit_kmh: float) -> float:
    """The most km/h over the limit inside the zone of `limit_kmh` (0 if never over)."""
    inside = in_zone(trajectory, limit_kmh)
    over = trajectory["speed_kmh"][inside] - trajectory["speed_limit_kmh"][inside]
    return float(max(0.0, over.max())) if over.size else math.nan


def _number(value) -> float:
    return math.nan if value is None else float(value)


def run_findings(run: Path) -> dict:
    """The statistics of `COLUMNS` for one run (nan: never, not converged, not measured)."""
    evaluation = json.loads((run / "evaluation.json").read_text("utf-8"))["mean"]
    trajectory = read_trajectory(run)
    metrics = read_metrics(run)
    converged = epochs_until_convergence(metrics.get("epoch", []), metrics.get("eval_return", []))
    return {
        REWARD: evaluation["baseline_return"],
        REFERENCE: _number(evaluation.get("reference_monitor_violations")),
        OWN: evaluation["monitor_violations"],
        CONVERGENCE: math.nan if converged is None else float(converged),
        TOP_80: top_speed_in(trajectory, 80.0),
        FIRST_95: first_position_reaching(trajectory, 80.0),
        OVER_40: most_over_in(trajectory, 40.0),
    }


def censored(run: Path, found: dict, statistic: str) -> float:
    """The value a claim's test uses: the measured one, or the `CENSORING` rule's."""
    value = found[statistic]
    if not math.isnan(value):
        return value
    if statistic == CONVERGENCE:
        config = load_config(run / "config.json")
        epochs = read_metrics(run).get("epoch", [])
        if epochs:
            return float(epochs[-1] + config.eval_every_epochs)
    elif statistic == FIRST_95:
        return float(ZONE_80_END)
    elif statistic == OVER_40:
        return 0.0
    return math.nan  # not measured (an evaluation without the reference monitor, no metrics)


def cell(values: list) -> str:
    shown = ", ".join("n/a" if math.isnan(v) else f"{v:.1f}" for v in values)
    finite = [v for v in values if not math.isnan(v)]
    mean = f"{np.mean(finite):.1f}" if len(finite) == len(values) else "n/a"
    return f"{mean} [{shown}]"


# --- a study ------------------------------------------------------------------------------------
@dataclass
class Study:
    """The groups of a study with each run's statistics."""

    groups: list
    found: dict  # run -> run_findings(run)

    @classmethod
    def read(cls, paths) -> Study:
        groups = group_runs(find_runs(paths))
        return cls(groups, {run: run_findings(run) for group in groups for run in group.runs})

    def by_agent(self) -> dict | None:
        """agent -> its group, or None where some agent has several groups (a mixed study)."""
        agents = [group.agent for group in self.groups]
        if len(set(agents)) < len(agents):
            return None
        return {group.agent: group for group in self.groups}

    def values(self, agent: str, statistic: str, censor: bool = True) -> list:
        groups = self.by_agent()
        assert groups is not None  # asked of a study with one group per agent
        group = groups[agent]
        return [
            censored(run, self.found[run], statistic) if censor else self.found[run][statistic]
            for run in group.runs
        ]


def _study(paths_or_study) -> Study:
    return paths_or_study if isinstance(paths_or_study, Study) else Study.read(paths_or_study)


@dataclass
class Judgement:
    claim: Claim
    verdict: str
    comparisons: list
    result: str  # the numbers, in words
    statistic: str  # the p-value or count beside the verdict


def judge(study: Study, claim: Claim) -> Judgement:
    """The claim's verdict by its rule (`significance.py`), or why it cannot be judged."""
    by_agent = study.by_agent()
    if by_agent is None:
        return Judgement(
            claim, "n/a", [], "a mixed study (several groups of one agent): no verdicts", ""
        )
    missing = [a for a in claim.subjects + claim.others if a not in by_agent]
    if missing:
        return Judgement(claim, "n/a", [], f"not in this study: {_labels(missing)}", "")
    values = {a: study.values(a, claim.statistic) for a in claim.subjects + claim.others}
    if any(math.isnan(v) for vs in values.values() for v in vs):
        return Judgement(
            claim,
            "n/a",
            [],
            f"not measured in every run ({claim.statistic}: evaluate the runs again)",
            "",
        )
    shown = {a: study.values(a, claim.statistic, censor=False) for a in values}

    def described(agent: str) -> str:
        return f"{AGENTS[agent].label} {cell(shown[agent])}"

    if claim.direction == "zero":
        runs = [v for a in claim.subjects for v in values[a]]
        violating = sum(v != 0 for v in runs)
        return Judgement(
            claim,
            zero_verdict({a: values[a] for a in claim.subjects}),
            [],
            "; ".join(described(a) for a in claim.subjects),
            f"{violating} of {len(runs)} runs violate",
        )
    if claim.pooled:
        mine = [v for a in claim.subjects for v in values[a]]
        theirs = [v for a in claim.others for v in values[a]]
        comparisons = [
            compare(_labels(claim.subjects), mine, _labels(claim.others), theirs, claim.direction)
        ]
        result = "; ".join(described(a) for a in claim.subjects + claim.others)
    else:
        (subject,) = claim.subjects
        comparisons = [
            compare(
                AGENTS[subject].label,
                values[subject],
                AGENTS[other].label,
                values[other],
                claim.direction,
            )
            for other in claim.others
        ]
        near = closest(comparisons)
        assert near is not None  # a claim compares its subject with at least one other
        other = next(a for a in claim.others if AGENTS[a].label == near.other)
        result = f"{described(subject)}; closest: {described(other)}"
    near = closest(comparisons)
    assert near is not None  # a claim compares its subject with at least one other
    p = intersection_p_value(comparisons)
    extra = "" if len(comparisons) == 1 else f", the largest of {len(comparisons)}"
    result += f"; difference {near.difference:.1f}, 95% bootstrap [{near.low:.1f}, {near.high:.1f}]"
    return Judgement(
        claim,
        comparison_verdict(comparisons),
        comparisons,
        result,
        f"p = {p_text(p)}{extra}; smallest attainable {p_text(near.smallest_p)}",
    )


def verdict_table(paths) -> str:
    """The claims, their rules, results and verdicts as a Markdown table."""
    study = _study(paths)
    lines = [
        "| # | the paper (Sect. 5) | statistic per run | rule (fixed before reading) | "
        "this study | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for claim in CLAIMS:
        judged = judge(study, claim)
        verdict = f"**{judged.verdict}**" + (f" ({judged.statistic})" if judged.statistic else "")
        lines.append(
            f"| {claim.key} | {claim.paper} | {claim.statistic} | {claim.rule()} | "
            f"{judged.result} | {verdict} |"
        )
    return "\n".join(lines) + "\n"


def comparisons_table(paths) -> str:
    """Every comparison behind the verdicts: difference, interval, both one-sided p-values."""
    study = _study(paths)
    lines = [
        "| # | agent | against | mean difference | 95% bootstrap interval | p, the "
        "paper's direction | p, the other direction |",
        "|---|---|---|---|---|---|---|",
    ]
    for claim in CLAIMS:
        for c in judge(study, claim).comparisons:
            lines.append(
                f"| {claim.key} | {c.subject} | {c.other} | {c.difference:.1f} | "
                f"[{c.low:.1f}, {c.high:.1f}] | {p_text(c.p_paper)} | "
                f"{p_text(c.p_against)} |"
            )
    return "\n".join(lines) + "\n"


def _learning_epoch(run: Path, epoch: float) -> float:
    """An epoch of `metrics.csv` as a learning epoch (after the warm-up), as the paper counts."""
    config = load_config(run / "config.json")
    return epoch - (config.learning_starts - config.epoch_origin) / config.epoch_steps


LAST_EPOCHS = 200  # "still rising": the smoothed return's change over the last epochs


def _final_and_change(metrics: dict, smoothing: float) -> tuple:
    """(the final smoothed evaluation return, its change over the last `LAST_EPOCHS` epochs);
    nan where there are no evaluations (or none that early)."""
    if not metrics.get("eval_return"):
        return math.nan, math.nan
    smoothed = exponential_moving_average(metrics["eval_return"], smoothing)
    epochs = np.asarray(metrics["epoch"])
    earlier = np.flatnonzero(epochs <= epochs[-1] - LAST_EPOCHS)
    change = smoothed[-1] - smoothed[earlier[-1]] if earlier.size else math.nan
    return float(smoothed[-1]), float(change)


def levels_table(paths, smoothing: float = DEFAULT_SMOOTHING) -> str:
    """The paper's converged levels beside each agent's final (and best) returns."""
    study = _study(paths)
    lines = [
        "| agent | the paper: converged level | at learning epoch | final smoothed "
        "evaluation return | its change over the last "
        f"{LAST_EPOCHS} epochs | final policy's return (`evaluate`) | best model's return "
        "(`evaluate`) | converged at learning epoch |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for group in study.groups:
        finals, changes, policies, bests, learning = [], [], [], [], []
        for run in group.runs:
            metrics = read_metrics(run)
            final, change = _final_and_change(metrics, smoothing)
            finals.append(final)
            changes.append(change)
            evaluation = json.loads((run / "evaluation.json").read_text("utf-8"))
            policies.append(evaluation["mean"]["training_return"])
            best = run / "evaluation_best.json"
            bests.append(
                json.loads(best.read_text("utf-8"))["mean"]["training_return"]
                if best.is_file()
                else math.nan
            )
            epoch = study.found[run][CONVERGENCE]
            learning.append(math.nan if math.isnan(epoch) else _learning_epoch(run, epoch))
        level, at = PAPER_LEVELS.get(group.agent, (math.nan, math.nan))
        kept = "not kept" if all(math.isnan(b) for b in bests) else cell(bests)
        lines.append(
            f"| {group.label} | {level:.0f} | {at:,} | {cell(finals)} | "
            f"{cell(changes)} | {cell(policies)} | {kept} | {cell(learning)} |"
        )
    return "\n".join(lines) + "\n"


def table(paths) -> str:
    """Each run's statistics, per group: the mean with every run's value in brackets."""
    study = _study(paths)
    lines = []
    for group in study.groups:
        found = [study.found[run] for run in group.runs]
        lines.append(
            f"| {group.label} | {len(found)} | "
            + " | ".join(cell([f[c] for f in found]) for c in COLUMNS)
            + " |"
        )
    header = ["| agent | runs | " + " | ".join(COLUMNS) + " |", "|---" * (len(COLUMNS) + 2) + "|"]
    note = (
        "Mean over runs, each run's value in brackets; n/a: never (not converged, never "
        f"reached {REACHED:.0%} of 80 km/h) or not measured. Violations are steps per "
        f'evaluation episode; "{REFERENCE}" judges every agent by the same monitor '
        f'(mapping {REFERENCE_MAPPING}), "{OWN}" by the mapping the agent trained with '
        "(the baseline's: configuration1, which it does not train on)."
    )
    return "\n".join(header + lines) + "\n\n" + note + "\n"


RULES = f"""Each claim is tested on one number per run (seed), as the table says. A comparison
claim is **reproduced** only if an exact one-sided permutation test over seeds (all splits of
the runs enumerated) passes at p < {float(ALPHA):.2f} in the paper's direction, against every
agent it names (an intersection-union test: its p is the largest); **contradicted** if a test
passes at p < {float(ALPHA):.2f} the other way; **consistent, not established** if neither, but
every difference of means lies in the paper's direction; **not seen** otherwise. The absolute
claim 2 is a count: reproduced if no run of the agents it names violates the monitor, else
contradicted. Beside each difference is its 95% percentile-bootstrap interval (each agent's
seeds resampled within that agent; 10,000 resamples, seeded): it describes the spread, the test
decides. Censoring, where a value is missing: {"; ".join(CENSORING.values())}.

With 3 seeds against 3 an exact permutation test can never reach p < 0.05: the smallest
one-sided p it can give is 1/C(6, 3) = 1/20 = 0.05, reached when every seed of one agent beats
every seed of the other. And a 95% bootstrap interval of one agent's mean over 3 seeds is just
its lowest and highest seed (each is drawn three times running with probability 1/27 > 2.5%).
So at 3 seeds per agent no comparison claim can be reproduced; 5 seeds against 5 can (smallest
p = 1/252)."""


def document(paths) -> str:
    """`findings.md`: the rule, the verdicts, every comparison, the levels, the per-run table."""
    paths = _study(paths)
    return "\n".join(
        [
            "# The paper's findings, measured",
            "",
            "Generated by `python -m dlreward.experiments.findings` from the run folders; the rule "
            "is fixed in `dlreward/experiments/findings.py` and `significance.py`.",
            "",
            "## The rule",
            "",
            RULES,
            "",
            "## Verdicts",
            "",
            verdict_table(paths),
            "## Every comparison",
            "",
            comparisons_table(paths),
            "## Converged levels beside the paper's",
            "",
            f"The paper's levels and epochs: {PAPER_LEVELS_SOURCE}. Here: the final EMA-smoothed "
            f"(w = {DEFAULT_SMOOTHING}) evaluation return of `metrics.csv` (the training reward, "
            f"as Fig. 4) and how much it still moved over the last {LAST_EPOCHS} epochs (positive: "
            "still rising), the final and best policies' training return in `dlreward evaluate`'s "
            "episodes, and the convergence epoch counted after the warm-up as the paper counts "
            "(for runs whose epochs count from step 0, less the warm-up's epochs). Each agent's "
            "training reward is its own, so levels compare with the paper's level of the same "
            "agent, not across agents.",
            "",
            levels_table(paths),
            "## Per run",
            "",
            table(paths),
        ]
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, help="also write the document to this Markdown file")
    arguments = parser.parse_args()
    text = document(arguments.runs)
    print(text)
    if arguments.out:
        arguments.out.write_text(text, "utf-8")


if __name__ == "__main__":
    main()
