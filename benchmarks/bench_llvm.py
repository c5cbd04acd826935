"""The llvmlite back end (`dlreward/compiler/backends/llvm/emit.py`) against issue 19's targets.

Run as `python benchmarks/bench_llvm.py` from the repository root (about 5 minutes on 2 busy
cores). Everything runs on one core (NUMBA_NUM_THREADS=1), numbers side by side in one run:

  (r) ready to call, for the synthetic monitors of `bench_compiler.synthetic_text` with 10^2,
      10^3 and 10^4 atoms, each in a fresh process with empty caches: the front end
      (`compile_text`), IR emission, llvmlite parse + optimisation, code generation, and the
      first call of each of the three batch functions (robustness, verdict, deciding atom);
      the total against the targets (10^3 atoms < 10 s, 10^4 < 60 s);
  (b) batch cost per atom per state on 10^6 rows of 20 columns, llvm against the numba
      module's `m_robustness_batch` at 10^2 and 320 atoms, measured alternately (A/B/A/B, best
      of 7 each) in one process, with the ratio; llvm alone at 10^3 and 10^4 atoms (numba needs
      minutes to compile those); llvm with 4 and 8 rows per vector;
  (c) chunk size: compile time and batch cost of the robustness kernel of 10^3 and 10^4 atoms
      with chunks of 500, 2,000 and 8,000 operations and one single chunk (fresh processes,
      time limit 120 s each), the measurement behind `CHUNK_OPS`.

The tables are printed and written to `benchmarks/results_llvm.md`.
"""

from __future__ import annotations

import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported anywhere

import json  # noqa: E402
import pathlib  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_compiler import synthetic_text  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results_llvm.md"
N = 1_000_000
READY = {100: (None, 300), 1_000: (10.0, 300), 10_000: (60.0, 300)}  # target, time limit
NUMBA_BATCH = (100, 320)
LLVM_ONLY_BATCH = (1_000, 10_000)
CACHE = tempfile.TemporaryDirectory(prefix="bench-llvm-")
CHUNKS = (500, 2_000, 8_000, None)  # None: one chunk
NUMBA_BASELINE_320 = 0.30  # ns/atom/state, benchmarks/results_compiler.md (h)

READY_SCRIPT = """
import json, sys, time
import numpy as np
import llvmlite.binding, dlreward, dlreward.compiler   # imported before the clock starts
sys.path.insert(0, {benchmarks!r})
from bench_compiler import synthetic_text
from dlreward.compiler import compile_text
from dlreward.compiler.backends.llvm.emit import MODES, compile_llvm
text = synthetic_text({n})
start = time.perf_counter()
compiled = compile_text(text, "ready{n}.mx")
front = time.perf_counter() - start
monitor = compile_llvm(compiled)
count = len(monitor.arguments)
first = 0.0
for mode in MODES:
    monitor.kernel(mode)
    clock = time.perf_counter()
    monitor.run(mode, [np.ones(4)] * count, {{}})
    first += time.perf_counter() - clock
total = time.perf_counter() - start
timings = monitor.timings
print(json.dumps({{
    "front": front, "total": total, "first": first,
    "emit": sum(t["emit"] for t in timings.values()),
    "optimise": sum(t["parse"] + t["optimise"] for t in timings.values()),
    "codegen": sum(t["codegen"] for t in timings.values()),
    "operations": sum(k.statistics["operations"] for k in monitor.kernels.values()),
    "chunks": sum(k.statistics["chunks"] for k in monitor.kernels.values()),
    "slots": max(k.statistics["slots"] for k in monitor.kernels.values())}}))
"""

CHUNK_SCRIPT = """
import json, sys, time
import numpy as np
sys.path.insert(0, {benchmarks!r})
from bench_compiler import synthetic_text
from dlreward.compiler import compile_text
from dlreward.compiler.backends.llvm.emit import compile_llvm
compiled = compile_text(synthetic_text({n}), "chunk{n}.mx")
monitor = compile_llvm(compiled, chunk_ops={chunk})
monitor.kernel("robustness")
t = monitor.timings["robustness"]
rng = np.random.default_rng(2)
columns = [np.ascontiguousarray(rng.uniform(-10, 10, {rows})) for _ in monitor.arguments]
best = float("inf")
for _ in range(5):
    clock = time.perf_counter()
    monitor.run("robustness", columns, {{}})
    best = min(best, time.perf_counter() - clock)
print(json.dumps({{"compile": t["emit"] + t["parse"] + t["optimise"] + t["codegen"],
                   "codegen": t["codegen"], "ns": best / {rows} * 1e9 / {n},
                   "chunks": monitor.kernels["robustness"].statistics["chunks"]}}))
"""


def fresh_process(script: str, extra_env: dict = None, timeout: float = 300) -> dict:
    env = dict(os.environ, NUMBA_NUM_THREADS="1", PYTHONPATH=str(ROOT), **(extra_env or {}))
    result = subprocess.run(
        [sys.executable, "-c", script],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    if result.returncode != 0:
        raise RuntimeError(result.stderr)
    return json.loads(result.stdout.strip().splitlines()[-1])


def ready_to_call() -> dict:
    found = {}
    for n, (_, limit) in READY.items():
        with tempfile.TemporaryDirectory() as empty:
            try:
                found[n] = fresh_process(
                    READY_SCRIPT.format(n=n, benchmarks=str(ROOT / "benchmarks")),
                    {"DLREWARD_CACHE": f"{empty}/dlreward", "NUMBA_CACHE_DIR": f"{empty}/numba"},
                    timeout=limit,
                )
            except subprocess.TimeoutExpired:
                found[n] = None
    return found


def timed(function, columns) -> float:
    start = time.perf_counter()
    function(*columns)
    return time.perf_counter() - start


def batch_costs() -> dict:
    """ns per atom per state: (llvm W=4, llvm W=8, numba or None) by atom count."""
    import dlreward
    from dlreward.compiler import compile_text
    from dlreward.compiler.backends.llvm.emit import compile_llvm

    rng = np.random.default_rng(2)
    columns = [np.ascontiguousarray(rng.uniform(-10, 10, N)) for _ in range(20)]
    found = {}
    for n in NUMBA_BATCH + LLVM_ONLY_BATCH:
        text = synthetic_text(n)
        compiled = compile_text(text, f"batch{n}.mx")
        arguments = compiled.monitors["m"].monitor.arguments
        mine = [columns[int(a[1:])] for a in arguments]
        contenders = {f"llvm{w}": compile_llvm(compiled, width=w).robustness_batch for w in (4, 8)}
        if n in NUMBA_BATCH:  # compiled into this run's own cache (CACHE below)
            module = dlreward.compile_source(text, f"batch{n}.mx")
            contenders["numba"] = module.m_robustness_batch
        results = {}
        for name, function in contenders.items():
            results[name] = function(*mine)  # JIT, and the values for the check below
        reference = results.get("numba", results["llvm4"])
        for name, values in results.items():
            assert np.array_equal(values.view(np.int64), reference.view(np.int64)), name
        best = {name: float("inf") for name in contenders}
        for _ in range(7):  # A/B alternation: a slow moment of the machine hits both
            for name, function in contenders.items():
                best[name] = min(best[name], timed(function, mine))
        found[n] = {name: seconds / N * 1e9 / n for name, seconds in best.items()}
    return found


def chunk_sizes() -> dict:
    found = {}
    for n in (1_000, 10_000):
        for chunk in CHUNKS:
            size = chunk if chunk is not None else 10**9
            try:
                found[(n, chunk)] = fresh_process(
                    CHUNK_SCRIPT.format(
                        n=n, chunk=size, rows=N, benchmarks=str(ROOT / "benchmarks")
                    ),
                    timeout=120,
                )
            except subprocess.TimeoutExpired:
                found[(n, chunk)] = None
    return found


def table(header: tuple, rows: list) -> str:
    widths = [max(len(str(r[i])) for r in [header] + rows) for i in range(len(header))]

    def line(r):
        return "| " + " | ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)) + " |"

    return "\n".join(
        [line(header), "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
        + [line(r) for r in rows]
    )


def main() -> None:
    import llvmlite
    import numba

    from dlreward.compiler.backends.llvm.emit import default_width

    ready = ready_to_call()
    os.environ["DLREWARD_CACHE"] = CACHE.name  # numba's modules for (b), removed at exit
    rows = []
    for n, figures in ready.items():
        target = READY[n][0]
        if figures is None:
            rows.append((f"{n:,}", "", "", "", "", "", f"over {READY[n][1]} s", ""))
            continue
        verdict = (
            ""
            if target is None
            else (f"< {target:g} s: " + ("PASS" if figures["total"] < target else "MISS"))
        )
        rows.append(
            (
                f"{n:,}",
                f"{figures['front']:.2f} s",
                f"{figures['emit']:.2f} s",
                f"{figures['optimise']:.2f} s",
                f"{figures['codegen']:.2f} s",
                f"{figures['first'] * 1e3:.1f} ms",
                f"{figures['total']:.2f} s",
                verdict,
            )
        )
    ready_table = table(
        (
            "atoms",
            "front end",
            "IR emission (3 kernels)",
            "llvmlite parse + optimise",
            "code generation",
            "first calls",
            "ready to call",
            "target",
        ),
        rows,
    )

    costs = batch_costs()
    rows = []
    for n, figures in costs.items():
        numba_ns = figures.get("numba")
        best_llvm = min(figures["llvm4"], figures["llvm8"])
        ratio = (
            f"{figures['llvm4'] / numba_ns:.2f} / {figures['llvm8'] / numba_ns:.2f}"
            if numba_ns
            else "numba not compiled (minutes)"
        )
        target = (
            "no worse than numba: " + ("PASS" if best_llvm <= numba_ns else "MISS")
            if numba_ns
            else f"<= {NUMBA_BASELINE_320} (numba at 320 atoms): "
            + ("PASS" if best_llvm <= NUMBA_BASELINE_320 else "MISS")
        )
        rows.append(
            (
                f"{n:,}",
                f"{figures['llvm4']:.3f}",
                f"{figures['llvm8']:.3f}",
                f"{numba_ns:.3f}" if numba_ns else "",
                ratio,
                target,
            )
        )
    batch_table = table(
        (
            "atoms",
            "llvm, 4 rows/vector",
            "llvm, 8 rows/vector",
            "numba",
            "llvm / numba (4 / 8)",
            "target",
        ),
        rows,
    )

    chunks = chunk_sizes()
    rows = []
    for (n, chunk), figures in chunks.items():
        shown = f"{chunk:,}" if chunk else "one chunk"
        if figures is None:
            rows.append((f"{n:,}", shown, "", "over 120 s", "", ""))
            continue
        rows.append(
            (
                f"{n:,}",
                shown,
                str(figures["chunks"]),
                f"{figures['compile']:.2f} s",
                f"{figures['codegen']:.2f} s",
                f"{figures['ns']:.3f}",
            )
        )
    chunk_table = table(
        (
            "atoms",
            "operations per chunk",
            "chunks",
            "robustness kernel: emit + compile",
            "of which code generation",
            "ns/atom/state",
        ),
        rows,
    )

    header = (
        f"{platform.machine()}, {platform.processor() or platform.platform()}; Python "
        f"{platform.python_version()}, numba {numba.__version__}, llvmlite "
        f"{llvmlite.__version__}; NUMBA_NUM_THREADS=1; batch on {N:,} states; "
        f"{os.cpu_count()} cores shared with other work."
    )
    text = "\n\n".join(
        [
            "# LLVM back end benchmark (`python benchmarks/bench_llvm.py`)",
            header,
            "(r) Ready to call: front end + three batch kernels compiled + one call of each "
            "(fresh process, empty caches).",
            ready_table,
            "(b) Batch robustness, ns per atom per state (synthetic monitor, 20 columns; llvm and "
            "numba alternated, best of 7).",
            batch_table,
            "(c) Chunk size of the robustness kernel (default rows per vector: "
            f"{default_width(1_000)} here from 256 atoms on).",
            chunk_table,
        ]
    )
    print(text)
    RESULTS.write_text(text + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
