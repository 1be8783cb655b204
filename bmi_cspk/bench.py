"""Performance benchmark of the cSPH-TVD core against Landlab's ``OverlandFlow``.

The problem is a circular dam break on an ``N x N`` flat bed with ``dx = 1 m``:
10 m of water inside the radius ``N dx / 8`` about the centre, 1 m outside,
walls on all sides and Manning ``n = 0.03``; the full scheme runs (all four
stages, friction on). For each ``N`` the benchmark reports

* steps, simulated time, wall time and the cell-update rate
  ``N^2 steps / wall`` of the timed steps, which follow one untimed warm-up
  step (the kernels are compiled before any size is timed);
* the solver's working memory: the bytes of its private (``_``-prefixed)
  ndarrays, which are all the tiles, face fluxes and buffers it allocates
  beyond its state and input fields, and the process peak-RSS increase over
  construction and run;
* Landlab's ``OverlandFlow(steep_slopes=True)`` on the same problem in the
  same process, over the same simulated time: its rate (core nodes times
  steps over wall time), the ratio of the two rates and of the two
  times-to-solution. The two models take turns in five timed blocks over
  the same simulated spans, so each block's ratio compares runs made back
  to back; the bars use the medians of the block rates and of those paired
  ratios, which a host changing speed mid-run moves far less than totals.

Once per run it also measures the JIT compile time (cold, in a subprocess
with an empty ``NUMBA_CACHE_DIR``; cached, in a second subprocess reusing
it), profiles one size stage by stage, and bounds what a strip-fused step
could gain on this host (``fusion_ceiling``). Results go to ``cspk_bench.json``
and ``cspk_bench.png`` (rate against ``N``) in ``--output``.

By default each size runs ``2**24`` cell updates (at least 3 steps), so the
simulated time shrinks as ``N`` grows (about 6 s at ``N = 256``, 0.1 s at
``N = 2048``); this caps ``OverlandFlow``, whose steps are about 3 times
longer, at 5 to 9 million node updates per size and keeps the whole default
run to a few minutes on an idle machine. ``--sim-time`` imposes one simulated time on
every size instead (cost then grows as ``N^3``).
"""

import argparse
import contextlib
import gc
import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from importlib import metadata
from pathlib import Path

import numpy as np

from bmi_cspk.core.solver import CsphTvd
from bmi_cspk.tuning import tune

DEFAULT_SIZES = (256, 512, 1024, 2048)
QUICK_SIZES = (16, 32)
MIN_SIZE = 8  # the dam radius N/8 must cover at least one cell
CELL_UPDATES_PER_SIZE = 2**24
TIMED_BLOCKS = 5  # per size; the core and OverlandFlow take turns block by block
PROFILE_CELL_UPDATES = 2**23
REFERENCE_BYTES = 2**26  # the copy of the bandwidth yardstick, 64 MiB
QUICK_CELL_UPDATES = 2**10
MIN_STEPS = 3
DX = 1.0
DEPTH_INSIDE = 10.0
DEPTH_OUTSIDE = 1.0
MANNING_N = 0.03
#: The benchmark's ``CsphTvd`` options but the bed and the depth.
SOLVER_OPTIONS = {"dx": DX, "boundaries": "wall", "manning_n": MANNING_N}
JSON_NAME = "cspk_bench.json"
PNG_NAME = "cspk_bench.png"

# The issue's bars; checked and reported by the benchmark, never by a test.
RATE_BAR_N = 1024
RATE_BAR = 20.0  # M cell-updates/s at N = RATE_BAR_N
OVERLAND_RATIO_BAR = 3.0
LINEARITY_N = (1024, 2048)
LINEARITY_TOLERANCE = 0.2
MEMORY_BAR = 200.0  # bytes of working memory per cell
COMPILE_COLD_BAR = 15.0
COMPILE_CACHED_BAR = 2.0
# The fusion ceiling (``fusion_ceiling``): the stage profile at a size whose
# working arrays fill at most this share of the threads' L2 caches, net of the
# per-step cost of a tiny grid, against the profiled size.
CEILING_L2_SHARE = 0.75
CEILING_TINY_N = MIN_SIZE
CEILING_TINY_STEPS = 400
CEILING_REPEATS = 3  # per size, interleaved; the fastest of each kernel counts
ASSUMED_L2_BYTES = 2**20  # per core, where sysfs does not say
# The passes that only stream arrays between the stages (a strip-fused step
# would keep their arrays in cache), against the sub-steps and face fluxes.
LIGHT_PASSES = ("load_tile", "midpoint_state", "positivity_factors", "limit_mass_fluxes",
                "apply_fluxes")

# Stage kernels of ``CsphTvd._advance``/``_load``/``_stable_dt`` and the group
# each one is reported in. ``face_fluxes`` is split by its ``axis`` argument.
STAGE_KERNELS = {
    "load_tile": "load (state -> tiles, dt)",
    "lagrangian_predictor": "predictor",
    "lagrangian_corrector": "corrector",
    "midpoint_state": "midpoint",
    "face_fluxes": "fluxes",
    "positivity_factors": "positivity/update",
    "limit_mass_fluxes": "positivity/update",
    "apply_fluxes": "positivity/update",
    "boundary_exchange": "positivity/update",
}
# The kernels that sweep every array they are passed, so that the bytes passed
# estimate their traffic (the halo kernels and ``boundary_exchange`` touch edges).
SWEEP_KERNELS = frozenset(STAGE_KERNELS) - {"boundary_exchange"}
# Halo kernels, imported into ``bmi_cspk.core.solver`` by name.
HALO_KERNELS = ("fill_ghosts", "fill_bed_ghosts", "apply_imposed_ghosts", "halo_velocity",
                "hold_inflow_ghosts", "close_outfall_inflow")
HALO_GROUP = "halo fills"
GLUE_GROUP = "Python glue"

# Run in a fresh interpreter: time from the first import to the end of the
# first step on a tiny grid with the benchmark's options (same kernel types).
# As a first run compiles: split with a helper process (``bmi_cspk.warmup``).
_COMPILE_PROBE = f"""
import time
t0 = time.perf_counter()
from bmi_cspk.bench import SOLVER_OPTIONS, make_solver
from bmi_cspk.warmup import compile_step_kernels
compile_step_kernels(SOLVER_OPTIONS)
make_solver({MIN_SIZE}).step()
print(time.perf_counter() - t0)
"""


# ----------------------------------------------------------------- problem
def dam_break_depth(n, dx=DX):
    """Initial depth (n, n): 10 m within ``n dx / 8`` of the centre, 1 m outside."""
    centre = 0.5 * n * dx
    x = (np.arange(n) + 0.5) * dx
    r2 = (x[np.newaxis, :] - centre) ** 2 + (x[:, np.newaxis] - centre) ** 2
    return np.where(r2 < (n * dx / 8.0) ** 2, DEPTH_INSIDE, DEPTH_OUTSIDE)


def dam_break_inputs(n, dx=DX):
    """``(args, kwargs)`` of the benchmark's ``CsphTvd``: flat bed, walls, Manning friction."""
    return (np.zeros((n, n)),), {"depth": dam_break_depth(n, dx), **SOLVER_OPTIONS, "dx": dx}


def make_solver(n, dx=DX):
    """The benchmark's ``CsphTvd`` for size ``n``."""
    args, kwargs = dam_break_inputs(n, dx)
    return CsphTvd(*args, **kwargs)


def make_overland(n, dx=DX):
    """Landlab's ``OverlandFlow`` on the same problem.

    The grid has a ring of closed boundary nodes around ``n x n`` core nodes,
    which hold the benchmark's cells.
    """
    from landlab import RasterModelGrid
    from landlab.components import OverlandFlow

    grid = RasterModelGrid((n + 2, n + 2), xy_spacing=dx)
    grid.add_zeros("topographic__elevation", at="node")
    depth = grid.add_zeros("surface_water__depth", at="node")
    grid.set_closed_boundaries_at_grid_edges(True, True, True, True)
    depth.reshape(n + 2, n + 2)[1:-1, 1:-1] = dam_break_depth(n, dx)
    return OverlandFlow(grid, steep_slopes=True, mannings_n=MANNING_N)


def default_steps(n, budget=CELL_UPDATES_PER_SIZE):
    """Timed steps for size ``n``: ``budget`` cell updates, at least ``MIN_STEPS``."""
    return max(MIN_STEPS, budget // (n * n))


# ------------------------------------------------------------------ memory
def working_arrays(solver):
    """The solver's private ndarrays, one entry per distinct buffer.

    Returns a list of dicts ``name, shape, dtype, nbytes`` and, for an
    attribute that is a view of an array already listed, ``alias_of`` (and
    ``nbytes`` 0): the midpoint tiles reuse the predictor's, for example.
    """
    return _ndarray_attributes(solver, private=True)


def state_arrays(solver):
    """The solver's public ndarrays: state, bed and input fields."""
    return _ndarray_attributes(solver, private=False)


def _ndarray_attributes(solver, private):
    entries, seen = [], []
    for name, value in sorted(vars(solver).items()):
        if not isinstance(value, np.ndarray) or name.startswith("_") != private:
            continue
        entry = {"name": name, "shape": list(value.shape), "dtype": str(value.dtype),
                 "nbytes": int(value.nbytes)}
        for other_name, other in seen:
            if np.may_share_memory(value, other):
                entry["alias_of"] = other_name
                entry["nbytes"] = 0
                break
        else:
            seen.append((name, value))
        entries.append(entry)
    return entries


def _rss_kib():
    """``(current, peak)`` resident set size [KiB] of this process (Linux)."""
    fields = {}
    with open("/proc/self/status") as f:
        for line in f:
            key, _, value = line.partition(":")
            if key in ("VmRSS", "VmHWM"):
                fields[key] = int(value.split()[0])
    return fields["VmRSS"], fields["VmHWM"]


@contextlib.contextmanager
def _peak_rss_increase(record):
    """Store in ``record["rss_increase_bytes"]`` how far the peak RSS rose
    above the RSS at entry. On Linux the high-water mark is reset at entry
    (``/proc/self/clear_refs``); elsewhere the ``getrusage`` high-water mark
    is used, which misses any rise below an earlier, higher peak."""
    gc.collect()
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        before, _ = _rss_kib()
        method = "VmHWM after reset"
    except OSError:
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        method = "getrusage ru_maxrss"
    yield
    if method == "VmHWM after reset":
        _, peak = _rss_kib()
    else:
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    record["rss_increase_bytes"] = max(0, peak - before) * 1024
    record["rss_method"] = method


# ----------------------------------------------------------------- timing
def _block_plan(steps, blocks):
    """Steps of each timed block: ``steps`` cut into ``min(blocks, steps)`` near-equal parts."""
    parts = min(blocks, steps)
    return [steps // parts + (1 if i < steps % parts else 0) for i in range(parts)]


def _timed(function, *args):
    """``(result, wall seconds, process CPU seconds)`` of one call."""
    cpu0, wall0 = time.process_time(), time.perf_counter()
    out = function(*args)
    return out, time.perf_counter() - wall0, time.process_time() - cpu0


def _advance_overland(flow, span):
    """Run ``OverlandFlow`` over ``span`` simulated seconds with its own stable
    ``calc_time_step()`` (the last step shortened to land on it); returns the steps."""
    elapsed, steps = 0.0, 0
    # A relative slack, or round-off in the sum of dt leaves a sliver step.
    while span - elapsed > 1e-9 * span:
        dt = min(flow.calc_time_step(), span - elapsed)
        flow.run_one_step(dt)
        elapsed += dt
        steps += 1
    return steps


def _rates(record, cells, blocks):
    """Totals and rates of the timed ``blocks``, each ``(steps, wall, cpu)`` as ``_timed`` gives."""
    steps, wall, cpu = (sum(b[k] for b in blocks) for k in range(3))
    record.update(wall_s=wall, cpu_s=cpu, steps=steps, rate_mcups=cells * steps / wall / 1e6,
                  cpu_rate_mcups=cells * steps / cpu / 1e6,
                  block_rates_mcups=[cells * k / w / 1e6 for k, w, _ in blocks])
    record["rate_median_mcups"] = float(np.median(record["block_rates_mcups"]))


def run_size(n, steps=None, sim_time=None, overland=True, blocks=TIMED_BLOCKS):
    """Time the core at size ``n`` over ``steps`` steps or ``sim_time``
    seconds and, with ``overland``, Landlab's ``OverlandFlow`` over the same
    simulated time, the two taking turns in ``blocks`` timed blocks.

    The core's timed steps are cut into blocks; after each, ``OverlandFlow``
    runs over the simulated span that block covered. Both models are timed
    back to back in every block, so a change in the machine's speed during
    the run (this benchmark's host swings by 2x within minutes) hits both
    alike: ``paired_rate_ratios`` are the two block rates' ratios and
    ``rate_ratio_median`` their median.

    One untimed warm-up step comes first for each model (the kernels must
    already be compiled: see ``run_benchmark``). The core's construction and
    warm-up run under ``tracemalloc`` (numpy reports its buffers to it); its
    peak-RSS increase covers construction, warm-up and its first timed block,
    before ``OverlandFlow`` is built. Returns the size's row: ``cspk`` and
    ``overland`` dicts with steps, sim_time (the simulated span of the timed
    steps), wall_s, cpu_s (process CPU time, all threads), rate_mcups (``n^2
    steps / wall``, millions), the block rates and their median, and for the
    core the working and state arrays and the memory figures; the ratios.
    """
    if (steps is None) == (sim_time is None):
        raise ValueError("run_size: give exactly one of steps and sim_time")
    cells = n * n
    args, kwargs = dam_break_inputs(n)
    c = {"n": n, "cells": cells}
    with _peak_rss_increase(c):
        tracemalloc.start()
        try:
            solver = CsphTvd(*args, **kwargs)
            solver.step()
            _, traced_peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        t_start = solver.time
        c["loadavg_1min"] = os.getloadavg()[0]
        if sim_time is None:
            plan = _block_plan(steps, blocks)
        else:
            plan = [t_start + sim_time * (i + 1) / blocks for i in range(blocks)]

        def advance(i):
            if sim_time is not None:
                return solver.run_until(plan[i])
            for _ in range(plan[i]):
                solver.step()
            return plan[i]

        c_blocks, spans = [], []

        def cspk_block(i):
            t0 = solver.time
            c_blocks.append(_timed(advance, i))
            spans.append(solver.time - t0)

        cspk_block(0)
    row = {"n": n, "cspk": c}
    if overland:
        flow = make_overland(n)
        flow.run_one_step(flow.calc_time_step())
        o = {"n": n, "cells": int(flow.grid.number_of_core_nodes)}
        o_blocks = []
    for i in range(len(plan)):
        if i > 0:
            cspk_block(i)
        if overland:
            o_blocks.append(_timed(_advance_overland, flow, spans[i]))
    _rates(c, cells, c_blocks)
    work = working_arrays(solver)
    state = state_arrays(solver)
    work_bytes = sum(a["nbytes"] for a in work)
    state_bytes = sum(a["nbytes"] for a in state)
    c.update(
        sim_time=solver.time - t_start,
        working_bytes=work_bytes, working_bytes_per_cell=work_bytes / cells,
        state_bytes=state_bytes, state_bytes_per_cell=state_bytes / cells,
        traced_peak_bytes=traced_peak, traced_peak_bytes_per_cell=traced_peak / cells,
        rss_increase_bytes_per_cell=c["rss_increase_bytes"] / cells,
        working_arrays=work, state_arrays=[a["name"] for a in state],
    )
    if overland:
        o["sim_time"] = sum(spans)
        _rates(o, o["cells"], o_blocks)
        row["overland"] = o
        row["rate_ratio"] = c["rate_mcups"] / o["rate_mcups"]
        row["time_to_solution_ratio"] = o["wall_s"] / c["wall_s"]
        row["paired_rate_ratios"] = [a / b for a, b in zip(c["block_rates_mcups"],
                                                           o["block_rates_mcups"])]
        row["rate_ratio_median"] = float(np.median(row["paired_rate_ratios"]))
    return row


def compile_times(threads=None):
    """JIT compile time [s] from import to the first completed step on a tiny grid.

    Each figure is one fresh interpreter: the first with an empty temporary
    ``NUMBA_CACHE_DIR`` (everything compiles and is written to it), the second
    reusing that cache. ``*_cpu_s`` are the child's CPU seconds (user +
    system), which a busy machine inflates less than the wall time.
    """
    env = dict(os.environ)
    if threads is not None:
        env["NUMBA_NUM_THREADS"] = str(threads)
    with tempfile.TemporaryDirectory(prefix="cspk-numba-cache-") as cache:
        env["NUMBA_CACHE_DIR"] = cache
        cold, cold_cpu = _compile_probe(env)
        cached, cached_cpu = _compile_probe(env)
    return {"cold_s": cold, "cached_s": cached, "cold_cpu_s": cold_cpu, "cached_cpu_s": cached_cpu}


def _compile_probe(env):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run([sys.executable, "-c", _COMPILE_PROBE], env=env, capture_output=True,
                         text=True, timeout=900)
    if out.returncode != 0:
        raise RuntimeError(f"compile probe failed (exit {out.returncode}):\n{out.stderr}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return float(out.stdout.split()[-1]), cpu


# ---------------------------------------------------------------- profile
def stage_profile(n, steps, bandwidth_bytes=REFERENCE_BYTES, threaded=False):
    """Wall time of each stage kernel over ``steps`` steps at size ``n``.

    The kernels are wrapped in place (the ``stages`` module attributes and the
    halo functions the solver imported), so ``CsphTvd.step`` runs unchanged
    and in its own order; the wrappers are removed afterwards. Returns the
    total, the per-kernel and per-group times per step (``Python glue`` is
    the rest: argument marshalling, reductions, the step's own Python), and
    per sweeping kernel the bytes of the arrays it was passed, an upper
    estimate of its memory traffic, as an effective bandwidth, next to the
    ``reference_bandwidth`` of a ``bandwidth_bytes`` copy. ``threaded``: on
    all numba threads even below the solver's ``SERIAL_BELOW_CELLS``.
    """
    solver = make_solver(n)
    solver.step()
    kernels = {}
    with _timed_kernels(solver, kernels), _threaded_below(threaded):
        wall0 = time.perf_counter()
        for _ in range(steps):
            solver.step()
        total = time.perf_counter() - wall0
    groups = {}
    for k in kernels.values():
        groups[k["group"]] = groups.get(k["group"], 0.0) + k["seconds"]
    groups[GLUE_GROUP] = total - sum(groups.values())
    cells = n * n
    per_kernel = [
        {"kernel": name, "group": k["group"], "calls_per_step": k["calls"] / steps,
         "ms_per_step": 1e3 * k["seconds"] / steps, "ns_per_cell": 1e9 * k["seconds"] / steps / cells,
         "share": k["seconds"] / total,
         "gb_per_s": (k["bytes"] / k["seconds"] / 1e9
                      if name.partition(" ")[0] in SWEEP_KERNELS and k["seconds"] > 0.0 else None)}
        for name, k in sorted(kernels.items(), key=lambda kv: -kv[1]["seconds"])
    ]
    per_group = [
        {"group": g, "ms_per_step": 1e3 * t / steps, "ns_per_cell": 1e9 * t / steps / cells,
         "share": t / total}
        for g, t in sorted(groups.items(), key=lambda kv: -kv[1])
    ]
    return {"n": n, "steps": steps, "ms_per_step": 1e3 * total / steps,
            "ns_per_cell": 1e9 * total / steps / cells, "groups": per_group, "kernels": per_kernel,
            "reference_bandwidth_gb_per_s": reference_bandwidth(bandwidth_bytes),
            "reference_bytes": bandwidth_bytes}


@contextlib.contextmanager
def _threaded_below(threaded):
    """Small grids stepped on all threads, as large ones are (``threaded``)."""
    from bmi_cspk.core import solver as solver_module

    if not threaded:
        yield
        return
    cells = solver_module.SERIAL_BELOW_CELLS
    solver_module.SERIAL_BELOW_CELLS = 0
    try:
        yield
    finally:
        solver_module.SERIAL_BELOW_CELLS = cells


def fusion_ceiling(n, cell_updates=PROFILE_CELL_UPDATES, repeats=CEILING_REPEATS):
    """What a strip-fused step could gain at size ``n`` on this host.

    Fusing the stages per strip of rows keeps a strip's arrays in the cores'
    L2 caches between the stages; it saves memory traffic, not arithmetic.
    Its gain is therefore at most what the same step gains when the whole
    tile fits those caches: the stage profile at ``n`` against the same
    problem at ``n_small``, whose working arrays fill ``CEILING_L2_SHARE``
    of the threads' L2 caches (``l2_cache_bytes`` per core), both on all
    threads and net of the per-step cost at ``n_tiny`` (kernel launches,
    the step's Python; a fused step would save that too, and it is reported
    on its own). Each size is profiled ``repeats`` times, interleaved, and
    the fastest time of each kernel counts (the host's speed drifts).

    Returns ``n, n_small, n_tiny``, the L2 bytes per core (``l2_assumed``
    where sysfs did not say), the working bytes per cell at ``n`` and of the
    whole small tile, the overhead per step [us], each kernel's net
    ns/cell at both sizes, their sums over the sweeping kernels and over the
    light passes (``LIGHT_PASSES``), the step's net ns/cell at ``n`` and
    ``fused_step_ns_per_cell``, the same step with its sweeping kernels at
    their cost at ``n_small`` (the halo fills and the Python glue, which
    grow as ``N``, not ``N^2``, as at ``n``), and ``ceiling``, the ratio of
    the two: the largest speed-up fusion could give. None where ``n`` is
    too small to have a smaller size.
    """
    import numba

    threads = numba.get_num_threads()
    l2 = l2_cache_bytes()
    per_core = l2 or ASSUMED_L2_BYTES
    solver = make_solver(n)
    per_cell = sum(a["nbytes"] for a in working_arrays(solver)) / (n * n)
    del solver
    n_small = min(n // 2, int(math.sqrt(CEILING_L2_SHARE * threads * per_core / per_cell)))
    n_tiny = CEILING_TINY_N
    if n_small <= n_tiny:
        return None
    # its own halo is a larger share of a small tile: counted, not scaled from n's
    small_bytes = sum(a["nbytes"] for a in working_arrays(make_solver(n_small)))
    sizes = {"large": n, "small": n_small, "tiny": n_tiny}
    steps = {key: CEILING_TINY_STEPS if key == "tiny" else default_steps(m, cell_updates)
             for key, m in sizes.items()}
    best = {key: {} for key in sizes}
    for _ in range(repeats):
        for key, m in sizes.items():
            prof = stage_profile(m, steps[key], bandwidth_bytes=2**20, threaded=True)
            times = {k["kernel"]: k["ms_per_step"] * 1e-3 for k in prof["kernels"]}
            times["step"] = prof["ms_per_step"] * 1e-3
            for name, t in times.items():
                best[key][name] = min(best[key].get(name, math.inf), t)

    def net(key, name):
        return 1e9 * (best[key].get(name, 0.0) - best["tiny"].get(name, 0.0)) / sizes[key] ** 2

    kernels = sorted(set(best["large"]) - {"step"}, key=lambda k: -net("large", k))
    out = {"n": n, "n_small": n_small, "n_tiny": n_tiny, "threads": threads,
           "l2_bytes_per_core": per_core, "l2_assumed": l2 is None,
           "working_bytes_per_cell": per_cell, "small_working_bytes": small_bytes,
           "overhead_us_per_step": 1e6 * best["tiny"]["step"],
           "kernels": [{"kernel": k, "ns_per_cell": net("large", k),
                        "small_ns_per_cell": net("small", k)} for k in kernels]}
    sweeps = [k for k in kernels if k.partition(" ")[0] in SWEEP_KERNELS]
    for key in ("large", "small"):
        prefix = "" if key == "large" else "small_"
        out[f"{prefix}sweep_ns_per_cell"] = sum(net(key, k) for k in sweeps)
        out[f"{prefix}light_ns_per_cell"] = sum(net(key, k) for k in LIGHT_PASSES)
    # The halo fills and the Python glue grow as N, not N^2: a fused step
    # keeps them as they are at n.
    out["step_ns_per_cell"] = net("large", "step")
    out["fused_step_ns_per_cell"] = out["step_ns_per_cell"] - (
        out["sweep_ns_per_cell"] - out["small_sweep_ns_per_cell"])
    out["ceiling"] = out["step_ns_per_cell"] / out["fused_step_ns_per_cell"]
    return out


def l2_cache_bytes(cpu_dir=Path("/sys/devices/system/cpu/cpu0/cache")):
    """One core's L2 cache [bytes] as sysfs gives it, or None."""
    for index in sorted(cpu_dir.glob("index*")):
        try:
            if ((index / "level").read_text().strip() == "2"
                    and (index / "type").read_text().strip() in ("Unified", "Data")):
                return cache_size_bytes((index / "size").read_text())
        except (OSError, ValueError):
            return None
    return None


def cache_size_bytes(text):
    """``"2048K"``, ``"1M"`` or ``"524288"`` (sysfs) in bytes."""
    text = text.strip().upper()
    scale = {"K": 2**10, "M": 2**20, "G": 2**30}.get(text[-1:], 1)
    return int(text[:-1] if scale > 1 else text) * scale


@contextlib.contextmanager
def _timed_kernels(solver, kernels):
    from bmi_cspk.core import solver as solver_module
    from bmi_cspk.core import stages

    def timed(function, name, group):
        def wrapper(*args):
            if name == "face_fluxes":
                key, grp = f"face_fluxes ({'xy'[args[0]]})", f"fluxes {'xy'[args[0]]}"
            else:
                key, grp = name, group
            t0 = time.perf_counter()
            out = function(*args)
            dt = time.perf_counter() - t0
            k = kernels.setdefault(key, {"group": grp, "seconds": 0.0, "calls": 0, "bytes": 0})
            k["seconds"] += dt
            k["calls"] += 1
            k["bytes"] += sum(a.nbytes for a in _arrays(args))
            return out
        return wrapper

    patched = [(stages, name, group) for name, group in STAGE_KERNELS.items()]
    patched += [(solver_module, name, HALO_GROUP) for name in HALO_KERNELS]
    originals = [(module, name, getattr(module, name)) for module, name, _ in patched]
    try:
        for (module, name, group), (_, _, function) in zip(patched, originals):
            setattr(module, name, timed(function, name, group))
        # The periodic/unit halo of the positivity factors is a Python method.
        solver._fill_theta_halo = timed(solver._fill_theta_halo, "_fill_theta_halo", HALO_GROUP)
        yield
    finally:
        for module, name, function in originals:
            setattr(module, name, function)
        vars(solver).pop("_fill_theta_halo", None)


def _arrays(args):
    """The ndarrays among ``args``, those in (named) tuples included."""
    for a in args:
        if isinstance(a, tuple):
            yield from _arrays(a)
        elif isinstance(a, np.ndarray):
            yield a


def reference_bandwidth(nbytes=REFERENCE_BYTES, repeats=5):
    """Bandwidth [GB/s] of a single-threaded numpy copy of ``nbytes`` (read +
    write counted, best of ``repeats``): a yardstick for the kernels'
    effective bandwidths (an array that fits the last-level cache measures
    that cache, not DRAM)."""
    src = np.ones(nbytes // 8)
    dst = np.empty_like(src)
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        np.copyto(dst, src)
        best = min(best, time.perf_counter() - t0)
    return 2 * src.nbytes / best / 1e9


# ---------------------------------------------------------------- machine
def machine_info():
    """CPU model (as ``lscpu`` names it), CPU counts, threads and versions."""
    import numba

    info = {
        "cpu_model": _cpu_model(),
        **_vector_target(),
        "logical_cpus": os.cpu_count(),
        "usable_cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "numba_threads": numba.get_num_threads(),
        "numba_threading_layer": _threading_layer(),
        "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
    }
    try:
        info["landlab"] = metadata.version("landlab")
    except metadata.PackageNotFoundError:
        info["landlab"] = None
    return info


def source_revision():
    """The git commit of the checkout the package runs from and whether its
    core has uncommitted changes (None outside a git checkout)."""
    package = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "-C", str(package), "rev-parse", "HEAD"],
                                capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(package), "status", "--porcelain", "--", "core"],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return {"commit": commit, "core_modified": bool(dirty)}


# The x86 vector extensions that decide how the kernels vectorise, as LLVM names them.
VECTOR_FEATURES = ("sse4.2", "avx", "avx2", "fma", "avx512f", "avx512dq", "avx512bw", "avx512vl")


def _vector_target():
    """What numba compiles the kernels for: the CPU name LLVM targets (the
    host's, or ``NUMBA_CPU_NAME``'s), the features it may use
    (``numba_cpu_features``: ``NUMBA_CPU_FEATURES``, or None for the host's,
    which numba passes even under another ``NUMBA_CPU_NAME``, so that
    ``haswell`` alone still makes AVX-512 code on an AVX-512 host), and the
    vector extensions the host has (``vector_extensions``)."""
    import llvmlite.binding as llvm
    from numba.core import config

    host = llvm.get_host_cpu_features()
    has = [f for f in VECTOR_FEATURES if host.get(f, False)]
    return {"numba_cpu_name": config.CPU_NAME or llvm.get_host_cpu_name(),
            "numba_cpu_features": config.CPU_FEATURES, "vector_extensions": has}


def _cpu_model():
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "Model name":
                return value.strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key.strip() == "model name":
                    return value.strip()
    except OSError:
        pass
    return platform.processor() or None


def _threading_layer():
    import numba

    try:
        return numba.threading_layer()
    except ValueError:  # no parallel kernel has run yet
        return None


# ------------------------------------------------------------------- bars
def evaluate_bars(record):
    """The issue's bars against a benchmark record: a list of dicts with
    ``bar, target, value, passed`` (``passed`` is None when not measured)."""
    by_n = {r["n"]: r for r in record["sizes"]}
    bars = []

    def bar(name, target, value, passed):
        bars.append({"bar": name, "target": target, "value": value,
                     "passed": None if value is None else bool(passed)})

    # Medians over the timed blocks, and for OverlandFlow of the ratios of
    # blocks timed back to back: robust to the host changing speed mid-run.
    rate = by_n.get(RATE_BAR_N, {}).get("cspk", {}).get("rate_median_mcups")
    bar(f"M cell-updates/s at N = {RATE_BAR_N} (block median)", f">= {RATE_BAR:g}", rate,
        rate is not None and rate >= RATE_BAR)
    ratios = [r["rate_ratio_median"] for r in record["sizes"]
              if r.get("rate_ratio_median") is not None]
    worst = min(ratios) if ratios else None
    bar("rate / OverlandFlow rate (paired median, worst size)", f">= {OVERLAND_RATIO_BAR:g}", worst,
        worst is not None and worst >= OVERLAND_RATIO_BAR)
    lo, hi = (by_n.get(m, {}).get("cspk", {}).get("rate_median_mcups") for m in LINEARITY_N)
    lin = hi / lo if lo and hi else None
    bar(f"rate N = {LINEARITY_N[1]} / rate N = {LINEARITY_N[0]}",
        f"within {LINEARITY_TOLERANCE:.0%} of 1", lin,
        lin is not None and abs(lin - 1.0) <= LINEARITY_TOLERANCE)
    # The largest size: the halo's share of the tiles is smallest there.
    largest = max(record["sizes"], key=lambda r: r["n"])["cspk"] if record["sizes"] else None
    mem = largest["working_bytes_per_cell"] if largest else None
    bar(f"working bytes per cell (N = {largest['n'] if largest else '-'})", f"<= {MEMORY_BAR:g}",
        mem, mem is not None and mem <= MEMORY_BAR)
    comp = record.get("compile") or {}
    for key, target, label in (("cold_s", COMPILE_COLD_BAR, "cold"),
                               ("cached_s", COMPILE_CACHED_BAR, "cached")):
        value = comp.get(key)
        bar(f"compile time, {label} [s]", f"<= {target:g}", value,
            value is not None and value <= target)
    return bars


# ----------------------------------------------------------------- output
def plot(record, path):
    """Save the cell-update rate against N, for both models, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sizes = record["sizes"]
    ns = [r["n"] for r in sizes]
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.plot(ns, [r["cspk"]["rate_mcups"] for r in sizes], "o-", label="bmi_cspk CsphTvd")
    over = [(r["n"], r["overland"]["rate_mcups"]) for r in sizes if r.get("overland")]
    if over:
        ax.plot(*zip(*over), "s--", label="Landlab OverlandFlow (steep_slopes)")
    ax.axhline(RATE_BAR, color="grey", lw=0.8, ls=":", label=f"bar: {RATE_BAR:g} M/s at N = {RATE_BAR_N}")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xticks(ns, [str(n) for n in ns])
    ax.set_xlabel("N (N x N cells)")
    ax.set_ylabel("M cell-updates / s")
    m = record["machine"]
    ax.set_title(f"Circular dam break, {m['cpu_model']}, {m['numba_threads']} thread(s)", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fmt(value, spec):
    return "-" if value is None else format(value, spec)


def size_line(r):
    """One row of the per-size table (see ``SIZE_HEADER``)."""
    c, o = r["cspk"], r.get("overland")
    return (f"{r['n']:>5} {c['steps']:>6} {c['sim_time']:>8.3f} {c['wall_s']:>8.2f} "
            f"{c['rate_mcups']:>8.2f} {c['rate_median_mcups']:>7.2f} {c['cpu_rate_mcups']:>7.2f} "
            f"{c['working_bytes_per_cell']:>7.1f} {c['rss_increase_bytes_per_cell']:>7.1f} "
            f"{_fmt(o and o['steps'], '>6')} {_fmt(o and o['wall_s'], '>8.2f')} "
            f"{_fmt(o and o['rate_mcups'], '>8.2f')} {_fmt(r.get('rate_ratio'), '>6.2f')} "
            f"{_fmt(r.get('rate_ratio_median'), '>6.2f')} "
            f"{_fmt(r.get('time_to_solution_ratio'), '>6.2f')} {c['loadavg_1min']:>5.1f}")


SIZE_HEADER = ("    N  steps  sim [s] wall [s]  M cu/s  median CPU M/s  work B   RSS B "
               "OFstep  OF wall  OF M/s  rate× paired  tts×  load\n"
               "                                                        /cell   /cell"
               "                               median")


def format_report(record, table=True):
    """The human-readable summary: the per-size table (unless ``table`` is
    False: ``main`` prints its rows as they come), compile times, profile, bars."""
    m = record["machine"]
    lines = [f"bmi_cspk benchmark: circular dam break, {m['cpu_model']}, "
             f"{m['usable_cpus']} CPU(s) with {' '.join(m['vector_extensions'])}, "
             f"{m['numba_threads']} numba thread(s), compiled for {m['numba_cpu_name']} "
             f"({m.get('numba_cpu_features') or 'with the host features'})"
             + (f", OMP_WAIT_POLICY={m['omp_wait_policy']}" if m.get("omp_wait_policy") else "")]
    src = record.get("source")
    if src:
        lines.append(f"bmi_cspk at commit {src['commit'][:10]}"
                     + (" with uncommitted changes in core/" if src["core_modified"] else ""))
    if table:
        lines += [SIZE_HEADER] + [size_line(r) for r in record["sizes"]]
    comp = record.get("compile")
    if comp:
        lines.append(f"JIT compile, import to first step: cold {_fmt(comp['cold_s'], '.2f')} s, "
                     f"cached {_fmt(comp['cached_s'], '.2f')} s (CPU {comp['cold_cpu_s']:.2f} s "
                     f"and {comp['cached_cpu_s']:.2f} s)")
    prof = record.get("profile")
    if prof:
        lines.append(f"Stage profile at N = {prof['n']} ({prof['steps']} steps, "
                     f"{prof['ms_per_step']:.1f} ms/step, {prof['ns_per_cell']:.0f} ns/cell):")
        lines += [f"  {g['group']:<24} {g['ms_per_step']:9.2f} ms {g['ns_per_cell']:7.1f} ns/cell "
                  f"{g['share']:6.1%}" for g in prof["groups"]]
        lines.append(f"  kernels (effective GB/s of the arrays passed; a numpy copy of "
                     f"{prof['reference_bytes'] / 2**20:g} MiB: "
                     f"{prof['reference_bandwidth_gb_per_s']:.1f} GB/s):")
        lines += [f"    {k['kernel']:<24} {k['ms_per_step']:9.2f} ms {k['share']:6.1%} "
                  f"{_fmt(k['gb_per_s'], '6.2f')} GB/s" for k in prof["kernels"]]
    ceil = record.get("fusion_ceiling")
    if ceil:
        lines.append(
            f"Fusion ceiling at N = {ceil['n']} (the most a strip-fused step could gain here): "
            f"the sweeping kernels take {ceil['sweep_ns_per_cell']:.1f} ns/cell, and "
            f"{ceil['small_sweep_ns_per_cell']:.1f} at N = {ceil['n_small']}, whose "
            f"{ceil['small_working_bytes'] / 2**20:.1f} MiB of working "
            f"arrays fit {ceil['threads']} x {ceil['l2_bytes_per_core'] / 2**20:g} MiB of L2"
            f"{' (assumed)' if ceil['l2_assumed'] else ''} (both net of the "
            f"{ceil['overhead_us_per_step']:.0f} us per step at N = {ceil['n_tiny']}); the light "
            f"passes {ceil['light_ns_per_cell']:.1f} and {ceil['small_light_ns_per_cell']:.1f}. "
            f"Step {ceil['step_ns_per_cell']:.1f} -> {ceil['fused_step_ns_per_cell']:.1f} ns/cell "
            f"with every sweep cache-resident: at most {ceil['ceiling']:.2f}x")
    lines.append("Bars:")
    for b in record["bars"]:
        verdict = {True: "PASS", False: "FAIL", None: "not measured"}[b["passed"]]
        lines.append(f"  {b['bar']:<52} {_fmt(b['value'], '10.2f')}  {b['target']:<18} {verdict}")
    load = record["loadavg"]
    if max(load["start"], load["end"]) > (m["usable_cpus"] or 1):
        lines.append(f"Note: the machine was busy (1-min load average {load['start']:.1f} at the "
                     f"start, {load['end']:.1f} at the end, {m['usable_cpus']} CPUs): wall-clock "
                     "figures are pessimistic; cpu_s in the JSON record is the process CPU time.")
    return "\n".join(lines)


# ------------------------------------------------------------------ driver
DEFINITIONS = {
    "rate_mcups": "cells x timed steps / wall seconds of the timed steps, in millions",
    "cpu_rate_mcups": "the same over process CPU seconds (all threads)",
    "rate_ratio": "cspk rate_mcups / overland rate_mcups",
    "block_rates_mcups": f"the rate of each of the {TIMED_BLOCKS} timed blocks; the core and "
                         "OverlandFlow take turns block by block over the same simulated spans",
    "rate_median_mcups": "the median of block_rates_mcups (the bars use it)",
    "paired_rate_ratios": "cspk block rate / overland block rate, for blocks timed back to back",
    "rate_ratio_median": "the median of paired_rate_ratios (the bars use it)",
    "time_to_solution_ratio": "overland wall_s / cspk wall_s for the same simulated time "
                              "(> 1: cspk reaches it sooner)",
    "working_bytes_per_cell": "bytes of the solver's private ndarrays (distinct buffers) / cells",
    "state_bytes_per_cell": "bytes of its public ndarrays (state, bed, input fields) / cells",
    "traced_peak_bytes_per_cell": "tracemalloc peak over construction and the warm-up step / cells "
                                  "(solver copies of the inputs, all its arrays, transients)",
    "rss_increase_bytes_per_cell": "peak RSS over construction, the warm-up step and the first "
                                   "timed block minus RSS before (inputs already built) / cells",
    "fusion_ceiling": "each kernel's ns/cell at the profiled size n and at n_small, whose "
                      "working arrays fit the L2 caches, both on all threads and net of the "
                      "per-step cost at n_tiny; ceiling = the step at n over the same step with "
                      "its sweeping kernels at their n_small cost: the most a strip-fused step "
                      "(which saves traffic, not arithmetic) could gain",
    "compile": "seconds from the first import to the end of the first step on an 8 x 8 grid, "
               "each in a fresh interpreter",
}


def profile_size(sizes):
    """The size profiled: ``RATE_BAR_N`` if run, else the largest smaller one, else the smallest."""
    below = [n for n in sizes if n <= RATE_BAR_N]
    return max(below) if below else min(sizes)


def run_benchmark(sizes=DEFAULT_SIZES, steps=None, sim_time=None, threads=None, overland=True,
                  quick=False, echo=None):
    """Run the whole benchmark and return its record (see ``DEFINITIONS``).

    ``steps`` fixes the timed steps of every size and ``sim_time`` the
    simulated time instead (give at most one); by default each size gets
    ``default_steps``. ``quick`` shrinks the default work to a few thousand
    cell updates per size and skips the compile-time subprocesses.
    ``echo`` receives each size's table row as it completes.
    """
    import numba

    sizes = [int(n) for n in sizes]
    if not sizes or min(sizes) < MIN_SIZE:
        raise ValueError(f"sizes: need at least one size, each >= {MIN_SIZE}; got {sizes}")
    if steps is not None and sim_time is not None:
        raise ValueError("steps and sim_time: give at most one")
    if steps is not None and steps < 1:
        raise ValueError(f"steps: must be >= 1, got {steps}")
    if sim_time is not None and not (math.isfinite(sim_time) and sim_time > 0.0):
        raise ValueError(f"sim_time: must be > 0 and finite, got {sim_time}")
    if threads is not None:
        numba.set_num_threads(threads)
    budget = QUICK_CELL_UPDATES if quick else CELL_UPDATES_PER_SIZE
    echo = echo or (lambda line: None)
    # Compile (or load from the cache) outside every measured region.
    make_solver(MIN_SIZE).step()
    record = {
        "problem": {"dx": DX, "depth_inside": DEPTH_INSIDE, "depth_outside": DEPTH_OUTSIDE,
                    "radius": "N dx / 8", "manning_n": MANNING_N, "boundaries": "wall",
                    "bed": "flat"},
        "config": {"sizes": sizes, "steps": steps, "sim_time": sim_time,
                   "cell_updates_per_size": None if steps or sim_time else budget,
                   "threads": threads, "overland": overland, "quick": quick},
        "definitions": DEFINITIONS,
        "loadavg": {"start": os.getloadavg()[0]},
        "sizes": [],
    }
    echo(SIZE_HEADER)
    for n in sizes:
        n_steps = steps if steps is not None or sim_time is not None else default_steps(n, budget)
        row = run_size(n, steps=n_steps, sim_time=sim_time, overland=overland)
        gc.collect()
        record["sizes"].append(row)
        echo(size_line(row))
    n_prof = profile_size(sizes)
    record["profile"] = stage_profile(
        n_prof, default_steps(n_prof, budget if quick else PROFILE_CELL_UPDATES),
        bandwidth_bytes=2**20 if quick else REFERENCE_BYTES)
    record["fusion_ceiling"] = fusion_ceiling(
        n_prof, budget if quick else PROFILE_CELL_UPDATES, repeats=1 if quick else CEILING_REPEATS)
    record["compile"] = None if quick else compile_times(threads)
    record["loadavg"]["end"] = os.getloadavg()[0]
    record["machine"] = machine_info()
    record["source"] = source_revision()
    record["bars"] = evaluate_bars(record)
    return record


def _int_at_least(lo, what):
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} must be an integer, got {text!r}") from None
        if value < lo:
            raise argparse.ArgumentTypeError(f"{what} must be >= {lo}, got {value}")
        return value
    return parse


def _positive_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"simulated time must be a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"simulated time must be > 0 and finite, got {value}")
    return value


def _threads(text):
    import numba

    value = _int_at_least(1, "thread count")(text)
    if value > numba.config.NUMBA_NUM_THREADS:
        raise argparse.ArgumentTypeError(
            f"thread count must be <= NUMBA_NUM_THREADS = {numba.config.NUMBA_NUM_THREADS}, got {value}")
    return value


def build_parser(prog=None):
    """The command-line options of ``main``."""
    p = argparse.ArgumentParser(
        prog=prog, description="Benchmark the cSPH-TVD core on a circular dam break against "
                               "Landlab's OverlandFlow.")
    p.add_argument("--sizes", nargs="+", type=_int_at_least(MIN_SIZE, "each size N"),
                   help=f"grid sizes N (N x N cells); default {' '.join(map(str, DEFAULT_SIZES))} "
                        f"({' '.join(map(str, QUICK_SIZES))} with --quick)")
    work = p.add_mutually_exclusive_group()
    work.add_argument("--steps", type=_int_at_least(1, "the step count"),
                      help=f"timed steps per size; default {CELL_UPDATES_PER_SIZE} cell updates "
                           f"per size, at least {MIN_STEPS} steps")
    work.add_argument("--sim-time", type=_positive_float,
                      help="simulated seconds per size instead of a step count")
    p.add_argument("--threads", type=_threads, help="numba threads (numba.set_num_threads)")
    p.add_argument("--passive-wait", action="store_true",
                   help="idle OpenMP threads sleep instead of spinning (bmi_cspk.tune(); faster on a "
                        "busy host with few cores)")
    p.add_argument("--no-overland", action="store_true",
                   help="skip Landlab's OverlandFlow comparison")
    p.add_argument("--output", type=Path, default=Path("."),
                   help=f"directory for {JSON_NAME} and {PNG_NAME} (created if missing)")
    p.add_argument("--quick", action="store_true",
                   help="tiny sizes and work, no compile timing (a smoke test)")
    return p


def main(argv=None, prog=None):
    """Run the benchmark from command-line arguments; returns the exit status."""
    args = build_parser(prog).parse_args(argv)
    if args.passive_wait:
        tune("PASSIVE")
    sizes = args.sizes or (QUICK_SIZES if args.quick else DEFAULT_SIZES)
    record = run_benchmark(sizes, steps=args.steps, sim_time=args.sim_time, threads=args.threads,
                           overland=not args.no_overland, quick=args.quick,
                           echo=lambda line: print(line, flush=True))
    args.output.mkdir(parents=True, exist_ok=True)
    json_path, png_path = args.output / JSON_NAME, args.output / PNG_NAME
    json_path.write_text(json.dumps(record, indent=1) + "\n")
    plot(record, png_path)
    print(format_report(record, table=False))
    print(f"Wrote {json_path} and {png_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(prog="python -m bmi_cspk.bench"))
