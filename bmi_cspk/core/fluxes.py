"""Stage 2 of cSPH-TVD: the Eulerian face fluxes, eq. (21)-(24).

MUSCL reconstruction (23)-(24) of the midpoint state about the displaced
particle centres, the paper's virtual-particle rule at walls and waterfalls,
the hydrostatic reconstruction of the face depths and a Riemann solver
(``riemann``) with a slope limiter (``limiters``). Works on padded tiles
(``boundaries.G`` ghost cells) as every stage kernel does.
"""

from numba import njit, prange

from .boundaries import G
from .limiters import limited_slope, minmod
from .riemann import riemann_flux
from .sph import REAL, WATERFALL, classify_neighbour


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
def _reconstruct(ahead, eta_c, un_c, ut_c, b_c, d_c, closed_p, eta_p, un_p, ut_p, b_p, d_p,
                 closed_q, eta_q, un_q, ut_q, b_q, d_q, h, limiter):
    """Values (23)-(24) of cell c on one face normal to the axis (``ahead``:
    the face towards neighbour p, else towards q), reconstructed about its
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
    arm = 0.5 * (h - d_c) if ahead else -0.5 * (h + d_c)
    b_face = b_c + half_db if ahead else b_c - half_db
    return eta_c + arm * s_eta, un_c + arm * s_un, ut_c + arm * s_ut, b_face


@njit(cache=True, error_model="numpy")
def _face(e_q, n_q, t_q, b_q, c_q, d_q, e_l, n_l, t_l, b_l, c_l, d_l,
          e_r, n_r, t_r, b_r, c_r, d_r, e_p, n_p, t_p, b_p, c_p, d_p, h, limiter, riemann, g):
    """Flux through the face between cells l and r (q behind l, p ahead of r):
    MUSCL values of both, hydrostatic reconstruction against the higher of
    the two face beds, the Riemann solver. Returns ``(f_h, f_un, f_ut)``."""
    eta_l, un_l, ut_l, bf_l = _reconstruct(True, e_l, n_l, t_l, b_l, d_l, c_r, e_r, n_r, t_r,
                                           b_r, d_r, c_q, e_q, n_q, t_q, b_q, d_q, h, limiter)
    eta_r, un_r, ut_r, bf_r = _reconstruct(False, e_r, n_r, t_r, b_r, d_r, c_p, e_p, n_p, t_p,
                                           b_p, d_p, c_l, e_l, n_l, t_l, b_l, d_l, h, limiter)
    b_face = max(bf_l, bf_r)
    f_h, f_un, f_ut = riemann_flux(riemann, max(0.0, eta_l - b_face), un_l, ut_l,
                                   max(0.0, eta_r - b_face), un_r, ut_r, g)
    shut = c_l or c_r  # a face touching a closed cell carries nothing
    return (0.0 if shut else f_h), (0.0 if shut else f_un), (0.0 if shut else f_ut)


@njit(parallel=True, cache=True, error_model="numpy")
def face_fluxes(axis, eta_m, u_m, v_m, bp, closed, disp, h, limiter, riemann, g, flux):
    """Advective fluxes through the faces normal to ``axis`` (0: x, 1: y).

    ``flux`` is ``(3, ny, nx + 1)`` for x faces and ``(3, ny + 1, nx)`` for y
    faces; components are (mass, x momentum, y momentum) per unit width, face
    0 being the west (south) boundary. Both directions loop over contiguous
    memory (x: along a row; y: along a row of faces, reading four rows) and
    the loop bodies are written without branches (1.8x faster than the
    branchy form at 512^2, bitwise the same results).
    """
    nyp, nxp = eta_m.shape
    ny, nx = nyp - 2 * G, nxp - 2 * G
    if axis == 0:
        for a in prange(ny):
            j = G + a
            e, u, v, b, c, d = eta_m[j], u_m[j], v_m[j], bp[j], closed[j], disp[j]
            for f in range(nx + 1):
                q, l, r, p = G - 2 + f, G - 1 + f, G + f, G + 1 + f
                flux[0, a, f], flux[1, a, f], flux[2, a, f] = _face(
                    e[q], u[q], v[q], b[q], c[q], d[q], e[l], u[l], v[l], b[l], c[l], d[l],
                    e[r], u[r], v[r], b[r], c[r], d[r], e[p], u[p], v[p], b[p], c[p], d[p],
                    h, limiter, riemann, g)
    else:
        for a in prange(ny + 1):
            q, l, r, p = G - 2 + a, G - 1 + a, G + a, G + 1 + a
            for f in range(nx):
                i = G + f
                # normal velocity v, tangential u
                f_h, f_v, f_u = _face(
                    eta_m[q, i], v_m[q, i], u_m[q, i], bp[q, i], closed[q, i], disp[q, i],
                    eta_m[l, i], v_m[l, i], u_m[l, i], bp[l, i], closed[l, i], disp[l, i],
                    eta_m[r, i], v_m[r, i], u_m[r, i], bp[r, i], closed[r, i], disp[r, i],
                    eta_m[p, i], v_m[p, i], u_m[p, i], bp[p, i], closed[p, i], disp[p, i],
                    h, limiter, riemann, g)
                flux[0, a, f] = f_h
                flux[1, a, f] = f_u
                flux[2, a, f] = f_v
