"""Non-blocking exchange of the ``G``-deep halos of padded tiles.

A padded tile is ``(ny + 2G, nx + 2G)``; its physical cells are
``[G:-G, G:-G]``. The exchange runs in two phases, as ``fill_ghosts`` fills
a single tile: first the west and east halos, whole padded columns high, then
the south and north halos, whole padded rows wide -- the rows sent in the
second phase carry the columns received in the first, so the corner cells
arrive from the diagonal neighbour without a message of their own, and a
physical side's ghost cells next to a shared side arrive from the tile that
owns them. Several fields travel in one message per neighbour and phase.
"""

from __future__ import annotations

import numpy as np

from ..core.boundaries import EAST, NORTH, SOUTH, WEST, G
from ._mpi import MPI

__all__ = ["HaloExchange"]

# The side of the receiving tile a message sent from ``side`` lands on.
_OPPOSITE = {WEST: EAST, EAST: WEST, SOUTH: NORTH, NORTH: SOUTH}


def _strips(side, nyp, nxp):
    """(interior strip sent through ``side``, halo strip received on it)."""
    if side == WEST:
        return np.s_[:, G:2 * G], np.s_[:, :G]
    if side == EAST:
        return np.s_[:, nxp - 2 * G:nxp - G], np.s_[:, nxp - G:]
    if side == SOUTH:
        return np.s_[G:2 * G, :], np.s_[:G, :]
    return np.s_[nyp - 2 * G:nyp - G, :], np.s_[nyp - G:, :]


class HaloExchange:
    """Halo exchange of one tile with its neighbours.

    Parameters
    ----------
    comm : mpi4py.MPI.Comm
    neighbours : sequence of 4 (int or None)
        Rank across the west, east, south and north sides, ``None`` where the
        side is physical.
    padded_shape : (int, int)
        Shape of the padded tiles to exchange.
    """

    def __init__(self, comm, neighbours, padded_shape):
        self.comm = comm
        self.neighbours = tuple(neighbours)
        self.padded_shape = nyp, nxp = tuple(padded_shape)
        self._strips = {side: _strips(side, nyp, nxp) for side in (WEST, EAST, SOUTH, NORTH)}
        self._buffers = {}
        self.bytes_sent = 0
        self.messages_sent = 0

    def _buffer(self, side, direction, count):
        key = side, direction, count
        buf = self._buffers.get(key)
        if buf is None:
            nyp, nxp = self.padded_shape
            strip = (nyp, G) if side in (WEST, EAST) else (G, nxp)
            buf = self._buffers[key] = np.empty((count,) + strip)
        return buf

    def exchange(self, *tiles):
        """Overwrite the halo of every tile in ``tiles`` on the shared sides
        with its neighbours' edge cells (collective over the neighbours)."""
        for pair in ((WEST, EAST), (SOUTH, NORTH)):
            self._phase(pair, tiles)

    def _phase(self, pair, tiles):
        count = len(tiles)
        requests, arrivals = [], []
        for side in pair:
            rank = self.neighbours[side]
            if rank is None:
                continue
            buf = self._buffer(side, "recv", count)
            # the neighbour sends through its opposite side, tagged so
            requests.append(self.comm.Irecv(buf, source=rank, tag=_OPPOSITE[side]))
            arrivals.append((buf, self._strips[side][1]))
        for side in pair:
            rank = self.neighbours[side]
            if rank is None:
                continue
            buf = self._buffer(side, "send", count)
            sent = self._strips[side][0]
            for k, tile in enumerate(tiles):
                buf[k] = tile[sent]
            requests.append(self.comm.Isend(buf, dest=rank, tag=side))
            self.bytes_sent += buf.nbytes
            self.messages_sent += 1
        MPI.Request.Waitall(requests)
        for buf, halo in arrivals:
            for k, tile in enumerate(tiles):
                tile[halo] = buf[k]
