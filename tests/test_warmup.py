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


def test_nothing_to_compile_starts_no_helper(monkeypatch):
    warmup.compile_step_kernels(OPTIONS)  # compiled or loaded: in memory from now on

    def no_process(*args, **kwargs):
        raise AssertionError("a helper process was started with every kernel loaded")

    monkeypatch.setattr(subprocess, "Popen", no_process)
    warmup.compile_step_kernels(OPTIONS)


@pytest.mark.parametrize("cpus", [1, 2])
def test_one_cpu_compiles_alone(monkeypatch, cpus):
    started = []
    monkeypatch.setattr(warmup, "_cpus", lambda: cpus)
    monkeypatch.setattr(warmup, "_HelperOnFirstCompile",
                        lambda options: started.append(options) or _NoHelper())
    warmup.compile_step_kernels(OPTIONS)
    assert started == ([] if cpus == 1 else [OPTIONS])


class _NoHelper(warmup._HelperOnFirstCompile):
    def __init__(self):
        super().__init__(OPTIONS)
        self._started = True  # as if started: the real one is never spawned


def test_the_helper_command_runs_this_module_with_the_options():
    command = warmup.helper_command(OPTIONS)
    assert command[:3] == [sys.executable, "-m", "bmi_cspk.warmup"]
    assert json.loads(command[3]) == OPTIONS
