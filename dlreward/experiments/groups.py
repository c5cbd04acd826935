"""Which runs are seeds of one experiment: runs grouped by their full training configuration.

Two run folders are seeds of the same experiment only if their `config.json` agree on every
field but the seed and the runtime fields that cannot change a result (threads, progress bar).
Runs of one agent with different settings (say 20,000 and 3,000,000 steps) are different groups,
each labelled with the settings that tell it apart, so that a report never averages them as
seeds; `differing_settings` names every setting that varies between the groups of a report
beyond what the agents themselves fix (their reward, mapping and learning rate), so a
comparison across groups that were trained differently says so.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from dlreward.experiments.agents import AGENTS
from dlreward.experiments.config import TrainConfig, load_config

# Fields that do not make two runs different experiments.
NOT_SETTINGS = ("seed", "torch_threads", "progress_bar")
# Fields that differ between the agents by design: not a sign of a mixed comparison.
AGENT_SETTINGS = ("agent", "mapping", "learning_rate")


@dataclass
class RunGroup:
    agent: str
    settings: dict  # the configuration without NOT_SETTINGS
    runs: list  # run folders, by seed
    label: str = ""

    @property
    def seeds(self) -> list:
        return [load_config(run / "config.json").seed for run in self.runs]


def settings_of(config: TrainConfig) -> dict:
    data = config.to_json()
    for name in NOT_SETTINGS:
        data.pop(name, None)
    return data


def group_runs(runs: list) -> list:
    """The runs as groups of seeds, agents in the order of `AGENTS`, each with its label."""
    groups: dict = {}
    for run in runs:
        config = load_config(Path(run) / "config.json")
        settings = settings_of(config)
        key = json.dumps(settings, sort_keys=True)
        if key not in groups:
            groups[key] = RunGroup(config.agent, settings, [])
        groups[key].runs.append(Path(run))
    order = list(AGENTS)
    ordered = sorted(
        groups.values(),
        key=lambda g: (order.index(g.agent), json.dumps(g.settings, sort_keys=True)),
    )
    for group in ordered:
        group.runs.sort(key=lambda run: load_config(run / "config.json").seed)
    _label(ordered)
    return ordered


def differing_settings(groups: list) -> list:
    """Settings (beyond the agents' own) whose value is not the same in every group."""
    names = sorted({name for group in groups for name in group.settings})
    return [
        name
        for name in names
        if name not in AGENT_SETTINGS
        and len({json.dumps(group.settings.get(name)) for group in groups}) > 1
    ]


def _label(groups: list) -> None:
    """The agent's label, plus `name=value` for each setting that varies between groups."""
    varying = differing_settings(groups)
    for group in groups:
        label = AGENTS[group.agent].label
        # two groups of one agent that differ only in an agent setting (a --learning-rate)
        same_agent = [g for g in groups if g.agent == group.agent]
        extra = [
            name
            for name in AGENT_SETTINGS[1:]
            if len(same_agent) > 1
            and len({json.dumps(g.settings.get(name)) for g in same_agent}) > 1
        ]
        details = [f"{name}={_value(group.settings.get(name))}" for name in varying + extra]
        group.label = f"{label} [{', '.join(details)}]" if details else label


def _value(value) -> str:
    if isinstance(value, list):
        return ",".join(map(str, value))
    if isinstance(value, str) and "/" in value:
        return Path(value).name  # a model path: its file name is what tells runs apart
    return str(value)


def plural(count: int, noun: str) -> str:
    return f"{count} {noun}" if count == 1 else f"{count} {noun}s"
