"""Pure numerics of the cSPH-TVD scheme: numpy and numba only."""

import os

# numba's OpenMP threads spin between parallel regions by default. On a
# machine with as few cores as 2 any other busy process then stalls every
# region (the demo ran 10x slower than on one thread, measured); passive
# waiting costs microseconds per region. Set before libgomp is first loaded;
# a value the user chose is kept.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import llvmlite.binding  # noqa: E402

# LLVM's partial redundancy elimination of loads in loops (GVN load-PRE) turns
# the reads of neighbouring cells -- a[i] in one iteration is a[i - 1 + 1] in
# the next -- into values carried from one iteration to the next, a recurrence
# the loop vectoriser then rejects: the sub-step kernels stay scalar, 2-5x
# slower (measured: with the option off the predictor's loop vectorises, with
# it on it does not). Turned off for the whole process before any kernel is
# compiled; other numba code loses at most that one optimisation.
llvmlite.binding.set_option("bmi_cspk", "-enable-load-in-loop-pre=0")

from .solver import CsphTvd  # noqa: E402

__all__ = ["CsphTvd"]
