"""A verified monitor as a guard and as a cost: `Shield` and `MonitorCost` (Gymnasium wrappers).

ModelPlex monitors were made to guard a controller: KeYmaera X's generated monitors come with
a fallback that runs the proposed control only if the monitor accepts it. `Shield` does that for
an agent: before an action reaches the environment it evaluates the monitor on (s0, s1), the
state now and the state with the control the action would choose, and replaces a rejected
action by a fallback, either a fixed action the user gives or the most robust accepted action
(the one maximising Q, Def. 2): a grid and then bisection-style refinement on a 1-D action
space such as LongiControl's, sampling otherwise.

`MonitorCost` gives constrained-RL methods (Safety-Gymnasium, OmniSafe) their convention:
`info["cost"]` is 1.0 where the monitor rejects the transition and 0.0 where it accepts it, and
`info["costs"]` holds one margin max(0, -Q_i) per top-level conjunct of the disjunct that decides
Q, for methods with several constraints.

`ModelCompliance` asks the other question, with a *model* monitor (`dlreward monitor --kind
model` or `--kind plant`): did the world move as the verified model says it can? It records the
state before each action and the state after the step, evaluates the monitor on that pair and
reports `info["model_violation"]`, the monitor's Q (`info["model_robustness"]`, with a
`tolerance` a deviation measure) and the running rate `info["model_violation_rate"]`.
`model_compliance(module, *arguments)` does the same for a batch, over a module compiled for
numba (`_batch` functions), JAX or torch.

All take a compiled module (or an `.mx` path) and a variable mapping, like the reward wrappers
of `dlreward.experiments.wrappers`. The shield needs an environment that can say what s1 an
action would lead to without taking it: `env.unwrapped.control_choice(action) -> (s0, s1)`
(LongiControl has it; for another environment pass `control_choice=`).
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np

from dlreward.binding import BoundMonitor, as_mapping, load_reward_module
from dlreward.mappings import VariableMapping

SHIELD_INFO_KEYS = (
    "shield_intervened",
    "shield_proposed_action",
    "shield_action",
    "shield_no_accepted_action",
    "shield_robustness",
)
GRID = 201  # candidate actions on a 1-D action space
REFINEMENTS = 30  # halvings of the search interval around the best grid point
SAMPLES = 512  # candidate actions on any other action space


class Shield(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Run the proposed action only if the monitor accepts it; otherwise run the fallback.

    `fallback` is "most_robust" (the accepted action of largest Q, searched over the action
    space) or a fixed action. Every step records in `info`: `shield_intervened` (the action was
    replaced), `shield_proposed_action`, `shield_action` (what ran), `shield_robustness` (Q of
    what ran) and `shield_no_accepted_action` (no candidate was accepted: the least bad one ran;
    `no_accepted_states` keeps those states).
    """

    def __init__(
        self,
        env: gym.Env,
        module,
        mapping: VariableMapping | str,
        monitor: str | None = None,
        fallback: str | float | np.ndarray = "most_robust",
        control_choice: Callable | None = None,
        seed: int = 0,
    ):
        # recorded as given: a compiled module cannot be deep-copied
        gym.utils.RecordConstructorArgs.__init__(
            self,
            _disable_deepcopy=True,
            module=module,
            mapping=mapping,
            monitor=monitor,
            fallback=fallback,
            control_choice=control_choice,
            seed=seed,
        )
        gym.Wrapper.__init__(self, env)
        self.monitor = BoundMonitor(load_reward_module(module), as_mapping(mapping), monitor)
        functions = self.monitor.module.MONITORS[self.monitor.name]["functions"]
        self._verdict = getattr(self.monitor.module, functions["verdict"] + "_batch")
        self._robustness = getattr(self.monitor.module, functions["robustness"] + "_batch")
        self._defined = getattr(self.monitor.module, functions["defined"] + "_batch")
        self.fallback = fallback
        self._control_choice = control_choice
        self._rng = np.random.default_rng(seed)
        self.interventions = 0
        self.no_accepted_states: list = []

    # -- what the monitor says of candidate actions
    def control_choice(self, actions):
        if self._control_choice is not None:
            return self._control_choice(self.env, actions)
        return self.env.unwrapped.control_choice(actions)

    def judge(self, actions: np.ndarray):
        """(accepted, Q) of each candidate action (rows of `actions`), from one batch call."""
        s0, s1 = self.control_choice(actions)
        values = self.monitor.mapping.values(self.monitor.arguments, s0, s1)
        broadcast = np.broadcast_arrays(
            *[np.asarray(v, dtype=np.float64) for v in values], np.zeros(len(actions))
        )[:-1]
        columns = [np.array(c, dtype=np.float64) for c in broadcast]  # writeable copies
        inside = self._defined(*columns)
        accepted = np.zeros(len(actions), dtype=bool)
        robustness = np.full(len(actions), -np.inf)
        if inside.any():
            accepted[inside] = self._verdict(*[c[inside] for c in columns])
            robustness[inside] = self._robustness(*[c[inside] for c in columns])
        return accepted, robustness

    def candidates(self) -> np.ndarray:
        space = self.action_space
        if isinstance(space, gym.spaces.Box) and space.shape in ((), (1,)):
            low, high = (
                float(np.asarray(space.low).reshape(-1)[0]),
                float(np.asarray(space.high).reshape(-1)[0]),
            )
            return np.linspace(low, high, GRID).reshape(-1, *space.shape)
        if isinstance(space, gym.spaces.Discrete):
            return np.arange(space.start, space.start + space.n)
        return np.array([space.sample() for _ in range(SAMPLES)])

    def most_robust(self):
        """(action, accepted, Q): the accepted candidate of largest Q, refined on a 1-D box;
        the candidate of largest Q if none is accepted."""
        actions = self.candidates()
        accepted, robustness = self.judge(actions)
        score = np.where(accepted, robustness, -np.inf)
        pool = score if accepted.any() else robustness
        best = int(np.argmax(pool))
        action, value = actions[best], pool[best]
        if accepted.any() and actions.ndim <= 2 and len(actions) == GRID:
            action, value = self._refine(actions, best, value)
        return action, bool(accepted.any()), float(value)

    def _refine(self, actions, best: int, value: float):
        """Halve the interval around the best grid point, keeping accepted actions only."""
        step = (actions[1] - actions[0]) if len(actions) > 1 else 0.0
        centre = actions[best]
        space = self.action_space
        assert isinstance(space, gym.spaces.Box)  # `candidates` refines a Box only
        low, high = space.low, space.high
        for _ in range(REFINEMENTS):
            step = step / 2
            trial = np.clip(np.stack([centre - step, centre + step]), low, high)
            accepted, robustness = self.judge(trial)
            for k in range(2):
                if accepted[k] and robustness[k] > value:
                    centre, value = trial[k], robustness[k]
        return centre.astype(self.action_space.dtype), value

    # -- Gymnasium API
    def step(self, action):
        proposed = np.asarray(action, dtype=np.float64).reshape(
            getattr(self.action_space, "shape", ()) or ()
        )
        accepted, robustness = self.judge(proposed.reshape(1, *proposed.shape))
        chosen, value, any_accepted = proposed, float(robustness[0]), True
        if not accepted[0]:
            if isinstance(self.fallback, str) and self.fallback == "most_robust":
                chosen, any_accepted, value = self.most_robust()
            else:
                chosen = np.asarray(self.fallback, dtype=np.float64).reshape(proposed.shape)
                ok, q = self.judge(chosen.reshape(1, *chosen.shape))
                any_accepted, value = bool(ok[0]), float(q[0])
            self.interventions += 1
            if not any_accepted:
                s0, _ = self.control_choice(chosen.reshape(1, *chosen.shape))
                self.no_accepted_states.append(dict(s0))
        observation, reward, terminated, truncated, info = self.env.step(
            np.asarray(chosen, dtype=self.action_space.dtype)
        )
        info = dict(info)
        info.update(
            shield_intervened=not bool(accepted[0]),
            shield_proposed_action=np.asarray(action).copy(),
            shield_action=np.asarray(chosen).copy(),
            shield_robustness=value,
            shield_no_accepted_action=not any_accepted,
        )
        return observation, reward, terminated, truncated, info


class MonitorCost(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Safety-Gymnasium's cost convention from a verified monitor (the reward is untouched).

    `info["cost"]`: 1.0 where the monitor rejects the transition (s0, s1), 0.0 where it accepts
    it. `info["costs"]`: max(0, -Q_i) for each top-level conjunct i of the disjunct that decides
    Q (the one of largest Q, Def. 2), an array; `info["cost_disjunct"]` is that disjunct's index.
    """

    def __init__(
        self,
        env: gym.Env,
        module,
        mapping: VariableMapping | str,
        monitor: str | None = None,
    ):
        gym.utils.RecordConstructorArgs.__init__(
            self, _disable_deepcopy=True, module=module, mapping=mapping, monitor=monitor
        )
        gym.Wrapper.__init__(self, env)
        self.monitor = BoundMonitor(load_reward_module(module), as_mapping(mapping), monitor)
        description = self.monitor.module.MONITORS[self.monitor.name]
        self._components = getattr(self.monitor.module, description["functions"]["components"])
        self._verdict = getattr(self.monitor.module, description["functions"]["verdict"])
        layout = description["components"]
        self._disjuncts = [i for i, (d, c, _) in enumerate(layout) if c == -1]
        self._conjuncts = [
            [i for i, (d2, c, _) in enumerate(layout) if d2 == d and c >= 0]
            for d, _, _ in (layout[i] for i in self._disjuncts)
        ]

    def costs(self, info) -> tuple:
        values = [float(v) for v in self.monitor.argument_values(info)]
        components = self._components(*values)
        deciding = int(np.argmax(components[self._disjuncts]))
        # + 0.0: a satisfied-with-equality conjunct's margin is 0, not -0
        margins = np.maximum(0.0, -components[self._conjuncts[deciding]]) + 0.0
        cost = 0.0 if self._verdict(*values) else 1.0
        return cost, margins, deciding

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        info = dict(info)
        info["cost"], info["costs"], info["cost_disjunct"] = self.costs(info)
        return observation, reward, terminated, truncated, info


class ModelCompliance(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Whether each step is a transition of the verified model: a model monitor on (before,
    after), the state before the action and the state after the step.

    The mapping's `s0.` expressions read the state before, its `s1.` expressions the state
    after (`dlreward/mappings/longicontrol_plant.json`). `state(info)` gives an environment's
    state from a `reset` or `step` info; by default the keys of `info["s0"]` read at the top of
    `info` (LongiControl's post-step state). Every step records `model_violation` (the monitor
    rejects the pair), `model_robustness` (its Q: with `tolerance ε;` on the frame equalities,
    ε - |θ| of the first equality the step misses, a deviation measure), `model_atom` (the
    atom that decides Q) and `model_violation_rate` (violations / steps since the wrapper was
    made); `steps`, `violations` and `violations_at` (the `before` state of each violation)
    keep the counts. `key` replaces the prefix `model` of the info keys, so that several
    monitors can watch one environment (`key="plant"` gives `plant_violation`, ...).
    """

    def __init__(
        self,
        env: gym.Env,
        module,
        mapping: VariableMapping | str,
        monitor: str | None = None,
        state: Callable | None = None,
        key: str = "model",
    ):
        gym.utils.RecordConstructorArgs.__init__(
            self,
            _disable_deepcopy=True,
            module=module,
            mapping=mapping,
            monitor=monitor,
            state=state,
            key=key,
        )
        gym.Wrapper.__init__(self, env)
        self.key = key
        self.monitor = BoundMonitor(load_reward_module(module), as_mapping(mapping), monitor)
        self._state = state or _state_at_top
        self._before: dict | None = None
        self.steps = 0
        self.violations = 0
        self.violations_at: list = []

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        self._before = dict(self._state(info))
        return observation, info

    def step(self, action):
        if self._before is None:
            raise RuntimeError("ModelCompliance.step() called before reset()")
        observation, reward, terminated, truncated, info = self.env.step(action)
        after = dict(self._state(info))
        reading = self.monitor.reading({"s0": self._before, "s1": after})
        violated = not reading["monitor_verdict"]
        self.steps += 1
        if violated:
            self.violations += 1
            self.violations_at.append(self._before)
        info = dict(info)
        info.update(
            {
                f"{self.key}_violation": violated,
                f"{self.key}_robustness": reading["monitor_robustness"],
                f"{self.key}_atom": reading["monitor_atom_text"],
                f"{self.key}_violation_rate": self.violations / self.steps,
            }
        )
        self._before = after
        return observation, reward, terminated, truncated, info


def _state_at_top(info) -> dict:
    """The environment's state in a `reset`/`step` info: the keys of `info["s0"]`, read at the
    top level (LongiControl puts its post-step state there)."""
    if "s0" not in info:
        raise KeyError(
            "the environment's info has no 's0' state: pass state=, a function "
            "from info to the environment's state"
        )
    return {key: info[key] for key in info["s0"]}


def model_compliance(module, *arguments, monitor: str | None = None) -> dict:
    """A model monitor over a batch of transitions: `arguments` in the monitor's argument order
    (`module.MONITORS[m]["arguments"]`), arrays of the module's kind (numpy for a numba
    module, whose `_batch` functions are used; jax.numpy arrays or torch tensors for the
    `--target jax` / `torch` modules, whose functions are elementwise). Returns
    `model_violation` (a boolean mask), `model_robustness` (Q of each) and
    `model_violation_rate` (their mean, a scalar of the same library): jit-able in JAX with the
    module and monitor fixed."""
    monitors = module.MONITORS
    name = monitor if monitor is not None else next(iter(monitors))
    if monitor is None and len(monitors) != 1:
        raise ValueError(f"the module has monitors {', '.join(monitors)}: name the one to use")
    functions = monitors[name]["functions"]
    suffix = "_batch" if hasattr(module, functions["verdict"] + "_batch") else ""
    verdict = getattr(module, functions["verdict"] + suffix)(*arguments)
    robustness = getattr(module, functions["robustness"] + suffix)(*arguments)
    violated = ~verdict
    count = violated.shape[0] if violated.shape else 1
    return {
        "model_violation": violated,
        "model_robustness": robustness,
        "model_violation_rate": violated.sum() / count,
    }
