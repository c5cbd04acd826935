"""The third-party versions that shape a generated file's bytes, besides dlreward's own.

A generated module or sign test is a function of its source, the compiler, and three packages
the compiler asks for answers that are correct but not unique:

* z3-solver finds the sign test's states (any model of a query will do) and eliminates the
  quantifiers of a synthesised KeYmaera X monitor (any equivalent formula will do);
* sympy proves the Def. 4 obligations of scaling functions ("proved" or "tested only" depends on
  how far it gets within its work bound) and evaluates the exact reference;
* mpmath evaluates the exact reference's powers (the sign test's intervals).

So every generated file records their versions in its header (`header_line`), and
`dlreward check` reads them back (`recorded`) to tell a stale file from one made by another
toolchain (`dlreward.tools.check_generated`).
"""

from __future__ import annotations

import functools
import re
from importlib import metadata

PACKAGES = ("z3-solver", "sympy", "mpmath")
_PREFIX = "# Toolchain: "
_SUFFIX = " (the versions that shape these bytes besides dlreward's own)."


@functools.lru_cache(maxsize=1)
def current() -> dict[str, str]:
    """{package: version} of the installed toolchain ("absent" for a missing package)."""
    versions: dict[str, str] = {}
    for package in PACKAGES:
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = "absent"
    return versions


def describe(versions: dict[str, str]) -> str:
    """`z3-solver 5.5.0.0, sympy 1.14.0, mpmath 1.3.0`."""
    return ", ".join(f"{package} {version}" for package, version in versions.items())


def header_line(versions: dict[str, str] | None = None) -> str:
    """The header comment a generated Python file carries (without a newline)."""
    return _PREFIX + describe(current() if versions is None else versions) + _SUFFIX


_LINE = re.compile(re.escape(_PREFIX) + r"(?P<versions>.*?)" + re.escape(_SUFFIX))


def recorded(text: str) -> dict[str, str] | None:
    """The versions a generated file's header records, or None if it records none (a file
    made before the header existed)."""
    for line in text.splitlines()[:5]:
        match = _LINE.fullmatch(line)
        if match:
            pairs = [item.rsplit(" ", 1) for item in match["versions"].split(", ")]
            return {package: version for package, version in pairs}
    return None


def without_header_line(text: str) -> str:
    """`text` with its toolchain line removed (to compare two files' other bytes)."""
    return "\n".join(line for line in text.split("\n") if not _LINE.fullmatch(line))


def differences(
    made_with: dict[str, str] | None, this: dict[str, str] | None = None
) -> dict[str, tuple[str, str]]:
    """{package: (made with, this)} for every package whose version differs; a file that
    records no toolchain differs in every package."""
    this = current() if this is None else this
    made_with = made_with or {}
    return {
        package: (made_with.get(package, "unrecorded"), version)
        for package, version in this.items()
        if made_with.get(package) != version
    }
