"""Importing and running the package changes nothing for the rest of the process.

``bmi_cspk`` shares its Python process with Landlab components and users' own
numba kernels, so neither importing it nor stepping a solver may leave an LLVM
command-line option changed (it would change how every later numba kernel
compiles) or set an environment variable such as ``OMP_WAIT_POLICY`` (libgomp
reads it when it loads, for every OpenMP region of the process). The one LLVM
option the sweeping kernels compile with (``core.compiling``) is set only while
they compile, under numba's compiler lock, and set back to LLVM's default.
Each check runs in a fresh interpreter, where nothing has been imported or
compiled yet.
"""

import json
import os
import subprocess
import sys

import pytest

# numba is imported first: it sets an LLVM option of its own on import where
# Intel's SVML is installed. Every later call of ``set_option`` is recorded,
# with whether this thread then held numba's compiler lock, and passed on.
_PROBE = """
import json, os, sys
import numba
import llvmlite.binding
import llvmlite.binding.options
from numba.core.compiler_lock import global_compiler_lock

calls = []
set_option = llvmlite.binding.options.set_option

def recording_set_option(name, option):
    calls.append([name, option, global_compiler_lock.is_locked()])
    set_option(name, option)

llvmlite.binding.set_option = llvmlite.binding.options.set_option = recording_set_option
environ = dict(os.environ)

import numpy as np
import bmi_cspk
import bmi_cspk.core
# above the solver's serial threshold, so that the kernels run on the thread pool
ny, nx = 128, 136
solver = bmi_cspk.CsphTvd(np.zeros((ny, nx)), 1.0, depth=np.linspace(1.0, 2.0, nx) * np.ones((ny, 1)))
solver.step()
solver.step()

{after}
added = sorted(set(os.environ) - set(environ))
changed = sorted(k for k in environ if os.environ.get(k) != environ[k])
print(json.dumps({{"calls": calls, "added": added, "changed": changed, "extra": extra,
                   "layer": numba.threading_layer(), "steps": solver.n_steps}}))
"""


def _probe(after="extra = None", **env):
    environ = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    environ.update(env)
    done = subprocess.run([sys.executable, "-c", _PROBE.format(after=after)], capture_output=True,
                          text=True, timeout=600, env=environ)
    assert done.returncode == 0, done.stderr[-4000:]
    return json.loads(done.stdout.splitlines()[-1])


def test_import_and_step_leave_llvm_options_and_environment_alone():
    # two threads, so that the parallel kernels start numba's thread pool
    out = _probe(NUMBA_NUM_THREADS="2")
    assert out["steps"] == 2  # the kernels ran (compiled or loaded from the cache)
    assert out["layer"] is not None
    _assert_scoped(out["calls"])
    assert out["added"] == []
    assert out["changed"] == []


def _assert_scoped(calls):
    """Every LLVM option set was the kernels' one, set and then set back to
    LLVM's default within one compilation under numba's compiler lock."""
    from bmi_cspk.core.compiling import KERNEL_LLVM_OPTIONS

    assert calls, "no kernel compilation was seen"  # each compile (or cache load) sets them
    ours = [f"{name}={value}" for name, value, _ in KERNEL_LLVM_OPTIONS]
    defaults = [f"{name}={default}" for name, _, default in KERNEL_LLVM_OPTIONS]
    assert [option for _, option, _ in calls] == (ours + defaults) * (len(calls) // len(ours + defaults))
    assert all(locked for _, _, locked in calls)


# After bmi_cspk compiled its kernels (with an empty cache, so that they really
# compile), two user kernels, a copy of the corrector and an integer sum loop,
# compile as they do under LLVM's defaults set explicitly: the kernels'
# options are not left behind. The copies of the corrector differ from ours,
# whose cell loop is vectorised.
_USER_KERNELS = """
import re
from bmi_cspk.core import stages

def instructions(dispatcher):
    # the counts of packed double arithmetic and of all AVX instructions
    asm = "\\n".join(dispatcher.inspect_asm().values())
    return [len(re.findall(r"\\bv(?:add|sub|mul|div|max|min)pd\\s+%[yz]mm", asm)),
            len(re.findall(r"^\\s+v\\w+", asm, re.MULTILINE))]

def total(x):
    s = 0
    for i in range(x.size):
        s += x[i]
    return s

def compiled_users_kernels():
    corrector = numba.njit(parallel=True, error_model="numpy")(stages.lagrangian_corrector.py_func)
    corrector.compile(stages.lagrangian_corrector.signatures[0])
    loop = numba.njit(total)  # vectorised and interleaved by default
    loop.compile("int64(int64[::1])")
    return instructions(corrector) + instructions(loop)

after = compiled_users_kernels()
for default in ("-enable-load-in-loop-pre=1", "-force-vector-interleave=0"):  # LLVM's
    llvmlite.binding.set_option("", default)
extra = {"after": after, "defaults": compiled_users_kernels(),
         "ours": instructions(stages.lagrangian_corrector)}
"""


def test_the_kernels_llvm_options_do_not_reach_a_users_kernels(tmp_path):
    out = _probe(after=_USER_KERNELS, NUMBA_NUM_THREADS="2", NUMBA_CACHE_DIR=str(tmp_path))
    calls = out["calls"]
    # the last two calls are the test's own, setting LLVM's defaults
    _assert_scoped(calls[:-2])
    extra = out["extra"]
    assert extra["after"] == extra["defaults"], extra
    # measured: 421 packed ops in ours, 73 in the user's copy (numba 0.68.1, Xeon;
    # 395 in ours compiled for Haswell with AVX2 only)
    assert extra["ours"][0] > 4 * extra["defaults"][0], extra


# A parallel kernel starts numba's OpenMP threads; then the process sleeps and
# its CPU time (all threads) shows whether the idle threads spin or sleep.
_IDLE_CPU = """
import json, os, resource, sys, time
import bmi_cspk
{before}
import numba
import numpy as np

@numba.njit(parallel=True)
def total(a):
    s = 0.0
    for i in numba.prange(a.size):
        s += a[i]
    return s

total(np.ones(1000))

def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime

c0 = cpu()
time.sleep(0.5)
idle = cpu() - c0
{after}
print(json.dumps({{"idle_cpu_s": idle, "layer": numba.threading_layer(),
                   "policy": os.environ.get("OMP_WAIT_POLICY")}}))
"""


def _idle_cpu(before="", after=""):
    environ = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    environ["NUMBA_NUM_THREADS"] = "2"
    done = subprocess.run([sys.executable, "-c", _IDLE_CPU.format(before=before, after=after)],
                          capture_output=True, text=True, timeout=300, env=environ)
    assert done.returncode == 0, done.stderr[-4000:]
    return json.loads(done.stdout.splitlines()[-1])


def test_tune_sets_the_wait_policy_the_openmp_threads_then_use():
    active = _idle_cpu(before="bmi_cspk.tune('ACTIVE')")
    passive = _idle_cpu(before="bmi_cspk.tune()")
    if active["layer"] != "omp":
        pytest.skip(f"numba's threading layer here is {active['layer']!r}, not OpenMP")
    assert (active["policy"], passive["policy"]) == ("ACTIVE", "PASSIVE")
    # over 0.5 s of sleep: the spinning worker burns CPU (0.25-0.33 s measured on
    # a busy 2-core host), the sleeping one none
    assert active["idle_cpu_s"] > 0.05
    assert passive["idle_cpu_s"] < 0.02


def test_tune_after_the_threads_started_raises_and_changes_nothing():
    out = _idle_cpu(after="""
try:
    bmi_cspk.tune()
except RuntimeError as e:
    assert "too late" in str(e) and "before the first parallel numba kernel" in str(e), e
else:
    raise AssertionError("tune() after the threads started did not raise")
""")
    assert out["policy"] is None


def test_tune_rejects_an_unknown_policy():
    from bmi_cspk import tune

    with pytest.raises(ValueError, match="wait_policy: expected one of"):
        tune("passive")


def test_a_kernel_compiled_inside_another_keeps_the_options_for_the_outer_one(monkeypatch):
    # the inner compilation (while the outer kernel is typed) must not set LLVM's
    # defaults back before the outer kernel's own optimisation runs
    import numpy as np

    from bmi_cspk.core import compiling

    calls = []
    monkeypatch.setattr(compiling.llvm, "set_option", lambda name, option: calls.append(option))

    @compiling.sweep_kernel()
    def inner(a):
        return a[0] + 1.0

    @compiling.sweep_kernel()
    def outer(a):
        return inner(a) * 2.0

    assert outer(np.ones(3)) == 4.0
    ours = [f"{name}={value}" for name, value, _ in compiling.KERNEL_LLVM_OPTIONS]
    defaults = [f"{name}={default}" for name, _, default in compiling.KERNEL_LLVM_OPTIONS]
    assert calls == ours + defaults
