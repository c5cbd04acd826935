"""The paper's SAC in the jitted loop (`--algorithm sac-v1`, issue 17) and the paper's protocol.

The update is checked against an independent implementation written here in torch from the
equations of the paper's public training code, following its structure literally: one forward
pass of each network, the α loss stepped first, four separate losses back-propagated one after
another into the networks' gradient buffers (the policy loss not detached from Q1 and Q2), then
the four optimisers stepped together and the target V moved by Polyak averaging. Both start from
the same weights and get the same batch and the same Gaussian noise; after each of two updates
every weight, the target V and log α must agree: in float32 (what the loop runs) to its rounding
as Adam amplifies it, in float64 to 1e-11 (`TOLERANCES`). Breaking the update on purpose (the
policy loss detached from Q1 and Q2, or α taken before its update) fails both. The same holds
for `--no-policy-loss-trains-critics` against the torch policy loss computed with the critics
frozen (Haarnoja et al.'s J_π).

The protocol: forward-only warm-up actions, a reset at the start of every learning epoch,
scan lengths that change nothing, resume, and the best evaluation's model.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from typing import TYPE_CHECKING

import numpy as np
import pytest

jax = pytest.importorskip("jax")
if TYPE_CHECKING:  # the annotations below name torch's classes
    import torch
else:
    torch = pytest.importorskip("torch")
import jax.numpy as jnp  # noqa: E402

from dlreward.experiments.config import TrainConfig  # noqa: E402
from dlreward.experiments.jax_networks import Hyper  # noqa: E402
from dlreward.experiments.jax_sac_v1 import init_learner, update_with_noise  # noqa: E402

BATCH, RATE, GAMMA, TAU, TARGET_ENTROPY = 16, 1e-3, 0.99, 0.01, -1.0


# --- the independent implementation ---------------------------------------------------------------
def linear_from(layer) -> torch.nn.Linear:
    w = np.asarray(layer["w"])
    linear = torch.nn.Linear(*w.shape)
    linear.weight.data = torch.tensor(w.T.copy())  # of w's dtype
    linear.bias.data = torch.tensor(np.asarray(layer["b"]).copy())
    return linear


class Mlp(torch.nn.Module):
    """Linear layers with ReLU between them, the last one linear."""

    def __init__(self, layers):
        super().__init__()
        self.layers = torch.nn.ModuleList(linear_from(layer) for layer in layers)

    def forward(self, x):
        for index, layer in enumerate(self.layers):
            x = layer(x)
            if index < len(self.layers) - 1:
                x = torch.relu(x)
        return x


class Policy(torch.nn.Module):
    def __init__(self, actor):
        super().__init__()
        self.trunk = torch.nn.ModuleList(linear_from(layer) for layer in actor["trunk"])
        self.mean = linear_from(actor["mean"])
        self.log_std = linear_from(actor["log_std"])

    def forward(self, state, noise):
        """(tanh-squashed reparameterised sample, its log π), as the paper's policy."""
        h = state
        for layer in self.trunk:
            h = torch.relu(layer(h))
        mean = self.mean(h)
        std = torch.exp(torch.clamp(self.log_std(h), -20, 2))
        normal = torch.distributions.Normal(mean, std)
        sample = mean + std * noise
        action = torch.tanh(sample)
        log_prob = normal.log_prob(sample) - torch.log(1 - action.pow(2) + 1e-6)
        return action, log_prob.sum(1, keepdim=True)


class PaperSac:
    """The paper's SAC in torch, from the JAX learner's initial weights."""

    def __init__(self, networks):
        self.policy = Policy(networks.actor)
        self.q1, self.q2 = (Mlp(layers) for layers in networks.critics)
        self.value = Mlp(networks.value)
        self.target_value = Mlp(networks.target_value)
        self.log_alpha = torch.tensor(np.asarray(networks.log_alpha).reshape(1), requires_grad=True)
        self.optimisers = {
            name: torch.optim.Adam(module.parameters(), lr=RATE)
            for name, module in (
                ("policy", self.policy),
                ("q1", self.q1),
                ("q2", self.q2),
                ("value", self.value),
            )
        }
        self.alpha_optimiser = torch.optim.Adam([self.log_alpha], lr=RATE)

    def update(self, batch, noise, policy_loss_trains_critics=True):
        state, action, reward, next_state, done = batch
        q1_pred = self.q1(torch.cat((state, action), dim=1))
        q2_pred = self.q2(torch.cat((state, action), dim=1))
        value_pred = self.value(state)
        new_action, log_pi = self.policy(state, noise)

        alpha_loss = -(self.log_alpha * (log_pi + TARGET_ENTROPY).detach()).mean()
        self.alpha_optimiser.zero_grad()
        alpha_loss.backward()
        self.alpha_optimiser.step()
        alpha = self.log_alpha.exp()

        q_target = reward + (1 - done) * GAMMA * self.target_value(next_state)
        mse = torch.nn.MSELoss()
        q1_loss = mse(q1_pred, q_target.detach())
        q2_loss = mse(q2_pred, q_target.detach())
        q_new = torch.min(
            self.q1(torch.cat((state, new_action), dim=1)),
            self.q2(torch.cat((state, new_action), dim=1)),
        )
        value_loss = mse(value_pred, (q_new - alpha * log_pi).detach())
        if policy_loss_trains_critics:
            policy_loss = torch.mean(alpha * log_pi - q_new)  # reaches Q1 and Q2
        else:  # Haarnoja et al.'s J_π: the critics judge the action but do not learn from it
            critics = (*self.q1.parameters(), *self.q2.parameters())
            for parameter in critics:
                parameter.requires_grad_(False)
            judged = torch.min(
                self.q1(torch.cat((state, new_action), dim=1)),
                self.q2(torch.cat((state, new_action), dim=1)),
            )
            for parameter in critics:
                parameter.requires_grad_(True)
            policy_loss = torch.mean(alpha * log_pi - judged)

        for name, loss in (
            ("q1", q1_loss),
            ("q2", q2_loss),
            ("value", value_loss),
            ("policy", policy_loss),
        ):
            self.optimisers[name].zero_grad()
            loss.backward()
        for name in ("q1", "q2", "value", "policy"):
            self.optimisers[name].step()
        with torch.no_grad():
            for target, source in zip(
                self.target_value.parameters(), self.value.parameters(), strict=True
            ):
                target.copy_(target * (1 - TAU) + source * TAU)


def pairs(paper: PaperSac, nets) -> list:
    """(torch tensor, jax array) for every weight, bias and log α of the two implementations."""
    linears = [
        *zip(paper.policy.trunk, nets.actor["trunk"], strict=True),
        (paper.policy.mean, nets.actor["mean"]),
        (paper.policy.log_std, nets.actor["log_std"]),
    ]
    for module, layers in (
        (paper.q1, nets.critics[0]),
        (paper.q2, nets.critics[1]),
        (paper.value, nets.value),
        (paper.target_value, nets.target_value),
    ):
        linears += zip(module.layers, layers, strict=True)
    found = [(paper.log_alpha, nets.log_alpha.reshape(1))]
    for linear, layer in linears:
        found += [(linear.weight.T, layer["w"]), (linear.bias, layer["b"])]
    return found


# float32 is what the loop runs. There, Adam's first steps lr·g/(|g| + 1e-8) turn the rounding
# of a gradient element that nearly cancels (XLA's float32 tanh, exp and log differ from torch's
# by an ulp or so) into a visible part of a step: a few elements of the actor move up to 1% of a
# step (lr = 1e-3) apart, in both implementations against a float64 reference. The bound is 2%
# of a step; a change of the algorithm (a loss detached, a term missing) moves whole steps.
# float64 runs the same equations with rounding out of the way: every weight agrees to 1e-11,
# where even α taken before its update (a relative change of 1e-3 in α) shows.
TOLERANCES = {np.float32: 0.02 * RATE, np.float64: 1e-11}


@pytest.mark.parametrize("trains_critics", [True, False], ids=["paper-code", "detached"])
@pytest.mark.parametrize("dtype", list(TOLERANCES), ids=lambda d: d.__name__)
def test_two_updates_equal_the_paper_s_algorithm_in_torch(dtype, trains_critics):
    torch.set_num_threads(1)
    hyper = Hyper(
        RATE,
        GAMMA,
        TAU,
        TARGET_ENTROPY,
        BATCH,
        "relu",
        1000,
        10,
        1,
        algorithm="sac-v1",
        policy_loss_trains_critics=trains_critics,
    )
    with jax.enable_x64(True):  # as the loop runs (its networks float32), float64 possible
        learner = init_learner(jax.random.PRNGKey(3), hyper, (64, 64))
        learner = jax.tree_util.tree_map(
            lambda x: x.astype(dtype) if x.dtype == np.float32 else x, learner
        )
        paper = PaperSac(learner.networks)
        step = jax.jit(update_with_noise, static_argnums=3)
        rng = np.random.default_rng(0)
        for _ in range(2):
            batch = {
                "obs": rng.uniform(0, 1, (BATCH, 8)),
                "action": rng.uniform(-1, 1, (BATCH, 1)),
                "reward": rng.normal(-1, 1, BATCH),
                "next_obs": rng.uniform(0, 1, (BATCH, 8)),
                "terminated": (rng.uniform(0, 1, BATCH) < 0.3).astype(float),
            }
            batch = {name: value.astype(dtype) for name, value in batch.items()}
            noise = rng.normal(0, 1, (BATCH, 1)).astype(dtype)
            paper.update(
                [
                    torch.tensor(batch[name]).reshape(BATCH, -1)
                    for name in ("obs", "action", "reward", "next_obs", "terminated")
                ],
                torch.tensor(noise),
                trains_critics,
            )
            learner = step(
                learner,
                {k: jnp.asarray(v) for k, v in batch.items()},
                {"obs": jnp.asarray(noise)},
                hyper,
            )
            found = pairs(paper, learner.networks)
            assert len(found) == 1 + 2 * 16  # log α, 16 layers
            for theirs, mine in found:
                assert mine.dtype == dtype
                np.testing.assert_allclose(
                    theirs.detach().numpy(), np.asarray(mine), rtol=0, atol=TOLERANCES[dtype]
                )


def test_every_layer_starts_xavier_uniform_with_bias_one_tenth_and_target_v_equals_v():
    hyper = Hyper(RATE, GAMMA, TAU, TARGET_ENTROPY, BATCH, "relu", 1000, 10, 1, algorithm="sac-v1")
    with jax.enable_x64(True):  # as the loop initialises them
        nets = init_learner(jax.random.PRNGKey(0), hyper, (64, 64)).networks
    layers = [
        *nets.actor["trunk"],
        nets.actor["mean"],
        nets.actor["log_std"],
        *nets.critics[0],
        *nets.critics[1],
        *nets.value,
    ]
    assert len(layers) == 13
    for layer in layers:
        w = np.asarray(layer["w"])
        bound = math.sqrt(6.0 / sum(w.shape))
        assert w.dtype == np.float32 and np.abs(w).max() <= bound
        if w.size >= 64:  # a uniform sample fills its interval
            assert np.abs(w).max() > 0.8 * bound
        np.testing.assert_array_equal(np.asarray(layer["b"]), np.float32(0.1))
    for target, value in zip(
        jax.tree_util.tree_leaves(nets.target_value),
        jax.tree_util.tree_leaves(nets.value),
        strict=True,
    ):
        np.testing.assert_array_equal(target, value)
    assert float(nets.log_alpha) == 0.0


# --- the protocol in the loop ---------------------------------------------------------------------
# A short run with the paper's protocol: 74 warm-up steps, then 37 epochs of 10 learning steps
# (starting at steps 74, 84, ..., 434), each evaluated. Trained twice: in the loop directly, in
# scans of 37 steps that mostly start inside an epoch (the epoch resets happen within a scan),
# and by `dlreward train`, whose scans run from one evaluation to the next, stopped at step 274
# (a checkpoint) and resumed to the end.
WARM_UP, EPOCH, STEPS, STOP = 74, 10, 444, 274
CONFIG = TrainConfig(
    agent="baseline",
    library="jax",
    steps=STEPS,
    learning_starts=WARM_UP,
    epoch_steps=EPOCH,
    eval_every_epochs=1,
    eval_episodes=1,
    checkpoint_every_epochs=20,
    buffer_size=1000,
    batch_size=8,
    max_episode_steps=150,
    progress_bar=False,
)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The run of `CONFIG` both ways: the loop's final carry and the reset observation; the
    trained run folder and its `training.json`."""
    from dlreward.envs.jax_longicontrol import LongiControlJax
    from dlreward.experiments.jax_sac import compile_loop, init_carry
    from dlreward.experiments.jax_train import agent_reward, hyper_of
    from dlreward.experiments.sac import numerics
    from dlreward.experiments.train import train

    config = CONFIG.resolved()
    assert (
        config.algorithm,
        config.warmup_actions,
        config.epoch_reset,
        config.epochs_after_warmup,
    ) == ("sac-v1", "forward", True, True)
    with numerics("jax"):
        env = LongiControlJax.make(max_episode_steps=config.max_episode_steps)
        agent, hyper = agent_reward(config), hyper_of(config)
        assert hyper.buffer_size == STEPS  # every transition stays in its row
        loop = compile_loop(env, agent, hyper, chunk=37)
        carry = init_carry(config.seed, hyper, config.hidden_layers, env, agent)
        carry = jax.device_get(loop.learn(loop.warm_up(carry, WARM_UP), STEPS - WARM_UP))
        start = np.asarray(env.reset()[1], np.float32)
    folder = tmp_path_factory.mktemp("runs") / "baseline-seed0"
    train(dataclasses.replace(CONFIG, steps=STOP), folder, log=lambda _: None)
    summary = train(CONFIG, folder, resume=True, log=lambda _: None)
    return {"carry": carry, "start": start, "folder": folder, "summary": summary}


def test_a_sac_v1_run_does_not_depend_on_the_steps_per_scan_nor_on_a_resume(runs):
    from dlreward.experiments.jax_train import STATE_FILE

    assert int(runs["carry"].stored) == STEPS
    with np.load(runs["folder"] / "checkpoint" / STATE_FILE) as saved:
        resumed = [saved[name] for name in sorted(saved.files)]
    leaves = jax.tree_util.tree_leaves(runs["carry"])
    assert len(leaves) == len(resumed)
    for mine, theirs in zip(leaves, resumed, strict=True):
        np.testing.assert_array_equal(mine, theirs)


def test_warm_up_actions_are_forward_only(runs):
    warm_up = np.asarray(runs["carry"].buffer["action"][:WARM_UP, 0])
    assert warm_up.min() >= 0.0 and warm_up.max() <= 1.0
    assert warm_up.min() < 0.1 and warm_up.max() > 0.9  # Uniform(0, 1), not a constant


def test_the_environment_resets_at_every_learning_epoch_start_and_nowhere_else(runs):
    start, buffer = runs["start"], runs["carry"].buffer
    obs, next_obs = np.asarray(buffer["obs"]), np.asarray(buffer["next_obs"])
    assert not np.asarray(buffer["terminated"]).any()  # every reset below is an epoch's
    epoch_starts = set(range(WARM_UP, STEPS, EPOCH))  # rows 74, 84, ..., 434
    np.testing.assert_array_equal(obs[0], start)
    assert not np.array_equal(next_obs[WARM_UP - 1], start)  # the warm-up drove off
    for row in range(1, STEPS):
        if row in epoch_starts:
            np.testing.assert_array_equal(obs[row], start)
        else:  # the episode goes on, in the warm-up too (rows 10, 20, ... are no resets)
            np.testing.assert_array_equal(obs[row], next_obs[row - 1])


def test_epochs_count_after_the_warm_up_and_best_model_is_the_best_evaluation_s(runs):
    from dlreward.experiments.evaluate import evaluate_runs

    folder, summary = runs["folder"], runs["summary"]
    with (folder / "metrics.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    # an evaluation after every learning epoch, 1 to 37 (the resumed session wrote 21 to 37)
    assert [(int(r["epoch"]), int(r["step"])) for r in rows] == [
        (epoch, WARM_UP + EPOCH * epoch) for epoch in range(1, 38)
    ]
    best_row = max(rows, key=lambda r: float(r["eval_return"]))
    assert best_row is not rows[-1]  # (else the best model would be the final one)
    assert summary["algorithm"] == "sac-v1" and summary["warmup_actions"] == "forward"
    assert summary["epoch_reset"] is True and summary["epochs_after_warmup"] is True
    assert summary["best_model"] == {
        "file": "best_model.npz",
        "epoch": int(best_row["epoch"]),
        "step": int(best_row["step"]),
        "eval_return": float(best_row["eval_return"]),
    }
    assert json.loads((folder / "config.json").read_text())["algorithm"] == "sac-v1"
    # `dlreward evaluate` plays both in the Gymnasium environment with the numba reward: the
    # saved best actor earns the best training evaluation's return, the final one the last's
    (result,) = evaluate_runs([folder], episodes=1, log=lambda _: None)
    best = result["best"]
    assert (best["best_epoch"], best["trained_steps"]) == (
        int(best_row["epoch"]),
        int(best_row["step"]),
    )
    assert best["mean"]["training_return"] == pytest.approx(
        float(best_row["eval_return"]), rel=1e-9
    )
    assert result["mean"]["training_return"] == pytest.approx(
        float(rows[-1]["eval_return"]), rel=1e-9
    )
    assert result["trained_steps"] == STEPS
    assert json.loads((folder / "evaluation_best.json").read_text())["best_epoch"] == int(
        best_row["epoch"]
    )
    with (folder / "evaluation.csv").open() as handle:
        (row,) = csv.DictReader(handle)
    assert int(row["best_epoch"]) == int(best_row["epoch"])
    assert (folder / "evaluation_best_summary.csv").is_file()


def test_old_config_files_read_as_what_they_were_trained_with():
    old = {"agent": "lcr1", "library": "jax", "steps": 1000, "learning_starts": 100}
    config = TrainConfig.from_json(old).resolved()
    assert (
        config.algorithm,
        config.warmup_actions,
        config.epoch_reset,
        config.epochs_after_warmup,
    ) == ("sac", "symmetric", False, False)
    assert config.epoch_origin == 0 and config.epoch_of(10_000) == 10
    new = TrainConfig(library="jax", learning_starts=100_000).resolved()
    assert new.algorithm == "sac-v1" and new.epoch_of(110_000) == 10
    assert not new.evaluates_at(100_000) and new.evaluates_at(110_000)
    assert TrainConfig().resolved().algorithm == "sac"  # sb3 has stable-baselines3's only
    from dlreward.experiments.config import ExperimentError

    with pytest.raises(ExperimentError, match="needs --library jax"):
        TrainConfig(algorithm="sac-v1").resolved()


def test_whether_the_policy_loss_trains_the_critics_is_recorded_and_checked():
    from dlreward.experiments.config import ExperimentError, protocol_text

    paper = TrainConfig(library="jax").resolved()
    assert paper.algorithm == "sac-v1" and paper.policy_loss_trains_critics is True
    detached = TrainConfig(library="jax", policy_loss_trains_critics=False).resolved()
    assert "policy loss against detached critics" in protocol_text(detached)
    assert "detached" not in protocol_text(paper)
    assert TrainConfig().resolved().policy_loss_trains_critics is False  # sb3's SAC: never
    with pytest.raises(ExperimentError, match="is the paper's sac-v1 only"):
        TrainConfig(library="jax", algorithm="sac", policy_loss_trains_critics=True).resolved()
    # a run folder from before the option: its sac-v1 let the policy loss train the critics
    saved = json.loads(json.dumps(dataclasses.asdict(paper)))
    del saved["policy_loss_trains_critics"]
    assert TrainConfig.from_json(saved).policy_loss_trains_critics is True
    saved["algorithm"] = "sac"
    assert TrainConfig.from_json(saved).policy_loss_trains_critics is False
