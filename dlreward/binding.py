"""A compiled monitor bound to an environment: the reward module, the variable mapping that
feeds its arguments from the transition (s0, s1) of Fig. 1, and the two together.

The library's side of every environment binding: `dlreward.safety` (shield, cost) and the
experiment harness's reward wrappers (`dlreward.experiments.wrappers`) both stand on it, so a
user's own environment needs neither the harness nor its training extra.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import numpy as np

import dlreward
from dlreward.mappings import VariableMapping, load_mapping

MONITOR_INFO_KEYS = ("monitor_verdict", "monitor_robustness", "monitor_atom", "monitor_atom_text")
CONSTANT_ATOM_TEXT = "(constant true/false)"  # text for atom id -1


def load_reward_module(module_or_path: ModuleType | str | Path) -> ModuleType:
    """A generated module as is, or a `.mx` path compiled on the fly (cached by `dlreward.load`)."""
    if isinstance(module_or_path, ModuleType):
        return module_or_path
    return dlreward.load(module_or_path)


def as_mapping(mapping: VariableMapping | str | Path) -> VariableMapping:
    """A mapping as is, or a shipped mapping's name or a JSON file's path loaded."""
    return mapping if isinstance(mapping, VariableMapping) else load_mapping(mapping)


class BoundMonitor:
    """One monitor of a generated module together with the mapping that feeds its arguments.

    `reading(info)` evaluates the monitor on the transition (info["s0"], info["s1"]) of one
    environment, `reading_batch(infos)` on the stacked infos of a vector environment.
    """

    def __init__(self, module: ModuleType, mapping: VariableMapping, monitor: str | None = None):
        monitors = module.MONITORS
        if monitor is None:
            if len(monitors) != 1:
                raise ValueError(
                    f"{module.SOURCE} has monitors {', '.join(monitors)}: name the one to use"
                )
            monitor = next(iter(monitors))
        if monitor not in monitors:
            raise ValueError(
                f"{module.SOURCE} has no monitor {monitor!r} (it has {', '.join(monitors)})"
            )
        description = monitors[monitor]
        mapping.check(
            monitor, description["arguments"], description["pre_state"], description["post_state"]
        )
        self.module = module
        self.mapping = mapping
        self.name = monitor
        self.arguments = tuple(description["arguments"])
        self.atoms = tuple(description["atoms"])
        # index -1 (a constant decided) picks the last entry, CONSTANT_ATOM_TEXT
        self._atom_texts = np.array(self.atoms + (CONSTANT_ATOM_TEXT,), dtype=object)
        self._keys_checked = False

    def function(self, name: str):
        """A function of the generated module, e.g. `function("slc_verdict")`."""
        return getattr(self.module, name)

    def argument_values(self, info) -> tuple:
        """The monitor's arguments for the transition recorded in `info` (floats or arrays)."""
        if "s0" not in info or "s1" not in info:
            raise KeyError(
                "the environment's info has no 's0'/'s1' states (Fig. 1 of the paper); "
                "monitor wrappers need both"
            )
        if not self._keys_checked:
            self.mapping.check_state_keys(info["s0"], info["s1"])
            self._keys_checked = True
        return self.mapping.values(self.arguments, info["s0"], info["s1"])

    def role(self, role: str, form: str = ""):
        """The module's function for `role` ("verdict", "robustness", ...) of this monitor."""
        return getattr(self.module, self.module.MONITORS[self.name]["functions"][role] + form)

    def reading(self, info) -> dict:
        """Verdict, Q and deciding atom of one transition, as plain Python values."""
        values = self.argument_values(info)
        atom = int(self.role("deciding_atom")(*values))
        return {
            "monitor_verdict": bool(self.role("verdict")(*values)),
            "monitor_robustness": float(self.role("robustness")(*values)),
            "monitor_atom": atom,
            "monitor_atom_text": str(self._atom_texts[atom]),
        }

    def reading_batch(self, infos) -> dict:
        """Verdicts, Q values and deciding atoms of N transitions, as arrays."""
        values = self.argument_values(infos)
        atoms = self.role("deciding_atom", "_batch")(*values).astype(np.int64)
        return {
            "monitor_verdict": self.role("verdict", "_batch")(*values).astype(bool),
            "monitor_robustness": self.role("robustness", "_batch")(*values),
            "monitor_atom": atoms,
            "monitor_atom_text": self._atom_texts[atoms],
        }
