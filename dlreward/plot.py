"""Pictures of a compiled monitor: a 2-D slice of its state space (`dlreward plot`).

Two arguments of a monitor vary over a grid, every other one is fixed, and the generated
module's batch functions evaluate every grid point in one call each:

- Q (Def. 2) as a colour field, a diverging colormap centred at 0 (blue where Q > 0, red where
  Q < 0), and the verdict boundary Q = 0 as a black contour (Lemma 1: where the sign of Q
  changes, the verdict changes);
- the deciding atom (the atom whose θ is Q there, `<monitor>_deciding_atom_batch`): thin dotted
  lines between the regions where different atoms decide, and a label "id: atom" at a point of
  each larger region (the region's point nearest to its centroid, so the label is inside it);
- optionally a reward of the module (a logical constraint reward, Def. 3, or potential-based
  shaping, Example 5) as a second panel.

An axis is a monitor argument (`v`, `a+` or `apost`) or the difference of two (`e-p`: the grid
value is e − p, and e = p + value with p fixed, or p the other axis). Points outside the
monitor's domain (`<monitor>_defined` false) are left blank. From Python::

    from dlreward import plot
    picture = plot.picture("models/slc.mx", "v", "e-p", {"p": 0, "vdes": 13.89, "d": 22.22,
                           "apost": 1}, reward="LCR", reward_arguments={"goal_reward": -0.2})
    plot.save(picture.figure, "slc.png")
"""

from __future__ import annotations

import dataclasses
import difflib
import io
import os
import tempfile
import textwrap
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

import matplotlib
import numpy as np
from matplotlib import colors
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from .build import load
from .compiler.errors import MxError

POINTS = (201, 161)  # grid points along x and y
LABEL_SHARE = 0.01  # a region of the deciding atom gets a label from this share of the grid on
FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}
_METADATA = {"png": {}, "svg": {"Date": None}, "pdf": {"CreationDate": None}}  # no clock


@dataclass(frozen=True)
class Axis:
    """A picture's axis: the argument `variable` it sets; with `base`, a difference: the axis
    value is `variable − base`, so variable = base + value."""

    text: str
    variable: str
    base: str | None = None


@dataclass(frozen=True)
class Label:
    """A deciding atom's label: at (x, y), atom `atom` decides Q; `text` is what is written."""

    x: float
    y: float
    atom: int
    text: str


@dataclass
class Slice:
    """A monitor evaluated on a grid: `xs` (nx) and `ys` (ny) are the axis values; `columns`
    the monitor's arguments at the grid points (arrays of ny·nx, row by row: y outer); the
    grids are (ny, nx) arrays: `defined`, `verdict`, `q` (NaN outside the domain), `atom` (-2
    outside the domain, -1 where true or false decides), and `reward` where a reward is drawn."""

    module: ModuleType
    monitor: str
    x: Axis
    y: Axis
    xs: np.ndarray
    ys: np.ndarray
    fixed: dict
    columns: dict
    defined: np.ndarray
    verdict: np.ndarray
    q: np.ndarray
    atom: np.ndarray
    reward_name: str | None = None
    reward: np.ndarray | None = None
    reward_arguments: dict = field(default_factory=dict)


@dataclass
class Picture:
    """A drawn slice: the figure, the Q = 0 contour (a matplotlib ContourSet; None where Q has
    one sign on the whole grid) and the deciding atoms' labels."""

    figure: Figure
    slice: Slice
    contour: object
    labels: list


# ------------------------------------------------------------------ the slice


def argument_name(text: str) -> str:
    """`a+` is `apost`, the argument's name (as `dlreward eval --at`)."""
    text = text.strip()
    return text[:-1].strip() + "post" if text.endswith("+") and text[:-1].strip() else text


def parse_axis(text: str, arguments, option: str = "axis") -> Axis:
    """`v`, `a+` or `e-p` (spaces allowed) over the monitor's `arguments`."""
    variable, minus, base = text.replace(" ", "").partition("-")
    names = [argument_name(variable)] + ([argument_name(base)] if minus else [])
    for name in names:
        if name not in arguments:
            close = difflib.get_close_matches(name, list(arguments), n=1)
            raise MxError(
                f"{option} {text}: {name or '(nothing)'} is no argument of the monitor"
                + (f" (did you mean {close[0]}?)" if close else "")
                + f"; arguments: {', '.join(arguments)}; an axis is an argument or "
                "the difference of two, e.g. e-p"
            )
    if minus and names[0] == names[1]:
        raise MxError(f"{option} {text}: the difference of an argument with itself")
    return Axis(text, names[0], names[1] if minus else None)


def default_range(axis: Axis, at: dict) -> tuple:
    """Around the value c that `at` gives the axis: (c − w, c + w) with w = max(abs(c), 1);
    (-10, 10) if it gives none."""
    try:
        centre = at[axis.variable] - (at[axis.base] if axis.base else 0.0)
    except KeyError:
        return (-10.0, 10.0)
    width = max(abs(centre), 1.0)
    return (centre - width, centre + width)


def monitor_of(module: ModuleType, monitor: str | None, reward: str | None) -> str:
    monitors = module.MONITORS
    if reward is not None:
        if reward not in module.REWARDS:
            raise MxError(
                f"--reward {reward}: {module.SOURCE} has no reward {reward}"
                + (
                    f"; rewards: {', '.join(module.REWARDS)}"
                    if module.REWARDS
                    else " (it declares none)"
                )
            )
        owner = module.REWARDS[reward]["monitor"]
        if monitor is not None and monitor != owner:
            raise MxError(f"reward {reward} is built on monitor {owner}, not {monitor}")
        return owner
    if monitor is not None:
        if monitor not in monitors:
            raise MxError(
                f"--monitor {monitor}: {module.SOURCE} has no monitor {monitor}"
                + (f"; monitors: {', '.join(monitors)}" if monitors else "")
            )
        return monitor
    if len(monitors) != 1:
        raise MxError(
            f"{module.SOURCE} has monitors {', '.join(monitors)}: pick one with --monitor"
            if monitors
            else f"{module.SOURCE} declares no monitor"
        )
    return next(iter(monitors))


def grid_columns(x: Axis, y: Axis, xs: np.ndarray, ys: np.ndarray, at: dict, arguments) -> tuple:
    """({argument: array of ny·nx}, {argument: value} of those `at` fixes) at the grid points.
    An axis `e-p` sets e = p + value, with p from the other axis or from `at`."""
    if x.variable == y.variable:
        raise MxError(f"--x {x.text} and --y {y.text} both set {x.variable}")
    for axis, other in ((x, y), (y, x)):
        if axis.base is not None and axis.base == other.variable and other.base is not None:
            raise MxError(f"--x {x.text} and --y {y.text} define each other")
    gx, gy = np.meshgrid(xs, ys)  # (ny, nx): y outer
    values = {x.variable: gx.ravel(), y.variable: gy.ravel()}
    set_by_axes = {x.variable, y.variable}
    wanted = [a for a in arguments if a not in set_by_axes]
    wanted += [axis.base for axis in (x, y) if axis.base and axis.base not in set_by_axes]
    missing = [a for a in dict.fromkeys(wanted) if a not in at]
    if missing:
        raise MxError(
            f"--at is missing {', '.join(missing)} (the arguments that no axis sets: "
            f"{', '.join(dict.fromkeys(wanted))})"
        )
    fixed = {a: float(at[a]) for a in dict.fromkeys(wanted)}
    size = gx.size
    columns = {a: np.full(size, fixed[a]) for a in arguments if a not in set_by_axes}
    for axis in (x, y):
        offset = 0.0
        if axis.base is not None:
            offset = values[axis.base] if axis.base in set_by_axes else fixed[axis.base]
        columns[axis.variable] = values[axis.variable] + offset
    return columns, fixed


def compute_slice(
    module: ModuleType,
    x: str,
    y: str,
    at: dict,
    x_range=None,
    y_range=None,
    monitor: str | None = None,
    reward: str | None = None,
    reward_arguments: dict | None = None,
    points=POINTS,
) -> Slice:
    """Evaluate monitor `monitor` (and `reward`) of `module` on the grid of the axes `x`, `y`
    (names or differences, as `parse_axis` reads them) with the other arguments from `at`.
    Each function is one batch call over the whole grid."""
    name = monitor_of(module, monitor, reward)
    info = module.MONITORS[name]
    arguments = tuple(info["arguments"])
    at = {argument_name(k): float(v) for k, v in at.items()}
    known = set(arguments) | set(module.STATE) | {s + "post" for s in module.STATE}
    unknown = sorted(set(at) - known)
    if unknown:
        raise MxError(
            f"--at names no state variable or argument of monitor {name}: "
            f"{', '.join(unknown)} (arguments: {', '.join(arguments)})"
        )
    xa, ya = parse_axis(x, arguments, "--x"), parse_axis(y, arguments, "--y")
    ranges = []
    for axis, given, option in ((xa, x_range, "--x-range"), (ya, y_range, "--y-range")):
        low, high = (float(v) for v in (given if given is not None else default_range(axis, at)))
        if not (np.isfinite(low) and np.isfinite(high) and low < high):
            raise MxError(f"{option} {low:g} {high:g}: give LOW HIGH with LOW < HIGH")
        ranges.append((low, high))
    nx, ny = (int(n) for n in points)
    if nx < 2 or ny < 2:
        raise MxError(f"points {nx} x {ny}: at least 2 along each axis")
    xs, ys = np.linspace(*ranges[0], nx), np.linspace(*ranges[1], ny)
    columns, fixed = grid_columns(xa, ya, xs, ys, at, arguments)
    ordered = [columns[a] for a in arguments]

    def batch(role):
        return getattr(module, info["functions"][role] + "_batch")

    defined = np.asarray(batch("defined")(*ordered), dtype=bool)
    inside = [c[defined] for c in ordered]
    verdict = np.zeros(defined.size, dtype=bool)
    q = np.full(defined.size, np.nan)
    atom = np.full(defined.size, -2, dtype=np.int64)
    if defined.any():
        verdict[defined] = batch("verdict")(*inside)
        q[defined] = batch("robustness")(*inside)
        atom[defined] = batch("deciding_atom")(*inside)
    values, extras = None, {}
    if reward is not None:
        description = module.REWARDS[reward]
        extra_names = [a for a in description["arguments"] if a not in arguments]
        given = dict(reward_arguments or {})
        missing = [a for a in extra_names if a not in given]
        if missing:
            raise MxError(f"reward {reward} needs {', '.join(missing)}")
        extras = {a: float(given[a]) for a in extra_names}
        values = np.full(defined.size, np.nan)
        if defined.any():
            function = getattr(module, description["functions"]["reward"] + "_batch")
            values[defined] = function(*inside, *extras.values())
    shape = (ny, nx)
    return Slice(
        module,
        name,
        xa,
        ya,
        xs,
        ys,
        fixed,
        columns,
        defined.reshape(shape),
        verdict.reshape(shape),
        q.reshape(shape),
        atom.reshape(shape),
        reward,
        None if values is None else values.reshape(shape),
        extras,
    )


# ---------------------------------------------------------- deciding atoms


def regions(atom: np.ndarray) -> list:
    """The connected regions (4-neighbours) of equal deciding atom on the grid: (atom id, rows,
    columns) each, largest first; points outside the domain (-2) belong to none."""
    ny, nx = atom.shape
    seen = atom == -2
    found = []
    for start in zip(*np.nonzero(~seen), strict=True):
        if seen[start]:
            continue
        identity = atom[start]
        seen[start] = True
        cells, queue = [], deque([start])
        while queue:
            i, j = queue.popleft()
            cells.append((i, j))
            for k, m in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)):
                if 0 <= k < ny and 0 <= m < nx and not seen[k, m] and atom[k, m] == identity:
                    seen[k, m] = True
                    queue.append((k, m))
        rows, cols = (np.array(c) for c in zip(*cells, strict=True))
        found.append((int(identity), rows, cols))
    return sorted(found, key=lambda region: -len(region[1]))


def atom_labels(s: Slice, share: float = LABEL_SHARE) -> list:
    """A label for every region of the deciding atom that covers at least `share` of the grid:
    at the region's grid point nearest to its centroid (a point of the region itself)."""
    atoms = s.module.MONITORS[s.monitor]["atoms"]
    ny, nx = s.atom.shape
    labels = []
    for identity, rows, cols in regions(s.atom):
        if len(rows) < share * s.atom.size:
            continue
        # distances in shares of each axis, so that a wide grid does not favour one direction
        distance = ((rows - rows.mean()) / ny) ** 2 + ((cols - cols.mean()) / nx) ** 2
        k = int(np.argmin(distance))
        text = f"{identity}: {atoms[identity]}" if identity >= 0 else "true/false"
        labels.append(Label(float(s.xs[cols[k]]), float(s.ys[rows[k]]), identity, text))
    return labels


def region_edges(s: Slice) -> np.ndarray:
    """Segments ((x0, y0), (x1, y1)) between neighbouring grid cells whose deciding atoms differ
    (cells centred on the grid points)."""
    xs, ys = s.xs, s.ys
    xe = np.concatenate([[xs[0]], (xs[1:] + xs[:-1]) / 2, [xs[-1]]])  # cell edges
    ye = np.concatenate([[ys[0]], (ys[1:] + ys[:-1]) / 2, [ys[-1]]])
    defined = s.atom != -2
    across = (s.atom[:, 1:] != s.atom[:, :-1]) & defined[:, 1:] & defined[:, :-1]
    i, j = np.nonzero(across)  # between columns j and j + 1 of row i: a vertical segment
    vertical = np.stack([np.stack([xe[j + 1], ye[i]], 1), np.stack([xe[j + 1], ye[i + 1]], 1)], 1)
    up = (s.atom[1:, :] != s.atom[:-1, :]) & defined[1:, :] & defined[:-1, :]
    i, j = np.nonzero(up)  # between rows i and i + 1 of column j: a horizontal segment
    horizontal = np.stack([np.stack([xe[j], ye[i + 1]], 1), np.stack([xe[j + 1], ye[i + 1]], 1)], 1)
    return np.concatenate([vertical, horizontal]).reshape(-1, 2, 2)


# ---------------------------------------------------------------- drawing


def display_name(module: ModuleType, name: str) -> str:
    """An argument as the .mx source writes it: `apost` of a state variable `a` is `a+`."""
    return name[:-4] + "+" if name.endswith("post") and name[:-4] in module.STATE else name


def axis_label(module: ModuleType, axis: Axis) -> str:
    label = display_name(module, axis.variable)
    return f"{label} − {display_name(module, axis.base)}" if axis.base else label


def centred_norm(values: np.ndarray) -> colors.Normalize:
    """A norm with 0 at the colormap's centre: each sign over its own range, so that the small
    side is not washed out by the large one."""
    finite = values[np.isfinite(values)]
    low, high = (float(finite.min()), float(finite.max())) if finite.size else (-1.0, 1.0)
    scale = max(abs(low), abs(high), 1e-12)
    return colors.TwoSlopeNorm(0.0, min(low, -1e-6 * scale), max(high, 1e-6 * scale))


def draw(s: Slice, labels: list | None = None) -> Picture:
    """The figure of a slice: Q with its zero contour and the deciding atoms; the reward beside
    it when the slice has one."""
    panels = 2 if s.reward is not None else 1
    figure = Figure(figsize=(6.4 * panels, 5.0), layout="constrained")
    axes = figure.subplots(1, panels, squeeze=False)[0]
    q = np.ma.masked_invalid(s.q)
    ax = axes[0]
    # rasterized: in an SVG or PDF the field is one image, the lines and labels stay vectors
    mesh = ax.pcolormesh(
        s.xs, s.ys, q, cmap="RdBu", norm=centred_norm(s.q), shading="nearest", rasterized=True
    )
    figure.colorbar(mesh, ax=ax, label=f"Q({s.monitor})")
    finite = s.q[np.isfinite(s.q)]
    contour = None
    if finite.size and finite.min() < 0.0 < finite.max():
        contour = ax.contour(s.xs, s.ys, q, levels=[0.0], colors="black", linewidths=1.6)
    ax.add_collection(
        LineCollection(list(region_edges(s)), colors="0.25", linewidths=0.6, linestyles=":")
    )
    labels = atom_labels(s) if labels is None else labels
    for label in labels:
        ax.annotate(
            label.text,
            (label.x, label.y),
            ha="center",
            va="center",
            fontsize=8,
            bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.4", alpha=0.85),
        )
    ax.set_title(f"Q({s.monitor}): colour; Q = 0: black line;\ndeciding atom: dotted regions")
    if s.reward is not None:
        assert s.reward_name is not None  # a reward is drawn by its name
        ax2 = axes[1]
        kind = s.module.REWARDS[s.reward_name]["kind"].replace("_", " ")
        mesh2 = ax2.pcolormesh(
            s.xs,
            s.ys,
            np.ma.masked_invalid(s.reward),
            cmap="viridis",
            shading="nearest",
            rasterized=True,
        )
        given = ", ".join(f"{k} = {v:g}" for k, v in s.reward_arguments.items())
        figure.colorbar(mesh2, ax=ax2, label=s.reward_name + (f" ({given})" if given else ""))
        if contour is not None:
            ax2.contour(
                s.xs, s.ys, q, levels=[0.0], colors="white", linewidths=1.2, linestyles="--"
            )
        ax2.set_title(f"reward {s.reward_name} ({kind});\nQ({s.monitor}) = 0: dashed")
    for a in axes:
        a.set_xlabel(axis_label(s.module, s.x))
        a.set_ylabel(axis_label(s.module, s.y))
        a.set_xlim(s.xs[0], s.xs[-1])
        a.set_ylim(s.ys[0], s.ys[-1])
    fixed = ", ".join(f"{display_name(s.module, k)} = {v:g}" for k, v in s.fixed.items())
    title = f"{s.module.SOURCE}, monitor {s.monitor}" + (f": {fixed}" if fixed else "")
    figure.suptitle(textwrap.fill(title, 60 * panels))
    return Picture(figure, s, contour, labels)


def picture(
    model: ModuleType | str | Path,
    x: str,
    y: str,
    at: dict,
    x_range=None,
    y_range=None,
    monitor: str | None = None,
    reward: str | None = None,
    reward_arguments: dict | None = None,
    points=POINTS,
    parameters: dict | None = None,
) -> Picture:
    """Compile `model` (an `.mx` or `.kyx` path, through `dlreward.load`; or a generated module)
    and draw the slice over the axes `x` and `y` (see `compute_slice`)."""
    return draw(
        slice_of(
            model, x, y, at, x_range, y_range, monitor, reward, reward_arguments, points, parameters
        )
    )


def slice_of(
    model: ModuleType | str | Path,
    x: str,
    y: str,
    at: dict,
    x_range=None,
    y_range=None,
    monitor: str | None = None,
    reward: str | None = None,
    reward_arguments: dict | None = None,
    points=POINTS,
    parameters: dict | None = None,
) -> Slice:
    """`compute_slice` of `model`, a path compiled by `dlreward.load` or a generated module."""
    module = model if isinstance(model, ModuleType) else load(model, parameters)
    return compute_slice(
        module, x, y, at, x_range, y_range, monitor, reward, reward_arguments, points
    )


def write(s: Slice, paths) -> None:
    """Draw the slice anew for each path and save it there (`save`): a figure drawn once in one
    format and then saved in another can come out laid out slightly differently, so each file
    is the same whatever else was written with it."""
    for path in paths:
        save(draw(s).figure, path)


def offset(s: Slice, amount: float) -> Slice:
    """The slice with Q moved by `amount` (verdicts and atoms as they are): a field that no
    longer changes sign where the verdict changes, for a test that must then fail."""
    return dataclasses.replace(s, q=s.q + amount)


def save(figure: Figure, path: str | Path, dpi: int = 120) -> None:
    """Write the figure in the format its suffix names (.png, .svg or .pdf), atomically; an SVG
    or PDF carries no date, and an SVG's element ids are the same in every run."""
    path = Path(path)
    kind = FORMATS.get(path.suffix.lower())
    if kind is None:
        raise MxError(f"-o {path}: the suffix names the format: {', '.join(FORMATS)}")
    buffer = io.BytesIO()
    with matplotlib.rc_context({"svg.hashsalt": "dlreward"}):
        figure.savefig(buffer, format=kind, dpi=dpi, metadata=_METADATA[kind])
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as file:
            file.write(buffer.getvalue())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise
