"""From `.mx` files to Python modules on disk: compile, write atomically, load with a cache.

`load("slc.mx")` is what a training script calls: it compiles on first use into a cache
directory keyed by the source text (and every imported file), the compiler version and any
parameter overrides, then imports the generated module. Later calls, and later processes,
import the cached file (numba's own cache makes that fast too).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
import os
import sys
import tempfile
from pathlib import Path
from types import ModuleType
from typing import Optional

from .compiler import COMPILER_VERSION, compile_file, compile_text, read_source
from .compiler.emit import module_source


def cache_directory() -> Path:
    """`$DLREWARD_CACHE`, else the user cache directory."""
    configured = os.environ.get("DLREWARD_CACHE")
    if configured:
        return Path(configured)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "dlreward"


def write_atomically(path: Path, text: str) -> None:
    """Write `text` to `path` so that a reader sees the old file or the new one, never half."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.",
                                         suffix=".tmp")
    try:
        with os.fdopen(handle, "w", encoding="utf-8", newline="\n") as file:
            file.write(text)
        os.replace(temporary, path)
    except BaseException:
        os.unlink(temporary)
        raise


def compile_to_files(source: Path, output: Path, test: Optional[Path] = None,
                     parameters: Optional[dict] = None):
    """`dlreward compile`: both texts are generated before either file is written.

    Returns the `Compiled` model (for its proof obligations)."""
    from .compiler.signtest import test_source

    compiled = compile_file(source, parameters)
    module_text = module_source(compiled)
    test_text = test_source(compiled, output, test) if test is not None else None
    write_atomically(output, module_text)
    if test is not None:
        write_atomically(test, test_text)
    return compiled


def import_path(path: Path, name: Optional[str] = None) -> ModuleType:
    """Import a generated module from its file."""
    path = Path(path).resolve()
    # The file name, as `import <stem>` would use: numba's on-disk cache records the module
    # name, so every importer of one file must use the same one.
    name = name or path.stem
    if name in sys.modules and getattr(sys.modules[name], "__file__", None) == str(path):
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


@functools.lru_cache(maxsize=1)
def compiler_fingerprint() -> str:
    """sha256 of everything that shapes a generated module: the compiler passes, the grammar,
    the templates, the scaling library and this file. Part of the cache key, so that a changed
    compiler never hands out modules an older one generated (the version alone would)."""
    from .compiler.parse import grammar_text

    package = Path(__file__).resolve().parent
    digest = hashlib.sha256(COMPILER_VERSION.encode())
    digest.update(grammar_text().encode("utf-8"))
    for path in sorted([*package.glob("compiler/*.py"), *package.glob("templates/*.j2"),
                        *package.glob("library/*.mx"), package / "build.py"]):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def _cache_key(text: str, filename: str, parameters: Optional[dict]) -> str:
    digest = hashlib.sha256()
    digest.update(compiler_fingerprint().encode())
    digest.update(json.dumps(sorted((parameters or {}).items())).encode())
    digest.update(text.encode("utf-8"))
    for imported in _imported_texts(text, filename):
        digest.update(imported.encode("utf-8"))
    return digest.hexdigest()[:20]


def _imported_texts(text: str, filename: str) -> list:
    """Texts of the files an `.mx` source imports, so that editing them invalidates the cache."""
    from .compiler.parse import parse
    from .compiler.resolve import find_import

    texts = []
    seen = set()
    pending = [(text, filename)]
    while pending:
        current, name = pending.pop()
        for decl in parse(current, name).declarations:
            if decl.kind != "import":
                continue
            found = find_import(decl.name, name)
            if found is not None and str(found.resolve()) not in seen:
                seen.add(str(found.resolve()))
                imported = found.read_text(encoding="utf-8")
                texts.append(imported)
                pending.append((imported, str(found)))
    return texts


def compile_source(text: str, filename: str = "<string>",
                   parameters: Optional[dict] = None) -> ModuleType:
    """Compile `.mx` text (cached) and return the generated module."""
    key = _cache_key(text, filename, parameters)
    stem = Path(filename).stem if filename != "<string>" else "source"
    stem = "".join(c if c.isalnum() else "_" for c in stem)
    path = cache_directory() / f"{stem}_{key}.py"
    if path.is_file():
        try:
            return import_path(path)
        except Exception:  # a damaged cache entry (or numba cache): rebuild it once
            _discard(path)
    write_atomically(path, module_source(compile_text(text, filename, parameters)))
    return import_path(path)


def _discard(path: Path) -> None:
    """Remove a cached module, numba's cache files for it and its failed import."""
    sys.modules.pop(path.stem, None)
    path.unlink(missing_ok=True)
    for stale in (path.parent / "__pycache__").glob(f"{path.stem}.*"):
        stale.unlink(missing_ok=True)


def load(path, parameters: Optional[dict] = None) -> ModuleType:
    """Compile an `.mx` file on the fly (cached) and return the generated reward module.

    `parameters` overrides the declared parameter defaults, e.g. `load("slc.mx", {"A": 2})`.
    """
    return compile_source(read_source(path), str(path), parameters)
