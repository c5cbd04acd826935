"""The wheel ships the whole package: every module and data file of dlreward/, and of the folders
pyproject.toml maps into it (grammars/ as dlreward.grammars, models/ as dlreward.models), under
its package path, and nothing else (issue 31). A file the package finds at run time (a grammar,
a template, the `.mx` library, a mapping, a shipped model) that the wheel lacks works in a
checkout and fails for everyone who installs the wheel, so the expectation is read from the
source tree, not from pyproject.toml's patterns.

The wheel is built from a copy of the project's files (so the build leaves nothing in the
source tree) by pip without build isolation: the setuptools already installed, seconds, no
index. `scripts/wheel-check.sh` goes further in CI: it installs the wheel into a fresh
environment and runs the commands from outside the source tree."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
setuptools = pytest.importorskip("setuptools")  # the build backend, without isolation
tomllib = pytest.importorskip("tomllib")  # Python 3.11+

# where each folder of the source tree goes in the installed package
FOLDERS = {"dlreward": "dlreward", "grammars": "dlreward/grammars", "models": "dlreward/models"}
BUILD_FILES = ("pyproject.toml", "setup.py", "README.md")


def project_files(root: Path) -> list:
    """The files of the project under FOLDERS, relative to `root`: what git tracks plus what it
    does not ignore (a new file not yet committed counts); outside a git checkout, every file
    but bytecode."""
    folders = list(FOLDERS)
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z", "--", *folders],
        cwd=root,
        capture_output=True,
    )
    if listed.returncode == 0 and listed.stdout:
        names = [n for n in listed.stdout.decode().split("\0") if n]
        return sorted(n for n in names if (root / n).is_file())  # a deleted, unstaged file
    return sorted(
        p.relative_to(root).as_posix()
        for folder in folders
        for p in (root / folder).rglob("*")
        if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc"
    )


def installed_path(name: str) -> str:
    """The path a project file `folder/rest` has in the wheel."""
    folder, _, rest = name.partition("/")
    return f"{FOLDERS[folder]}/{rest}"


def copy_project(root: Path, into: Path) -> Path:
    """The files a build reads (pyproject.toml, setup.py, README.md, licence files, FOLDERS),
    copied into a fresh folder."""
    into.mkdir()
    for name in [*BUILD_FILES, *(p.name for p in root.glob("LICEN[CS]E*"))]:
        shutil.copy2(root / name, into / name)
    for name in project_files(root):
        (into / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(root / name, into / name)
    return into


def build_wheel(source: Path, out: Path) -> Path:
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "--disable-pip-version-check",
            "--quiet",
            "--wheel-dir",
            str(out),
            str(source),
        ],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    wheels = list(out.glob("dlreward-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


def package_contents(wheel: Path) -> set:
    """The wheel's files apart from its .dist-info metadata."""
    with zipfile.ZipFile(wheel) as archive:
        return {
            n
            for n in archive.namelist()
            if not n.split("/")[0].endswith(".dist-info") and not n.endswith("/")
        }


def differences(root: Path, wheel: Path) -> tuple:
    """(project files the wheel lacks, files of the wheel that are no project file), as paths
    inside the installed package."""
    expected = {installed_path(n) for n in project_files(root)}
    shipped = package_contents(wheel)
    return sorted(expected - shipped), sorted(shipped - expected)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    work = tmp_path_factory.mktemp("wheel")
    return build_wheel(copy_project(ROOT, work / "project"), work / "out")


def test_the_wheel_holds_every_module_and_data_file_and_nothing_else(wheel):
    missing, extra = differences(ROOT, wheel)
    assert missing == [], f"the wheel lacks {missing}"
    assert extra == [], f"the wheel holds files that are no project file: {extra}"


def test_the_expectation_covers_what_the_package_reads_at_run_time():
    # the expectation comes from the source tree; here it is checked to name, by hand, one of
    # each kind of file the package opens when it runs, so that an empty listing cannot pass
    expected = {installed_path(n) for n in project_files(ROOT)}
    for name in (
        "dlreward/__init__.py",
        "dlreward/py.typed",
        "dlreward/cli.py",
        "dlreward/grammars/mx.lark",
        "dlreward/grammars/__init__.py",
        "dlreward/templates/module.py.j2",
        "dlreward/library/scalings.mx",
        "dlreward/mappings/configuration1.json",
        "dlreward/models/slc.mx",
        "dlreward/models/slc.kyx",
    ):
        assert name in expected, name


def test_the_wheel_declares_the_command_and_the_extras(wheel):
    with zipfile.ZipFile(wheel) as archive:
        info = next(n.split("/")[0] for n in archive.namelist() if ".dist-info/" in n)
        entry_points = archive.read(f"{info}/entry_points.txt").decode()
        metadata = archive.read(f"{info}/METADATA").decode()
    assert "dlreward = dlreward.cli:main" in entry_points
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"][
        "optional-dependencies"
    ]
    for extra in extras:
        assert f"Provides-Extra: {extra}" in metadata


def test_the_check_fails_for_a_wheel_without_a_data_pattern(tmp_path):
    # the same build with one pattern of package-data removed (the models' *.kyx) must be
    # reported, file by file: the check above can fail
    project = copy_project(ROOT, tmp_path / "project")
    pyproject = project / "pyproject.toml"
    text = pyproject.read_text(encoding="utf-8")
    line = '"dlreward.models" = ["*.mx", "*.kyx"]'
    assert text.count(line) == 1
    pyproject.write_text(text.replace(line, '"dlreward.models" = ["*.mx"]'), encoding="utf-8")
    missing, extra = differences(ROOT, build_wheel(project, tmp_path / "out"))
    kyx = sorted(
        installed_path(n)
        for n in project_files(ROOT)
        if n.startswith("models/") and n.endswith(".kyx")
    )
    assert kyx and missing == kyx and extra == []
