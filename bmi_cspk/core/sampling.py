"""Cell fields at points, and discharges through staircases of cell faces.

Points are sampled either at the cell that holds them (``"cell"``) or
bilinearly between the four surrounding cell centres (``"bilinear"``). A
point's *stencil* is four flat cell indices and weights, computed once:

* ``"cell"``: the holding cell with weight 1 (the other three are dummies
  with weight 0);
* ``"bilinear"``: the bilinear weights of the surrounding centres. A centre
  outside the grid (within half a cell of its edge) or in a closed cell gets
  weight 0 and the open ones are renormalised; the holding cell, which must
  be open, always keeps a weight of at least 1/4, so the sum never vanishes.
  Near an edge this is the value held constant across the last half cell.

A value is evaluated as ``f[hold] + sum_k w_k (f[c_k] - f[hold])``: exactly the
holding cell's value where the stencil sees a constant field (a lake at
rest's stage), and the bilinear interpolant to round-off on a linear one.

The stage is interpolated over the *wet* centres only (depth > the wet
threshold), renormalised, so a dry bank's bed does not lift the water
surface; where none of the open centres is wet it is interpolated over the
open centres like the other fields (it is then the bed).
"""

import numpy as np
from numba import njit

__all__ = ["SAMPLING_METHODS", "line_discharges", "point_stencils", "sample_points",
           "sample_stage"]

SAMPLING_METHODS = ("cell", "bilinear")


def point_stencils(x, y, shape, dx, dy, x0, y0, closed, method="cell", names=None):
    """Stencils of the points ``(x, y)`` on a grid of ``shape`` cells of
    ``dx`` by ``dy`` whose south-west cell centre is ``(x0, y0)``.

    Returns ``(hold, cells, weights)``: the flat index of the cell holding
    each point, shape (n,), and the stencil's flat indices and weights, shape
    (n, 4). A point outside the grid, not finite, or in a ``closed`` cell
    raises ValueError naming it (``names[k]``, else ``point k``). A point on a
    face between two cells belongs to the one east (north) of it, on the grid's
    east (north) edge to the last cell.
    """
    if method not in SAMPLING_METHODS:
        raise ValueError(f"method: unknown sampling method {method!r}; expected one of {list(SAMPLING_METHODS)}")
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError(f"x and y: expected the same number of points, got {x.size} and {y.size}")
    ny, nx = shape
    # positions in cells from the grid's south-west corner
    px = (x - x0) / dx + 0.5
    py = (y - y0) / dy + 0.5

    def label(k):
        return f"point {k}" if names is None else f"{names[k]!r}"

    outside = ~(np.isfinite(px) & np.isfinite(py)) | (px < 0.0) | (px > nx) | (py < 0.0) | (py > ny)
    if outside.any():
        k = int(np.argmax(outside))
        west, south = x0 - 0.5 * dx, y0 - 0.5 * dy
        raise ValueError(f"{label(k)}: (x, y) = ({float(x[k])!r}, {float(y[k])!r}) is outside the domain "
                         f"x in [{west!r}, {west + nx * dx!r}], y in [{south!r}, {south + ny * dy!r}]")
    i = np.minimum(np.floor(px).astype(np.int64), nx - 1)
    j = np.minimum(np.floor(py).astype(np.int64), ny - 1)
    in_closed = closed[j, i]
    if in_closed.any():
        k = int(np.argmax(in_closed))
        raise ValueError(f"{label(k)}: (x, y) = ({float(x[k])!r}, {float(y[k])!r}) lies in a closed cell "
                         f"(row {j[k]}, column {i[k]})")
    hold = j * nx + i
    cells = np.repeat(hold[:, np.newaxis], 4, axis=1)
    weights = np.zeros((hold.size, 4))
    if method == "cell":
        weights[:, 0] = 1.0
        return hold, cells, weights
    # the south-west one of the four surrounding centres, and the fractions beyond it
    gx, gy = px - 0.5, py - 0.5
    i0, j0 = np.floor(gx), np.floor(gy)
    tx, ty = gx - i0, gy - j0
    i0, j0 = i0.astype(np.int64), j0.astype(np.int64)
    ii = np.stack([i0, i0 + 1, i0, i0 + 1], axis=1)
    jj = np.stack([j0, j0, j0 + 1, j0 + 1], axis=1)
    w = np.stack([(1.0 - tx) * (1.0 - ty), tx * (1.0 - ty), (1.0 - tx) * ty, tx * ty], axis=1)
    ic, jc = np.clip(ii, 0, nx - 1), np.clip(jj, 0, ny - 1)
    active = (ii == ic) & (jj == jc) & ~closed[jc, ic]
    w[~active] = 0.0
    weights[...] = w / w.sum(axis=1, keepdims=True)
    cells[active] = (jc * nx + ic)[active]
    return hold, cells, weights


@njit(cache=True)
def sample_points(field, hold, cells, weights, out):
    """``out[k] = f[hold] + sum_m w_km (f[c_km] - f[hold])`` for a flat field."""
    for k in range(hold.size):
        held = field[hold[k]]
        acc = 0.0
        for m in range(4):
            acc += weights[k, m] * (field[cells[k, m]] - held)
        out[k] = held + acc


@njit(cache=True)
def sample_stage(depth, bed, wet_depth, hold, cells, weights, out):
    """The stage ``depth + bed`` at the points (flat fields), over the wet
    centres of each stencil (``depth > wet_depth``) renormalised, or over all
    of it where none is wet. (Closed cells are never in a stencil, so a NaN
    bed there is never read.)"""
    for k in range(hold.size):
        wet_sum = 0.0
        for m in range(4):
            if depth[cells[k, m]] > wet_depth:
                wet_sum += weights[k, m]
        held = depth[hold[k]] + bed[hold[k]]
        acc = 0.0
        for m in range(4):
            c = cells[k, m]
            w = weights[k, m]
            if wet_sum > 0.0:
                w = w / wet_sum if depth[c] > wet_depth else 0.0
            acc += w * ((depth[c] + bed[c]) - held)
        out[k] = held + acc


@njit(cache=True)
def line_discharges(flux_x, flux_y, starts, faces, weights, out):
    """Discharge through each line: ``out[n] = sum of weights * face flux``
    over the line's faces ``starts[n]:starts[n+1]``. ``faces`` index the x
    faces (flat in ``flux_x``) first, then the y faces (flat in ``flux_y``,
    offset by ``flux_x.size``); ``weights`` carry the sign and face length."""
    nfx = flux_x.size
    for n in range(starts.size - 1):
        acc = 0.0
        for f in range(starts[n], starts[n + 1]):
            face = faces[f]
            q = flux_x[face] if face < nfx else flux_y[face - nfx]
            acc += weights[f] * q
        out[n] = acc
