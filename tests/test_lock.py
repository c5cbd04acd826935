"""requirements.lock: the exact toolchain CI installs (scripts/install.sh), refreshed by
scripts/lock.sh. It must keep torch the CPU build, pin every package with a hash, and satisfy
every range of pyproject.toml (a dependency added there without relocking fails here)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements.lock"
tomllib = pytest.importorskip("tomllib")  # Python 3.11+
packaging = pytest.importorskip("packaging.requirements")
from packaging.utils import canonicalize_name  # noqa: E402
from packaging.version import Version  # noqa: E402

CUDA = re.compile(r"^(nvidia-.*|triton|cuda-.*|.*-cu\d+)$")


def pins(text: str) -> dict:
    """{canonical name: version} of every `name==version` requirement in a lock's text."""
    found = {}
    for match in re.finditer(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;\\]+)", text, re.M):
        found[canonicalize_name(match[1])] = match[2]
    return found


def cuda_packages(text: str) -> list:
    """The packages of a lock that belong to a CUDA build: nvidia-*, triton, a torch whose
    local version is not +cpu."""
    locked = pins(text)
    bad = sorted(name for name in locked if CUDA.match(name))
    torch = locked.get("torch")
    if torch is not None and not torch.endswith("+cpu"):
        bad.append(f"torch=={torch}")
    return bad


def test_no_cuda_package_and_torch_is_the_pinned_cpu_build():
    text = LOCK.read_text()
    assert cuda_packages(text) == []
    assert pins(text)["torch"] == "2.13.0+cpu"


def test_the_cuda_check_can_fail():
    assert cuda_packages("torch==2.13.0\nnvidia-cublas==13.4.1.3 \\\n") == [
        "nvidia-cublas",
        "torch==2.13.0",
    ]
    assert cuda_packages("triton==3.2.0\ntorch==2.13.0+cpu\n") == ["triton"]


def test_every_package_has_a_hash():
    blocks = re.split(r"\n(?=[A-Za-z0-9])", LOCK.read_text().split("\n", 2)[2])
    requirements = [b for b in blocks if re.match(r"[A-Za-z0-9].*==", b)]
    assert len(requirements) == len(pins(LOCK.read_text())) > 50
    for block in requirements:
        assert "--hash=sha256:" in block, block.split()[0]


def test_the_lock_satisfies_every_range_of_pyproject():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    requirements = list(project["dependencies"])
    for extra in ("train", "test", "jax", "torch", "dev"):  # what scripts/install.sh installs
        requirements += project["optional-dependencies"][extra]
    locked = pins(LOCK.read_text())
    for line in requirements:
        requirement = packaging.Requirement(line)
        name = canonicalize_name(requirement.name)
        assert name in locked, f"{name} is in pyproject.toml but not in requirements.lock"
        version = Version(locked[name])
        assert requirement.specifier.contains(version, prereleases=True), (
            f"requirements.lock pins {name}=={version}, outside pyproject's {requirement}"
        )


def test_the_version_is_a_literal_setuptools_reads_without_importing():
    """pyproject's `version = {attr = ...}` must name a module-level string literal: setuptools
    reads it from the file's syntax before anything is installed, and falls back to importing
    the package, which a fresh clone cannot (a re-exported name broke `pip install -e .`)."""
    import ast

    attr = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"][
        "setuptools"
    ]["dynamic"]["version"]["attr"]
    module, _, name = attr.rpartition(".")
    path = ROOT.joinpath(*module.split("."))
    path = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
    literals = [
        node.value.value
        for node in ast.parse(path.read_text(encoding="utf-8")).body
        if isinstance(node, ast.Assign)
        and isinstance(node.value, ast.Constant)
        and any(isinstance(t, ast.Name) and t.id == name for t in node.targets)
    ]
    assert literals and Version(literals[0]), f"{attr}: no literal assignment in {path}"
