"""The part of requirements.lock that a wheel needs: `python scripts/wheel-requirements.py WHEEL
LOCK OUT [EXTRA ...]` writes to OUT the lock's blocks (pin and hashes) of every package that the
wheel's Requires-Dist, with the given extras, needs, directly or through other packages.

The packages' own requirements are read from the environment this runs in, which must have the
lock installed (scripts/install.sh's .venv). scripts/wheel-check.sh installs the result with
`--no-deps --require-hashes` into a fresh environment: what a user's `pip install dlreward`
brings, at the lock's versions. A package the closure needs that the lock does not pin is an
error, never a silent omission."""

from __future__ import annotations

import importlib.metadata
import re
import sys
import zipfile
from email.parser import Parser

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

PIN = re.compile(r"([A-Za-z0-9][A-Za-z0-9._-]*)==")


def wheel_requirements(wheel: str) -> list:
    with zipfile.ZipFile(wheel) as archive:
        name = next(n for n in archive.namelist() if n.endswith(".dist-info/METADATA"))
        metadata = Parser().parsestr(archive.read(name).decode("utf-8"))
    return [Requirement(line) for line in metadata.get_all("Requires-Dist") or ()]


def closure(requirements: list, extras: set) -> set:
    """The canonical names of every package `requirements` (with `extras`) need, transitively,
    by the requirements of the installed distributions."""
    wanted = [(requirement, {""} | extras) for requirement in requirements]
    needed = set()
    while wanted:
        requirement, active = wanted.pop()
        if requirement.marker and not any(
            requirement.marker.evaluate({"extra": e}) for e in active
        ):
            continue
        name = canonicalize_name(requirement.name)
        if name in needed:
            continue
        needed.add(name)
        for line in importlib.metadata.distribution(name).requires or ():
            wanted.append((Requirement(line), {""} | set(requirement.extras)))
    return needed


def lock_blocks(text: str) -> dict:
    """{canonical name: its block of the lock (the pin, its hashes, its `# via` lines)}."""
    blocks = re.split(r"\n(?=[A-Za-z0-9])", text)
    return {
        canonicalize_name(m[1]): block.rstrip("\n") for block in blocks if (m := PIN.match(block))
    }


def main(wheel: str, lock: str, out: str, *extras: str) -> int:
    needed = closure(wheel_requirements(wheel), set(extras))
    with open(lock, encoding="utf-8") as file:
        blocks = lock_blocks(file.read())
    absent = sorted(needed - set(blocks))
    if absent:
        print(f"wheel-requirements: {lock} pins no {', '.join(absent)}", file=sys.stderr)
        return 1
    with open(out, "w", encoding="utf-8") as file:
        file.write("".join(blocks[name] + "\n" for name in sorted(needed)))
    print(
        f"wheel-requirements: {len(needed)} of the lock's {len(blocks)} packages: "
        f"{', '.join(sorted(needed))}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
