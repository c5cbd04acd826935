"""Every hyperparameter of a training run, in one dataclass (CleanRL style).

The defaults reproduce the paper's setup (Sect. 5, "Model training") with the hyperparameters of
the original LongiControl work (docs/longicontrol.md, "Published figures / Training setup"): SAC
with two hidden layers of 64 ReLU units, batch 256, replay buffer 1e6, γ 0.99, τ 0.01, automatic
entropy tuning with target entropy -1, one gradient step per environment step, 100,000 warm-up
steps with random actions; epochs of 1000 steps, the deterministic policy evaluated every 10
epochs on 10 episodes; 3000 epochs. The learning rate is the agent's (1e-4 for the baseline,
1e-5 for the monitor rewards, `agents.py`) unless set.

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
from typing import Optional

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
    steps: int = option(3_000_000, "environment steps to train for (paper: 3000 epochs)")
    env_id: str = option("dlreward/LongiControl-v0", "Gymnasium id of the training environment")
    max_episode_steps: Optional[int] = option(None, "time limit per episode (None: the id's, 1800)")
    model: str = option("models/slc.mx", "the .mx model whose rewards the agents use")
    mapping: Optional[str] = option(None, "variable mapping, name or JSON path (None: the agent's)")
    pbrs_gamma: Optional[float] = option(None, "γ of the potential shaping (None: compiled, 1)")
    shield: bool = option(False, "run every action through the monitor's shield "
                                 "(dlreward.safety.Shield: rejected actions become the most "
                                 "robust accepted one)")
    # --- SAC (LongiControl, Table 4) -------------------------------------------------------------
    library: str = option("sb3", "SAC implementation: sb3 (stable-baselines3, CPU torch, as the "
                                 "paper), sbx (SBX, JAX) or jax (environment, reward and SAC in "
                                 "one jitted loop); the same hyperparameters for all")
    learning_rate: Optional[float] = option(None, "Adam learning rate (None: the agent's)")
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
    # --- schedule --------------------------------------------------------------------------------
    epoch_steps: int = option(1000, "environment steps per epoch")
    eval_every_epochs: int = option(10, "epochs between evaluations of the deterministic policy")
    eval_episodes: int = option(10, "episodes per evaluation")
    checkpoint_every_epochs: int = option(100, "epochs between resumable checkpoints")
    # --- runtime (may change when a run is resumed) ----------------------------------------------
    torch_threads: int = option(1, "torch CPU threads of this run")
    progress_bar: bool = option(True, "show a progress bar")

    def resolved(self) -> "TrainConfig":
        """A copy with the agent's defaults filled in and every value checked."""
        if self.agent not in AGENTS:
            raise ExperimentError(f"unknown agent {self.agent!r}; the agents are "
                                  f"{', '.join(AGENTS)}")
        agent = AGENTS[self.agent]
        resolved = dataclasses.replace(
            self,
            mapping=self.mapping or agent.mapping,
            learning_rate=agent.learning_rate if self.learning_rate is None else self.learning_rate,
            hidden_layers=tuple(int(n) for n in self.hidden_layers),
            model=str(resolve_model_path(self.model)),
        )
        for name in ("steps", "batch_size", "buffer_size", "train_freq", "gradient_steps",
                     "epoch_steps", "eval_every_epochs", "eval_episodes",
                     "checkpoint_every_epochs", "torch_threads"):
            if getattr(resolved, name) < 1:
                raise ExperimentError(f"{name} must be at least 1, got {getattr(resolved, name)}")
        if resolved.learning_starts < 0:
            raise ExperimentError(f"learning_starts must be >= 0, got {resolved.learning_starts}")
        if resolved.library not in ("sb3", "sbx", "jax"):
            raise ExperimentError(f"library must be sb3, sbx or jax, got {resolved.library!r}")
        if resolved.activation not in ACTIVATIONS:
            raise ExperimentError(f"activation must be one of {', '.join(ACTIVATIONS)}")
        return resolved

    @property
    def eval_every_steps(self) -> int:
        return self.epoch_steps * self.eval_every_epochs

    @property
    def checkpoint_every_steps(self) -> int:
        return self.epoch_steps * self.checkpoint_every_epochs

    def to_json(self) -> dict:
        data = dataclasses.asdict(self)
        data["hidden_layers"] = list(self.hidden_layers)
        return data

    @classmethod
    def from_json(cls, data: dict) -> "TrainConfig":
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ExperimentError(f"config has unknown field(s) {', '.join(unknown)}")
        data = dict(data)
        if "hidden_layers" in data:
            data["hidden_layers"] = tuple(data["hidden_layers"])
        return cls(**data)


ACTIVATIONS = ("relu", "tanh")
# Fields that a resumed run may change; everything else must match the saved config.
RUNTIME_FIELDS = ("steps", "torch_threads", "progress_bar")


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
        if hint is bool:
            group.add_argument(flag, action=argparse.BooleanOptionalAction,
                               default=argparse.SUPPRESS, help=text)
            continue
        if hint is tuple:
            convert = _parse_layers
        else:
            base = [t for t in typing.get_args(hint) if t is not type(None)] or [hint]
            convert = base[0]
            if type(None) in typing.get_args(hint):
                convert = _optional(convert)
        choices = {"agent": list(AGENTS), "library": ["sb3", "sbx", "jax"],
                   "activation": list(ACTIVATIONS)}.get(config_field.name)
        group.add_argument(flag, type=convert, default=argparse.SUPPRESS, choices=choices,
                           help=text)


def config_overrides(args: argparse.Namespace) -> dict:
    """The `TrainConfig` fields given on the command line."""
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    return {name: value for name, value in vars(args).items() if name in names}
