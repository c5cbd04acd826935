"""Per-state cost of one compiled monitor on every target, measured side by side.

Run as `python benchmarks/bench_targets.py` from the repository root (about a minute). Q(slc)
and the reward LCR of `models/slc.mx` over 4,096 states (one step of 4,096 environments) and
over 10^6 states, on one CPU core:

  * numba: the generated `*_batch` functions (the baseline of the ratios);
  * JAX: the generated jax.numpy functions under `jax.jit` (float64, x64 enabled);
  * PyTorch: the generated tensor functions, float64 and float32, with and without the check
    (the check costs a device synchronisation on a GPU; on the CPU it is the finiteness test).

The table is printed and written to `benchmarks/results_targets.md`.
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault(
    "XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
)

import pathlib  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import jax  # noqa: E402
import torch  # noqa: E402

import dlreward  # noqa: E402

jax.config.update("jax_enable_x64", True)
torch.set_num_threads(1)
SLC = ROOT / "models" / "slc.mx"
RESULTS = ROOT / "benchmarks" / "results_targets.md"
SIZES = (4096, 1_000_000)


def states(n: int, seed: int = 0) -> list:
    rng = np.random.default_rng(seed)
    p = rng.uniform(0.0, 1000.0, n)
    columns = [
        p,
        rng.uniform(0.0, 30.0, n),
        rng.uniform(5.0, 30.0, n),
        rng.uniform(5.0, 30.0, n),
        p + rng.uniform(0.0, 300.0, n),
        rng.uniform(-3.5, 3.5, n),
    ]
    return [np.ascontiguousarray(c) for c in columns]


def blocked(function, *arguments):
    """`function(*arguments)`, waited for (jax dispatches asynchronously)."""
    return function(*arguments).block_until_ready()


def best(function, *arguments, repeat: int = 7, **keywords) -> float:
    """The shortest of `repeat` timings of `function(*arguments, **keywords)`."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function(*arguments, **keywords)
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> int:
    numba_module = dlreward.load(SLC)
    jax_module = dlreward.load(SLC, target="jax")
    torch_module = dlreward.load(SLC, target="torch")
    q_jax = jax.jit(jax_module.slc_robustness)
    lcr_jax = jax.jit(jax_module.LCR)
    rows = []
    for n in SIZES:
        columns = states(n)
        goal = np.full(n, -0.2)
        as_jax = [jax.numpy.asarray(c) for c in columns]
        goal_jax = jax.numpy.asarray(goal)
        as_torch = {
            dtype: [torch.as_tensor(c, dtype=dtype) for c in columns]
            for dtype in (torch.float64, torch.float32)
        }
        expected = numba_module.slc_robustness_batch(*columns)
        assert np.allclose(np.asarray(q_jax(*as_jax)), expected, rtol=0, atol=1e-9)
        assert np.array_equal(
            torch_module.slc_robustness(*as_torch[torch.float64]).numpy(), expected
        )
        timings = {
            "numba Q": best(numba_module.slc_robustness_batch, *columns),
            "numba LCR": best(numba_module.LCR_batch, *columns, goal),
            "jax Q (jit)": best(blocked, q_jax, *as_jax),
            "jax LCR (jit)": best(blocked, lcr_jax, *as_jax, goal_jax),
            "torch Q float64": best(torch_module.slc_robustness, *as_torch[torch.float64]),
            "torch Q float64, check=False": best(
                torch_module.slc_robustness, *as_torch[torch.float64], check=False
            ),
            "torch Q float32": best(torch_module.slc_robustness, *as_torch[torch.float32]),
            "torch LCR float64": best(
                torch_module.LCR, *as_torch[torch.float64], torch.as_tensor(goal)
            ),
        }
        base = {"Q": timings["numba Q"], "LCR": timings["numba LCR"]}
        for what, seconds in timings.items():
            kind = "LCR" if "LCR" in what else "Q"
            rows.append(
                (
                    f"{n:,}",
                    what,
                    f"{seconds / n * 1e9:.2f} ns/state",
                    f"{seconds / base[kind]:.2f}x",
                )
            )
    widths = [max(len(r[i]) for r in rows + [HEAD]) for i in range(4)]
    lines = [
        "| " + " | ".join(h.ljust(w) for h, w in zip(HEAD, widths, strict=True)) + " |",
        "|" + "|".join("-" * (w + 2) for w in widths) + "|",
    ]
    lines += [
        "| " + " | ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) + " |" for r in rows
    ]
    table = "\n".join(lines)
    print(table)
    header = (
        f"# Targets benchmark (`python benchmarks/bench_targets.py`)\n\n"
        f"{platform.machine()}; Python {platform.python_version()}, jax {jax.__version__}, "
        f"torch {torch.__version__}, one core; models/slc.mx.\n\n"
    )
    RESULTS.write_text(header + table + "\n", encoding="utf-8")
    return 0


HEAD = ("states", "what", "time", "vs numba batch")

if __name__ == "__main__":
    sys.exit(main())
