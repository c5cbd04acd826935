"""Every hyperparameter of a training run, in one dataclass (CleanRL style).

The defaults reproduce the paper's setup (Sect. 5, "Model training") with the hyperparameters of
the original LongiControl work (docs/longicontrol.md, "Published figures / Training setup"): SAC
with two hidden layers of 64 ReLU units, batch 256, replay buffer 1e6, γ 0.99, τ 0.01, automatic
entropy tuning with target entropy -1, one gradient step per environment step, 100,000 warm-up
steps with random actions; epochs of 1000 steps, the deterministic policy evaluated every 10
epochs on 10 episodes; 3000 epochs. The learning rate is the agent's (1e-4 for the baseline,
1e-5 for the monitor rewards, `agents.py`) unless set.

The algorithm and the training protocol (`algorithm`, `warmup_actions`, `epoch_reset`,
`epochs_after_warmup`) default to the library's: with `--library jax` the paper's (its public
training code: SAC with a state-value network, "sac-v1"; a warm-up of Uniform(0, 1) actions; an
environment reset at the start of every epoch; epochs counted from the end of the warm-up, so
100,000 + 3,000,000 steps are 3,000 learning epochs), with sb3 and sbx the only one they have
(stable-baselines3's SAC, Uniform(-1, 1) warm-up, episodes across epochs, epochs counted from
step 0). A `config.json` written before these fields existed is read as what it was trained
with: the latter (`LEGACY_PROTOCOL`).

Every field is a command-line option of `dlreward train` and `dlreward sweep`: `--batch-size 64`,
`--hidden-layers 256,256`, `--no-progress-bar`. A run folder's `config.json` holds the resolved
configuration (the agent's mapping and learning rate filled in, the model path made absolute), so
a run can be resumed and compared without the command line.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import typing
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from dlreward.experiments.agents import AGENTS


class ExperimentError(Exception):
    """A user error in an experiment command: reported as a message, not a traceback."""


def option(default, help: str):
    return field(default=default, metadata={"help": help})


@dataclass
class TrainConfig:
    # --- what is trained -------------------------------------------------------------------------
    agent: str = option("baseline", f"agent of the paper: {', '.join(AGENTS)}")
    seed: int = option(0, "seed of SAC, the replay sampling and the environments")
    steps: int = option(
        3_100_000,
        "environment steps to train for (the paper's: 100,000 warm-up "
        "steps, then 3000 learning epochs of 1000)",
    )
    env_id: str = option("dlreward/LongiControl-v0", "Gymnasium id of the training environment")
    max_episode_steps: int | None = option(None, "time limit per episode (None: the id's, 1800)")
    model: str = option("models/slc.mx", "the .mx model whose rewards the agents use")
    mapping: str | None = option(None, "variable mapping, name or JSON path (None: the agent's)")
    pbrs_gamma: float | None = option(None, "γ of the potential shaping (None: compiled, 1)")
    shield: bool = option(
        False,
        "run every action through the monitor's shield "
        "(dlreward.safety.Shield: rejected actions become the most "
        "robust accepted one)",
    )
    # --- SAC (LongiControl, Table 4) -------------------------------------------------------------
    library: str = option(
        "sb3",
        "SAC implementation: sb3 (stable-baselines3, CPU torch), sbx "
        "(SBX, JAX) or jax (environment, reward and SAC in one jitted "
        "loop; the paper's SAC and protocol by default); the same "
        "hyperparameters for all",
    )
    learning_rate: float | None = option(None, "Adam learning rate (None: the agent's)")
    hidden_layers: tuple = option((64, 64), "hidden layer sizes of actor and critics")
    activation: str = option("relu", "activation of the hidden layers: relu or tanh")
    batch_size: int = option(256, "minibatch size of each gradient step")
    buffer_size: int = option(1_000_000, "replay buffer capacity (transitions)")
    gamma: float = option(0.99, "discount factor of SAC")
    tau: float = option(0.01, "soft update coefficient of the target critics")
    target_entropy: float = option(-1.0, "target entropy of the automatic entropy tuning")
    train_freq: int = option(1, "environment steps between gradient phases")
    gradient_steps: int = option(1, "gradient steps per gradient phase")
    learning_starts: int = option(100_000, "warm-up steps with uniformly random actions")
    algorithm: str | None = option(
        None,
        "SAC variant: sac-v1 (the paper's: a state-value "
        "network, --library jax only) or sac (stable-"
        "baselines3's: twin Q with target Q); None: the "
        "library's (jax: sac-v1, sb3/sbx: sac)",
    )
    warmup_actions: str | None = option(
        None,
        "warm-up actions: forward = Uniform(0, 1) (the "
        "paper's), symmetric = Uniform(-1, 1); None: "
        "the library's (jax: forward, sb3/sbx: "
        "symmetric)",
    )
    policy_loss_trains_critics: bool | None = option(
        None,
        "whether the policy loss's gradient also reaches Q1 and Q2 (sac-v1 only): yes in "
        "the paper's public code, which back-propagates all its losses before any "
        "optimiser steps; no in Haarnoja et al.'s SAC; None: yes for sac-v1, and sac "
        "never does",
    )
    # --- schedule --------------------------------------------------------------------------------
    epoch_steps: int = option(1000, "environment steps per epoch")
    epoch_reset: bool | None = option(
        None,
        "reset the environment at the start of every "
        "learning epoch (the paper's); None: the "
        "library's (jax: yes, sb3/sbx: no)",
    )
    epochs_after_warmup: bool | None = option(
        None,
        "count epochs (metrics.csv, evaluations, "
        "checkpoints) from the end of the warm-up, "
        "as the paper; else from step 0; None: "
        "the library's (jax: yes, sb3/sbx: no)",
    )
    eval_every_epochs: int = option(10, "epochs between evaluations of the deterministic policy")
    eval_episodes: int = option(10, "episodes per evaluation")
    checkpoint_every_epochs: int = option(100, "epochs between resumable checkpoints")
    # --- runtime (may change when a run is resumed) ----------------------------------------------
    torch_threads: int = option(1, "torch CPU threads of this run")
    progress_bar: bool = option(True, "show a progress bar")

    def resolved(self) -> TrainConfig:
        """A copy with the agent's defaults filled in and every value checked."""
        if self.agent not in AGENTS:
            raise ExperimentError(
                f"unknown agent {self.agent!r}; the agents are {', '.join(AGENTS)}"
            )
        agent = AGENTS[self.agent]
        resolved = dataclasses.replace(
            self,
            mapping=self.mapping or agent.mapping,
            learning_rate=agent.learning_rate if self.learning_rate is None else self.learning_rate,
            hidden_layers=tuple(int(n) for n in self.hidden_layers),
            model=str(resolve_model_path(self.model)),
        )
        for name in (
            "steps",
            "batch_size",
            "buffer_size",
            "train_freq",
            "gradient_steps",
            "epoch_steps",
            "eval_every_epochs",
            "eval_episodes",
            "checkpoint_every_epochs",
            "torch_threads",
        ):
            if getattr(resolved, name) < 1:
                raise ExperimentError(f"{name} must be at least 1, got {getattr(resolved, name)}")
        if resolved.learning_starts < 0:
            raise ExperimentError(f"learning_starts must be >= 0, got {resolved.learning_starts}")
        if resolved.library not in ("sb3", "sbx", "jax"):
            raise ExperimentError(f"library must be sb3, sbx or jax, got {resolved.library!r}")
        if resolved.activation not in ACTIVATIONS:
            raise ExperimentError(f"activation must be one of {', '.join(ACTIVATIONS)}")
        return _resolved_protocol(resolved)

    @property
    def eval_every_steps(self) -> int:
        return self.epoch_steps * self.eval_every_epochs

    @property
    def checkpoint_every_steps(self) -> int:
        return self.epoch_steps * self.checkpoint_every_epochs

    @property
    def epoch_origin(self) -> int:
        """The step at which epoch 0 ends and epoch 1 begins counting: the end of the warm-up
        where epochs are counted after it (the paper's), else step 0."""
        return self.learning_starts if self.epochs_after_warmup else 0

    def epoch_of(self, step: int) -> int:
        """The epoch that ends at `step` (metrics.csv's `epoch` column)."""
        return (step - self.epoch_origin) // self.epoch_steps

    def evaluates_at(self, step: int) -> bool:
        """Whether the deterministic policy is evaluated after `step`: every
        `eval_every_epochs` epochs, counted from `epoch_origin`."""
        since = step - self.epoch_origin
        return since > 0 and since % self.eval_every_steps == 0

    def checkpoints_at(self, step: int) -> bool:
        since = step - self.epoch_origin
        return since > 0 and since % self.checkpoint_every_steps == 0

    def protocol(self) -> dict:
        """The algorithm and training protocol of a resolved config (`training.json`)."""
        return {name: getattr(self, name) for name in PROTOCOL_FIELDS}

    def to_json(self) -> dict:
        data = dataclasses.asdict(self)
        data["hidden_layers"] = list(self.hidden_layers)
        return data

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> TrainConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ExperimentError(f"config has unknown field(s) {', '.join(unknown)}")
        data = LEGACY_PROTOCOL | dict(data)
        # a run folder from before the option trained as its algorithm then did
        data.setdefault("policy_loss_trains_critics", data["algorithm"] == "sac-v1")
        if "hidden_layers" in data:
            data["hidden_layers"] = tuple(data["hidden_layers"])
        return cls(**data)


ACTIVATIONS = ("relu", "tanh")
ALGORITHMS = ("sac-v1", "sac")
WARMUP_ACTIONS = ("forward", "symmetric")
PROTOCOL_FIELDS = ("algorithm", "warmup_actions", "epoch_reset", "epochs_after_warmup")
# The paper's algorithm and protocol (its public training code), the default of `--library jax`
PAPER_PROTOCOL: dict[str, Any] = {
    "algorithm": "sac-v1",
    "warmup_actions": "forward",
    "epoch_reset": True,
    "epochs_after_warmup": True,
}
# What sb3 and sbx do, and what every run folder written before these fields were trained with
LEGACY_PROTOCOL: dict[str, Any] = {
    "algorithm": "sac",
    "warmup_actions": "symmetric",
    "epoch_reset": False,
    "epochs_after_warmup": False,
}
# Fields that a resumed run may change; everything else must match the saved config.
RUNTIME_FIELDS = ("steps", "torch_threads", "progress_bar")


def _resolved_protocol(config: TrainConfig) -> TrainConfig:
    """`config` with the library's algorithm and protocol where it leaves them None, checked:
    sb3 and sbx have only the legacy ones."""
    defaults = PAPER_PROTOCOL if config.library == "jax" else LEGACY_PROTOCOL
    resolved = dataclasses.replace(
        config,
        **{name: defaults[name] for name in PROTOCOL_FIELDS if getattr(config, name) is None},
    )
    if resolved.algorithm not in ALGORITHMS:
        raise ExperimentError(
            f"algorithm must be one of {', '.join(ALGORITHMS)}, got {resolved.algorithm!r}"
        )
    if resolved.warmup_actions not in WARMUP_ACTIONS:
        raise ExperimentError(
            f"warmup_actions must be one of {', '.join(WARMUP_ACTIONS)}, got "
            f"{resolved.warmup_actions!r}"
        )
    if resolved.policy_loss_trains_critics is None:
        resolved = dataclasses.replace(
            resolved, policy_loss_trains_critics=resolved.algorithm == "sac-v1"
        )
    elif resolved.policy_loss_trains_critics and resolved.algorithm != "sac-v1":
        raise ExperimentError(
            "--policy-loss-trains-critics is the paper's sac-v1 only; "
            f"{resolved.algorithm} trains its actor against detached critics"
        )
    if resolved.library != "jax":
        unsupported = [
            f"--{name.replace('_', '-')} {getattr(resolved, name)}"
            for name in PROTOCOL_FIELDS
            if getattr(resolved, name) != defaults[name]
        ]
        if unsupported:
            raise ExperimentError(
                f"--library {resolved.library} trains stable-baselines3's SAC "
                f"with its own protocol only: {', '.join(unsupported)} needs "
                "--library jax"
            )
    return resolved


def protocol_text(config: TrainConfig) -> str:
    """The algorithm and protocol of a resolved config in words (report captions)."""
    assert config.algorithm is not None  # a resolved config
    algorithm = {
        "sac-v1": "sac-v1 (the paper's SAC: state-value network and target V)",
        "sac": "sac (stable-baselines3's SAC: twin Q with target Q)",
    }[config.algorithm]
    if config.algorithm == "sac-v1" and not config.policy_loss_trains_critics:
        algorithm = algorithm[:-1] + "; policy loss against detached critics)"
    low = "0" if config.warmup_actions == "forward" else "-1"
    return (
        f"{config.library} library, {algorithm}; warm-up {config.learning_starts:,} steps of "
        f"Uniform({low}, 1) actions; "
        + ("a reset at every epoch start" if config.epoch_reset else "episodes run across epochs")
        + "; epochs of "
        f"{config.epoch_steps:,} steps counted "
        + ("after the warm-up" if config.epochs_after_warmup else "from step 0")
    )


def resolve_model_path(model: str) -> Path:
    """The model path as given if it exists, else relative to the repository root, else a
    shipped model of that name (so that the default `models/slc.mx` works from any directory,
    in a source checkout and in an installed package alike)."""
    path = Path(model)
    if path.is_file():
        return path.resolve()
    repository_root = Path(__file__).resolve().parents[2]
    if not path.is_absolute() and (repository_root / path).is_file():
        return repository_root / path
    try:
        shipped = Path(str(resources.files("dlreward.models").joinpath(path.name)))
    except ModuleNotFoundError:  # a checkout used without installing
        shipped = None
    if shipped is not None and path.parent in (Path("models"), Path(".")) and shipped.is_file():
        return shipped
    raise ExperimentError(f"model file {model} not found")


def save_config(config: TrainConfig, path: Path) -> None:
    path.write_text(json.dumps(config.to_json(), indent=2) + "\n", encoding="utf-8")


def load_config(path: Path) -> TrainConfig:
    try:
        return TrainConfig.from_json(json.loads(Path(path).read_text(encoding="utf-8")))
    except (OSError, json.JSONDecodeError) as error:
        raise ExperimentError(f"cannot read run config {path}: {error}") from None


# --- command-line options from the dataclass ----------------------------------------------------
def _parse_layers(text: str) -> tuple:
    try:
        layers = tuple(int(n) for n in text.split(",") if n.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected sizes like 64,64, got {text!r}") from None
    if not layers or min(layers) < 1:
        raise argparse.ArgumentTypeError(f"expected positive sizes like 64,64, got {text!r}")
    return layers


def _optional(convert):
    def parse(text: str):
        return None if text.lower() == "none" else convert(text)

    parse.__name__ = convert.__name__
    return parse


def add_config_arguments(parser: argparse.ArgumentParser, exclude=()) -> None:
    """One `--option` per `TrainConfig` field; options not given are absent from the namespace
    (default SUPPRESS), so `config_overrides` sees exactly what the user typed."""
    hints = typing.get_type_hints(TrainConfig)
    group = parser.add_argument_group("hyperparameters (TrainConfig; defaults as in the paper)")
    for config_field in dataclasses.fields(TrainConfig):
        if config_field.name in exclude:
            continue
        flag = "--" + config_field.name.replace("_", "-")
        hint = hints[config_field.name]
        text = f"{config_field.metadata['help']} (default: {config_field.default})"
        if hint is bool or hint == (bool | None):
            group.add_argument(
                flag, action=argparse.BooleanOptionalAction, default=argparse.SUPPRESS, help=text
            )
            continue
        if hint is tuple:
            convert = _parse_layers
        else:
            base = [t for t in typing.get_args(hint) if t is not type(None)] or [hint]
            convert = base[0]
            if type(None) in typing.get_args(hint):
                convert = _optional(convert)
        choices = {
            "agent": list(AGENTS),
            "library": ["sb3", "sbx", "jax"],
            "activation": list(ACTIVATIONS),
            "algorithm": list(ALGORITHMS),
            "warmup_actions": list(WARMUP_ACTIONS),
        }.get(config_field.name)
        group.add_argument(
            flag, type=convert, default=argparse.SUPPRESS, choices=choices, help=text
        )


def config_overrides(args: argparse.Namespace) -> dict:
    """The `TrainConfig` fields given on the command line."""
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    return {name: value for name, value in vars(args).items() if name in names}
