"""The jitted loop's `--algorithm sac` update is stable-baselines3's (issue 10, `--library jax`).

Both start from the same weights; both get the same replay batch and the same Gaussian noise
(SB3's `Normal.rsample` is patched to use it); after each of two gradient steps every weight of
the actor, both critics, their targets and the entropy coefficient must agree to float32
rounding. An independent check: SB3's own torch code is the reference."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

jax = pytest.importorskip("jax")
torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")
import jax.numpy as jnp  # noqa: E402
from stable_baselines3 import SAC  # noqa: E402
from stable_baselines3.common.logger import configure  # noqa: E402
from stable_baselines3.common.type_aliases import ReplayBufferSamples  # noqa: E402

import dlreward.envs  # noqa: E402, F401  (registers the LongiControl ids)
from dlreward.experiments.jax_networks import Hyper  # noqa: E402
from dlreward.experiments.jax_sac_sb3 import init_learner, update_with_noise  # noqa: E402

BATCH, RATE = 16, 1e-3


def copy_into(linear, layer) -> None:
    linear.weight.data = torch.tensor(np.asarray(layer["w"]).T.copy())
    linear.bias.data = torch.tensor(np.asarray(layer["b"]).copy())


def sb3_twin(networks):
    """An SB3 SAC with the paper's structure and `networks`' weights (critic targets too)."""
    model = SAC(
        "MlpPolicy",
        gym.make("dlreward/LongiControl-v0"),
        learning_rate=RATE,
        batch_size=BATCH,
        tau=0.01,
        gamma=0.99,
        ent_coef="auto",
        target_entropy=-1.0,
        policy_kwargs={"net_arch": [64, 64]},
        device="cpu",
        seed=0,
    )
    actor = model.actor
    copy_into(actor.latent_pi[0], networks.actor["trunk"][0])
    copy_into(actor.latent_pi[2], networks.actor["trunk"][1])
    copy_into(actor.mu, networks.actor["mean"])
    copy_into(actor.log_std, networks.actor["log_std"])
    for critic in (model.critic, model.critic_target):
        for q, layers in zip(critic.q_networks, networks.critics, strict=True):
            for linear, layer in zip((q[0], q[2], q[4]), layers, strict=True):
                copy_into(linear, layer)
    # fresh optimisers: their state must start from the copied weights
    actor.optimizer = torch.optim.Adam(actor.parameters(), lr=RATE)
    model.critic.optimizer = torch.optim.Adam(model.critic.parameters(), lr=RATE)
    model._logger = configure(None, [])
    return model


def assert_same(linear, layer) -> None:
    np.testing.assert_allclose(
        linear.weight.detach().numpy().T, np.asarray(layer["w"]), atol=2e-7, rtol=1e-5
    )
    np.testing.assert_allclose(
        linear.bias.detach().numpy(), np.asarray(layer["b"]), atol=2e-7, rtol=1e-5
    )


def test_two_updates_equal_stable_baselines3_s(monkeypatch):
    hyper = Hyper(RATE, 0.99, 0.01, -1.0, BATCH, "relu", 1000, 10, 1)
    learner = init_learner(jax.random.PRNGKey(3), hyper, (64, 64))
    model = sb3_twin(learner.networks)
    rng = np.random.default_rng(0)
    batch = {
        "obs": rng.uniform(0, 1, (BATCH, 8)),
        "action": rng.uniform(-1, 1, (BATCH, 1)),
        "reward": rng.normal(0, 1, BATCH),
        "next_obs": rng.uniform(0, 1, (BATCH, 8)),
        "terminated": (rng.uniform(0, 1, BATCH) < 0.3).astype(float),
    }
    batch = {name: value.astype(np.float32) for name, value in batch.items()}
    samples = ReplayBufferSamples(
        *(torch.tensor(batch[name]) for name in ("obs", "action", "next_obs")),
        torch.tensor(batch["terminated"][:, None]),
        torch.tensor(batch["reward"][:, None]),
    )
    monkeypatch.setattr(model.replay_buffer, "sample", lambda *args, **kwargs: samples)
    queue = []

    def rsample(self, sample_shape=None):  # the shape is unused: the queue holds the noise
        return self.loc + self.scale * queue.pop(0)

    monkeypatch.setattr(torch.distributions.Normal, "rsample", rsample)
    update = jax.jit(update_with_noise, static_argnums=3)  # as the loop runs it
    for _ in range(2):
        noise, next_noise = (rng.normal(0, 1, (BATCH, 1)).astype(np.float32) for _ in range(2))
        queue += [torch.tensor(noise), torch.tensor(next_noise)]
        model.train(gradient_steps=1, batch_size=BATCH)
        learner = update(
            learner,
            {k: jnp.asarray(v) for k, v in batch.items()},
            {"obs": jnp.asarray(noise), "next_obs": jnp.asarray(next_noise)},
            hyper,
        )
        nets = learner.networks
        assert_same(model.actor.latent_pi[0], nets.actor["trunk"][0])
        assert_same(model.actor.latent_pi[2], nets.actor["trunk"][1])
        assert_same(model.actor.mu, nets.actor["mean"])
        assert_same(model.actor.log_std, nets.actor["log_std"])
        for critic, mine in (
            (model.critic, nets.critics),
            (model.critic_target, nets.target_critics),
        ):
            for q, layers in zip(critic.q_networks, mine, strict=True):
                for linear, layer in zip((q[0], q[2], q[4]), layers, strict=True):
                    assert_same(linear, layer)
        assert float(nets.log_alpha) == pytest.approx(model.log_ent_coef.item(), abs=1e-7)
    assert not queue  # both used exactly the noise they were given


def test_rows_sampled_during_a_chunk_are_those_a_write_per_step_leaves():
    """`stored_rows` against a circular buffer written one row at a time in numpy, across a
    wrap-round of the buffer."""
    from dlreward.experiments.jax_sac import stored_rows

    size, before, count = 10, 17, 8  # 17 stored before the chunk: the buffer has wrapped once
    rng = np.random.default_rng(0)
    values = rng.normal(size=(before + count, 3)).astype(np.float32)
    reference = np.zeros((size, 3), np.float32)
    for k in range(before):
        reference[k % size] = values[k]
    buffer = {"obs": jnp.asarray(reference.copy())}
    chunk = {"obs": jnp.zeros((count, 3), jnp.float32)}
    for written in range(count):  # the chunk's step `written`: its row `written` just stored
        chunk["obs"] = chunk["obs"].at[written].set(values[before + written])
        reference[(before + written) % size] = values[before + written]
        rows = jnp.arange(size)
        got = stored_rows(buffer, chunk, before, written, rows)["obs"]
        np.testing.assert_array_equal(np.asarray(got), reference)


def test_a_run_does_not_depend_on_the_steps_per_scan():
    """The same seed, 296 steps (74 of them warm-up) into a 64-row buffer that wraps, also
    inside a scan: scans of 1 step (every transition written at once) and of 37 end in the same
    weights and buffer. Both phases are whole multiples of 37 steps, so each run compiles one
    warm-up scan and one learning scan (a scan's length is part of its compiled program).
    This algorithm's with its protocol (`--algorithm sac`); the paper's SAC with epoch resets:
    `tests/test_jax_sac_v1.py`."""
    from dlreward.envs.jax_longicontrol import LongiControlJax
    from dlreward.experiments.config import TrainConfig
    from dlreward.experiments.jax_sac import compile_loop, init_carry
    from dlreward.experiments.jax_train import agent_reward, hyper_of
    from dlreward.experiments.sac import numerics

    scan, warm_up, learn = 37, 2 * 37, 6 * 37
    config = TrainConfig(
        agent="lcr1",
        steps=warm_up + learn,
        learning_starts=warm_up,
        buffer_size=64,
        batch_size=16,
        library="jax",
        algorithm="sac",
        warmup_actions="symmetric",
        epoch_reset=False,
        epochs_after_warmup=False,
    ).resolved()
    with numerics("jax"):
        env, agent, hyper = LongiControlJax.make(), agent_reward(config), hyper_of(config)
        ends = []
        for chunk in (1, scan):
            loop = compile_loop(env, agent, hyper, chunk=chunk)
            carry = init_carry(0, hyper, (8, 8), env, agent)
            carry = loop.learn(loop.warm_up(carry, warm_up), learn)
            ends.append(jax.tree_util.tree_leaves(jax.device_get(carry)))
    assert len(ends[0]) == len(ends[1])
    for one, other in zip(*ends, strict=True):
        np.testing.assert_array_equal(one, other)


def test_every_algorithm_has_the_one_interface_and_no_two_classes_share_a_name():
    """The loop calls an algorithm only through `jax_sac.ALGORITHMS`, by the same names with the
    same arguments; `--algorithm` offers exactly its keys. Across the modules of the loop no two
    classes have one name (each algorithm's network set and learner are named for it)."""
    import inspect

    from dlreward.experiments import config as config_module
    from dlreward.experiments import jax_networks, jax_sac, jax_sac_sb3, jax_sac_v1, jax_train

    assert set(jax_sac.ALGORITHMS) == set(config_module.ALGORITHMS)
    interface = {
        "init_learner": ["key", "hyper", "hidden"],
        "update": ["learner", "batch", "key", "hyper"],
        "update_with_noise": ["learner", "batch", "noise", "hyper"],
    }
    for module in jax_sac.ALGORITHMS.values():
        for name, parameters in interface.items():
            assert list(inspect.signature(getattr(module, name)).parameters) == parameters, (
                module.__name__,
                name,
            )
    classes = [
        name
        for module in (jax_networks, jax_sac, jax_sac_sb3, jax_sac_v1, jax_train)
        for name, value in vars(module).items()
        if inspect.isclass(value) and value.__module__ == module.__name__
    ]
    assert len(classes) == len(set(classes)), sorted(classes)
