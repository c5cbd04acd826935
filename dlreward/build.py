"""From `.mx` files to Python modules on disk: compile, write atomically, load with a cache.

`load("slc.mx")` is what a training script calls: it compiles on first use into a cache
directory keyed by the source text (and every imported file), the compiler's own code and any
parameter overrides, then imports the generated module. Later calls, and later processes,
import the cached file (numba's own cache makes that fast too).

A cache entry is trusted only after its bytes match the sha256 recorded beside it when it was
written, so a truncated, emptied or edited entry is compiled anew; an unwritable cache
directory falls back to a private temporary one, with a warning.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
import logging
import os
import sys
import tempfile
import warnings
from pathlib import Path
from types import ModuleType

from . import kyx  # noqa: F401  (registers the front end of .kyx and .key files: load them too)
from .compiler import (
    COMPILER_VERSION,
    compile_file,
    compile_text,
    read_source,
    reward_kinds,
    toolchain,
)
from .compiler.backends import back_end, targets
from .compiler.backends.llvm.attach import LLVM_ATOMS
from .compiler.checks.signtest import SUPPORT_NAME, recorded_revision, support_source, test_source
from .compiler.errors import MxError
from .compiler.language.parse import grammar_folder, parse
from .compiler.language.resolve import ImportRefused, find_import

# The stages of a compile (INFO), for a front end that shows them (`dlreward compile`).
progress = logging.getLogger(__name__)

_UMASK = os.umask(0)
os.umask(_UMASK)


def module_source(compiled, target: str = "numba", **options) -> str:
    """The generated module for `target`, by its back end (`compiler.backends`): numba's
    takes `llvm_atoms` (the families of monitors with at least that many atoms through
    llvmlite, None for none)."""
    return back_end(target).module_source(compiled, **options)


def cache_directory() -> Path:
    """`$DLREWARD_CACHE`, else the user cache directory."""
    configured = os.environ.get("DLREWARD_CACHE")
    if configured:
        return Path(configured)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "dlreward"


# ------------------------------------------------------------------ writing


def write_atomically(path: Path, text: str) -> None:
    """Write `text` to `path` so that a reader sees the old file or the new one, never half."""
    write_all({Path(path): text})


def write_all(outputs: dict) -> None:
    """Write every `path: text` or none: all texts go to temporary files beside their targets
    first, then each is renamed into place. Files get the usual mode (0644 under umask 022)."""
    staged = []
    try:
        for path, text in outputs.items():
            path = Path(path)
            path.parent.mkdir(parents=True, exist_ok=True)
            handle, temporary = tempfile.mkstemp(
                dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"
            )
            staged.append((temporary, path))
            with os.fdopen(handle, "w", encoding="utf-8", newline="\n") as file:
                file.write(text)
            os.chmod(temporary, 0o666 & ~_UMASK)
        for temporary, path in staged:
            os.replace(temporary, path)
    except BaseException:
        for temporary, _ in staged:
            if os.path.exists(temporary):
                os.unlink(temporary)
        raise


def check_output_path(path: Path, role: str) -> None:
    """A user error, before anything is written, for a path that cannot take a file."""
    path = Path(path)
    if path.is_dir():
        raise MxError(f"{role} {path} is a directory; give a file name")
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if parent.exists() and not parent.is_dir():
        raise MxError(f"{role} {path}: {parent} is a file, not a directory")
    if parent.exists() and not os.access(parent, os.W_OK | os.X_OK):
        raise MxError(f"{role} {path}: cannot write in {parent} (permission denied)")


def refuse_overwriting_inputs(outputs: dict, inputs) -> None:
    """A user error, before anything is written, where an output (`{role: path}`) is one of the
    command's input files by any spelling of its path (`./`, `..`, a symbolic link)."""
    for role, output in outputs.items():
        for source in inputs:
            if _same_file(Path(output), Path(source)):
                raise MxError(
                    f"{role} {output} is the input file {source}: refusing to "
                    "overwrite it; give another output path"
                )


def _same_file(output: Path, source: Path) -> bool:
    try:
        return os.path.samefile(output, source)
    except OSError:  # one of them does not exist (yet)
        return output.resolve() == source.resolve()


def compile_to_files(
    source: Path,
    output: Path,
    test: Path | None = None,
    parameters: dict | None = None,
    summary: list | None = None,
    target: str = "numba",
    options: dict | None = None,
):
    """`dlreward compile`: every text is generated, and every path checked, before any file is
    written; then all are written or none. Returns the `Compiled` model; `summary` receives
    the sign test's account of its solver states, and what became of the support file beside
    it (`_support_file`). `options` are the front end's (KeYmaera X's `entry`, `controller`,
    `monitor`)."""
    check_output_path(output, "output")
    if test is not None and target != "numba":
        raise MxError(
            f"--test writes the sign test of the numba module; compile with "
            f"--target numba for it (this is --target {target})"
        )
    roles = {"output": output}
    if test is not None:
        check_output_path(test, "--test")
        if Path(test).resolve() == Path(output).resolve():
            raise MxError(f"--test {test} is the output file itself")
        for role, path in (("output", output), ("--test", test)):
            if Path(path).name == SUPPORT_NAME:
                raise MxError(
                    f"{role} {path}: {SUPPORT_NAME} is the name of the checks every "
                    "sign test imports from beside itself; give another file name"
                )
        support, note = _support_file(Path(test))  # before compiling: a refusal costs nothing
        roles.update(
            {"--test": test, "the sign tests' support file": Path(test).parent / SUPPORT_NAME}
        )
    refuse_overwriting_inputs(roles, [source])
    progress.info("compiling %s", source)
    compiled = compile_file(source, parameters, **(options or {}))
    refuse_overwriting_inputs(roles, [f for f in compiled.model.sources if Path(f).is_file()])
    progress.info("emitting and checking the %s module", target)
    outputs = {Path(output): module_source(compiled, target)}
    if test is not None:
        progress.info("solving for the sign test's states")
        outputs[Path(test)] = test_source(compiled, output, test, summary)
        outputs.update(support)
        if note and summary is not None:
            summary.append(note)
        elif note:
            warnings.warn(f"dlreward: {note}", stacklevel=2)
    try:
        write_all(outputs)
    except OSError as error:
        raise MxError(f"cannot write {error.filename or output}: {error.strerror}") from None
    return compiled


def _support_file(test: Path) -> tuple:
    """({path: text} of the support file the sign test `test` needs beside it, or {} where it is
    there already; a note where it replaces one, else ""). A support file of another revision
    is replaced: the sign tests beside it written for that one then refuse to run, and the note
    names them. A file of that name that dlreward did not write is refused, never overwritten."""
    support, text = test.parent / SUPPORT_NAME, support_source()
    check_output_path(support, "the sign tests' support file")
    if not support.exists():
        return {support: text}, ""
    old, new = _revision_of(support), recorded_revision(text)
    if old is None:
        raise MxError(
            f"{support} is not a sign test support file that dlreward wrote (or "
            "cannot be read); move it away, or write the sign test into another "
            "folder"
        )
    if support.read_bytes() == text.encode("utf-8"):
        return {}, ""
    stale = sorted(
        other.name
        for other in support.parent.glob("test_*.py")
        if other.resolve() != test.resolve() and _revision_of(other) == old != new
    )
    return {support: text}, (
        f"replaced {support}, revision {old}, with revision {new}"
        + (
            f"; {', '.join(stale)} beside it, written for revision {old}, refuse to run until "
            "compiled again"
            if stale
            else ""
        )
    )


def _revision_of(path: Path) -> str | None:
    try:
        return recorded_revision(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError):
        return None


# ------------------------------------------------------------------ loading


def import_path(path: Path, name: str | None = None) -> ModuleType:
    """Import a generated module from its file."""
    path = Path(path).resolve()
    # The file name, as `import <stem>` would use: numba's on-disk cache records the module
    # name, so every importer of one file must use the same one.
    name = name or path.stem
    if name in sys.modules and getattr(sys.modules[name], "__file__", None) == str(path):
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"{path} is not a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def fingerprinted_files() -> list:
    """Every file that shapes a generated module: the compiler passes, the front end that
    synthesises a `.kyx` file's monitor, the grammars, the templates, the scaling library and
    this file."""
    package = Path(__file__).resolve().parent
    return sorted(
        [
            *grammar_folder().glob("*.lark"),
            *package.glob("compiler/**/*.py"),
            *package.glob("kyx/*.py"),
            *package.glob("templates/*.j2"),
            *package.glob("library/*.mx"),
            package / "build.py",
        ]
    )


@functools.lru_cache(maxsize=1)
def compiler_fingerprint() -> str:
    """sha256 of the `fingerprinted_files` and the toolchain's versions. Part of the cache key,
    so that a changed compiler never hands out modules an older one generated (the version
    alone would)."""
    digest = hashlib.sha256(COMPILER_VERSION.encode())
    digest.update(toolchain.header_line().encode())  # z3, sympy, mpmath shape the bytes too
    for path in fingerprinted_files():
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def _encoded(text: str) -> bytes:
    return text.encode("utf-8", "surrogatepass")


def _cache_key(text: str, filename: str, parameters: dict | None, target: str = "numba") -> str:
    digest = hashlib.sha256()
    digest.update(compiler_fingerprint().encode())
    digest.update(reward_kinds.fingerprint().encode())
    digest.update(target.encode())
    digest.update(json.dumps(sorted((parameters or {}).items())).encode())
    digest.update(_encoded(filename))
    digest.update(_encoded(text))
    for imported in _imported_texts(text, filename):
        digest.update(_encoded(imported))
    return digest.hexdigest()[:20]


def _imported_texts(text: str, filename: str) -> list:
    """Texts of the files an `.mx` source imports, so that editing them invalidates the cache
    (errors are left to the compiler, which reports them with positions)."""
    texts, seen, pending = [], set(), [(text, filename)]
    while pending:
        current, name = pending.pop()
        try:
            declarations = parse(current, name).declarations
        except MxError:
            continue
        for decl in declarations:
            if decl.kind != "import":
                continue
            try:
                found = find_import(decl.name, name)
                imported = found.read_bytes().decode("utf-8")
            except (ImportRefused, OSError, UnicodeDecodeError):
                continue
            if str(found) not in seen:
                seen.add(str(found))
                texts.append(imported)
                pending.append((imported, str(found)))
    return texts


def compile_source(
    text: str,
    filename: str = "<string>",
    parameters: dict | None = None,
    target: str = "numba",
    llvm_atoms: int | None = LLVM_ATOMS,
) -> ModuleType:
    """Compile `.mx` text (cached) and return the generated module for `target` (numba, jax
    or torch). `llvm_atoms` (numba target): a monitor of at least this many atoms gets its
    functions from llvmlite kernels (README, "The generated module"); 0 for every monitor,
    None for none."""
    if target not in targets():
        raise ValueError(f"unknown target {target!r}; targets: {', '.join(targets())}")
    key = _cache_key(
        text,
        filename,
        parameters,
        target if llvm_atoms == LLVM_ATOMS or target != "numba" else f"{target}-llvm{llvm_atoms}",
    )
    stem = Path(filename).stem if not filename.startswith("<") else "source"
    stem = "".join(c if c.isascii() and c.isalnum() else "_" for c in stem)[:40] or "source"
    name = f"{stem}_{key}" if target == "numba" else f"{stem}_{target}_{key}"
    for directory in _cache_directories():
        path = directory / f"{name}.py"
        module = _cached(path)
        if module is not None:
            return module
        compiled = compile_text(text, filename, parameters)
        source = module_source(
            compiled, target, **({"llvm_atoms": llvm_atoms} if target == "numba" else {})
        )
        try:
            write_all({path: source, _manifest(path): _digest(source)})
        except OSError as error:
            _warn_unwritable(directory, error)
            continue
        return import_path(path)
    raise AssertionError("unreachable: the private cache is always writable")  # pragma: no cover


def _cache_directories():
    """The configured cache directory, then a private temporary one."""
    yield cache_directory()
    yield _private_cache()


@functools.lru_cache(maxsize=1)
def _private_cache() -> Path:
    return Path(tempfile.mkdtemp(prefix="dlreward-cache-"))


def _warn_unwritable(directory: Path, error: OSError) -> None:
    warnings.warn(
        f"dlreward: cannot write the cache directory {directory} "
        f"({error.strerror}); compiling into {_private_cache()} for this process "
        "(set DLREWARD_CACHE to a writable directory)",
        RuntimeWarning,
        stacklevel=3,
    )


def _manifest(path: Path) -> Path:
    return path.with_suffix(".sha256")


def _digest(text: str) -> str:
    return hashlib.sha256(_encoded(text)).hexdigest() + "\n"


def _cached(path: Path) -> ModuleType | None:
    """The cached module at `path` if its bytes match their recorded sha256, else None (and a
    damaged entry is removed, so that it is compiled anew)."""
    try:
        recorded = _manifest(path).read_text(encoding="ascii").strip()
        actual = hashlib.sha256(path.read_bytes()).hexdigest()
    except (OSError, UnicodeDecodeError):
        return None
    if recorded != actual:
        _discard(path)
        return None
    try:
        return import_path(path)
    except Exception:  # numba's cache of it may be damaged: compile anew
        _discard(path)
        return None


def _discard(path: Path) -> None:
    """Remove a cached module, its manifest, numba's cache files for it and its import."""
    sys.modules.pop(path.stem, None)
    for stale in (path, _manifest(path), *(path.parent / "__pycache__").glob(f"{path.stem}.*")):
        try:
            stale.unlink()
        except OSError:
            pass


def load(path, parameters: dict | None = None, target: str = "numba") -> ModuleType:
    """Compile an `.mx` file on the fly (cached) and return the generated reward module.

    `parameters` overrides the declared parameter defaults, e.g. `load("slc.mx", {"A": 2})`;
    `target` "jax" or "torch" gives the array module for that library instead of numba's.
    """
    return compile_source(read_source(path), str(path), parameters, target)
