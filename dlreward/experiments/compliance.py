"""Does LongiControl move as the verified model says? Model monitors of `models/slc.kyx` over
episodes of a few policies, written up as a Markdown report (issue 30).

    python -m dlreward.experiments.compliance [--out docs/longicontrol-compliance.md]
    bash scripts/longicontrol-compliance.sh          # the same, into docs/

The paper's safety argument is a proof about the hybrid program of `models/slc.kyx`: it holds
for the simulator only as far as the simulator's steps are transitions of that program. Two
monitors ask, step by step, over the state before the action and the state after the step
(`dlreward.safety.ModelCompliance`):

* the **plant monitor** (`dlreward monitor models/slc.kyx --kind plant`): did the car move as
  the plant `{p' = v, v' = a, t' = 1 & v >= 0 & t <= eps}` says, for the acceleration the
  step applied and a step of dt = 0.1 s? Its frame equalities read within `tolerance ε;`; the
  exact deviation |ppost - p(dt)| and |vpost - v(dt)| of each step is computed in rational
  arithmetic from the floats the environment reports, so the report says how much ε must
  absorb;
* the **model monitor** (`--kind model`): the same, and the acceleration is one the model's
  controller may choose (formula (1) with Configuration 1's inputs), so a violation is either
  the agent's choice or the plant's.

The model also takes the speed limit, the next limit and its sign (vdes, d, e) as constants:
nothing in the loop changes them. The report counts the steps in which the environment changes
them (a sign passed, a new sign in the preview), which no monitor of this model sees.

Policies: the proportional controller with preview (docs/longicontrol.md, "Measured"), full
power, and uniformly random actions on the deterministic track and on seeded stochastic ones.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from dataclasses import dataclass, field
from fractions import Fraction
from importlib import resources
from pathlib import Path

import gymnasium as gym
import numpy as np

import dlreward
import dlreward.envs  # noqa: F401  (registers the environments)
from dlreward.kyx import monitor_of
from dlreward.safety import ModelCompliance

DT = Fraction(1, 10)  # LongiControl's step, docs/longicontrol.md
EPSILON = 1e-9  # the tolerance of the frame equalities (docs/semantics.md, "Model monitors")
SEGMENTS = (0, 250, 500, 750, 1000)  # the deterministic track's signs, m


def proportional(info: dict, rng) -> float:
    """The proportional speed controller with preview of docs/longicontrol.md ("Measured"):
    the highest speed from which braking at 0.3 m/s^2 reaches each previewed limit at its
    sign, gain 0.5."""
    target = min(
        info["speed_limit"],
        math.sqrt(info["next_limit"] ** 2 + 0.6 * info["next_limit_distance"]),
        math.sqrt(info["second_limit"] ** 2 + 0.6 * info["second_limit_distance"]),
    )
    return 0.5 * (target - info["speed"])


def full_power(info: dict, rng) -> float:
    return 1.0


def uniform(info: dict, rng) -> float:
    return float(rng.uniform(-1.0, 1.0))


RUNS = (  # (policy name, policy, environment id, seeds)
    ("proportional controller with preview", proportional, "dlreward/LongiControl-v0", (0,)),
    ("full power", full_power, "dlreward/LongiControl-v0", (0,)),
    ("uniform random actions", uniform, "dlreward/LongiControl-v0", (0, 1, 2)),
    (
        "proportional controller, stochastic tracks",
        proportional,
        "dlreward/LongiControlStochastic-v0",
        (0, 1, 2),
    ),
)


@dataclass
class Tally:
    """What one policy's episodes showed."""

    name: str
    episodes: int = 0
    steps: int = 0
    plant_violations: int = 0  # with tolerance EPSILON
    exact_violations: int = 0  # the plant monitor with exact equalities (tolerance 0)
    model_violations: int = 0
    model_by_control: int = 0  # of those, steps the plant monitor accepts: the control choice
    deviations_p: list = field(default_factory=list)  # exact |ppost - p(dt)| of each step
    deviations_v: list = field(default_factory=list)
    worst_q: float = math.inf  # the plant monitor's least Q
    violations_by_segment: dict = field(default_factory=dict)
    model_atoms: dict = field(default_factory=dict)  # deciding atom -> count, of violations
    model_by_segment: dict = field(default_factory=dict)
    limits_changed: int = 0  # vdes or d differ before and after the step
    sign_moved: int = 0  # only e differs: no sign in the preview, the horizon moves with p
    where_changed: dict = field(default_factory=dict)


def monitors(epsilon: float = EPSILON) -> dict:
    """{"plant", "model", "exact"}: the compiled plant and model monitors of models/slc.kyx
    (tolerance `epsilon`), and the plant monitor with exact equalities."""
    text = resources.files("dlreward.models").joinpath("slc.kyx").read_text(encoding="utf-8")
    compiled = {}
    for key, kind, tolerance in (
        ("plant", "plant", epsilon),
        ("model", "model", epsilon),
        ("exact", "plant", None),
    ):
        mx, _ = monitor_of(text, "slc.kyx", kind=kind, tolerance=tolerance)
        compiled[key] = dlreward.compile_source(mx, f"slc_{key}.mx")
    return compiled


def _segment(position: float) -> str:
    for low, high in itertools.pairwise(SEGMENTS):
        if position < high:
            return f"{low}-{high} m"
    return f">= {SEGMENTS[-1]} m"


def deviation(before: dict, after: dict) -> tuple:
    """(|ppost - p(dt)|, |vpost - v(dt)|) in exact arithmetic: the plant's solution for the
    acceleration the step applied, p(dt) = p + v*dt + a*dt^2/2, v(dt) = v + a*dt, against the
    floats the environment reports."""
    p, v = Fraction(before["position"]), Fraction(before["speed"])
    a = Fraction(after["acceleration"])
    return (
        abs(Fraction(after["position"]) - (p + v * DT + a * DT * DT / 2)),
        abs(Fraction(after["speed"]) - (v + a * DT)),
    )


def run_policy(
    name: str, policy, environment: str, seeds, compiled: dict, max_steps: int = 1800
) -> Tally:
    """Episodes of `policy` behind three `ModelCompliance` wrappers (plant, plant with exact
    equalities, model), tallied."""
    tally = Tally(name)
    for seed in seeds:
        env = gym.make(environment)
        env = ModelCompliance(env, compiled["plant"], "longicontrol_plant", key="plant")
        env = ModelCompliance(env, compiled["exact"], "longicontrol_plant", key="exact")
        env = ModelCompliance(env, compiled["model"], "longicontrol_model", key="model")
        rng = np.random.default_rng(seed)
        _, info = env.reset(seed=seed)
        tally.episodes += 1
        before = {k: info[k] for k in info["s0"]}
        for _ in range(max_steps):
            action = np.array([policy(info, rng)], dtype=np.float32)
            _, _, terminated, truncated, info = env.step(action)
            after = {k: info[k] for k in info["s0"]}
            _add(tally, before, after, info)
            before = after
            if terminated or truncated:
                break
        env.close()
    return tally


def _add(tally: Tally, before: dict, after: dict, info: dict) -> None:
    """One step's verdicts and exact deviations into the tally."""
    tally.steps += 1
    p_off, v_off = deviation(before, after)
    tally.deviations_p.append(p_off)
    tally.deviations_v.append(v_off)
    segment = _segment(before["position"])
    tally.worst_q = min(tally.worst_q, info["plant_robustness"])
    if info["plant_violation"]:
        tally.plant_violations += 1
        tally.violations_by_segment[segment] = tally.violations_by_segment.get(segment, 0) + 1
    tally.exact_violations += info["exact_violation"]
    if info["model_violation"]:
        tally.model_violations += 1
        atom = info["model_atom"]
        tally.model_atoms[atom] = tally.model_atoms.get(atom, 0) + 1
        tally.model_by_control += not info["plant_violation"]
        tally.model_by_segment[segment] = tally.model_by_segment.get(segment, 0) + 1
    sign = before["position"] + before["next_limit_distance"]
    if before["speed_limit"] != after["speed_limit"] or before["next_limit"] != after["next_limit"]:
        tally.limits_changed += 1
        tally.where_changed[segment] = tally.where_changed.get(segment, 0) + 1
    elif sign != after["position"] + after["next_limit_distance"]:
        tally.sign_moved += 1


# ------------------------------------------------------------------------------ the report


def _rate(part: int, whole: int) -> str:
    return f"{part} ({100 * part / whole:.2f} %)" if whole else "0"


def _float(value) -> str:
    return "0" if value == 0 else f"{float(value):.2e}"


def _by_segment(counts: dict) -> str:
    return (
        ", ".join(
            f"{segment}: {count}"
            for segment, count in sorted(
                counts.items(),
                key=lambda item: float(item[0].split("-")[0].lstrip(">= ").split()[0]),
            )
        )
        or "none"
    )


def report(tallies: list, epsilon: float, command: str) -> str:
    lines = [
        "# LongiControl against its verified model (model monitors)",
        "",
        f"Made by `{command}` (`dlreward/experiments/compliance.py`); do not edit by "
        "hand. It answers whether the paper's safety argument, a proof about "
        "`models/slc.kyx`, applies to the simulator: whether each step of "
        "`dlreward/LongiControl-v0` is a transition of that model. Every step is judged "
        "by three model monitors over the state before the action and the state after "
        'the step (`dlreward.safety.ModelCompliance`, README "Model monitors"):',
        "",
        "* the **plant monitor** (`dlreward monitor models/slc.kyx --kind plant "
        f"--tolerance {epsilon:g}`): the car moved as `{{p' = v, v' = a, t' = 1 & v >= 0 "
        "& t <= eps}` says for the acceleration the step applied, for dt = 0.1 s, its "
        "frame equalities within ε = " + f"{epsilon:g} (mapping `longicontrol_plant`);",
        "* the same monitor with **exact** equalities (no tolerance): what floating point "
        "alone makes of it;",
        "* the **model monitor** (`--kind model`): the plant as above and an acceleration "
        "the model's controller may choose (formula (1), Configuration 1's inputs; mapping "
        "`longicontrol_model`).",
        "",
        "The deviation columns are exact (rational arithmetic on the floats the environment "
        "reports): |ppost - (p + v·dt + a·dt²/2)| and |vpost - (v + a·dt)|, the distance of "
        "the reported post-state from the one the model allows from the same state with the "
        "same acceleration.",
        "",
        "| policy | episodes | steps | plant violations (ε) | plant violations (exact) "
        "| max deviation in p (m) | max deviation in v (m/s) | least Q of the plant "
        "monitor | model violations | of those with the plant monitor holding |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for t in tallies:
        lines.append(
            f"| {t.name} | {t.episodes} | {t.steps} | {_rate(t.plant_violations, t.steps)} | "
            f"{_rate(t.exact_violations, t.steps)} | {_float(max(t.deviations_p))} | "
            f"{_float(max(t.deviations_v))} | {t.worst_q:.3g} | "
            f"{_rate(t.model_violations, t.steps)} | {t.model_by_control} |"
        )
    steps = sum(t.steps for t in tallies)
    plant = sum(t.plant_violations for t in tallies)
    exact = sum(t.exact_violations for t in tallies)
    worst_p = max(max(t.deviations_p) for t in tallies)
    worst_v = max(max(t.deviations_v) for t in tallies)
    changed = sum(t.limits_changed for t in tallies)
    moved = sum(t.sign_moved for t in tallies)
    lines += ["", "## Where and how much", ""]
    for t in tallies:
        atoms = sorted(t.model_atoms.items(), key=lambda item: -item[1])[:3]
        lines.append(
            f"* {t.name}: plant violations by track segment: "
            f"{_by_segment(t.violations_by_segment)}; model violations by segment: "
            f"{_by_segment(t.model_by_segment)}; their most frequent deciding atoms: "
            + ("; ".join(f"`{atom}` ({count})" for atom, count in atoms) or "none")
            + f"; steps in which vdes or d changed: {t.limits_changed} "
            f"({_by_segment(t.where_changed)}), in which only e moved: "
            f"{t.sign_moved}."
        )
    lines += [
        "",
        "## Reading",
        "",
        f"Over {steps} steps the plant monitor found {plant} violations at ε = "
        f"{epsilon:g}: the simulator's dynamics are the model's plant (it integrates a "
        "constant acceleration exactly, `p += v*dt + a*dt^2/2`, `v += a*dt`, and never "
        "drives v below 0). With exact equalities the same monitor rejects "
        f"{_rate(exact, steps)} of the steps: floating-point rounding, whose largest "
        f"exact effect here is {_float(worst_p)} m in p and {_float(worst_v)} m/s in v. "
        "So ε must lie above the rounding of the largest positions (a few units in the "
        "last place of 1000 m, about 1e-13 m) and far below any deviation that matters; "
        f"{epsilon:g} does both.",
        "",
        "A model violation where the plant monitor holds left the model through the "
        "control choice, not through the physics: the policy chose an acceleration "
        "formula (1) does not allow there (full power keeps accelerating where formula "
        "(1) demands braking at -B; the deciding atom is then the braking branch's "
        "solution, `ppost = ... (-B()) ...`, which the accelerating car misses). The "
        "shield and the rewards are there to prevent such choices; where formula (1) "
        "demands B = 3 m/s² above about 13 m/s the car cannot comply at all (README, "
        '"Monitors as a shield and as a cost").',
        "",
        f"What no monitor of this model sees: in {changed} of the {steps} steps the "
        "environment changed vdes or d (a sign passed, a new sign entering the preview), "
        f"and in {moved} more only e moved (with no sign within the 150 m preview, "
        "Configuration 1 puts the next sign at the preview's horizon, p + 150 m, which "
        "moves with the car). `models/slc.kyx` treats vdes, d and e as constants of the "
        "whole run: no statement of its loop binds them, so they are not in a monitor's "
        "frame, and a step that changes them is no transition of the model. The mappings "
        "read them anew at every step, so each step is judged against the values of its "
        "own stretch: the safety argument applies stretch by stretch, to the steps "
        "between two such changes, not across them.",
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m dlreward.experiments.compliance", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument(
        "--out", type=Path, help="write the Markdown report here (default: print it)"
    )
    parser.add_argument(
        "--epsilon", type=float, default=EPSILON, help="the tolerance of the frame equalities"
    )
    args = parser.parse_args(argv)
    compiled = monitors(args.epsilon)
    tallies = [
        run_policy(name, policy, environment, seeds, compiled)
        for name, policy, environment, seeds in RUNS
    ]
    command = "bash scripts/longicontrol-compliance.sh"
    text = report(tallies, args.epsilon, command)
    if args.out is None:
        print(text)
    else:
        args.out.write_text(text, encoding="utf-8")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
