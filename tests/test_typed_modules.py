"""A generated module type-checks when typed user code imports it (issue 31, "Guards").

The public functions carry type hints (`float` scalars, `bool` verdicts, `int` deciding atoms,
`numpy.ndarray` rows and batches, `float` parameters): mypy, run as a user runs it (its default
settings, no configuration of this project), accepts a program that calls the committed
`generated/slc_reward.py` as its docstrings say, and reports the calls that are wrong.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mypy")

ROOT = Path(__file__).resolve().parents[1]
MODULE = ROOT / "generated" / "slc_reward.py"

GOOD = """\
import numpy as np

import slc_reward

state = (0.0, 1.0, 2.0, 0.0, 10.0, 0.5)  # p, v, vdes, d, e, a+
q: float = slc_reward.slc_robustness(*state)
holds: bool = slc_reward.slc_verdict(*state)
atom: int = slc_reward.slc_deciding_atom(*state)
defined: bool = slc_reward.slc_defined(*state)
reward: float = slc_reward.LCR(*state, -0.2)
row: float = slc_reward.slc_robustness_row(np.array(state))
columns = [np.full(4, value) for value in state]
batch: np.ndarray = slc_reward.slc_robustness_batch(*columns, A=2.0, out=np.empty(4))
verdicts: np.ndarray = slc_reward.slc_verdict_batch(*columns)
margins: np.ndarray = slc_reward.slc_components(*state, eps=0.2)
scaled: float = slc_reward.C1(0.5)
"""

BAD = """\
import numpy as np

import slc_reward

q: float = slc_reward.slc_robustness("0", 1.0, 2.0, 0.0, 10.0, 0.5)
name: str = slc_reward.slc_verdict(0.0, 1.0, 2.0, 0.0, 10.0, 0.5)
batch = slc_reward.slc_robustness_batch(*[np.zeros(4)] * 6, A="3")
scaled: float = slc_reward.C1(None)
"""


def test_a_typed_program_using_a_generated_module_passes_mypy_and_a_wrong_one_fails(tmp_path):
    shutil.copy(MODULE, tmp_path / MODULE.name)
    (tmp_path / "good.py").write_text(GOOD, encoding="utf-8")
    (tmp_path / "bad.py").write_text(BAD, encoding="utf-8")
    (tmp_path / "mypy.ini").write_text("[mypy]\n", encoding="utf-8")  # mypy's defaults
    command = [sys.executable, "-m", "mypy", "--config-file", "mypy.ini", "--cache-dir"]
    checked = subprocess.run(
        [*command, str(tmp_path / ".mypy_cache"), "good.py", "bad.py"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    errors = [line for line in checked.stdout.splitlines() if ": error:" in line]
    assert checked.returncode == 1, checked.stdout + checked.stderr
    # nothing in the user's good program, nothing in the generated module itself
    assert all(line.startswith("bad.py:") for line in errors), checked.stdout
    assert [int(line.split(":")[1]) for line in errors] == [5, 6, 7, 8], checked.stdout
    text = "\n".join(errors)
    assert 'Argument 1 to "slc_robustness" has incompatible type "str"; expected "float"' in text
    assert 'expression has type "bool", variable has type "str"' in text
    assert 'Argument "A" to "slc_robustness_batch" has incompatible type "str"' in text
    assert 'Argument 1 to "C1" has incompatible type "None"; expected "float"' in text
