"""A first run's compile, split with a helper process (``bmi_cspk.warmup``)."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

from bmi_cspk import warmup

OPTIONS = {"dx": 5.0, "boundaries": "open", "manning_n": 0.03}
HELPERS_KERNELS = ("lagrangian_corrector", "positivity_factors", "limit_mass_fluxes", "apply_fluxes")
OWN_KERNELS = ("load_tile", "lagrangian_predictor", "midpoint_state")

# A fresh interpreter with an empty numba cache: compile (the helper failing
# on purpose when asked), then step a pool on relief and print what compiled
# here, what was loaded from the cache, the helper's log line and the state.
_COLD_RUN = textwrap.dedent("""
    import hashlib, json, logging, sys
    import numpy as np
    from numba.core import event
    from bmi_cspk import warmup
    from bmi_cspk.core import CsphTvd, stages

    options, fail = json.loads(sys.argv[1]), sys.argv[2] == "fail"
    if fail:
        warmup.helper_command = lambda o: [sys.executable, "-c", "import sys; sys.exit(3)"]
    lines = []
    handler = logging.Handler(logging.DEBUG)
    handler.emit = lambda record: lines.append(record.getMessage())
    logger = logging.getLogger("bmi_cspk")
    logger.addHandler(handler)
    logger.setLevel(logging.DEBUG)
    compiled = event.RecordingListener()
    with event.install_listener("numba:compile", compiled):
        warmup.compile_step_kernels(options)
    here = sorted({e.data["dispatcher"].py_func.__qualname__ for _, e in compiled.buffer if e.is_start})
    cached = sorted(name for name in dir(stages)
                    if sum(getattr(getattr(getattr(stages, name), "stats", None), "cache_hits", {}).values()))
    y, x = np.mgrid[0:16, 0:16]
    bed = 0.05 * x + 0.5 * np.sin(y / 3.0)
    depth = np.where((x - 8) ** 2 + (y - 8) ** 2 < 16, 2.0, 0.0)
    s = CsphTvd(bed, depth=depth, **options)
    for _ in range(20):
        s.step()
    digest = hashlib.sha256(b"".join(a.tobytes() for a in (s.depth, s.hu, s.hv))).hexdigest()
    print(json.dumps({"here": here, "cached": cached, "log": lines, "digest": digest}))
""")


def _cold_run(tmp_path, name, mode):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / name))
    return subprocess.Popen([sys.executable, "-c", _COLD_RUN, json.dumps(OPTIONS), mode], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _result(process):
    out, err = process.communicate(timeout=600)
    assert process.returncode == 0, err
    return json.loads(out.splitlines()[-1])


def test_a_cold_compile_shares_the_step_with_a_helper_and_a_failed_helper_costs_only_time(tmp_path):
    # both at once: each compiles into its own empty cache
    split = _cold_run(tmp_path, "split", "helper")
    alone = _cold_run(tmp_path, "alone", "fail")
    split, alone = _result(split), _result(alone)
    # the helper's half was compiled there and loaded here; this process compiled its own half
    assert set(HELPERS_KERNELS).isdisjoint(split["here"]), split["here"]
    assert set(HELPERS_KERNELS) <= set(split["cached"]), split["cached"]
    assert set(OWN_KERNELS) <= set(split["here"])
    assert not any("helper" in line for line in split["log"]), split["log"]
    # a helper that fails: said why, and this process compiled everything
    assert any(line.startswith("the compile's helper process failed (exit status 3")
               for line in alone["log"]), alone["log"]
    assert set(HELPERS_KERNELS + OWN_KERNELS) <= set(alone["here"])
    assert alone["cached"] == []
    # the code the helper compiled steps the state bit for bit as this process's own
    assert split["digest"] == alone["digest"]


# Which parallel kernels a half compiles from an empty cache, past the small
# grid's construction (which this process has done, and cached, before the
# helper starts).
_HALF = textwrap.dedent("""
    import json, sys
    from numba.core import event
    from bmi_cspk import warmup

    options, half = json.loads(sys.argv[1]), sys.argv[2]
    constructed = event.RecordingListener()
    with event.install_listener("numba:compile", constructed):
        warmup.small_solver(options)
    compiled = event.RecordingListener()
    with event.install_listener("numba:compile", compiled):
        if half == "helper":
            warmup.compile_helper_half(options)
        else:
            warmup.compile_own_half(warmup.small_solver(options))
    def parallel(recording):
        return {e.data["dispatcher"].py_func.__qualname__ for _, e in recording.buffer
                if e.is_start and e.data["dispatcher"].targetoptions.get("parallel")}
    print(json.dumps(sorted(parallel(compiled) - parallel(constructed))))
""")


def test_the_two_halves_never_compile_one_parallel_kernel_at_once(tmp_path):
    # numba's cache of a parallel kernel is two files tied by an id new in each
    # compilation; two processes writing them at once can leave a mismatched
    # pair that crashes the process loading it (numba/numba#10128)
    running = {half: subprocess.Popen([sys.executable, "-c", _HALF, json.dumps(OPTIONS), half],
                                      env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / half)),
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
               for half in ("helper", "this")}
    halves = {}
    for half, process in running.items():
        out, err = process.communicate(timeout=600)
        assert process.returncode == 0, err[-4000:]
        halves[half] = set(json.loads(out.splitlines()[-1]))
    assert set(HELPERS_KERNELS) <= halves["helper"] and set(OWN_KERNELS) <= halves["this"]
    assert halves["helper"].isdisjoint(halves["this"]), halves


def test_nothing_to_compile_starts_no_helper(monkeypatch):
    warmup.compile_step_kernels(OPTIONS)  # compiled or loaded: in memory from now on

    def no_process(*args, **kwargs):
        raise AssertionError("a helper process was started with every kernel loaded")

    monkeypatch.setattr(subprocess, "Popen", no_process)
    warmup.compile_step_kernels(OPTIONS)


@pytest.mark.parametrize("cpus, frozen", [(1, False), (2, False), (2, True)])
def test_one_cpu_or_a_frozen_application_compiles_alone(monkeypatch, cpus, frozen):
    started = []
    monkeypatch.setattr(warmup, "_cpus", lambda: cpus)
    if frozen:  # as PyInstaller sets it: sys.executable is the application
        monkeypatch.setattr(sys, "frozen", True, raising=False)
    monkeypatch.setattr(warmup, "_HelperOnFirstCompile",
                        lambda options: started.append(options) or _NoHelper())
    warmup.compile_step_kernels(OPTIONS)
    assert started == ([] if cpus == 1 or frozen else [OPTIONS])


class _NoHelper(warmup._HelperOnFirstCompile):
    def __init__(self):
        super().__init__(OPTIONS)
        self._started = True  # as if started: the real one is never spawned


def test_the_helper_command_runs_this_module_with_the_options():
    command = warmup.helper_command(OPTIONS)
    assert command[:3] == [sys.executable, "-m", "bmi_cspk.warmup"]
    assert json.loads(command[3]) == OPTIONS


def _mixed_solver():
    """A solver whose kernels few others use: the MC limiter with HLLC, Chezy
    friction, Coriolis, viscosity, the summed step rule, and four kinds of side."""
    import numpy as np

    from bmi_cspk.core import CsphTvd

    bed = np.add.outer(np.linspace(0.0, 0.2, 6), np.linspace(0.3, 0.0, 9))
    return CsphTvd(bed, 2.0, 1.5, depth=np.full(bed.shape, 0.5), chezy=40.0, coriolis=1e-4,
                   viscosity=0.01, courant_rule="sum", limiter="mc", riemann="hllc",
                   boundaries={"west": {"discharge": 0.2}, "east": "open", "north": {"depth": 0.5},
                               "south": "wall"})


def test_solver_options_give_a_small_solver_of_the_same_kinds():
    s = _mixed_solver()
    options = warmup.solver_options(s)
    assert json.loads(json.dumps(options)) == options
    small = warmup.small_solver(options)
    assert small.boundaries == s.boundaries
    for name in ("dx", "dy", "courant_rule", "limiter", "riemann", "gravity", "coriolis", "viscosity",
                 "dry_depth", "_fric_kind"):
        assert getattr(small, name) == getattr(s, name), name


_RUN_AFTER_COMPILE_FOR = textwrap.dedent("""
    import json, sys
    from numba.core import event
    sys.path.insert(0, sys.argv[1])
    from test_warmup import _mixed_solver
    from bmi_cspk import warmup

    s = _mixed_solver()
    seconds = warmup.compile_for(s)
    compiled = event.RecordingListener()
    with event.install_listener("numba:compile", compiled):
        for _ in range(3):
            s.step()
    print(json.dumps({"seconds": seconds, "after": sorted(
        {e.data["dispatcher"].py_func.__qualname__ for _, e in compiled.buffer if e.is_start})}))
""")


def test_a_solver_steps_without_compiling_after_compile_for(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    done = subprocess.run([sys.executable, "-c", _RUN_AFTER_COMPILE_FOR, os.path.dirname(__file__)],
                          env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-4000:]
    out = json.loads(done.stdout.splitlines()[-1])
    assert out["seconds"] > 1.0  # an empty cache: it compiled
    assert out["after"] == [], out


def test_cspk_run_compiles_ahead_of_its_serial_run(tmp_path, monkeypatch):
    import numpy as np

    from bmi_cspk import run
    from bmi_cspk.io import dem_from_array, write_geotiff

    seen = []
    monkeypatch.setattr(run, "compile_for", lambda solver: seen.append(solver.n_steps) or 0.0)
    bed = np.zeros((4, 5))
    write_geotiff(tmp_path / "bed.tif", bed, dem_from_array(bed, 1.0, 1.0, x0=0.5, y0=0.5))
    (tmp_path / "run.yaml").write_text("dem: bed.tif\ninitial: {depth: 0.1}\nend_time: 1.0\n"
                                       "output: {maps: []}\n", encoding="utf-8")
    simulation, _ = run.run_config(tmp_path / "run.yaml", progress=False)
    assert seen == [0] and simulation.solver.n_steps > 0  # once, before the first step


def test_options_a_small_grid_cannot_take_compile_in_the_first_step(monkeypatch):
    s = _mixed_solver()
    monkeypatch.setattr(warmup, "solver_options", lambda solver: {"dx": -1.0})
    assert warmup.compile_for(s) == 0.0
