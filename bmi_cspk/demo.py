"""``cspk demo``: the embedded default case and its figures.

The paper's Test 5 (Khrapov et al. 2011): a circular column of water standing
35 m above the bed at its deepest collapses on irregular floodplain relief
with 50 m cells. The package ships no DEM, so the relief is
:func:`bmi_cspk.synthetic.floodplain_dem` (a Volga-Akhtuba-like floodplain in
UTM 38N: meandering channel, levees, terraces with vertical steps, oxbows and
ponds), 200 x 150 cells of 50 m; the dam, 1 km in radius, stands over the
channel at 30 % of the valley's length. The bed has Manning n = 0.03 and the
sides are open, so water leaves the domain and the volume budget shows it.

:func:`run_demo` writes the case as ordinary inputs (``demo_dem.tif``,
``demo_initial_depth.tif``, ``demo.yaml``, which ``cspk run`` re-runs), runs it
through :func:`bmi_cspk.run.run_config` (NetCDF, flood-map GeoTIFFs, budget
CSV) and draws three figures:

* ``demo_depth.png``: depth over a hillshade of the bed with velocity arrows
  at four times, and the section A-B;
* ``demo_section.png``: bed and free surface along A-B (south to north
  through the dam centre, across the terraces' steps) at those times;
* ``demo_budget.png``: storage and boundary outflow in time, and the
  relative closure error of the volume budget.

``quick=True`` runs a 64 x 48 grid of 156.25 m cells (the same 10 x 7.5 km
floodplain) for 60 s instead of 300 s, for tests and a first look.

Before the run :func:`compile_kernels` compiles the numba kernels the run
steps with (or loads them from numba's cache), on a grid of a few cells with
the case's options. The first run on a machine compiles them, split between
two processes (``bmi_cspk.warmup``): 10-12 s on a 2-core Intel Xeon, 18-21 s
in one process; when that wait passes ``COMPILE_NOTICE_S`` the demo says so
on the ``bmi_cspk`` logger, and how long it took once they are ready. Loading
them from the cache takes a fraction of a second and says nothing.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bmi_cspk.io import write_geotiff
from bmi_cspk.run import RunSummary, Simulation, run_config
from bmi_cspk.synthetic import PAPER_DAM_HEIGHT, circular_dam, floodplain_dem
from bmi_cspk.warmup import COMPILE_NOTICE_S, announced_compile, compile_step_kernels

__all__ = ["DemoCase", "DemoResult", "FULL", "QUICK", "case_state", "compile_kernels", "run_demo"]

logger = logging.getLogger("bmi_cspk")

#: Dam centre as fractions of the domain's width (west to east) and height (south to north).
DAM_CENTRE = (0.3, 0.5)
# Depths below this are drawn as dry land [m]; the arrows need a little more water.
_SHOW_DEPTH = 0.05
_ARROW_DEPTH = 0.1
_ARROWS_ACROSS = 16
#: The demo's sides (its config's ``boundaries``): water leaves through them.
BOUNDARIES = "open"


@dataclass(frozen=True)
class DemoCase:
    """Grid (``nx`` x ``ny`` cells of ``dx`` m), dam radius [m], friction, run
    length, record interval and the times of the figures [s]."""

    nx: int
    ny: int
    dx: float
    dam_radius: float
    manning_n: float
    end_time: float
    interval: float
    figure_times: tuple[float, ...]


FULL = DemoCase(200, 150, 50.0, 1000.0, 0.03, 300.0, 15.0, (30.0, 90.0, 180.0, 300.0))
QUICK = DemoCase(64, 48, 156.25, 1000.0, 0.03, 60.0, 15.0, (15.0, 30.0, 45.0, 60.0))


@dataclass
class DemoResult:
    """A finished demo: the run's summary, its :class:`Simulation`, the
    states at the figure times (``{t: (depth, u, v)}``), and the figures."""

    summary: RunSummary
    simulation: Simulation
    snapshots: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]]
    figures: list[Path] = field(default_factory=list)


def case_state(case: DemoCase):
    """The case's relief and initial depth: ``(dem, depth, dam centre (x, y))``."""
    dem = floodplain_dem(case.nx, case.ny, case.dx)
    width, height = case.nx * case.dx, case.ny * case.dx
    centre = (dem.x0 - 0.5 * dem.dx + DAM_CENTRE[0] * width,
              dem.y0 - 0.5 * dem.dy + DAM_CENTRE[1] * height)
    return dem, circular_dam(dem, centre, case.dam_radius), centre


def write_case(directory: Path, case: DemoCase) -> Path:
    """Write the case's DEM, initial depth and config into ``directory``;
    returns the config's path."""
    dem, depth, centre = case_state(case)
    write_geotiff(directory / "demo_dem.tif", dem.elevation, dem, description="bed elevation [m]")
    write_geotiff(directory / "demo_initial_depth.tif", depth, dem,
                  description="initial water depth [m]")
    config = directory / "demo.yaml"
    config.write_text(
        f"# cspk demo: collapse of a circular dam {PAPER_DAM_HEIGHT:g} m high (Khrapov et al.\n"
        f"# 2011, Test 5) of radius {case.dam_radius:g} m centred at x = {centre[0]:.1f},\n"
        f"# y = {centre[1]:.1f} (EPSG:32638) on a synthetic Volga-Akhtuba-like floodplain\n"
        f"# (bmi_cspk.synthetic.floodplain_dem({case.nx}, {case.ny}, {case.dx:g})).\n"
        f"# Edit and re-run with: cspk run {config.name}\n"
        f"dem: demo_dem.tif\n"
        f"initial: {{depth: demo_initial_depth.tif}}\n"
        f"boundaries: {BOUNDARIES}\n"
        f"manning_n: {case.manning_n:g}\n"
        f"end_time: {case.end_time:g}\n"
        f"output: {{path: demo.nc, interval: {case.interval:g}}}\n",
        encoding="utf-8")
    return config


def run_demo(directory: str | Path = "cspk_demo", *, quick: bool = False,
             progress: bool | None = None) -> DemoResult:
    """Write, run and plot the demo case in ``directory`` (created if needed)."""
    case = QUICK if quick else FULL
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    compile_kernels(case)
    config = write_case(directory, case)
    snapshots = {}

    def keep(simulation: Simulation, t: float) -> None:
        if any(math.isclose(t, moment) for moment in (0.0, *case.figure_times)):
            u, v = simulation.velocity()
            snapshots[t] = (simulation.solver.depth.copy(), u.copy(), v.copy())

    simulation, summary = run_config(config, progress=progress, on_output=keep)
    result = DemoResult(summary, simulation, snapshots)
    result.figures = _figures(result, case, directory)
    return result


def compile_kernels(case: DemoCase) -> float:
    """Compile, or load from numba's cache, the kernels a run of ``case``
    steps with: one step of a 4 x 4 grid with the case's options (the kernels
    are compiled for the arrays' types, not their sizes), a first run's
    compile split between this process and a helper
    (``bmi_cspk.warmup.compile_step_kernels``). Returns the seconds it took.

    A wait longer than ``COMPILE_NOTICE_S`` is the first run's compile,
    announced on the ``bmi_cspk`` logger (``warmup.announced_compile``).
    """
    return announced_compile(lambda: _step_small_grid(case), COMPILE_NOTICE_S)


def _step_small_grid(case: DemoCase) -> None:
    """One step of a small grid under the case's options: every kernel the
    case's run calls compiles, in two processes on a first run
    (``bmi_cspk.warmup``), or loads from the cache."""
    compile_step_kernels({"dx": case.dx, "boundaries": BOUNDARIES, "manning_n": case.manning_n})


# ---------------------------------------------------------------------- figures
def _section_column(simulation: Simulation) -> int:
    """The grid column of the section A-B, south to north through the dam centre."""
    nx = simulation.domain.shape[1]
    return min(int(DAM_CENTRE[0] * nx), nx - 1)


def _figures(result: DemoResult, case: DemoCase, directory: Path) -> list[Path]:
    # A bare Figure draws with Agg and leaves pyplot's global state alone.
    from matplotlib.figure import Figure

    paths = [directory / name for name in ("demo_depth.png", "demo_section.png",
                                           "demo_budget.png")]
    for path, draw in zip(paths, (_draw_depth_maps, _draw_section, _draw_budget)):
        figure = Figure(layout="constrained")
        draw(figure, result, case)
        figure.savefig(path, dpi=80)
    return paths


def _km_axes(domain):
    """Cell-centre x and y in km from the grid's south-west corner, and the
    image extent (left, right, bottom, top) in km."""
    x = (domain.x - domain.x[0] + 0.5 * domain.dx) / 1000.0
    y = (domain.y - domain.y[0] + 0.5 * domain.dy) / 1000.0
    extent = (0.0, domain.shape[1] * domain.dx / 1000.0, 0.0, domain.shape[0] * domain.dy / 1000.0)
    return x, y, extent


def _draw_depth_maps(figure, result: DemoResult, case: DemoCase) -> None:
    from matplotlib.colors import LightSource, LogNorm

    simulation = result.simulation
    domain = simulation.domain
    x, y, extent = _km_axes(domain)
    # imshow's "upper" origin wants north-up rows; the model's arrays are south-up
    shade = LightSource(azdeg=315, altdeg=45).hillshade(
        domain.elevation[::-1], vert_exag=20.0, dx=domain.dx, dy=domain.dy)
    norm = LogNorm(_SHOW_DEPTH, PAPER_DAM_HEIGHT)
    stride = max(1, domain.shape[1] // _ARROWS_ACROSS)
    spacing = stride * domain.dx / 1000.0
    column = _section_column(simulation)
    figure.set_size_inches(11.0, 7.6)
    axes = figure.subplots(2, 2, sharex=True, sharey=True).ravel()
    for ax, t in zip(axes, case.figure_times):
        depth, u, v = result.snapshots[t]
        ax.imshow(shade, cmap="gray", extent=extent, vmin=0.0, vmax=1.0)
        image = ax.imshow(np.ma.masked_less(depth, _SHOW_DEPTH)[::-1], cmap="YlGnBu",
                          norm=norm, extent=extent, alpha=0.85, interpolation="nearest")
        sub = (slice(stride // 2, None, stride), slice(stride // 2, None, stride))
        wet = depth[sub] > _ARROW_DEPTH
        speed = np.hypot(u[sub][wet], v[sub][wet])
        if speed.size and speed.max() > 0.0:
            X, Y = np.meshgrid(x[sub[1]], y[sub[0]])
            # speeds fall by an order of magnitude as the column spreads: each
            # panel has its own arrow scale, a round speed drawn one spacing long
            reference = _round_up(float(np.percentile(speed, 90)))
            arrows = ax.quiver(X[wet], Y[wet], u[sub][wet], v[sub][wet], color="white",
                               edgecolor="black", linewidth=0.3, scale=reference / spacing,
                               scale_units="xy", width=0.005)
            ax.quiverkey(arrows, 0.97, 1.035, reference, f"{reference:g} m/s", labelpos="W",
                         coordinates="axes", color="black")
        ax.plot([x[column]] * 2, [0.0, extent[3]], color="tab:red", lw=1.0, ls="--")
        ax.annotate("A", (x[column], 0.0), xytext=(3, 3), textcoords="offset points",
                    color="tab:red", weight="bold")
        ax.annotate("B", (x[column], extent[3]), xytext=(3, -12), textcoords="offset points",
                    color="tab:red", weight="bold")
        ax.set_title(f"t = {t:g} s", loc="left")
        ax.set_aspect("equal")
    for ax in axes[2:]:
        ax.set_xlabel("x [km]")
    for ax in axes[::2]:
        ax.set_ylabel("y [km]")
    figure.colorbar(image, ax=axes, label="water depth [m]", shrink=0.8)
    figure.suptitle(f"Collapse of a circular dam {PAPER_DAM_HEIGHT:g} m high on a synthetic "
                    f"floodplain ({domain.shape[1]} x {domain.shape[0]} cells of "
                    f"{domain.dx:g} m, EPSG:32638)")


def _round_up(value: float) -> float:
    """The smallest of 1, 2, 5 times a power of ten that is >= ``value`` (> 0)."""
    if value <= 0.0:
        return 1.0
    power = 10.0 ** math.floor(math.log10(value))
    return next(step * power for step in (1.0, 2.0, 5.0, 10.0) if step * power >= value)


def _draw_section(figure, result: DemoResult, case: DemoCase) -> None:
    simulation = result.simulation
    domain = simulation.domain
    _, y, _ = _km_axes(domain)
    column = _section_column(simulation)
    bed = domain.elevation[:, column]
    figure.set_size_inches(10.0, 4.5)
    ax = figure.subplots()
    ax.fill_between(y, bed, bed.min() - 2.0, step="mid", color="tan", label="bed")
    ax.step(y, bed, where="mid", color="saddlebrown", lw=1.0)
    colours = _colours(len(case.figure_times) + 1)
    for colour, t in zip(colours, (0.0, *case.figure_times)):
        depth = result.snapshots[t][0][:, column]
        surface = np.where(depth > _SHOW_DEPTH, bed + depth, np.nan)
        ax.step(y, surface, where="mid", color=colour, lw=1.4, label=f"surface, t = {t:g} s")
    ax.set_xlim(y[0] - 0.5 * domain.dy / 1000.0, y[-1] + 0.5 * domain.dy / 1000.0)
    ax.set_ylim(bed.min() - 2.0, None)
    ax.set_xlabel(f"distance from A (south) to B (north) along x = {domain.x[column]:.0f} m [km]")
    ax.set_ylabel("elevation [m]")
    ax.set_title("Section A-B: bed and free surface")
    ax.legend(loc="upper right", fontsize="small")


def _colours(n: int) -> list:
    """``n`` colours from dark to light along the 'plasma' map."""
    from matplotlib import colormaps

    return [colormaps["plasma"](k / max(n, 2)) for k in range(n)]


def _draw_budget(figure, result: DemoResult, case: DemoCase) -> None:
    budget = result.simulation.budget
    t, storage, sources, inflow, outflow, _, _, error = budget.T  # infiltration and external edits: none here
    figure.set_size_inches(8.0, 6.0)
    top, bottom = figure.subplots(2, 1, sharex=True)
    scale = 1e-6
    top.plot(t, storage * scale, label="stored")
    top.plot(t, outflow * scale, label="left through the open sides")
    top.plot(t, (storage + outflow - inflow - sources) * scale, ls="--",
             label="stored + outflow - inflow - sources")
    top.set_ylabel("volume [10$^6$ m$^3$]")
    top.legend(fontsize="small")
    top.set_title("Volume budget")
    # an exact zero has no place on a log axis: draw it at the floor
    floor = 1e-18
    bottom.semilogy(t, np.maximum(error, floor), marker="o", ms=3)
    bottom.set_ylim(floor / 2, 1e-10)
    bottom.set_ylabel("relative closure error")
    bottom.set_xlabel("time [s]")
    bottom.axhline(np.finfo(float).eps, color="grey", lw=0.8, ls=":")
    bottom.annotate("machine epsilon", (t[0], np.finfo(float).eps), xytext=(2, 3),
                    textcoords="offset points", color="grey", fontsize="small")
