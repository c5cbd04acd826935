"""Soft Actor-Critic with the paper's hyperparameters, from either of two libraries.

`library = "sb3"` is stable-baselines3 on CPU torch; `library = "sbx"` is SBX, the same
algorithm from the same project family written in JAX (its update is one jitted function,
several times faster on a CPU core: `benchmarks/bench_training.py`). Both take every
hyperparameter from the `TrainConfig`; both save, load and resume through stable-baselines3's
`BaseAlgorithm` interface, so the rest of the harness does not know which one trained a run.
Both are stable-baselines3's SAC (twin Q with target Q) with its protocol; the paper's own
training code trains the original SAC with a state-value network, which only `--library jax`
has (`jax_sac_v1.py`, `--algorithm sac-v1`).
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import sys

from dlreward.experiments.config import ExperimentError, TrainConfig

LIBRARIES = ("sb3", "sbx", "jax")


def sac_class(library: str):
    """The SAC class of `library` (imported on demand: SBX needs the `jax` extra). The `jax`
    library has no class: its loop is `jax_sac`, its saved policy `jax_train.JaxPolicy`."""
    if library == "sb3":
        from stable_baselines3 import SAC

        return SAC
    if library == "sbx":
        try:
            from sbx import SAC as SbxSAC
        except ImportError:
            raise ExperimentError(
                "library sbx needs the sbx-rl package: pip install -e '.[train,jax]'"
            ) from None
        return SbxSAC
    raise ExperimentError(f"unknown library {library!r}; choose one of {', '.join(LIBRARIES)}")


def _activation(library: str, name: str):
    if library == "sb3":
        import torch

        return {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}[name]
    import flax.linen

    return {"relu": flax.linen.relu, "tanh": flax.linen.tanh}[name]


def build_sac(config: TrainConfig, env):
    """SAC with the paper's hyperparameters (every one of them from `config`)."""
    return sac_class(config.library)(
        "MlpPolicy",
        env,
        learning_rate=config.learning_rate,
        buffer_size=config.buffer_size,
        learning_starts=config.learning_starts,
        batch_size=config.batch_size,
        tau=config.tau,
        gamma=config.gamma,
        train_freq=config.train_freq,
        gradient_steps=config.gradient_steps,
        ent_coef="auto",
        target_entropy=config.target_entropy,
        policy_kwargs={
            "net_arch": list(config.hidden_layers),
            "activation_fn": _activation(config.library, config.activation),
        },
        seed=config.seed,
        device="cpu",
        verbose=0,
    )


def load_sac(library: str, path, env=None):
    """A saved model of `library` (for evaluation without `env`, for resuming with it)."""
    if library == "jax":
        from dlreward.experiments.jax_train import JaxPolicy

        return JaxPolicy(path)
    return sac_class(library).load(path, env=env, device="cpu")


def numerics(library: str):
    """The context a model of `library` must be built, trained and run in. SBX's networks are
    float32 and its update breaks when JAX's 64-bit mode is on (which dlreward's own JAX target
    recommends): inside, it is off, whatever the process set elsewhere; the `jax` loop needs it
    on."""
    if library == "sb3":
        return contextlib.nullcontext()
    import jax

    # the jax loop runs the environment and the reward in float64 (its networks stay float32)
    return jax.enable_x64(library == "jax")


# What each library needs beyond the core package, and the extra that installs it
NEEDS = {
    "sb3": (("stable_baselines3", "train"), ("torch", "train")),
    "sbx": (("stable_baselines3", "train"), ("sbx", "train"), ("jax", "jax")),
    "jax": (("jax", "jax"), ("optax", "jax")),
}


def require(library: str) -> None:
    """A user error naming the extra to install where `library` cannot be imported."""
    for module, extra in NEEDS.get(library, ()):
        if importlib.util.find_spec(module) is None:
            raise ExperimentError(
                f"--library {library} needs {module}, which is not installed: "
                f"pip install 'dlreward[{extra}]'"
            )


def limit_threads(library: str, threads: int) -> None:
    """Run the library's numerics on `threads` CPU threads (`TrainConfig.torch_threads`). XLA
    reads its thread count once, when jax is first imported: set before that, or not at all."""
    require(library)
    if library == "sb3":
        import torch

        torch.set_num_threads(threads)
    if library in ("sbx", "jax") and "jax" not in sys.modules:
        os.environ.setdefault(
            "XLA_FLAGS",
            f"--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads={threads}",
        )


def library_versions(library: str) -> dict:
    if library == "jax":
        import jax
        import optax

        return {"jax": jax.__version__, "optax": optax.__version__}
    import stable_baselines3

    versions = {"stable_baselines3": stable_baselines3.__version__}
    if library == "sb3":
        import torch

        versions["torch"] = torch.__version__
    else:
        import jax
        import sbx

        versions.update(sbx=sbx.__version__, jax=jax.__version__)
    return versions
