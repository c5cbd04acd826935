"""Speed of the generated reward code for `models/slc.mx` against other ways to compute Q(slc).

Run as `python benchmarks/bench_compiler.py` from the repository root (a few minutes; (k) stops
each monitor size at its time limit, so at most about 15).
Everything runs on one core (NUMBA_NUM_THREADS=1) and in one run, so the ratios compare figures
measured side by side on the same machine:

  (a) the generated scalar `slc_robustness`, called from Python;
  (b) the generated `slc_robustness_batch` over 10^6 states (ns per state);
  (c) a plain-Python Q(slc) written by hand: scalar calls, and over the 10^6 states by a Python
      loop over a subsample (extrapolated) -- the baseline of the ratios;
  (d) sympy `lambdify` of Q(slc) (Min/Max, Piecewise for the equality guard) on numpy arrays;
  (e) rtamt's discrete-time online monitor, if `import rtamt` works (standard STL robustness,
      where `=` is -|θ| inside a min rather than Def. 2's guard: comparable cost, not values);
  (f) compile time without JIT (`compile_text` + `module_source`), in a fresh process;
  (g) import time of the already-cached generated module plus its first call in a fresh
      process (numba imported before the clock starts, best of 3), set beside numba's own
      floor measured alternately with it: the first call of a one-line cached njit function
      in a fresh process (numba loads its registries, and with them scipy where installed,
      on the first use of any compiled function); and `dlreward.load` of the module;
  plus a reference: a hand-written numba loop over nested binary min/max (what the issue's
  3 ns target was set against);
  (h) the widest model (`models/robot_obstacle.mx`, 18 arguments): the scalar call, the
      `_row` call (one float64 array) and the batch cost per atom per state, against slc's;
      and its batch against a hand-written numba kernel of Q(robot)
      (`benchmarks/hand_kernels.py`, held to the generated code by
      tests/test_bench_reference.py), the two alternated in the same process;
  (i) compile time without JIT for synthetic monitors of 1,000 to 10,000 distinct atoms
      (per atom: linear means constant);
  (j) the first call of one function of a model never compiled before (empty dlreward and
      numba caches, fresh process), and of a second function of the same tree;
  (k) ready to call: compile plus the first scalar and batch call of every function of a
      synthetic monitor of 10^2, 10^3 and 10^4 atoms (fresh process, empty caches), each size
      stopped at a time limit and the next not tried once one is stopped.

The table is printed and written to `benchmarks/results_compiler.md`.
`python benchmarks/bench_compiler.py --only wide` measures (h) alone (and slc's scalar and batch
call it is set beside), prints it and writes nothing: some ten seconds.
"""

from __future__ import annotations

import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported anywhere

import json  # noqa: E402
import pathlib  # noqa: E402
import platform  # noqa: E402
import resource  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import timeit  # noqa: E402

import numpy as np  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout without installing
sys.path.insert(0, str(ROOT / "benchmarks"))  # hand_kernels, when imported from elsewhere

import numba  # noqa: E402
from hand_kernels import ROBOT_ARGUMENTS, robot_reference_kernel  # noqa: E402

import dlreward  # noqa: E402
from dlreward.compiler import compile_file  # noqa: E402
from dlreward.compiler.backends.numba import module_source  # noqa: E402  (after sys.path)

SLC = ROOT / "models" / "slc.mx"
WIDE = ROOT / "models" / "robot_obstacle.mx"
RESULTS = ROOT / "benchmarks" / "results_compiler.md"
N = 1_000_000
PYTHON_SUBSAMPLE = 100_000
RTAMT_SAMPLES = 3_000
A, B, EPS = 3.0, 3.0, 0.1
ROW = (0.0, 10.0, 13.89, 22.22, 250.0, 1.0)  # the first acceptance state

TARGETS = {
    "batch_ns": 3.0,  # generated batch, ns per state, one core
    "scalar_ns": 200.0,  # generated scalar from Python
    "scalar_speedup": 3.0,  # scalar vs plain Python
    "compile_s": 1.0,  # compile without JIT
    "import_s": 0.1,  # import + first call of the cached module, less numba's own floor
    "wide_ratio": 1.5,  # widest model's scalar (or _row) call / slc's scalar call
    "atoms_10k_s": 10.0,  # a 10^4-atom monitor, compile without JIT
    "first_call_s": 3.0,  # first call of one function of a new model
    "batch_vs_hand": 1.15,  # generated batch / the hand-written numba loop, same run
    "compiler_import_s": 0.3,  # `import dlreward.compiler` in a fresh process
}
# (k) ready to call (compile + first call of each function) by atom count: target, time limit
READY = {100: (None, 180), 1_000: (10.0, 300), 10_000: (60.0, 300)}
READY_MEMORY = 8 * 2**30  # address space of one (k) process, bytes
ATOM_COUNTS = (1_000, 2_000, 5_000, 10_000)
# (h) batch cost per atom as the monitor grows, its 20 arguments fixed (the JIT of a batch kernel
# takes about a second per 100 atoms, so the largest is kept moderate)
BATCH_ATOM_COUNTS = (20, 80, 320)


# ----------------------------------------------------------------- states


def states(n: int, seed: int = 0) -> list:
    """n states of LongiControl's range; some with a+ = -B exactly and some with v = vdes."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(0.0, 1000.0, n)
    v = rng.uniform(0.0, 30.0, n)
    vdes = rng.uniform(5.0, 30.0, n)
    d = rng.uniform(5.0, 30.0, n)
    e = p + rng.uniform(0.0, 300.0, n)
    apost = rng.uniform(-3.5, 3.5, n)
    apost[rng.random(n) < 0.05] = -B  # the equality rule's branch
    tie = rng.random(n) < 0.02
    vdes[tie] = v[tie]
    return [np.ascontiguousarray(c) for c in (p, v, vdes, d, e, apost)]


# -------------------------------------------------- (c) plain Python, by hand


def q_slc_python(p, v, vdes, d, e, apost, A=A, B=B, eps=EPS):
    """Q(slc) of Def. 2, written by hand (equalities first: the guard on a+ = -B)."""
    s = (v**2 - d**2) / (2 * B) + (A / B + 1) * (A / 2 * eps**2 + v * eps)
    margin = e - p - s
    brake = apost + B
    first = min(v, vdes - v, brake, A - apost, margin)
    second = min(vdes, v - vdes, brake, -apost, margin)
    third = min(v, -margin) if brake == 0.0 else min(brake, -brake)
    return max(first, second, third)


# -------------------------------------------------------------- (d) sympy


def lambdified():
    import sympy

    p, v, vdes, d, e, apost = sympy.symbols("p v vdes d e apost", real=True)
    s = (v**2 - d**2) / (2 * B) + (sympy.Rational(1) * A / B + 1) * (
        sympy.Float(A) / 2 * sympy.Float(EPS) ** 2 + v * sympy.Float(EPS)
    )
    margin = e - p - s
    brake = apost + B
    q = sympy.Max(
        sympy.Min(v, vdes - v, brake, A - apost, margin),
        sympy.Min(vdes, v - vdes, brake, -apost, margin),
        sympy.Piecewise(
            (sympy.Min(v, -margin), sympy.Eq(brake, 0)), (sympy.Min(brake, -brake), True)
        ),
    )
    return sympy.lambdify((p, v, vdes, d, e, apost), q, modules="numpy")


# ------------------------------------------------------- reference numba loop


@numba.njit(
    "void(float64[::1], float64[::1], float64[::1], float64[::1], float64[::1], "
    "float64[::1], float64[::1])",
    cache=False,
    error_model="numpy",
)
def _reference_kernel(p, v, vdes, d, e, apost, out):
    for i in range(out.shape[0]):
        vi = v[i]
        s = (vi * vi - d[i] * d[i]) / (2 * B) + (A / B + 1) * (A / 2 * EPS * EPS + vi * EPS)
        margin = e[i] - p[i] - s
        brake = apost[i] + B
        first = min(min(min(vi, vdes[i] - vi), min(brake, A - apost[i])), margin)
        second = min(min(min(vdes[i], vi - vdes[i]), min(brake, -apost[i])), margin)
        third = min(vi, -margin) if brake == 0.0 else min(brake, -brake)
        out[i] = max(max(first, second), third)


# ---------------------------------------------------------------- timing


def best(function, repeat: int = 5) -> float:
    """Best wall time of `function()` over `repeat` runs, in seconds."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def alternated(functions: dict, rounds: int = 7, repeat: int = 3) -> dict:
    """Best wall time of each function, in seconds: `rounds` rounds, each timing every function
    `repeat` times in turn, so that a slow spell of a shared machine hits them all alike."""
    found = {name: [] for name in functions}
    for _ in range(rounds):
        for name, function in functions.items():
            found[name].append(best(function, repeat))
    return {name: min(times) for name, times in found.items()}


def per_call_ns(statement: str, namespace: dict, number: int, repeat: int = 5) -> float:
    return (
        min(timeit.repeat(statement, globals=namespace, number=number, repeat=repeat))
        / number
        * 1e9
    )


class OutOfMemory(RuntimeError):
    """A measured process went over its address-space limit."""


def fresh_process(
    script: str, extra_env: dict = None, timeout: float = 120, memory: int = None
) -> dict:
    """The last JSON line a fresh Python process prints; `memory`, a cap on its address
    space in bytes, past which it fails (`OutOfMemory`) instead of taking the machine."""
    env = dict(os.environ, NUMBA_NUM_THREADS="1", PYTHONPATH=str(ROOT), **(extra_env or {}))

    def cap():
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))

    result = subprocess.run(
        [sys.executable, "-c", script],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=cap if memory else None,
    )
    if result.returncode != 0:
        if memory and (
            "MemoryError" in result.stderr
            or "out of memory" in result.stderr
            or result.returncode < 0
        ):
            raise OutOfMemory(result.stderr[-2000:])
        raise RuntimeError(result.stderr)
    return json.loads(result.stdout.strip().splitlines()[-1])


COMPILE_SCRIPT = """
import json, time
from dlreward.compiler import compile_text
from dlreward.compiler.backends.numba import module_source
text = open({path!r}, encoding="utf-8").read()
start = time.perf_counter()
source = module_source(compile_text(text, {path!r}))
first = time.perf_counter() - start
warm = []
for _ in range(5):
    start = time.perf_counter()
    module_source(compile_text(text, {path!r}))
    warm.append(time.perf_counter() - start)
print(json.dumps({{"first": first, "warm": min(warm)}}))
"""

IMPORT_SCRIPT = """
import json, time, importlib.util, sys
import numpy, numba   # imported before the clock starts
path = {path!r}
name = {name!r}
start = time.perf_counter()
spec = importlib.util.spec_from_file_location(name, path)
module = importlib.util.module_from_spec(spec)
sys.modules[name] = module
spec.loader.exec_module(module)
module.slc_robustness(0.0, 10.0, 13.89, 22.22, 250.0, 1.0)
imported = time.perf_counter() - start
print(json.dumps({{"import": imported}}))
"""

FLOOR_MODULE = """
from numba import njit


@njit(cache=True, error_model="numpy")
def one(x):
    return x + 1.0
"""

FLOOR_SCRIPT = """
import json, time, sys
import numpy, numba   # imported before the clock starts
sys.path.insert(0, {directory!r})
start = time.perf_counter()
import floor_module
floor_module.one(1.0)
print(json.dumps({{"import": time.perf_counter() - start}}))
"""


def import_against_floor(cached: pathlib.Path, repeat: int = 3) -> tuple:
    """(g): best-of-`repeat` seconds of the cached module's import and first call, and of
    numba's floor (a one-line cached function's), measured alternately in fresh processes."""
    with tempfile.TemporaryDirectory() as directory:
        (pathlib.Path(directory) / "floor_module.py").write_text(FLOOR_MODULE)
        floor_script = FLOOR_SCRIPT.format(directory=directory)
        fresh_process(floor_script)  # fills the floor's cache
        module_times, floor_times = [], []
        for _ in range(repeat):
            module_times.append(
                fresh_process(IMPORT_SCRIPT.format(path=str(cached), name=cached.stem))["import"]
            )
            floor_times.append(fresh_process(floor_script)["import"])
    return min(module_times), min(floor_times)


FIRST_CALL_SCRIPT = """
import json, os, tempfile, time
import numpy, numba, dlreward   # imported before the clock starts
start = time.perf_counter()
module = dlreward.load({path!r})
loaded = time.perf_counter()
module.robot_robustness(*[1.0] * 18)
first = time.perf_counter()
module.robot_verdict(*[1.0] * 18)
second = time.perf_counter()
print(json.dumps({{"load": loaded - start, "first": first - loaded, "second": second - first}}))
"""


def synthetic_text(n: int) -> str:
    """A monitor of n linear atoms over 20 state variables, disjunctions of 10-atom conjunctions."""
    atoms = [f"x{i % 20} - {i + 1}*x{(7 * i + 3) % 20} >= {i % 11}" for i in range(n)]
    groups = [" & ".join(atoms[k : k + 10]) for k in range(0, len(atoms), 10)]
    return (
        "state "
        + ", ".join(f"x{i}" for i in range(20))
        + ";\nmonitor m = "
        + " | ".join(groups)
        + ";\n"
    )


def synthetic_batch_ns(n: int) -> float:
    """ns per state of the batch robustness of `synthetic_text(n)` on 10^6 random states."""
    module = dlreward.compile_source(synthetic_text(n), f"synthetic{n}.mx")
    rng = np.random.default_rng(2)
    columns = [np.ascontiguousarray(rng.uniform(-10, 10, N)) for _ in range(20)]
    module.m_robustness_batch(*columns)  # JIT
    return best(lambda: module.m_robustness_batch(*columns)) / N * 1e9


SYNTHETIC_SCRIPT = """
import json, sys, time
sys.path.insert(0, {benchmarks!r})
from bench_compiler import synthetic_text
from dlreward.compiler import compile_text
from dlreward.compiler.backends.numba import module_source
text = synthetic_text({n})
start = time.perf_counter()
module_source(compile_text(text, "synthetic.mx"))
print(json.dumps({{"seconds": time.perf_counter() - start}}))
"""

READY_SCRIPT = """
import json, sys, time
import numpy as np
import numba, dlreward   # imported before the clock starts
sys.path.insert(0, {benchmarks!r})
from bench_compiler import synthetic_text
start = time.perf_counter()
module = dlreward.compile_source(synthetic_text({n}), "ready{n}.mx")
functions = module.MONITORS["m"]["functions"].values()
count = len(module.MONITORS["m"]["arguments"])
for name in functions:
    getattr(module, name)(*[1.0] * count)
    if hasattr(module, name + "_batch"):  # components has a scalar form only
        getattr(module, name + "_batch")(*[np.ones(4)] * count)
print(json.dumps({{"seconds": time.perf_counter() - start, "functions": len(functions)}}))
"""


def ready_to_call() -> dict:
    """(k): atom count -> seconds, None where the time limit stopped it, "memory" where the
    memory limit did (numba took 24 GB for 10^3 atoms once, and the machine with it)."""
    found = {}
    for n, (_, limit) in READY.items():
        if any(not isinstance(v, float) for v in found.values()):
            break  # a smaller monitor did not make it: a larger one will not either
        with tempfile.TemporaryDirectory() as empty:
            try:
                found[n] = fresh_process(
                    READY_SCRIPT.format(n=n, benchmarks=str(ROOT / "benchmarks")),
                    {"DLREWARD_CACHE": f"{empty}/dlreward", "NUMBA_CACHE_DIR": f"{empty}/numba"},
                    timeout=limit,
                    memory=READY_MEMORY,
                )["seconds"]
            except subprocess.TimeoutExpired:
                found[n] = None
            except OutOfMemory:
                found[n] = "memory"
    return found


COMPILER_IMPORT_SCRIPT = """
import json, time
start = time.perf_counter()
import dlreward.compiler
print(json.dumps({"import": time.perf_counter() - start}))
"""

LOAD_SCRIPT = """
import json, time
import numpy, numba, dlreward   # imported before the clock starts
start = time.perf_counter()
loaded = dlreward.load({slc!r})
assert loaded.slc_robustness(0.0, 10.0, 13.89, 22.22, 250.0, 1.0) == 2.0
print(json.dumps({{"load": time.perf_counter() - start}}))
"""


# ------------------------------------------------------------------- rtamt


def rtamt_ns_per_state(columns) -> float | None:
    try:
        import rtamt
    except ImportError:
        return None
    names = ("p", "v", "vdes", "d", "e", "apost")
    spec = rtamt.StlDiscreteTimeSpecification()
    for name in names:
        spec.declare_var(name, "float")
    spec.declare_var("out", "float")
    s = f"((v*v - d*d)/{2 * B} + {A / B + 1}*({A / 2 * EPS**2} + v*{EPS}))"
    spec.spec = (
        f"out = ((v >= 0) and (v <= vdes) and (apost >= -{B}) and (apost <= {A}) and (e - p > {s}))"
        f" or ((vdes >= 0) and (vdes <= v) and (apost >= -{B}) and (apost <= 0.0)"
        f" and (e - p > {s}))"
        f" or ((v >= 0) and (apost == -{B}) and (e - p <= {s}))"
    )
    spec.parse()
    rows = [tuple(float(c[i]) for c in columns) for i in range(RTAMT_SAMPLES)]
    start = time.perf_counter()
    for t, row in enumerate(rows):
        spec.update(t, list(zip(names, row, strict=True)))
    return (time.perf_counter() - start) / RTAMT_SAMPLES * 1e9


# -------------------------------------------------------------------- main


def main(argv: list = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv == ["--only", "wide"]:
        return only_wide()
    if argv:
        print("usage: python benchmarks/bench_compiler.py [--only wide]", file=sys.stderr)
        return 2
    started = time.perf_counter()
    module = dlreward.load(SLC)  # compiles and JITs on first use, then cached
    assert pathlib.Path(module.__file__).read_text(encoding="utf-8") == module_source(
        compile_file(SLC)
    ), "the cached module is not today's compiler output"
    robustness, batch = module.slc_robustness, module.slc_robustness_batch
    columns = states(N)

    # correctness first: every implementation computes the same Q (on a subsample)
    generated = batch(*columns)
    sub = [c[:PYTHON_SUBSAMPLE] for c in columns]
    python_values = np.array(
        [q_slc_python(*row) for row in zip(*(c.tolist() for c in sub), strict=True)]
    )
    assert np.allclose(python_values, generated[:PYTHON_SUBSAMPLE], rtol=1e-12, atol=1e-12)
    assert robustness(*ROW) == q_slc_python(*ROW) == 2.0
    lambdify_q = lambdified()
    lambdify_values = lambdify_q(*columns)
    assert np.allclose(lambdify_values, generated, rtol=1e-12, atol=1e-12)
    reference = np.empty(N)
    _reference_kernel(*columns, reference)
    assert np.allclose(reference, generated, rtol=1e-12, atol=1e-12)

    namespace = {
        "f": robustness,
        "g": q_slc_python,
        "row": ROW,
        "p": ROW[0],
        "v": ROW[1],
        "vdes": ROW[2],
        "d": ROW[3],
        "e": ROW[4],
        "apost": ROW[5],
    }
    figures = {}
    figures["scalar_ns"] = per_call_ns("f(p, v, vdes, d, e, apost)", namespace, 200_000)
    figures["python_scalar_ns"] = per_call_ns("g(p, v, vdes, d, e, apost)", namespace, 100_000)
    figures["batch_ns"] = best(lambda: batch(*columns)) / N * 1e9
    python_rows = list(zip(*(c.tolist() for c in sub), strict=True))
    figures["python_batch_ns"] = (
        best(lambda: [q_slc_python(*row) for row in python_rows], repeat=3) / PYTHON_SUBSAMPLE * 1e9
    )
    figures["lambdify_ns"] = best(lambda: lambdify_q(*columns)) / N * 1e9
    figures["reference_ns"] = best(lambda: _reference_kernel(*columns, reference)) / N * 1e9
    figures["rtamt_ns"] = rtamt_ns_per_state(columns)
    compile_times = fresh_process(COMPILE_SCRIPT.format(path=str(SLC)))
    figures["compile_first_s"], figures["compile_warm_s"] = (
        compile_times["first"],
        compile_times["warm"],
    )
    cached = pathlib.Path(module.__file__)
    figures["import_s"], figures["numba_floor_s"] = import_against_floor(cached)
    figures["load_s"] = min(
        fresh_process(LOAD_SCRIPT.format(slc=str(SLC)))["load"] for _ in range(3)
    )
    figures["compiler_import_s"] = min(
        fresh_process(COMPILER_IMPORT_SCRIPT)["import"] for _ in range(3)
    )

    figures.update(wide_figures(module))
    figures["synthetic_batch_ns"] = {n: synthetic_batch_ns(n) for n in BATCH_ATOM_COUNTS}
    figures["synthetic"] = {
        n: fresh_process(SYNTHETIC_SCRIPT.format(n=n, benchmarks=str(ROOT / "benchmarks")))[
            "seconds"
        ]
        for n in ATOM_COUNTS
    }
    with tempfile.TemporaryDirectory() as empty:
        runs = [
            fresh_process(
                FIRST_CALL_SCRIPT.format(path=str(WIDE)),
                {"DLREWARD_CACHE": f"{empty}/{k}", "NUMBA_CACHE_DIR": f"{empty}/numba{k}"},
            )
            for k in range(2)
        ]
    figures["first_call"] = min(runs, key=lambda r: r["first"])
    figures["ready"] = ready_to_call()

    table = render(figures) + "\n\n" + render_wide(figures)
    print(table)
    header = (
        f"# Compiler benchmark (`python benchmarks/bench_compiler.py`)\n\n"
        f"{platform.processor() or platform.machine()}, {cpu_name()}; Python "
        f"{platform.python_version()}, numba {numba.__version__}, numpy "
        f"{np.__version__}, {rtamt_version()}; NUMBA_NUM_THREADS=1; {N:,} states.\n\n"
    )
    RESULTS.write_text(header + table + "\n", encoding="utf-8")
    print(f"\nwritten to {RESULTS.relative_to(ROOT)} ({time.perf_counter() - started:.0f} s)")
    return 0


def rtamt_version() -> str:
    try:
        from importlib.metadata import version

        return f"rtamt {version('rtamt')}"
    except Exception:  # noqa: BLE001 - not installed, or installed without metadata
        return "rtamt not installed"


def cpu_name() -> str:
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def render(f: dict) -> str:
    def status(ok: bool) -> str:
        return "PASS" if ok else "MISS"

    python_scalar, python_batch = f["python_scalar_ns"], f["python_batch_ns"]
    rows = [
        (
            "(a) generated scalar `slc_robustness` from Python",
            f"{f['scalar_ns']:.0f} ns/call",
            f"{python_scalar / f['scalar_ns']:.1f}x",
            f"<= {TARGETS['scalar_ns']:.0f} ns and >= {TARGETS['scalar_speedup']:.0f}x: "
            + status(
                f["scalar_ns"] <= TARGETS["scalar_ns"]
                and python_scalar / f["scalar_ns"] >= TARGETS["scalar_speedup"]
            ),
        ),
        ("(c) plain Python, scalar call", f"{python_scalar:.0f} ns/call", "1.0x (baseline)", ""),
        (
            "(b) generated `slc_robustness_batch`, 10^6 states",
            f"{f['batch_ns']:.2f} ns/state",
            f"{python_batch / f['batch_ns']:.0f}x",
            f"<= {TARGETS['batch_ns']:.0f} ns/state: "
            + status(f["batch_ns"] <= TARGETS["batch_ns"]),
        ),
        (
            "(c) plain Python loop (10^5 subsample, extrapolated)",
            f"{python_batch:.0f} ns/state ({python_batch * N / 1e9:.2f} s per 10^6)",
            "1.0x (baseline)",
            "",
        ),
        (
            "(d) sympy lambdify on numpy arrays",
            f"{f['lambdify_ns']:.2f} ns/state",
            f"{python_batch / f['lambdify_ns']:.0f}x",
            f"generated is {f['lambdify_ns'] / f['batch_ns']:.1f}x faster",
        ),
    ]
    if f["rtamt_ns"] is None:
        rows.append(("(e) rtamt online monitor", "rtamt not installed", "", ""))
    else:
        rows.append(
            (
                "(e) rtamt online monitor (STL robustness)",
                f"{f['rtamt_ns']:.0f} ns/state",
                f"{python_batch / f['rtamt_ns']:.2f}x",
                f"generated is {f['rtamt_ns'] / f['batch_ns']:.0f}x faster",
            )
        )
    rows += [
        (
            "reference: hand-written numba loop, nested binary min/max",
            f"{f['reference_ns']:.2f} ns/state",
            f"{python_batch / f['reference_ns']:.0f}x",
            f"generated / reference = {f['batch_ns'] / f['reference_ns']:.2f} (<= "
            f"{TARGETS['batch_vs_hand']}: "
            + status(f["batch_ns"] / f["reference_ns"] <= TARGETS["batch_vs_hand"])
            + ")",
        ),
        (
            "(f) compile without JIT, fresh process (warm: best of 5)",
            f"{f['compile_first_s']:.3f} s (warm {f['compile_warm_s']:.3f} s)",
            "",
            f"< {TARGETS['compile_s']:.0f} s: "
            + status(f["compile_first_s"] < TARGETS["compile_s"]),
        ),
        (
            "(g) import of the cached module and its first call, fresh process, numba imported",
            f"{f['import_s']:.3f} s",
            f"{f['import_s'] / f['numba_floor_s']:.2f}x of the floor",
            f"less the floor: {f['import_s'] - f['numba_floor_s']:+.3f} s, < "
            f"{TARGETS['import_s']} s: "
            + status(f["import_s"] - f["numba_floor_s"] < TARGETS["import_s"]),
        ),
        (
            "(g) numba's floor: first call of a one-line cached njit function, fresh process",
            f"{f['numba_floor_s']:.3f} s",
            "1.00x",
            "",
        ),
        (
            "(g) `dlreward.load` of the cached module, fresh process, dlreward imported",
            f"{f['load_s']:.3f} s",
            "",
            "",
        ),
        (
            "(g) `import dlreward.compiler`, fresh process (best of 3)",
            f"{f['compiler_import_s']:.3f} s",
            "",
            f"< {TARGETS['compiler_import_s']} s: "
            + status(f["compiler_import_s"] < TARGETS["compiler_import_s"]),
        ),
    ]
    widths = [max(len(r[i]) for r in rows + [HEADINGS]) for i in range(4)]
    lines = [
        "| " + " | ".join(h.ljust(w) for h, w in zip(HEADINGS, widths, strict=True)) + " |",
        "|" + "|".join("-" * (w + 2) for w in widths) + "|",
    ]
    lines += [
        "| " + " | ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) + " |" for r in rows
    ]
    return "\n".join(lines)


HEADINGS = ("what (models/slc.mx, Q)", "time", "vs plain Python", "target")


def wide_figures(slc_module) -> dict:
    """(h): the widest shipped model beside slc, measured in the same run."""
    wide = dlreward.load(WIDE)
    compiled = {name: compile_file(path) for name, path in (("slc", SLC), ("wide", WIDE))}
    atoms = {
        name: len(c.monitors[next(iter(c.monitors))].monitor.atoms) for name, c in compiled.items()
    }
    rng = np.random.default_rng(1)
    count = len(wide.MONITORS["robot"]["arguments"])
    wide_columns = [np.ascontiguousarray(rng.uniform(-10, 10, N)) for _ in range(count)]
    row = [1.0] * count
    namespace = {
        "f": wide.robot_robustness,
        "r": wide.robot_robustness_row,
        "row": np.array(row),
        "args": row,
    }
    wide.robot_robustness(*row)
    wide.robot_robustness_row(np.array(row))
    figures = {
        "wide_arguments": count,
        "atoms": atoms,
        "wide_scalar_ns": per_call_ns("f(*args)", namespace, 200_000),
        "wide_row_ns": per_call_ns("r(row)", namespace, 200_000),
    }
    assert wide.MONITORS["robot"]["arguments"] == ROBOT_ARGUMENTS
    generated = wide.robot_robustness_batch(*wide_columns)
    hand = np.empty(N)
    assert robot_reference_kernel(*wide_columns, hand) == 0
    assert np.allclose(hand, generated, rtol=1e-12, atol=0.0)
    seconds = alternated(
        {
            "batch": lambda: wide.robot_robustness_batch(*wide_columns),
            "hand": lambda: robot_reference_kernel(*wide_columns, hand),
        }
    )
    figures["wide_batch_ns"] = seconds["batch"] / N * 1e9
    figures["wide_hand_ns"] = seconds["hand"] / N * 1e9
    return figures


def only_wide() -> int:
    """(h) alone, beside slc's scalar and batch call; printed, not written."""
    module = dlreward.load(SLC)
    columns = states(N)
    module.slc_robustness_batch(*columns)
    namespace = dict(
        zip(("p", "v", "vdes", "d", "e", "apost"), ROW, strict=True), f=module.slc_robustness
    )
    figures = {
        "scalar_ns": per_call_ns("f(p, v, vdes, d, e, apost)", namespace, 200_000),
        "batch_ns": best(lambda: module.slc_robustness_batch(*columns)) / N * 1e9,
    }
    figures.update(wide_figures(module))
    print(render_wide(figures))
    return 0


def render_wide(f: dict) -> str:
    def status(ok: bool) -> str:
        return "PASS" if ok else "MISS"

    slc_atoms, wide_atoms = f["atoms"]["slc"], f["atoms"]["wide"]
    per_atom_slc = f["batch_ns"] / slc_atoms
    per_atom_wide = f["wide_batch_ns"] / wide_atoms
    best_wide = min(f["wide_scalar_ns"], f["wide_row_ns"])
    rows = [
        (
            f"(h) widest model `robot_robustness` scalar ({f['wide_arguments']} arguments)",
            f"{f['wide_scalar_ns']:.0f} ns/call",
            f"{f['wide_scalar_ns'] / f['scalar_ns']:.2f}x",
            "",
        ),
        (
            "(h) widest model `robot_robustness_row` (one float64 array)",
            f"{f['wide_row_ns']:.0f} ns/call",
            f"{f['wide_row_ns'] / f['scalar_ns']:.2f}x",
            f"best of the two <= {TARGETS['wide_ratio']}x slc scalar: "
            + status(best_wide <= TARGETS["wide_ratio"] * f["scalar_ns"]),
        ),
        (
            "(h) batch per atom per state: slc / widest (arguments read: 6 / "
            f"{f['wide_arguments']})",
            f"{per_atom_slc:.3f} / {per_atom_wide:.3f} ns",
            f"{per_atom_wide / per_atom_slc:.2f}x",
            "",
        ),
        (
            "(h) widest model `robot_robustness_batch`, 10^6 states / hand-written numba loop",
            f"{f['wide_batch_ns']:.2f} / {f['wide_hand_ns']:.2f} ns/state",
            "",
            f"generated / hand = {f['wide_batch_ns'] / f['wide_hand_ns']:.2f} (<= "
            f"{TARGETS['batch_vs_hand']}: "
            + status(f["wide_batch_ns"] / f["wide_hand_ns"] <= TARGETS["batch_vs_hand"])
            + ")",
        ),
    ]
    if "synthetic_batch_ns" not in f:  # --only wide
        return _table(("what (widest model)", "time", "vs slc / per atom", "target"), rows)
    batch = f["synthetic_batch_ns"]
    smallest = min(batch)
    for n, ns in batch.items():
        grows = ns / n / (batch[smallest] / smallest)
        rows.append(
            (
                f"(h) batch, {n} atoms over 20 arguments, per atom per state",
                f"{ns / n:.3f} ns ({ns:.1f} ns/state)",
                f"{grows:.2f}x of {smallest} atoms",
                ("must not grow with size (<= 1.2x): " + status(grows <= 1.2))
                if n == max(batch)
                else "",
            )
        )
    for n, seconds in f["synthetic"].items():
        rows.append(
            (
                f"(i) compile without JIT, {n:,} atoms",
                f"{seconds:.2f} s",
                f"{seconds / n * 1e6:.0f} µs/atom",
                (f"< {TARGETS['atoms_10k_s']:.0f} s: " + status(seconds < TARGETS["atoms_10k_s"]))
                if n == 10_000
                else "",
            )
        )
    first = f["first_call"]
    rows += [
        ("(j) new model: `dlreward.load` (compile, no JIT)", f"{first['load']:.2f} s", "", ""),
        (
            "(j) new model: first call of `robot_robustness` (JIT)",
            f"{first['first']:.2f} s",
            "",
            f"< {TARGETS['first_call_s']:.0f} s: "
            + status(first["first"] < TARGETS["first_call_s"]),
        ),
        ("(j) then `robot_verdict` (same tree)", f"{first['second']:.2f} s", "", ""),
    ]
    for n, (target, limit) in READY.items():
        seconds = f["ready"].get(n)
        shown = (
            "not tried"
            if n not in f["ready"]
            else f"over {limit} s (stopped)"
            if seconds is None
            else f"over {READY_MEMORY / 2**30:.0f} GiB of memory (stopped)"
            if seconds == "memory"
            else f"{seconds:.1f} s"
        )
        goal = (
            ""
            if target is None
            else f"< {target:.0f} s: " + status(isinstance(seconds, float) and seconds < target)
        )
        rows.append(
            (
                f"(k) ready to call, {n:,} atoms (compile + first call of each "
                "function, scalar and batch)",
                shown,
                "",
                goal,
            )
        )
    return _table(("what (wide and large monitors)", "time", "vs slc / per atom", "target"), rows)


def _table(headings: tuple, rows: list) -> str:
    widths = [max(len(r[i]) for r in rows + [headings]) for i in range(4)]
    lines = [
        "| " + " | ".join(h.ljust(w) for h, w in zip(headings, widths, strict=True)) + " |",
        "|" + "|".join("-" * (w + 2) for w in widths) + "|",
    ]
    lines += [
        "| " + " | ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) + " |" for r in rows
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
