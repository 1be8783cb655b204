"""Slope limiters for the MUSCL reconstruction (23)-(24).

Each limiter takes the forward and backward slopes ``a`` and ``b`` of a cell and
returns the limited slope. ``minmod`` is the paper's choice (25); van Leer, MC
and superbee are the usual TVD alternatives. ``limited_slope`` dispatches on an
integer code, which compiled code must give as a compile-time constant.
"""

from numba import njit, types
from numba.core.errors import TypingError
from numba.extending import overload

LIMITERS = {"minmod": 0, "vanleer": 1, "van_leer": 1, "mc": 2, "superbee": 3}

# Written without branches (selects only), so that the face loops vectorise
# once LLVM has inlined them (``forceinline``: always, whatever their size);
# ``error_model="numpy"`` lets a masked-out division by zero produce inf
# instead of raising.
FAST = dict(cache=True, error_model="numpy", forceinline=True)


@njit(**FAST)
def minmod(a, b):
    """Eq. (25): ``(sign a + sign b) / 2 * min(|a|, |b|)``."""
    return max(0.0, min(a, b)) + min(0.0, max(a, b))


@njit(**FAST)
def van_leer(a, b):
    """Van Leer's harmonic limiter ``2ab / (a + b)`` where a, b share a sign."""
    p = a * b
    q = 2.0 * p / (a + b)
    return q if p > 0.0 else 0.0


@njit(**FAST)
def monotonized_central(a, b):
    """MC limiter: ``minmod(2a, 2b, (a + b) / 2)``."""
    return minmod(minmod(2.0 * a, 2.0 * b), 0.5 * (a + b))


@njit(**FAST)
def superbee(a, b):
    """Roe's superbee: the larger of ``minmod(2a, b)`` and ``minmod(a, 2b)``."""
    s1 = minmod(2.0 * a, b)
    s2 = minmod(a, 2.0 * b)
    return s1 if abs(s1) > abs(s2) else s2


# In the order of the codes of ``LIMITERS``.
_BY_CODE = (minmod, van_leer, monotonized_central, superbee)


def limited_slope(a, b, kind):
    """Apply the limiter with integer code ``kind`` (see ``LIMITERS``).

    Compiled code must pass ``kind`` as a compile-time constant (a numba
    integer literal, as the face-flux kernel does): only that limiter is then
    typed and compiled, and no dispatch is left in the loop.
    """
    return _BY_CODE[kind](a, b)


@overload(limited_slope, inline="always")
def _limited_slope_jit(a, b, kind):
    """How compiled code calls ``limited_slope``: the limiter of the literal
    code, inlined (typed IR), so that the dispatch costs nothing."""
    if not isinstance(kind, types.IntegerLiteral):
        raise TypingError(f"limited_slope: the limiter code must be a compile-time constant, "
                          f"got {kind}")
    limiter = _BY_CODE[kind.literal_value]
    return lambda a, b, kind: limiter(a, b)
