"""The back-end registry (docs/backends.md): a target is one registration, and the command line,
the build and the cache find it by name without importing any back end up front."""

from __future__ import annotations

import subprocess
import sys

import pytest

from dlreward.compiler import backends, compile_text

SOURCE = "state x;\nmonitor m = x > 0 | x < -1;\n"


@pytest.fixture
def echo_back_end():
    """A back end of a few lines: a module that lists the monitors and their formulas."""

    def module_source(compiled, **options) -> str:
        lines = [f"# {name}: {cm.monitor.atoms}" for name, cm in compiled.monitors.items()]
        return "\n".join(lines) + "\n"

    back_end = backends.BackEnd("echo", "the monitors' atoms, as comments", module_source)
    backends.register(back_end)
    yield back_end
    del backends.REGISTERED["echo"]


def test_a_registered_back_end_is_a_target_of_the_build(echo_back_end):
    from dlreward.build import module_source

    assert "echo" in backends.targets()
    source = module_source(compile_text(SOURCE, "m.mx"), "echo")
    assert source == "# m: ('x > 0', 'x < -1')\n"


def test_an_unknown_target_names_the_known_ones():
    with pytest.raises(ValueError, match="unknown target 'fortran'; targets: numba, jax, torch"):
        backends.back_end("fortran")


def test_the_built_in_back_ends_register_themselves_on_first_use():
    code = (
        "import sys\nfrom dlreward.compiler import backends\n"
        "before = sorted(m for m in sys.modules if m.startswith('dlreward.compiler.backends.'))\n"
        "print(before, backends.targets())\n"
        "numba = backends.back_end('numba')\n"
        "print(numba.name, numba.needs, 'jinja2' in sys.modules)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.splitlines()
    # listing the targets imports no back end (and so no jinja2)
    assert out[0] == "[] ('numba', 'jax', 'torch')"
    assert out[1] == "numba ('numba',) True"


def test_each_built_in_back_end_writes_its_own_module():
    compiled = compile_text(SOURCE, "m.mx")
    sources = {
        name: backends.back_end(name).module_source(compiled) for name in ("numba", "jax", "torch")
    }
    assert "from numba import njit as _njit" in sources["numba"]
    assert "import jax.numpy as _jnp" in sources["jax"]
    assert "import torch as _torch" in sources["torch"]
