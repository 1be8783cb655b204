"""Rectangular tiles of a grid, one per MPI rank.

A grid of ``(ny, nx)`` cells is cut into a process grid of ``(py, px)``
tiles: ``py`` bands of rows times ``px`` bands of columns. Bands differ by at
most one cell (the first ``n % p`` bands are one cell longer), so any grid
size works with any layout whose tiles keep at least ``G = 2`` cells across
each cut (the halo a tile receives must come from one neighbour). Ranks are
numbered row-major over the process grid, as MPI's Cartesian topologies do:
rank ``cy * px + cx`` holds tile ``(cy, cx)``, tile ``(0, 0)`` being the
south-west one (row 0 of the grid is the south).

This module is pure Python: it never imports mpi4py.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..core.boundaries import G

__all__ = ["Tile", "decompose", "process_grid"]


@dataclass(frozen=True)
class Tile:
    """The block of the grid that one rank owns.

    ``rows`` and ``cols`` are slices of the global ``(ny, nx)`` arrays;
    ``coords`` is the tile's ``(cy, cx)`` position in the ``layout``
    ``(py, px)`` process grid.
    """

    rank: int
    coords: tuple[int, int]
    layout: tuple[int, int]
    rows: slice
    cols: slice

    @property
    def shape(self) -> tuple[int, int]:
        """Cells of the tile, ``(ny, nx)``."""
        return self.rows.stop - self.rows.start, self.cols.stop - self.cols.start

    def neighbour(self, dy: int, dx: int, periodic: tuple[bool, bool]) -> int | None:
        """Rank of the tile ``dy`` rows and ``dx`` columns of tiles away, wrapping
        around along the axes that ``periodic`` ``(y, x)`` marks; ``None`` past
        the edge of the grid or when the wrap comes back to this very tile."""
        (py, px), (cy, cx) = self.layout, self.coords
        ny_, nx_ = cy + dy, cx + dx
        if periodic[0]:
            ny_ %= py
        if periodic[1]:
            nx_ %= px
        if not (0 <= ny_ < py and 0 <= nx_ < px) or (ny_, nx_) == (cy, cx):
            return None
        return ny_ * px + nx_


def _bands(n: int, parts: int) -> list[slice]:
    small, extra = divmod(n, parts)
    edges = [0]
    for k in range(parts):
        edges.append(edges[-1] + small + (1 if k < extra else 0))
    return [slice(a, b) for a, b in zip(edges[:-1], edges[1:])]


def _fits(n: int, parts: int) -> bool:
    return parts == 1 or n // parts >= G


def _check_shape(shape) -> tuple[int, int]:
    try:
        ny, nx = (int(v) for v in shape)
    except (TypeError, ValueError):
        raise ValueError(f"shape: expected (ny, nx), got {shape!r}") from None
    if ny < 1 or nx < 1 or (ny, nx) != tuple(shape):
        raise ValueError(f"shape: expected two whole numbers of cells >= 1, got {shape!r}")
    return ny, nx


def process_grid(shape, n_ranks: int) -> tuple[int, int]:
    """The default layout ``(py, px)`` of ``n_ranks`` tiles over ``shape``.

    Of the factorisations ``py * px = n_ranks`` whose tiles keep at least
    ``G`` cells across each cut, the one with the shortest total cut
    ``(px - 1) ny + (py - 1) nx`` -- the cells whose halos travel -- wins
    (ties: more bands of rows, whose halo strips are contiguous in memory).
    On a square grid that is the near-square process grid of
    ``MPI.Compute_dims``; on an elongated one it cuts across the long side.
    """
    ny, nx = _check_shape(shape)
    if isinstance(n_ranks, bool) or not isinstance(n_ranks, int) or n_ranks < 1:
        raise ValueError(f"n_ranks: expected a whole number >= 1, got {n_ranks!r}")
    best = None
    for py in range(1, n_ranks + 1):
        if n_ranks % py:
            continue
        px = n_ranks // py
        if not (_fits(ny, py) and _fits(nx, px)):
            continue
        key = ((px - 1) * ny + (py - 1) * nx, px)
        if best is None or key < best[0]:
            best = key, (py, px)
    if best is None:
        raise ValueError(
            f"n_ranks: {n_ranks} tiles cannot cover a {ny} x {nx} grid with at least {G} "
            "cells across every cut; use fewer ranks"
        )
    return best[1]


def decompose(shape, n_ranks: int, layout=None) -> list[Tile]:
    """Cut a ``shape`` ``(ny, nx)`` grid into ``n_ranks`` tiles.

    ``layout`` ``(py, px)`` fixes the process grid (``py * px`` must be
    ``n_ranks``); by default :func:`process_grid` picks it. Returns the tiles
    in rank order.

    >>> [(t.rows, t.cols) for t in decompose((5, 8), 3, layout=(1, 3))]  # doctest: +NORMALIZE_WHITESPACE
    [(slice(0, 5, None), slice(0, 3, None)), (slice(0, 5, None), slice(3, 6, None)),
     (slice(0, 5, None), slice(6, 8, None))]
    """
    ny, nx = _check_shape(shape)
    if layout is None:
        py, px = process_grid((ny, nx), n_ranks)
    else:
        try:
            py, px = (int(v) for v in layout)
        except (TypeError, ValueError):
            raise ValueError(f"layout: expected (py, px) tiles along y and x, got {layout!r}") from None
        if py < 1 or px < 1 or (py, px) != tuple(layout):
            raise ValueError(f"layout: expected two whole numbers >= 1, got {layout!r}")
        if py * px != n_ranks:
            raise ValueError(f"layout: {py} x {px} tiles for {n_ranks} ranks; py * px must equal the number of ranks")
        for n, p, axis in ((ny, py, "rows"), (nx, px, "columns")):
            if not _fits(n, p):
                raise ValueError(
                    f"layout: {p} tiles across {n} {axis} leave fewer than {G} {axis} in a tile "
                    f"(the halo is {G} cells deep)"
                )
    rows, cols = _bands(ny, py), _bands(nx, px)
    return [
        Tile(rank=cy * px + cx, coords=(cy, cx), layout=(py, px), rows=rows[cy], cols=cols[cx])
        for cy in range(py)
        for cx in range(px)
    ]
