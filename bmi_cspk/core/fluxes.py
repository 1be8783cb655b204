"""Stage 2 of cSPH-TVD: the Eulerian face fluxes, eq. (21)-(24).

MUSCL reconstruction (23)-(24) of the midpoint state about the displaced
particle centres, the paper's virtual-particle rule at walls and waterfalls,
the hydrostatic reconstruction of the face depths and a Riemann solver
(``riemann``) with a slope limiter (``limiters``). Works on padded tiles
(``boundaries.G`` ghost cells) as every stage kernel does.

The face loop is compiled once per (limiter, Riemann solver) pair, with only
that limiter and solver in it and every helper inlined, so that LLVM
vectorises it (AVX2/AVX-512: 55 -> 10 ns per cell and direction on one core
at 512^2, bitwise the same fluxes as the scalar loop).
"""

import functools

from numba import njit, prange

from .boundaries import G
from .limiters import limited_slope, minmod
from .riemann import riemann_flux
from .sph import REAL, WATERFALL, classify_neighbour

# The helpers of the face loop, inlined into it by LLVM whatever their size
# (``forceinline``); a loop body with a call left in it does not vectorise.
# numba's own IR inlining (``inline="always"``) gives the same loop at several
# times the compile time. Not cached by themselves: they only ever run inside
# the cached kernel. Selects only, no branches; ``error_model="numpy"`` lets a
# masked-out division by zero give inf instead of raising.
INLINED = dict(error_model="numpy", forceinline=True)


@njit(**INLINED)
def _neighbour(eta_c, un_c, ut_c, b_c, d_c, closed_k, eta_k, un_k, ut_k, b_k, d_k, sgn, h):
    """A neighbour as the reconstruction sees it: itself, or the virtual
    particle of the paper's rule (walls and waterfalls reflect the cell's own
    velocity and sit at the fixed spacing). ``sgn`` is +1 for the neighbour
    ahead, -1 behind. Returns ``(eta, u_n, u_t, 1 / distance, is_real)``."""
    kind = classify_neighbour(eta_c, b_c, eta_k, b_k, closed_k)
    real = kind == REAL
    eta = eta_k if real else (b_c if kind == WATERFALL else eta_c)
    inv_dist = 1.0 / (h + sgn * (d_k - d_c)) if real else 1.0 / h
    return eta, (un_k if real else un_c), (ut_k if real else ut_c), inv_dist, real


@njit(**INLINED)
def _reconstruct(sgn, eta_c, un_c, ut_c, b_c, d_c, closed_p, eta_p, un_p, ut_p, b_p, d_p,
                 closed_q, eta_q, un_q, ut_q, b_q, d_q, h, limiter):
    """Values (23)-(24) of cell c on one face normal to the axis (``sgn`` +1:
    the face towards neighbour p, -1: towards q), reconstructed about its
    displaced particle centre ``x0 + d_c``. Returns ``(eta, u_n, u_t, b)``.

    The bed does not move with the particles: its minmod slope is taken over
    the fixed centres and its face value at the fixed face, and only between
    real neighbours. On a smooth slope both sides of a face then see the same
    bed, so the hydrostatic reconstruction costs no O(h) depth there
    (cell-constant beds make it first order); at a step, a wall or a waterfall
    the bed stays the cell's, as the Lagrangian stage's virtual particles see it.
    """
    e_p, u_p, t_p, inv_p, real_p = _neighbour(eta_c, un_c, ut_c, b_c, d_c, closed_p, eta_p,
                                              un_p, ut_p, b_p, d_p, 1.0, h)
    e_q, u_q, t_q, inv_q, real_q = _neighbour(eta_c, un_c, ut_c, b_c, d_c, closed_q, eta_q,
                                              un_q, ut_q, b_q, d_q, -1.0, h)
    s_eta = limited_slope((e_p - eta_c) * inv_p, (eta_c - e_q) * inv_q, limiter)
    s_un = limited_slope((u_p - un_c) * inv_p, (un_c - u_q) * inv_q, limiter)
    s_ut = limited_slope((t_p - ut_c) * inv_p, (ut_c - t_q) * inv_q, limiter)
    half_db = 0.5 * minmod(b_p - b_c, b_c - b_q) if (real_p and real_q) else 0.0
    # face minus displaced centre, 0.5 (h - d_c) ahead and -0.5 (h + d_c) behind, bit for bit
    arm = sgn * 0.5 * (h - sgn * d_c)
    b_face = b_c + sgn * half_db
    return eta_c + arm * s_eta, un_c + arm * s_un, ut_c + arm * s_ut, b_face


@njit(**INLINED)
def _face(e_q, n_q, t_q, b_q, c_q, d_q, e_l, n_l, t_l, b_l, c_l, d_l,
          e_r, n_r, t_r, b_r, c_r, d_r, e_p, n_p, t_p, b_p, c_p, d_p, h, limiter, riemann, g):
    """Flux through the face between cells l and r (q behind l, p ahead of r):
    MUSCL values of both, hydrostatic reconstruction against the higher of
    the two face beds, the Riemann solver. Returns ``(f_h, f_un, f_ut)``."""
    eta_l, un_l, ut_l, bf_l = _reconstruct(1.0, e_l, n_l, t_l, b_l, d_l, c_r, e_r, n_r, t_r,
                                           b_r, d_r, c_q, e_q, n_q, t_q, b_q, d_q, h, limiter)
    eta_r, un_r, ut_r, bf_r = _reconstruct(-1.0, e_r, n_r, t_r, b_r, d_r, c_p, e_p, n_p, t_p,
                                           b_p, d_p, c_l, e_l, n_l, t_l, b_l, d_l, h, limiter)
    b_face = max(bf_l, bf_r)
    f_h, f_un, f_ut = riemann_flux(riemann, max(0.0, eta_l - b_face), un_l, ut_l,
                                   max(0.0, eta_r - b_face), un_r, ut_r, g)
    shut = c_l or c_r  # a face touching a closed cell carries nothing
    return (0.0 if shut else f_h), (0.0 if shut else f_un), (0.0 if shut else f_ut)


@njit(inline="always")  # cheaper to copy in than to compile on its own
def _tile_rows(eta_m, un_m, ut_m, bp, closed, disp, j, i):
    """Views of row ``j`` of the six tiles, from column ``i`` on."""
    return eta_m[j, i:], un_m[j, i:], ut_m[j, i:], bp[j, i:], closed[j, i:], disp[j, i:]


@njit(error_model="numpy")
def _row_fluxes(axis, a, eta_m, u_m, v_m, bp, closed, disp, h, limiter, riemann, g, flux):
    """Fluxes through the faces of row ``a`` of ``flux`` (see ``face_fluxes``).

    Both directions loop along a row of faces over contiguous memory: four
    rows of cells (q, l, r, p) for y faces, one row read at four offsets for
    x faces. Compiled for the literal codes ``limiter`` and ``riemann``.
    """
    dj, di = axis, 1 - axis  # from a cell to its neighbour across the face
    un_m, ut_m = (u_m, v_m) if axis == 0 else (v_m, u_m)
    j, i = G + a, G  # cell r of the first face; l and q behind it, p ahead
    e_q, n_q, t_q, b_q, c_q, d_q = _tile_rows(eta_m, un_m, ut_m, bp, closed, disp,
                                              j - 2 * dj, i - 2 * di)
    e_l, n_l, t_l, b_l, c_l, d_l = _tile_rows(eta_m, un_m, ut_m, bp, closed, disp, j - dj, i - di)
    e_r, n_r, t_r, b_r, c_r, d_r = _tile_rows(eta_m, un_m, ut_m, bp, closed, disp, j, i)
    e_p, n_p, t_p, b_p, c_p, d_p = _tile_rows(eta_m, un_m, ut_m, bp, closed, disp, j + dj, i + di)
    f_h, f_un, f_ut = flux[0, a], flux[1 + axis, a], flux[2 - axis, a]
    for f in range(flux.shape[2]):
        f_h[f], f_un[f], f_ut[f] = _face(
            e_q[f], n_q[f], t_q[f], b_q[f], c_q[f], d_q[f], e_l[f], n_l[f], t_l[f], b_l[f], c_l[f],
            d_l[f], e_r[f], n_r[f], t_r[f], b_r[f], c_r[f], d_r[f], e_p[f], n_p[f], t_p[f], b_p[f],
            c_p[f], d_p[f], h, limiter, riemann, g)


def face_fluxes(axis, eta_m, u_m, v_m, bp, closed, disp, h, limiter, riemann, g, flux):
    """Advective fluxes through the faces normal to ``axis`` (0: x, 1: y),
    with the limiter and the Riemann solver of codes ``limiter`` and
    ``riemann`` (``limiters.LIMITERS``, ``riemann.RIEMANN_SOLVERS``).

    ``flux`` is ``(3, ny, nx + 1)`` for x faces and ``(3, ny + 1, nx)`` for y
    faces; components are (mass, x momentum, y momentum) per unit width, face
    0 being the west (south) boundary.
    """
    _face_flux_kernel(limiter, riemann)(axis, eta_m, u_m, v_m, bp, closed, disp, h, g, flux)


@functools.cache
def _face_flux_kernel(limiter, riemann):
    """The parallel face loop compiled for one limiter and one Riemann solver.

    The codes are constants of the closure, which numba types as literals:
    ``_row_fluxes`` and its helpers are compiled for them, so that
    ``limited_slope`` and ``riemann_flux`` resolve to the chosen functions
    while typing and nothing else is compiled. (Closing over the jitted
    functions themselves would defeat the on-disk cache: numba keys a
    closure's cache entry on its pickled cells, and a jitted function pickles
    with an id new in every process.)
    """
    @njit(parallel=True, cache=True)
    def kernel(axis, eta_m, u_m, v_m, bp, closed, disp, h, g, flux):
        # prange(0, n), not prange(n): keeps the row index signed as typed, so
        # that _row_fluxes is compiled once, not again for an unsigned index
        for a in prange(0, flux.shape[1]):
            _row_fluxes(axis, a, eta_m, u_m, v_m, bp, closed, disp, h, limiter, riemann, g, flux)

    return kernel
