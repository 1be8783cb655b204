"""Compile the kernels of a step in two processes at once: a first run's wait.

numba compiles one function at a time in a process (under its compiler
lock), and a step's kernels and their helpers, about seventy functions, take
about 20 s to compile on one core of an Intel Xeon (numba 0.68.1; twice that
on the AMD EPYC of issue 15). Two compilations in two processes run side by
side on two cores without slowing each other (20.1 and 20.3 s, measured
together, against 20.2 alone). So :func:`compile_step_kernels` splits a step:

* this process runs the load, the predictor and stage 2 (the midpoint state
  and the face fluxes) of one step on a small grid, which compiles their
  kernels;
* at its first compilation it starts a helper process (``python -m
  bmi_cspk.warmup OPTIONS``), which runs the corrector and the update (22)
  on a small grid of its own;
* both save what they compile in numba's on-disk cache; this process waits
  for the helper and then takes a whole step, loading the helper's half from
  that cache.

The two halves share small serial helpers, which both may compile and write
to the cache at once: numba writes each file whole and then renames it, and
both write the same entries. They share no parallel kernel (tested): numba
caches one in two files tied by an id new in each compilation, and two
processes writing them at once can leave a mismatched pair that crashes the
process loading it (numba/numba#10128). The one parallel kernel both call,
the volume's ``open_water_rows`` in the solver's constructor, this process
compiles before it starts the helper, which then loads it.

Nothing of the helper's is shared but the cache: a kernel loaded from it is
the code the helper compiled, the same as this process would compile (numba
keys the cache on the source, the signature and the CPU it compiles for, and
the helper inherits the environment). When all the kernels are cached,
nothing compiles, no helper starts, and the call takes a fraction of a
second. A helper that cannot start or fails costs nothing but time: what it
did not cache, the whole step compiles here (a ``DEBUG`` line on the
``bmi_cspk`` logger says why).

``cspk demo`` calls it with the demo's options before its run, and ``cspk
run`` (serial; under ``mpiexec`` every rank compiles in its first step)
through :func:`compile_for`, with the options of the run's own solver
(:func:`solver_options`); both say so while a compile lasts
(:func:`announced_compile`). A Landlab or BMI user can call
``compile_for(solver)`` the same way before the first step.
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numba.core import event

from bmi_cspk.core import CsphTvd, stages

logger = logging.getLogger("bmi_cspk")

#: The longest wait for the helper [s]: it compiles in about half the time of
#: one process compiling all, tens of seconds on a slow host.
HELPER_TIMEOUT_S = 600.0
#: A wait for the kernels longer than this [s] is a compile, and
#: ``announced_compile`` says so: loading all of them from numba's cache takes
#: well under a second.
COMPILE_NOTICE_S = 1.0


def small_solver(options: dict) -> CsphTvd:
    """A 4 x 4 pool with water on the move under ``options`` (keyword
    arguments of ``CsphTvd`` other than the bed and the depth). Kernels are
    compiled for the arrays' types, not their sizes: a step of it compiles
    what a step of any grid under these options calls."""
    depth = np.full((4, 4), 1.0)
    depth[1:3, 1:3] = 2.0
    return CsphTvd(np.zeros((4, 4)), depth=depth, **options)


def compile_own_half(solver: CsphTvd) -> None:
    """This process's half: the load, the predictor (14)-(16) and stage 2 of
    one step of ``solver`` (a ``small_solver``), without the update, so its
    state stays as it was."""
    solver._load()
    tau = solver._stable_dt()
    inputs = solver._substep_inputs()
    solver._predict(tau, *inputs)
    solver._transport()


def compile_helper_half(options: dict) -> None:
    """The helper's half: the corrector (17)-(20) and the update (22) of one
    step of ``small_solver(options)``, from its start (an all-zero tile)."""
    solver = small_solver(options)
    tau = 0.01
    solver._correct(tau, *solver._substep_inputs())
    solver._update(tau, 0.0)


def compile_step_kernels(options: dict, *, helper: bool = True) -> None:
    """Compile, or load from numba's cache, every kernel a step under
    ``options`` (JSON-serialisable keyword arguments of ``CsphTvd``: numbers,
    strings, lists and dicts) calls, and leave them loaded in this process.

    With ``helper``, more than one CPU for this process and a Python
    interpreter to start (not a frozen application, whose executable is the
    application), a cold cache's compile is split with a helper process
    (module docstring).
    """
    # constructed before the helper can start: its parallel kernel is then
    # cached when the helper's constructor calls it (module docstring)
    solver = small_solver(options)
    alone = _cpus() < 2 or getattr(sys, "frozen", False)
    spawn = None if alone or not helper else _HelperOnFirstCompile(options)
    if spawn is None:
        solver.step()
        return
    try:
        with event.install_listener("numba:compile", spawn):
            compile_own_half(solver)
        spawn.wait()
    finally:
        spawn.stop()
    solver.step()


def solver_options(solver: CsphTvd) -> dict:
    """The options of a ``small_solver`` whose step calls the kernels that a
    step of ``solver`` calls: its scalar options (cell sizes, step, limiter,
    Riemann solver, gravity, Coriolis, viscosity, dry depth), its friction law
    and the specs of its four sides (JSON-serialisable). Not its segments,
    which are placed along sides longer than a small grid's, nor its
    infiltration law: what they add compiles in the first step of ``solver``
    itself."""
    sides = {side: spec for side, spec in solver.boundaries.items() if side != "segments"}
    friction = ({"chezy": float(solver.chezy.max()) or 1.0} if solver.chezy is not None
                else {"manning_n": 0.03})
    return {**solver._scalar_options(), "boundaries": sides, **friction}


def compile_for(solver: CsphTvd) -> float:
    """``compile_step_kernels(solver_options(solver))``, announced
    (``announced_compile``): what a run driver calls before stepping
    ``solver``. Returns the seconds it took. Options that a small grid
    cannot take (``ValueError``) compile nothing here: the first step of
    ``solver`` then compiles its kernels."""
    options = solver_options(solver)
    try:
        return announced_compile(lambda: compile_step_kernels(options))
    except ValueError as error:  # from the small grid's constructor
        logger.debug("no compile ahead of the run (%s): the first step compiles", error)
        return 0.0


def announced_compile(work: Callable[[], None], notice_after: float = COMPILE_NOTICE_S) -> float:
    """Run ``work``, the compile (or cache load) of kernels, and return the
    seconds it took. A wait longer than ``notice_after`` is a first run's
    compile: a line on the ``bmi_cspk`` logger says so while it lasts, with
    the folder of numba's cache, and a second one how long it took."""
    shown = threading.Event()

    def notice() -> None:
        shown.set()
        # (a dispatcher's stats name the folder of its cache files)
        where = getattr(getattr(stages.lagrangian_corrector, "stats", None), "cache_path", None)
        logger.info("compiling the numerical kernels (first run only: 10-40 s%s) ...",
                    f"; cached in {where}" if where else "")

    timer = threading.Timer(notice_after, notice)
    timer.daemon = True
    start = time.perf_counter()
    timer.start()
    try:
        work()
    finally:
        timer.cancel()
        timer.join()
    elapsed = time.perf_counter() - start
    if shown.is_set():
        logger.info("kernels compiled in %.1f s", elapsed)
    return elapsed


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def helper_command(options: dict) -> list[str]:
    """The helper process's command line."""
    return [sys.executable, "-m", "bmi_cspk.warmup", json.dumps(options)]


class _HelperOnFirstCompile(event.Listener):
    """Starts the helper at the first compilation it hears of (none: all
    cached), and waits for it."""

    def __init__(self, options):
        self._options = options
        self._process = None
        self._started = False
        # a file, not a pipe: a helper with more to say than a pipe holds
        # would wait for this process to read it
        self._stderr = None

    def on_start(self, ev):
        if self._started:
            return
        self._started = True
        # the helper imports this package as this process does, installed or not
        root = str(Path(__file__).resolve().parent.parent)
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
        try:
            self._stderr = tempfile.TemporaryFile()
            self._process = subprocess.Popen(helper_command(self._options), env=env,
                                             stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                             stderr=self._stderr)
        except OSError as error:  # inside numba's compilation: never raise from here
            logger.debug("no helper process for the compile (%s): compiling here", error)

    def on_end(self, ev):
        pass

    def wait(self):
        if self._process is None:
            return
        try:
            self._process.wait(timeout=HELPER_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            logger.debug("the compile's helper process ran over %g s: compiling the rest here",
                         HELPER_TIMEOUT_S)
            return
        if self._process.returncode != 0:
            self._stderr.seek(0)
            err = self._stderr.read()
            tail = err.decode(errors="replace").strip().splitlines()[-1:] or ["no message"]
            logger.debug("the compile's helper process failed (exit status %d: %s): compiling "
                         "the rest here", self._process.returncode, tail[0])

    def stop(self):
        """Ends a helper still running (this process failed or was interrupted)."""
        if self._process is not None and self._process.poll() is None:
            self._process.kill()
            self._process.wait()
        if self._stderr is not None:
            self._stderr.close()


if __name__ == "__main__":
    compile_helper_half(json.loads(sys.argv[1]))
