"""Dam-break flow against an isolated building: a measured laboratory case.

The experiment of S. Soares-Frazão and Y. Zech (2007), *Experimental study of
dam-break flow against an isolated obstacle*, Journal of Hydraulic Research
45 (sup1), 27-36, doi:10.1080/00221686.2007.9521830 (UCL flume). Anything
that uses its measurements must cite that paper (the data providers' terms).

A reservoir empties through a 1 m gate into a 3.6 m wide flume, and the flow
hits a 0.8 m x 0.4 m building that stands at 64 degrees to the flow. This
module builds the raster set-up from numbers (no data needed), runs it on
:class:`~bmi_cspk.core.solver.CsphTvd`, and compares the gauge series with the
measured ones when the data set is at hand (``../shared/data/isolated_building``
relative to the checkout, or a folder passed in).

Set-up (gauge frame of the data set's README: origin at the middle of the
gate in the dam wall's downstream face, x downstream, y towards G1; metres):

* flume ``-7.55 <= x <= 28.25``, ``-1.80 <= y <= 1.80``, cells of ``dx``
  anchored at ``(-7.55, -1.80)``. ``dx`` must put cell edges on the gate's
  sides ``y = +-0.50`` (``0.1 / k`` m); at 0.05 m the edges also fall on the
  dam wall's faces ``x = -0.80, 0``. Where they do not (0.1 m: centres lie
  on them), a region ``a <= x < b`` takes the cells whose centres lie in it,
  which moves the wall and the gate 0.05 m upstream;
* bed: horizontal along the flume, trapezoidal across it, ``z = 0`` for
  ``|y| <= 1.46`` and ``0.155 (|y| - 1.46) / 0.34`` on the side slopes,
  sampled at cell centres;
* closed (no-flow) cells: the two dam-wall blocks ``-0.80 <= x < 0``,
  ``|y| > 0.50`` and the building, the cells whose centres lie strictly
  inside the rectangle b1-b4 (corner b1 = (3.44, -0.05), long sides 0.80 m at
  64 degrees to x, short sides 0.40 m);
* the gate is removed at t = 0; water at rest, level 0.40 m for ``x < 0``
  (reservoir and gate passage), level ``downstream_level`` (default 0.02 m,
  0 = dry) for ``x >= 0`` -- a level, so the thin layer is at rest and the
  side slopes above it are dry;
* Manning n = 0.01 s m^-1/3; walls at ``x = -7.55`` and ``y = +-1.80``; the
  downstream end ``x = 28.25`` open (free outfall) or a wall (the sketch: no
  influence within the 30 s of the test).

Gauges are sampled bilinearly between the four surrounding cell centres (on
a 0.05 m grid G1-G5 lie on cell corners). Scores per gauge: RMSE, the peak
(the value of largest magnitude) and its time, and for depth the arrival
time, the first time the depth exceeds its initial value by 5 mm (the
measured depths at G1-G5 start at 0; whether they are relative to the thin
initial layer is not known, so depths are compared as they are). The model
is interpolated linearly in time onto the measured times. Also the mean
depth over the time windows the SWALS example and the data set's README use
(single-gauge records are sensitive to where the shocks sit; window means
are the steadier check).
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from ..core.solver import CsphTvd

__all__ = [
    "CITATION",
    "DEPTH_GAUGES",
    "GAUGES",
    "MEAN_WINDOWS",
    "OUTFALLS",
    "VELOCITY_GAUGES",
    "CaseOptions",
    "Geometry",
    "GaugeScore",
    "Measurements",
    "ModelRun",
    "WindowMean",
    "bed_elevation",
    "build_geometry",
    "build_solver",
    "building_corners",
    "compare",
    "default_data_dir",
    "format_table",
    "load_measurements",
    "parse_options",
    "plot_comparison",
    "run_case",
]

CITATION = ("S. Soares-Frazão and Y. Zech (2007). Experimental study of dam-break flow against an "
            "isolated obstacle. Journal of Hydraulic Research 45 (sup1), 27-36. "
            "doi:10.1080/00221686.2007.9521830")

# Flume geometry, gauge frame [m] (data set README, "Geometry").
X_WEST, X_EAST = -7.55, 28.25
HALF_WIDTH = 1.80
DAM_UPSTREAM_X, DAM_DOWNSTREAM_X = -0.80, 0.0
GATE_HALF_WIDTH = 0.50
FLAT_HALF_WIDTH = 1.46
SLOPE_HEIGHT = 0.155
BUILDING_B1 = (3.44, -0.05)
BUILDING_LENGTH, BUILDING_WIDTH = 0.80, 0.40
BUILDING_ANGLE_DEG = 64.0

RESERVOIR_LEVEL = 0.40
DOWNSTREAM_LEVEL = 0.02
MANNING_N = 0.01
DURATION = 30.0

#: Gauge positions (``gauges_positions.txt``).
GAUGES = {"G1": (2.65, 1.15), "G2": (2.65, -0.60), "G3": (4.00, 1.15),
          "G4": (4.00, -0.80), "G5": (5.20, 0.30), "G6": (-1.87, 1.10)}
DEPTH_GAUGES = ("G1", "G2", "G3", "G4", "G5", "G6")
VELOCITY_GAUGES = ("G1", "G2", "G3", "G4", "G5")
#: Time windows [s] of the mean-depth check (data set README, SWALS example).
MEAN_WINDOWS = {"G1": (15.0, 25.0), "G2": (20.0, 30.0), "G4": (15.0, 20.0), "G6": (18.0, 23.0)}
#: The rise above the initial depth that marks the front's arrival [m].
ARRIVAL_RISE = 0.005

DEPTH_FILE, VELOCITY_FILE = "building_gauges_h.txt", "building_gauges_uv.txt"
OUTFALLS = ("open", "wall")


# ------------------------------------------------------------------ options
def _number(name, value, *, minimum=0.0, strict=False):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < minimum or (strict and v == minimum):
        bound = ">" if strict else ">="
        raise ValueError(f"{name}: must be finite and {bound} {minimum:g}, got {value!r}")
    return v


@dataclass(frozen=True)
class CaseOptions:
    """The choices of one run; every field is checked on construction.

    ``dx`` cell size [m] (0.1 / k); ``outfall`` the downstream end,
    ``"open"`` or ``"wall"``; ``downstream_level`` the initial level for
    ``x >= 0`` [m] (0 = dry); ``reservoir_level`` [m]; ``manning_n``
    [s m^-1/3]; ``building`` whether the building stands (``False`` is the
    no-obstacle sensitivity run); ``t_end`` [s]; ``interval`` the gauge
    output interval [s], a divisor of ``t_end``.
    """

    dx: float = 0.1
    outfall: str = "open"
    downstream_level: float = DOWNSTREAM_LEVEL
    reservoir_level: float = RESERVOIR_LEVEL
    manning_n: float = MANNING_N
    building: bool = True
    t_end: float = DURATION
    interval: float = 0.05

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "dx", _number("dx", self.dx, strict=True))
        _grid_shape(self.dx)
        if self.outfall not in OUTFALLS:
            raise ValueError(f"outfall: expected one of {list(OUTFALLS)}, got {self.outfall!r}")
        set_(self, "reservoir_level", _number("reservoir_level", self.reservoir_level, strict=True))
        set_(self, "downstream_level", _number("downstream_level", self.downstream_level))
        if self.downstream_level >= self.reservoir_level:
            raise ValueError(f"downstream_level: must be below reservoir_level ({self.reservoir_level}), "
                             f"got {self.downstream_level!r}")
        set_(self, "manning_n", _number("manning_n", self.manning_n))
        if not isinstance(self.building, bool):
            raise ValueError(f"building: expected true or false, got {self.building!r}")
        set_(self, "t_end", _number("t_end", self.t_end, strict=True))
        set_(self, "interval", _number("interval", self.interval, strict=True))
        outputs = self.t_end / self.interval
        if abs(outputs - round(outputs)) > 1e-9 * outputs:
            raise ValueError(f"interval: must divide t_end ({self.t_end} s) into whole outputs, "
                             f"got {self.interval!r}")

    @property
    def outputs(self):
        """Number of output intervals up to ``t_end``."""
        return round(self.t_end / self.interval)


def parse_options(spec=None):
    """A :class:`CaseOptions` from a config-style dict; unknown keys refused."""
    if spec is None:
        return CaseOptions()
    if isinstance(spec, CaseOptions):
        return spec
    if not isinstance(spec, dict):
        raise ValueError(f"isolated_building: expected a dict of options, got {type(spec).__name__}")
    known = [f.name for f in fields(CaseOptions)]
    unknown = sorted(set(spec) - set(known))
    if unknown:
        raise ValueError(f"isolated_building: unknown option(s) {unknown}; expected some of {known}")
    return CaseOptions(**spec)


# ----------------------------------------------------------------- geometry
def _cells(length, dx):
    n = length / dx
    return round(n) if abs(n - round(n)) <= 1e-9 * n else None


def _grid_shape(dx):
    """``(ny, nx)`` of the flume at cell size ``dx``; refuses a ``dx`` that
    does not tile it with cell edges on the gate's sides."""
    nx = _cells(X_EAST - X_WEST, dx)
    ny = _cells(2.0 * HALF_WIDTH, dx)
    wall = _cells(HALF_WIDTH - GATE_HALF_WIDTH, dx)
    if nx is None or ny is None or wall is None:
        raise ValueError(f"dx: cells of {dx!r} m do not tile the flume ({X_EAST - X_WEST:.2f} m x "
                         f"{2 * HALF_WIDTH:.2f} m) with cell edges on the gate's sides y = +-{GATE_HALF_WIDTH} m; "
                         "use 0.1 m, 0.05 m or another 0.1 / k m")
    return ny, nx


def building_corners():
    """Corners b1-b4 of the building [m], counter-clockwise from b1 (the
    upstream corner): b2 = b1 + 0.40 m at -26 degrees, b4 = b1 + 0.80 m at 64."""
    a = math.radians(BUILDING_ANGLE_DEG)
    along = np.array([math.cos(a), math.sin(a)])
    across = np.array([math.sin(a), -math.cos(a)])
    b1 = np.array(BUILDING_B1)
    b2 = b1 + BUILDING_WIDTH * across
    return np.array([b1, b2, b2 + BUILDING_LENGTH * along, b1 + BUILDING_LENGTH * along])


def bed_elevation(y):
    """Bed [m] of the trapezoidal cross-section at ``y`` (the same all along x)."""
    ay = np.abs(np.asarray(y, dtype=float))
    slope = SLOPE_HEIGHT / (HALF_WIDTH - FLAT_HALF_WIDTH)
    return np.where(ay > FLAT_HALF_WIDTH, slope * (ay - FLAT_HALF_WIDTH), 0.0)


def _at_or_after(x, edge, dx):
    """``x >= edge`` for cell centres, robust to the round-off of a centre that
    lies on ``edge`` (regions are half-open, ``a <= x < b``)."""
    return x >= edge - 1e-6 * dx


def _inside_convex(px, py, corners):
    """Points strictly inside a counter-clockwise convex polygon."""
    inside = np.ones(np.broadcast(px, py).shape, dtype=bool)
    for (ax, ay), (bx, by) in zip(corners, np.roll(corners, -1, axis=0)):
        inside &= (bx - ax) * (py - ay) - (by - ay) * (px - ax) > 0.0
    return inside


@dataclass(frozen=True, eq=False)
class Geometry:
    """The raster set-up at one cell size: cell centres ``x`` (nx,) and ``y``
    (ny,) [m], ``bed`` (ny, nx) [m], and the closed cells of the ``dam_wall``
    and the ``building`` (boolean (ny, nx); row 0 is y = -1.80, the south)."""

    dx: float
    x: np.ndarray
    y: np.ndarray
    bed: np.ndarray
    dam_wall: np.ndarray
    building: np.ndarray

    @property
    def shape(self):
        return self.bed.shape

    @property
    def closed(self):
        return self.dam_wall | self.building


def build_geometry(dx=0.1, *, building=True):
    """The flume's raster at cell size ``dx`` [m] (see the module docstring).

    >>> g = build_geometry(0.05)
    >>> g.shape, int(g.dam_wall.sum()), int(g.building.sum())
    ((72, 716), 832, 127)
    """
    dx = _number("dx", dx, strict=True)
    ny, nx = _grid_shape(dx)
    x = X_WEST + (np.arange(nx) + 0.5) * dx
    y = -HALF_WIDTH + (np.arange(ny) + 0.5) * dx
    xc, yc = np.meshgrid(x, y)
    in_dam_x = _at_or_after(xc, DAM_UPSTREAM_X, dx) & ~_at_or_after(xc, DAM_DOWNSTREAM_X, dx)
    dam_wall = in_dam_x & (np.abs(yc) > GATE_HALF_WIDTH)
    house = _inside_convex(xc, yc, building_corners()) if building else np.zeros((ny, nx), dtype=bool)
    return Geometry(dx, x, y, np.ascontiguousarray(bed_elevation(yc)), dam_wall, house)


def initial_depth(geometry, options):
    """Water at rest: level ``reservoir_level`` for x < 0, ``downstream_level`` beyond."""
    downstream = _at_or_after(geometry.x, DAM_DOWNSTREAM_X, geometry.dx)
    level = np.where(downstream, options.downstream_level, options.reservoir_level)
    depth = np.maximum(level[np.newaxis, :] - geometry.bed, 0.0)
    depth[geometry.closed] = 0.0
    return depth


def build_solver(options=None):
    """``(solver, geometry)`` of the case at rest at t = 0, the gate removed."""
    options = parse_options(options)
    geometry = build_geometry(options.dx, building=options.building)
    solver = CsphTvd(geometry.bed, options.dx, depth=initial_depth(geometry, options),
                     boundaries={"west": "wall", "east": options.outfall, "south": "wall", "north": "wall"},
                     closed=geometry.closed, manning_n=options.manning_n)
    return solver, geometry


# ------------------------------------------------------------------ sampler
class _BilinearSampler:
    """Values at fixed points, bilinear between the four surrounding cell
    centres (private and minimal; a general gauge tool may replace it)."""

    def __init__(self, geometry, points):
        ny, nx = geometry.shape
        dx = geometry.dx
        px, py = np.asarray(points, dtype=float).T
        fi = (px - geometry.x[0]) / dx
        fj = (py - geometry.y[0]) / dx
        if (fi < 0).any() or (fi > nx - 1).any() or (fj < 0).any() or (fj > ny - 1).any():
            raise ValueError("points: every point must lie between the outermost cell centres")
        i0 = np.minimum(np.floor(fi).astype(np.int64), nx - 2)
        j0 = np.minimum(np.floor(fj).astype(np.int64), ny - 2)
        wx, wy = fi - i0, fj - j0
        self._index = np.stack([j0 * nx + i0, j0 * nx + i0 + 1, (j0 + 1) * nx + i0, (j0 + 1) * nx + i0 + 1], axis=1)
        self._weight = np.stack([(1 - wx) * (1 - wy), wx * (1 - wy), (1 - wx) * wy, wx * wy], axis=1)
        if (geometry.closed.ravel()[self._index] & (self._weight > 0)).any():
            raise ValueError("points: a point's bilinear stencil touches a closed cell")

    def __call__(self, field, out):
        np.sum(field.ravel()[self._index] * self._weight, axis=1, out=out)
        return out


# --------------------------------------------------------------------- runs
@dataclass(frozen=True, eq=False)
class ModelRun:
    """Gauge series of one run: ``time`` (n,) [s] and ``depth``, ``u``, ``v``
    (n, 6) at :data:`DEPTH_GAUGES`, with the run's step count, wall time [s],
    volume budget closure error, and inflow and outflow through the outfall
    [m^3]."""

    options: CaseOptions
    time: np.ndarray
    depth: np.ndarray
    u: np.ndarray
    v: np.ndarray
    steps: int
    wall_seconds: float
    closure_error: float
    inflow: float
    outflow: float

    @property
    def shape(self):
        """``(ny, nx)`` of the grid."""
        return _grid_shape(self.options.dx)


def run_case(options=None):
    """Run the case (a :class:`CaseOptions` or an options dict) to ``t_end``,
    recording the gauges every ``interval`` by ``run_until``."""
    options = parse_options(options)
    solver, geometry = build_solver(options)
    sampler = _BilinearSampler(geometry, [GAUGES[g] for g in DEPTH_GAUGES])
    n = options.outputs + 1
    times = options.interval * np.arange(n)
    depth, u, v = (np.zeros((n, len(DEPTH_GAUGES))) for _ in range(3))
    ufield, vfield = np.empty(geometry.shape), np.empty(geometry.shape)
    steps = 0
    start = _time.perf_counter()
    for k, t in enumerate(times):
        if k:
            steps += solver.run_until(t)
        solver.velocity(out=(ufield, vfield))
        sampler(solver.depth, depth[k])
        sampler(ufield, u[k])
        sampler(vfield, v[k])
    wall = _time.perf_counter() - start
    budget = solver.mass_balance
    return ModelRun(options, times, depth, u, v, steps, wall, budget["closure_error"],
                    budget["boundary_inflow"], budget["boundary_outflow"])


# -------------------------------------------------------------- measurements
def default_data_dir():
    """``../shared/data/isolated_building`` relative to the checkout."""
    return Path(__file__).resolve().parents[2].parent / "shared" / "data" / "isolated_building"


@dataclass(frozen=True, eq=False)
class Measurements:
    """Measured gauge series: ``depth_time`` (3001,) [s] and ``depth`` (3001, 6)
    [m] at :data:`DEPTH_GAUGES`; ``velocity_time`` (703,) [s] and ``u``, ``v``
    (703, 5) [m/s] at :data:`VELOCITY_GAUGES`, NaN before a gauge has data."""

    depth_time: np.ndarray
    depth: np.ndarray
    velocity_time: np.ndarray
    u: np.ndarray
    v: np.ndarray
    source: Path


def _read_table(path, columns):
    rows = []
    with open(path, encoding="utf-8") as f:
        lines = f.read().splitlines()
    # single tabs: the empty fields of a gauge without data stay missing
    # values; the velocity file also drops a row's empty trailing fields
    for number, line in enumerate(lines[2:], start=3):
        cells = line.split("\t")
        if not 1 < len(cells) <= columns or not cells[0].strip():
            raise ValueError(f"{path}: line {number} has {len(cells)} fields, expected a time and up to "
                             f"{columns - 1} values")
        cells += [""] * (columns - len(cells))
        rows.append([float(c) if c.strip() else math.nan for c in cells])
    return np.array(rows)


def load_measurements(data_dir=None):
    """The measured gauge series from ``data_dir`` (default :func:`default_data_dir`)."""
    folder = Path(default_data_dir() if data_dir is None else data_dir)
    for name in (DEPTH_FILE, VELOCITY_FILE):
        if not (folder / name).is_file():
            raise FileNotFoundError(f"isolated-building data: {folder / name} not found "
                                    "(the measured gauges of Soares-Frazão & Zech 2007)")
    h = _read_table(folder / DEPTH_FILE, 1 + len(DEPTH_GAUGES))
    uv = _read_table(folder / VELOCITY_FILE, 1 + 2 * len(VELOCITY_GAUGES))
    return Measurements(h[:, 0], h[:, 1:], uv[:, 0], uv[:, 1::2], uv[:, 2::2], folder)


# ---------------------------------------------------------------- comparison
@dataclass(frozen=True)
class GaugeScore:
    """One gauge and quantity (``"h"``, ``"u"`` or ``"v"``): RMSE over the
    measured times, the peak (value of largest magnitude) and its time, and
    for ``h`` the arrival time (NaN where the depth never rises 5 mm)."""

    gauge: str
    quantity: str
    rmse: float
    peak_measured: float
    peak_model: float
    peak_time_measured: float
    peak_time_model: float
    arrival_measured: float = math.nan
    arrival_model: float = math.nan


@dataclass(frozen=True)
class WindowMean:
    """Mean depth [m] at ``gauge`` over ``start <= t <= end`` [s]."""

    gauge: str
    start: float
    end: float
    measured: float
    model: float


def _peak(t, values):
    k = int(np.argmax(np.abs(values)))
    return float(values[k]), float(t[k])


def _arrival(t, depth):
    risen = np.flatnonzero(depth - depth[0] > ARRIVAL_RISE)
    return float(t[risen[0]]) if risen.size else math.nan


def _score(gauge, quantity, t, measured, model, arrival):
    peak_meas, t_meas = _peak(t, measured)
    peak_mod, t_mod = _peak(t, model)
    extra = (_arrival(t, measured), _arrival(t, model)) if arrival else ()
    rmse = float(np.sqrt(np.mean((model - measured) ** 2)))
    return GaugeScore(gauge, quantity, rmse, peak_meas, peak_mod, t_meas, t_mod, *extra)


def compare(run, measured):
    """``(scores, means)``: a :class:`GaugeScore` per depth gauge and per
    velocity gauge and component, and the :class:`WindowMean` records, over
    the measured times the run covers."""
    scores = []
    th = measured.depth_time
    keep = th <= run.time[-1]
    for k, g in enumerate(DEPTH_GAUGES):
        model = np.interp(th[keep], run.time, run.depth[:, k])
        scores.append(_score(g, "h", th[keep], measured.depth[keep, k], model, arrival=True))
    tv = measured.velocity_time
    for k, g in enumerate(VELOCITY_GAUGES):
        col = DEPTH_GAUGES.index(g)
        for name, meas, mod in (("u", measured.u, run.u), ("v", measured.v, run.v)):
            keep = np.isfinite(meas[:, k]) & (tv <= run.time[-1])
            if not keep.any():  # a run that ends before this gauge has data
                continue
            model = np.interp(tv[keep], run.time, mod[:, col])
            scores.append(_score(g, name, tv[keep], meas[keep, k], model, arrival=False))
    means = []
    for g, (t0, t1) in MEAN_WINDOWS.items():
        if t1 > run.time[-1]:
            continue
        col = DEPTH_GAUGES.index(g)
        in_meas = (th >= t0 - 1e-9) & (th <= t1 + 1e-9)
        in_model = (run.time >= t0 - 1e-9) & (run.time <= t1 + 1e-9)
        means.append(WindowMean(g, t0, t1, float(measured.depth[in_meas, col].mean()),
                                float(run.depth[in_model, col].mean())))
    return scores, means


def _f(value, spec):
    return "-" if math.isnan(value) else format(value, spec)


def format_table(scores, means):
    """The comparison as a plain-text table (m, m/s, s)."""
    lines = ["gauge  qty   RMSE    peak meas  peak model  t_peak meas  t_peak model  arrival meas  arrival model"]
    for s in scores:
        lines.append(f"{s.gauge:<6} {s.quantity:<3} {s.rmse:7.4f}  {s.peak_measured:9.3f}  {s.peak_model:10.3f}  "
                     f"{s.peak_time_measured:11.2f}  {s.peak_time_model:12.2f}  {_f(s.arrival_measured, '12.2f'):>12}  "
                     f"{_f(s.arrival_model, '13.2f'):>13}")
    lines.append("")
    lines.append("gauge  window (s)  mean h meas  mean h model  difference")
    for m in means:
        lines.append(f"{m.gauge:<6} {m.start:4.0f}-{m.end:<4.0f}   {m.measured:11.4f}  {m.model:12.4f}  "
                     f"{m.model - m.measured:+10.4f}")
    return "\n".join(lines)


# ------------------------------------------------------------------- figure
def plot_comparison(runs, measured, path, *, dpi=64):
    """Measured against modelled gauge series, saved to ``path`` (PNG by its
    suffix). ``runs`` maps a legend label to a :class:`ModelRun`."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 9))
    FigureCanvasAgg(fig)
    axes = fig.subplots(4, 3).ravel()
    colours = ("tab:red", "tab:blue", "tab:green", "tab:purple")
    panels = [("h", g) for g in DEPTH_GAUGES] + [("u", g) for g in VELOCITY_GAUGES]
    for ax, (qty, g) in zip(axes, panels):
        col = DEPTH_GAUGES.index(g)
        if qty == "h":
            ax.plot(measured.depth_time, measured.depth[:, col], color="k", lw=0.8, label="measured")
            for colour, (label, run) in zip(colours, runs.items()):
                ax.plot(run.time, run.depth[:, col], color=colour, lw=1.0, label=label)
            ax.set_ylabel("depth (m)")
        else:
            k = VELOCITY_GAUGES.index(g)
            ax.plot(measured.velocity_time, measured.u[:, k], color="k", lw=0.8, label="measured u")
            ax.plot(measured.velocity_time, measured.v[:, k], color="0.55", lw=0.8, label="measured v")
            for colour, run in zip(colours, runs.values()):
                ax.plot(run.time, run.u[:, col], color=colour, lw=1.0)
                ax.plot(run.time, run.v[:, col], color=colour, lw=0.8, ls="--")
            ax.set_ylabel("u, v (m/s)")
        what = "depth" if qty == "h" else "u, v"
        ax.set_title(f"{g} {what}  ({GAUGES[g][0]:.2f}, {GAUGES[g][1]:.2f})", fontsize=9)
        ax.set_xlim(0.0, DURATION)
        ax.grid(alpha=0.3)
    for ax in axes[-3:]:
        ax.set_xlabel("t (s)")
    axes[0].legend(fontsize=7)
    axes[6].legend(fontsize=7, loc="lower right")
    legend = axes[-1]
    legend.axis("off")
    legend.text(0.0, 0.5, "Dam break against an isolated building\n"
                "measured: Soares-Frazão & Zech (2007),\nJ. Hydraul. Res. 45 sup1, 27-36\n"
                "doi:10.1080/00221686.2007.9521830\n\nmodel: solid u, dashed v", fontsize=8, va="center")
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    return path
