"""How the sweeping kernels are compiled: numba's ``njit`` with one LLVM
setting of their own, scoped to their compilation.

LLVM's GVN pass, by default, carries a load of one loop iteration over to the
next where the next one loads the same element (``a[i + 1]`` now is ``a[i]``
next time): "load PRE in loops". In the corrector's cell loop, whose 3x3
block reads the closed mask and the tiles at neighbouring columns, that left
loop-carried values the loop vectoriser cannot handle ("value that could not
be identified as reduction is used outside the loop"), and the loop stayed
scalar: 73 packed ymm arithmetic instructions against 2074 with the setting
off (numba 0.68.1 / llvmlite 0.50, Intel Xeon compiled for rocketlake), and 59.6
against 19.5 ns per cell (N = 1024, 2 threads; README, Performance).

An LLVM option is a setting of the whole process, and the process is shared
with Landlab components and the user's own numba kernels, so it is set only
while one of these kernels compiles, with numba's compiler lock held (no
other thread compiles meanwhile), and set back to LLVM's default afterwards.
A kernel loaded from numba's on-disk cache was compiled that way too. Nothing
is set on import, and nothing outlives the compilation.
"""

import functools

import llvmlite.binding as llvm
from numba import njit
from numba.core.compiler_lock import global_compiler_lock

# (the kernels' value, LLVM's default)
LOOP_LOAD_PRE = ("-enable-load-in-loop-pre=0", "-enable-load-in-loop-pre=1")


def sweep_kernel(**options):
    """``numba.njit(**options)``, whose compilations run with
    ``LOOP_LOAD_PRE`` off (module docstring)."""
    def decorate(function):
        dispatcher = njit(**options)(function)
        # Dispatcher.compile is where every compilation of a signature goes:
        # a first call, an explicit compile, a call from another kernel
        dispatcher.compile = _without_loop_load_pre(dispatcher.compile)
        return dispatcher
    return decorate


def _without_loop_load_pre(compile_signature):
    @functools.wraps(compile_signature)
    def compile_without_loop_load_pre(sig):
        with global_compiler_lock:
            llvm.set_option("", LOOP_LOAD_PRE[0])
            try:
                return compile_signature(sig)
            finally:
                llvm.set_option("", LOOP_LOAD_PRE[1])
    return compile_without_loop_load_pre
