"""``CsphTvd``: the cSPH-TVD shallow-water model on a uniform grid.

The class owns the state (depth, discharges, bed, inputs) as ``(ny, nx)``
C-contiguous float64 arrays -- row 0 is the south, column 0 the west -- and
the padded work tiles of ``stages``. It knows nothing of Landlab or BMI; the
adapters in ``bmi_cspk.component`` and ``bmi_cspk.bmi`` wrap it.

Decisions on the open points of the paper (see ``sph``, ``riemann``,
``forces`` for details):

* SPH gradient (13) normalised by the lattice sum, virtual particles in the
  split form with fixed centres;
* the Eulerian stage reconstructs the free surface ``eta`` and the velocities
  (not ``H, HU``: reconstructing ``HU`` next to thin cells gives huge face
  velocities), with the paper's virtual-particle rule for neighbours that are
  walls or waterfalls, and the bed at the faces between real neighbours
  (minmod, fixed centres), then hydrostatic reconstruction and an HLL-family
  flux of the advective system with shallow-water wave speeds;
* the time step (26) from the state at ``t^n``, summed over directions;
* positivity by scaling the outgoing fluxes of a draining cell (no clipping);
* friction point-implicit in (16)/(19), Coriolis by the trapezoidal rule.
"""

import math
from contextlib import nullcontext

import numba
import numpy as np

from . import stages
from .boundaries import (
    BOUNDARY_KINDS,
    DEPTH,
    DISCHARGE,
    OPEN,
    PERIODIC,
    SIDES,
    STAGE,
    SUPERCRITICAL,
    G,
    apply_imposed_ghosts,
    close_outfall_inflow,
    fill_bed_ghosts,
    fill_ghosts,
    halo_velocity,
    hold_inflow_ghosts,
)
from .fluxes import flux_scratch
from .forces import FRICTION_CHEZY, FRICTION_MANNING, FRICTION_NONE, wind_stress
from .limiters import LIMITERS
from .riemann import RIEMANN_SOLVERS
from .sph import lattice_weights

__all__ = ["CsphTvd", "landing_step", "parse_boundary"]


def _as_field(value, shape, name, *, allow_nan=None):
    """Broadcast a scalar or check an array; always returns a new C array."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(shape, float(arr))
    elif arr.shape != shape:
        if arr.size == shape[0] * shape[1] and arr.ndim == 1 and shape[0] == 1:
            arr = arr.reshape(shape)
        else:
            raise ValueError(f"{name}: expected a scalar or an array of shape {shape}, got shape {arr.shape}")
    arr = np.array(arr, dtype=np.float64, order="C")
    bad = ~np.isfinite(arr)
    if allow_nan is not None:
        bad &= ~allow_nan
    if bad.any():
        j, i = np.argwhere(bad)[0]
        raise ValueError(f"{name}: {int(bad.sum())} value(s) are NaN or infinite (first at row {j}, column {i})")
    return arr


def parse_boundary(spec, side="boundary"):
    """Validate one side's boundary spec; returns ``(kind, q, h)`` codes."""
    if isinstance(spec, str):
        if spec not in BOUNDARY_KINDS:
            raise ValueError(
                f"boundaries[{side!r}]: unknown boundary kind {spec!r}; expected one of "
                f"{sorted(BOUNDARY_KINDS)} or a dict with 'discharge', 'depth' or 'stage'"
            )
        return BOUNDARY_KINDS[spec], 0.0, 0.0
    if not isinstance(spec, dict):
        raise ValueError(f"boundaries[{side!r}]: expected a string or a dict, got {type(spec).__name__}")
    keys = set(spec)
    allowed = ({"discharge"}, {"depth"}, {"stage"}, {"discharge", "depth"})
    if keys not in allowed:
        raise ValueError(
            f"boundaries[{side!r}]: unknown boundary spec keys {sorted(keys)}; expected "
            "{'discharge': q}, {'depth': h}, {'stage': eta} or {'discharge': q, 'depth': h}"
        )
    vals = {}
    for k in keys:
        try:
            v = float(spec[k])
        except (TypeError, ValueError):
            raise ValueError(f"boundaries[{side!r}][{k!r}]: expected a number, got {spec[k]!r}") from None
        if not math.isfinite(v):
            raise ValueError(f"boundaries[{side!r}][{k!r}]: must be finite, got {v}")
        vals[k] = v
    if vals.get("discharge", 0.0) < 0.0:
        raise ValueError(f"boundaries[{side!r}]['discharge']: inflow discharge must be >= 0 "
                         f"(m^2/s into the domain), got {vals['discharge']}")
    if "depth" in vals and vals["depth"] < 0.0:
        raise ValueError(f"boundaries[{side!r}]['depth']: must be >= 0, got {vals['depth']}")
    if keys == {"discharge"}:
        return DISCHARGE, vals["discharge"], 0.0
    if keys == {"depth"}:
        return DEPTH, 0.0, vals["depth"]
    if keys == {"stage"}:
        return STAGE, 0.0, vals["stage"]
    if vals["depth"] <= 0.0:
        raise ValueError(f"boundaries[{side!r}]: supercritical inflow needs depth > 0, got {vals['depth']}")
    return SUPERCRITICAL, vals["discharge"], vals["depth"]


# Below this many cells a step runs its kernels on one thread: a parallel
# region costs tens of microseconds to open, more than the work of a small tile,
# and on a busy machine each one waits for a free core.
SERIAL_BELOW_CELLS = 16384


class _single_thread:
    """Run numba's parallel kernels on one thread inside the block."""

    def __enter__(self):
        self._saved = numba.get_num_threads()
        numba.set_num_threads(1)

    def __exit__(self, *exc):
        numba.set_num_threads(self._saved)


def landing_step(stable, remaining):
    """The step ``step(until=...)`` takes with ``remaining`` time left: the
    stable step, all of the remaining time if it fits, or half of it when a
    stable step would leave a sliver (less than one stable step) behind."""
    if remaining <= stable:
        return remaining
    if remaining < 2.0 * stable:
        return 0.5 * remaining
    return stable


class CsphTvd:
    """The cSPH-TVD scheme of Khrapov et al. (2011) on a uniform grid.

    Parameters
    ----------
    bed : array_like, (ny, nx)
        Bed elevation b [m], row 0 south. A 1-D array is a channel (ny = 1).
        NaN is allowed only in ``closed`` cells.
    dx, dy : float
        Cell sizes [m]; ``dy`` defaults to ``dx``.
    depth, hu, hv : float or array_like
        Initial depth H [m] (>= 0) and unit discharges HU, HV [m^2/s].
    boundaries : str or dict
        One spec for all sides or a dict keyed by ``west, east, south, north``
        (missing sides are walls). A spec is ``"wall"``, ``"open"``,
        ``"periodic"``, ``{"discharge": q}``, ``{"depth": h}``,
        ``{"stage": eta}`` or ``{"discharge": q, "depth": h}``.
    closed : array_like of bool, optional
        Inactive cells (NODATA, buildings); they act as walls.
    courant : float
        Courant number K of (26), 0 < K < 1.
    limiter : {"minmod", "vanleer", "mc", "superbee"}
    riemann : {"hll", "hllc", "rusanov"}
    gravity : float
    manning_n, chezy : float or array_like, optional
        Bed friction (give at most one).
    coriolis : float, optional
        Coriolis parameter f [1/s].
    wind : (wx, wy), optional
        10 m wind [m/s], scalars or arrays; stored as stress ``wind_stress_x/y``.
    viscosity : float
        Turbulent (eddy) viscosity nu [m^2/s].
    dry_depth : float
        Depth below which velocities are desingularised [m].

    Examples
    --------
    A lake at rest over a bed with a vertical step stays at rest:

    >>> import numpy as np
    >>> bed = np.zeros((4, 8)); bed[:, 4:] = 0.5
    >>> s = CsphTvd(bed, 1.0, depth=1.0 - bed)
    >>> n = s.run_until(2.0)
    >>> float(abs(s.hu).max()) < 1e-12, s.time
    (True, 2.0)
    """

    def __init__(self, bed, dx, dy=None, *, depth=0.0, hu=0.0, hv=0.0, boundaries="wall",
                 closed=None, courant=0.5, limiter="minmod", riemann="hll", gravity=9.81,
                 manning_n=None, chezy=None, coriolis=None, wind=None, viscosity=0.0,
                 dry_depth=1e-6, **unknown):
        if unknown:
            raise ValueError(f"unknown option(s) {sorted(unknown)}; CsphTvd takes depth, hu, hv, "
                             "boundaries, closed, courant, limiter, riemann, gravity, manning_n, "
                             "chezy, coriolis, wind, viscosity, dry_depth")
        bed = np.asarray(bed, dtype=float)
        if bed.ndim == 1:
            bed = bed[np.newaxis, :]
        if bed.ndim != 2 or bed.size == 0:
            raise ValueError(f"bed: expected a non-empty 2-D (ny, nx) array, got shape {bed.shape}")
        self.shape = shape = bed.shape
        ny, nx = shape
        self.dx = self._positive(dx, "dx")
        self.dy = self.dx if dy is None else self._positive(dy, "dy")
        self.gravity = self._positive(gravity, "gravity")
        self.dry_depth = self._positive(dry_depth, "dry_depth")
        courant = float(courant)
        if not 0.0 < courant < 1.0:
            raise ValueError(f"courant: the Courant number K must satisfy 0 < K < 1, got {courant}")
        self.courant = courant
        if limiter not in LIMITERS:
            raise ValueError(f"limiter: unknown limiter {limiter!r}; expected one of {sorted(LIMITERS)}")
        if riemann not in RIEMANN_SOLVERS:
            raise ValueError(f"riemann: unknown Riemann solver {riemann!r}; expected one of {sorted(RIEMANN_SOLVERS)}")
        self.limiter, self.riemann = limiter, riemann
        self._limiter_code = LIMITERS[limiter]
        self._riemann_code = RIEMANN_SOLVERS[riemann]

        if closed is None:
            closed = np.zeros(shape, dtype=bool)
        else:
            closed = np.asarray(closed)
            if closed.shape != shape:
                raise ValueError(f"closed: expected shape {shape}, got {closed.shape}")
            closed = closed.astype(bool)
        self.closed = closed
        self.bed = _as_field(bed, shape, "bed", allow_nan=closed)
        self.depth = _as_field(depth, shape, "depth")
        if (self.depth < 0.0).any():
            raise ValueError(f"depth: must be >= 0 everywhere; min is {self.depth.min()}")
        self.depth[closed] = 0.0
        self.hu = _as_field(hu, shape, "hu")
        self.hv = _as_field(hv, shape, "hv")
        self.hu[closed] = 0.0
        self.hv[closed] = 0.0

        if manning_n is not None and chezy is not None:
            raise ValueError("manning_n and chezy: give one bed-friction law, not both")
        self.manning_n = _as_field(0.0 if manning_n is None else manning_n, shape, "manning_n")
        if (self.manning_n < 0.0).any():
            raise ValueError("manning_n: must be >= 0")
        self.chezy = None
        self._fric_kind = FRICTION_NONE if manning_n is None else FRICTION_MANNING
        if chezy is not None:
            self.chezy = _as_field(chezy, shape, "chezy")
            if (self.chezy <= 0.0).any():
                raise ValueError("chezy: the Chezy coefficient must be > 0")
            self._fric_kind = FRICTION_CHEZY
        self.coriolis = 0.0 if coriolis is None else float(coriolis)
        if not math.isfinite(self.coriolis):
            raise ValueError(f"coriolis: must be finite, got {coriolis}")
        self.viscosity = float(viscosity)
        if not (math.isfinite(self.viscosity) and self.viscosity >= 0.0):
            raise ValueError(f"viscosity: must be >= 0, got {viscosity}")
        self.source = np.zeros(shape)
        self.force_x = np.zeros(shape)
        self.force_y = np.zeros(shape)
        self.wind_stress_x = np.zeros(shape)
        self.wind_stress_y = np.zeros(shape)
        if wind is not None:
            try:
                wx, wy = wind
            except (TypeError, ValueError):
                raise ValueError("wind: expected a pair (wx, wy) of 10 m wind speeds") from None
            tx, ty = wind_stress(_as_field(wx, shape, "wind[0]"), _as_field(wy, shape, "wind[1]"))
            self.wind_stress_x[...] = tx
            self.wind_stress_y[...] = ty

        self._kinds = np.zeros(4, dtype=np.int64)
        # The kind codes the halo functions apply to this tile's sides: the
        # boundary kinds themselves for a single tile. A tile of a decomposed
        # run marks the sides it shares with other tiles PERIODIC (their halo
        # comes from elsewhere, so no boundary condition acts there).
        self._halo_kinds = self._kinds
        self._bc_q = np.zeros(4)
        self._bc_h = np.zeros(4)
        self._set_boundaries(boundaries)

        self._wx, self._wy, self._mx, self._my, self._inv_hs = lattice_weights(self.dx, self.dy)
        self._allocate()
        self.time = 0.0
        self.last_dt = 0.0
        self.n_steps = 0
        self._initial_volume = self.volume()
        self._sources = 0.0
        self._inflow = 0.0
        self._outflow = 0.0

    # ------------------------------------------------------------------ setup
    @staticmethod
    def _positive(value, name):
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{name}: expected a number, got {value!r}") from None
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"{name}: must be > 0 and finite, got {value!r}")
        return v

    def _set_boundaries(self, boundaries):
        if isinstance(boundaries, dict) and set(boundaries) & set(SIDES):
            unknown = set(boundaries) - set(SIDES)
            if unknown:
                raise ValueError(f"boundaries: unknown side(s) {sorted(unknown)}; expected {list(SIDES)}")
            specs = {side: boundaries.get(side, "wall") for side in SIDES}
        else:
            specs = {side: boundaries for side in SIDES}
        for side, spec in specs.items():
            self.set_boundary(side, spec, _check_pairs=False)
        self._check_periodic_pairs()

    def set_boundary(self, side, spec, *, _check_pairs=True):
        """Change one side's boundary condition (e.g. an inflow hydrograph's q)."""
        if side not in SIDES:
            raise ValueError(f"side: unknown side {side!r}; expected one of {list(SIDES)}")
        k = SIDES.index(side)
        previous = self._kinds[k], self._bc_q[k], self._bc_h[k]
        self._kinds[k], self._bc_q[k], self._bc_h[k] = parse_boundary(spec, side)
        if _check_pairs:
            try:
                self._check_periodic_pairs()
            except ValueError:
                self._kinds[k], self._bc_q[k], self._bc_h[k] = previous  # a refused change leaves nothing behind
                raise

    def _check_periodic_pairs(self):
        for a, b in ((0, 1), (2, 3)):
            if (self._kinds[a] == PERIODIC) != (self._kinds[b] == PERIODIC):
                raise ValueError(f"boundaries: periodic must be set on both {SIDES[a]} and {SIDES[b]}")

    @property
    def boundaries(self):
        """The boundary spec of each side, as given."""
        names = {v: k for k, v in BOUNDARY_KINDS.items()}
        out = {}
        for k, side in enumerate(SIDES):
            kind = self._kinds[k]
            if kind in names:
                out[side] = names[kind]
            elif kind == DISCHARGE:
                out[side] = {"discharge": self._bc_q[k]}
            elif kind == DEPTH:
                out[side] = {"depth": self._bc_h[k]}
            elif kind == STAGE:
                out[side] = {"stage": self._bc_h[k]}
            else:
                out[side] = {"discharge": self._bc_q[k], "depth": self._bc_h[k]}
        return out

    def _allocate(self):
        ny, nx = self.shape
        padded = (ny + 2 * G, nx + 2 * G)
        tile = lambda: np.zeros(padded)  # noqa: E731
        self._h0, self._hu0, self._hv0, self._bp = tile(), tile(), tile(), tile()
        self._u0, self._v0 = tile(), tile()
        self._hp, self._dxp, self._dyp = tile(), tile(), tile()
        self._h1, self._hu1, self._hv1, self._dx1, self._dy1 = tile(), tile(), tile(), tile(), tile()
        # The predictor's tiles are dead once the corrector has run: the
        # midpoint state of the Eulerian stage reuses them.
        self._eta_m, self._u_m, self._v_m = self._hp, self._dxp, self._dyp
        self._theta = np.ones(padded)
        # the corrector's kernel-gradient factors of the pairs of two rows, in
        # one block of rows per thread numba can run
        blocks = max(1, min(numba.config.NUMBA_NUM_THREADS, ny))
        self._pair_e = np.zeros((blocks, padded[1]))
        self._pair_n, self._pair_ne, self._pair_nw = (np.zeros((blocks, 2, padded[1]))
                                                      for _ in range(3))
        # the face fluxes' slopes and inverse distances of two rows of cells, in as many
        # blocks of face rows (named arrays, so that the benchmark's memory count sees them)
        (self._flux_inv_d, self._flux_s_eta, self._flux_s_un, self._flux_s_ut,
         self._flux_half_db) = flux_scratch(padded, blocks)
        self._fx = np.zeros((3, ny, nx + 1))
        self._fy = np.zeros((3, ny + 1, nx))
        self._row = np.zeros(ny)
        self._row_rate = np.zeros(ny)
        self._ghost_rate = 0.0
        # 1/dx, 1/dy in (26), 0 along a direction of a single cell (as ``load_tile``)
        self._rate_axes = (1.0 / self.dx if nx > 1 else 0.0, 1.0 / self.dy if ny > 1 else 0.0)
        self._bad = np.zeros(ny, dtype=np.int64)
        self._stage = np.zeros(self.shape)
        cl = np.zeros(padded)
        cl[G:-G, G:-G] = self.closed
        fill_ghosts(cl, self._halo_kinds, 1.0, 1.0)
        self._exchange(cl)
        self._closed_p = cl > 0.5
        # the sub-step kernels read the mask as bytes (see ``stages``)
        self._closed_u8 = self._closed_p.view(np.uint8)
        self._open = ~self._closed_p[G:-G, G:-G]

    # ------------------------------------------------------------- properties
    @property
    def stage(self):
        """Free-surface elevation ``eta = H + b`` (a buffer refreshed on access)."""
        np.add(self.depth, self.bed, out=self._stage)
        return self._stage

    @property
    def face_flux_x(self):
        """Mass flux through the x faces over the last step [m^2/s], (ny, nx+1)."""
        return self._fx[0]

    @property
    def face_flux_y(self):
        """Mass flux through the y faces over the last step [m^2/s], (ny+1, nx)."""
        return self._fy[0]

    def velocity(self, out=None):
        """Velocities ``(u, v)`` [m/s], desingularised below ``dry_depth``."""
        if out is None:
            out = (np.empty(self.shape), np.empty(self.shape))
        h = self.depth
        e4 = self.dry_depth**4
        denom = np.sqrt(h**4 + np.maximum(h**4, e4))
        with np.errstate(invalid="ignore", divide="ignore"):
            for src, dst in ((self.hu, out[0]), (self.hv, out[1])):
                np.divide(math.sqrt(2.0) * h * src, denom, out=dst)
                dst[h <= 0.0] = 0.0
        return out

    def volume(self):
        """Water volume [m^3] in the active (not closed) cells."""
        return self._global_sum(float(np.sum(self.depth, where=self._open))) * self.dx * self.dy

    @property
    def mass_balance(self):
        """Cumulative volume budget [m^3] since construction."""
        storage = self.volume()
        sources, inflow, outflow = (float(v) for v in self._global_sum(
            np.array([self._sources, self._inflow, self._outflow])))
        residual = storage - self._initial_volume - sources - inflow + outflow
        scale = max(self._initial_volume, abs(sources), inflow, outflow, storage)
        return {
            "storage": storage,
            "initial": self._initial_volume,
            "sources": sources,
            "boundary_inflow": inflow,
            "boundary_outflow": outflow,
            "closure_error": abs(residual) / scale if scale > 0.0 else 0.0,
        }

    # ------------------------------------------------------------------ halo
    def _fill_halo(self, a, parity_x, parity_y):
        """Refill the halo of one tile from the boundary conditions (the sides a
        decomposed run's tile shares are then overwritten by ``_exchange``)."""
        fill_ghosts(a, self._halo_kinds, parity_x, parity_y)

    # A decomposed run (``bmi_cspk.parallel``) overrides the four hooks below;
    # for a single tile they are identities.
    def _exchange(self, *tiles):
        """Complete the halos of ``tiles`` on the sides shared with other tiles,
        after the boundary conditions have filled the other sides."""

    def _global_max(self, value):
        """The largest ``value`` over all tiles."""
        return value

    def _global_sum(self, value):
        """``value`` (a float or a float array) summed over all tiles."""
        return value

    def _any_tile(self, flag):
        """Whether ``flag`` holds on any tile (a failed check stops every tile)."""
        return bool(flag)

    # ------------------------------------------------------------------ steps
    def _load(self):
        self._shape_guard()
        stages.load_tile(self.depth, self.hu, self.hv, self.bed, self._closed_u8, self.dx, self.dy,
                         self.gravity, self.dry_depth, self._h0, self._hu0, self._hv0, self._bp,
                         self._u0, self._v0, self._bad, self._row_rate)
        if self._any_tile(self._bad.any()):
            self._report_bad_state()
        fill_bed_ghosts(self._bp, self._closed_u8, self._h0, self._halo_kinds)
        self._fill_halo(self._h0, 1.0, 1.0)
        self._fill_halo(self._hu0, -1.0, 1.0)
        self._fill_halo(self._hv0, 1.0, -1.0)
        # U^n: mirrored, copied or wrapped with the discharges' parities it is
        # exactly the velocity of the ghost states (the sign of a quotient
        # follows its numerator) ...
        self._fill_halo(self._u0, -1.0, 1.0)
        self._fill_halo(self._v0, 1.0, -1.0)
        if self._open_sides():
            # the outfall ghosts read the depth along the edge, on a decomposed
            # run's tile cuts too
            self._exchange(self._h0)
        self._ghost_rate = 0.0
        if self._imposed_sides():
            self._ghost_rate = apply_imposed_ghosts(
                self._h0, self._hu0, self._hv0, self._bp, self._closed_u8, self._halo_kinds,
                self._bc_q, self._bc_h, self.gravity, self.dry_depth, False, True, *self._rate_axes)
            # ... except where ghost states are imposed: recomputed there
            halo_velocity(self._h0, self._hu0, self._hv0, self.dry_depth, self._u0, self._v0)
        self._exchange(self._bp, self._h0, self._hu0, self._hv0, self._u0, self._v0)

    def _shape_guard(self):
        for name in ("depth", "hu", "hv", "bed", "source", "force_x", "force_y",
                     "manning_n", "wind_stress_x", "wind_stress_y"):
            a = getattr(self, name)
            if not (isinstance(a, np.ndarray) and a.shape == self.shape and a.dtype == np.float64
                    and a.flags.c_contiguous):
                raise ValueError(f"{name}: must stay a C-contiguous float64 array of shape {self.shape}; "
                                 "assign in place (s.{name}[...] = value)")

    def _report_bad_state(self):
        active = ~self.closed
        for name, arr, test in (("bed", self.bed, lambda a: ~np.isfinite(a)),
                                ("depth", self.depth, lambda a: ~np.isfinite(a) | (a < 0.0)),
                                ("hu", self.hu, lambda a: ~np.isfinite(a)),
                                ("hv", self.hv, lambda a: ~np.isfinite(a))):
            bad = test(arr) & active
            if bad.any():
                j, i = np.argwhere(bad)[0]
                what = "negative, NaN or infinite" if name == "depth" else "NaN or infinite"
                raise ValueError(f"{name}: {int(bad.sum())} active cell(s) are {what} "
                                 f"(first at row {j}, column {i}, value {float(arr[j, i])!r})")

    def stable_dt(self):
        """The time step (26) for the current state [s]."""
        self._load()
        return self._stable_dt()

    def _stable_dt(self):
        # the rows' largest signal rates of (26) come with the state (``_load``)
        rate = self._global_max(max(float(self._row_rate.max()), self._ghost_rate))
        if self.viscosity > 0.0:
            rate = max(rate, 2.0 * self.viscosity * (1.0 / self.dx**2 + 1.0 / self.dy**2))
        if rate <= 0.0:
            # A dry domain: the step of a wave as deep as a cell is wide.
            hmin = min(self.dx, self.dy)
            rate = math.sqrt(self.gravity * hmin) / hmin
        return self.courant / rate

    def step(self, max_dt=None, *, until=None):
        """Advance one stable step and return its length.

        ``max_dt`` caps the step. ``until`` is an absolute time not to step
        past: the step lands exactly on it when the stable step reaches it, and
        when it would leave a sliver (less than one stable step) the remaining
        time is split into two even steps instead.
        """
        with self._threads():
            return self._step(max_dt, until)

    def _threads(self):
        small = self.shape[0] * self.shape[1] < SERIAL_BELOW_CELLS
        return _single_thread() if small else nullcontext()

    def _step(self, max_dt, until):
        self._load()
        tau = self._stable_dt()
        if max_dt is not None:
            tau = min(tau, self._positive(max_dt, "max_dt"))
        if until is not None:
            until = float(until)
            if not until > self.time:
                raise ValueError(f"until: must be later than the current time {self.time}, got {until}")
            remaining = until - self.time
            tau = landing_step(tau, remaining)
            self._advance(tau)
            self.time = until if tau == remaining else self.time + tau
            return tau
        self._advance(tau)
        self.time += tau
        return tau

    def _report_bad_inputs(self):
        for name in ("source", "force_x", "force_y", "manning_n", "wind_stress_x", "wind_stress_y"):
            a = getattr(self, name)
            bad = ~np.isfinite(a) & ~self.closed
            if name == "manning_n":
                bad |= (a < 0.0) & ~self.closed
            if bad.any():
                j, i = np.argwhere(bad)[0]
                raise ValueError(f"{name}: {int(bad.sum())} active cell(s) are invalid (NaN, infinite"
                                 f"{' or negative' if name == 'manning_n' else ''}; first at row {j}, "
                                 f"column {i}, value {float(a[j, i])!r})")

    def _advance(self, tau):
        g, hd, dx, dy = self.gravity, self.dry_depth, self.dx, self.dy
        fric = self.chezy if self._fric_kind == FRICTION_CHEZY else self.manning_n
        common = (self._h0, self._hu0, self._hv0, self._u0, self._v0, self._bp, self._closed_u8,
                  self.source,
                  self.force_x, self.force_y, self._fric_kind, fric, self.coriolis,
                  self.wind_stress_x, self.wind_stress_y, self.viscosity, self._wx, self._wy)
        stages.lagrangian_predictor(tau, *common, g, hd, dx, dy, self._hp, self._dxp, self._dyp,
                                    self._bad)
        if self._any_tile(self._bad.any()):
            self._report_bad_inputs()  # raises before the state is touched
        self._fill_stage_halo(self._hp, self._h0, 1.0, 1.0)
        self._fill_halo(self._dxp, -1.0, 1.0)
        self._fill_halo(self._dyp, 1.0, -1.0)
        self._exchange(self._hp, self._dxp, self._dyp)
        self._follow_outfalls(self._hp, self._hu0, self._hv0, False)

        stages.lagrangian_corrector(tau, *common, self._mx, self._my, self._inv_hs, g, hd, dx, dy,
                                    self._hp, self._dxp, self._dyp, self._h1, self._hu1,
                                    self._hv1, self._dx1, self._dy1, self._row, self._pair_e,
                                    self._pair_n, self._pair_ne, self._pair_nw)
        applied_source = float(self._row.sum()) * dx * dy
        self._fill_stage_halo(self._h1, self._h0, 1.0, 1.0)
        self._fill_stage_halo(self._hu1, self._hu0, -1.0, 1.0)
        self._fill_stage_halo(self._hv1, self._hv0, 1.0, -1.0)
        self._fill_halo(self._dx1, -1.0, 1.0)
        self._fill_halo(self._dy1, 1.0, -1.0)
        self._exchange(self._h1, self._hu1, self._hv1, self._dx1, self._dy1)
        self._follow_outfalls(self._h1, self._hu1, self._hv1, True)

        stages.midpoint_state(self._h0, self._hu0, self._hv0, self._h1, self._hu1, self._hv1,
                              self._bp, hd, self._eta_m, self._u_m, self._v_m)
        scratch = (self._flux_inv_d, self._flux_s_eta, self._flux_s_un, self._flux_s_ut,
                   self._flux_half_db)
        for axis, disp, h, flux in ((0, self._dx1, dx, self._fx), (1, self._dy1, dy, self._fy)):
            stages.face_fluxes(axis, self._eta_m, self._u_m, self._v_m, self._bp, self._closed_p,
                               disp, h, self._limiter_code, self._riemann_code, g, flux, scratch)
        if self._open_sides():
            close_outfall_inflow(self._fx, self._fy, self._halo_kinds)

        stages.positivity_factors(tau, dx, dy, self._h1, self._closed_u8, self._fx, self._fy,
                                  self._theta)
        self._fill_theta_halo()
        self._exchange(self._theta)
        stages.limit_mass_fluxes(self._fx, self._fy, self._theta)
        stages.apply_fluxes(tau, dx, dy, self._h1, self._hu1, self._hv1, self._closed_u8,
                            self._fx, self._fy, self._theta, self.depth, self.hu, self.hv)
        inflow, outflow = stages.boundary_exchange(self._fx, self._fy, self._halo_kinds, tau, dx, dy)
        self._sources += applied_source
        self._inflow += inflow
        self._outflow += outflow
        self.last_dt = tau
        self.n_steps += 1

    # Checked per call (a BMI caller may change a side between steps): a run
    # without open, inflow or level sides never compiles their kernels.
    def _characteristic_sides(self):
        return bool((self._halo_kinds >= DISCHARGE).any())

    def _open_sides(self):
        # the run's sides, not the tile's: every tile of a decomposed run
        # makes the same halo exchanges
        return bool((self._kinds == OPEN).any())

    def _imposed_sides(self):
        return self._characteristic_sides() or self._open_sides()

    def _fill_stage_halo(self, a, held, parity_x, parity_y):
        self._fill_halo(a, parity_x, parity_y)
        if self._characteristic_sides():
            hold_inflow_ghosts(a, held, self._halo_kinds)

    def _follow_outfalls(self, h, hu, hv, momentum):
        """The open sides' ghosts of a stage's state, whose halo is complete
        (``h`` alone when ``momentum`` is false: ``hu, hv`` are then only
        read), and a decomposed run's halo exchanged again: the corners a tile
        cut shares are those its neighbour computed."""
        if self._open_sides():
            apply_imposed_ghosts(h, hu, hv, self._bp, self._closed_u8, self._halo_kinds,
                                 self._bc_q, self._bc_h, self.gravity, self.dry_depth, True,
                                 momentum, *self._rate_axes)
            self._exchange(*((h, hu, hv) if momentum else (h,)))

    def _fill_theta_halo(self):
        # Only a periodic side has a real donor in its halo; elsewhere the halo
        # supplies (inflow) or mirrors (wall: no flux) and is never limited.
        # (The sides a decomposed run's tile shares get theta by the exchange.)
        t = self._theta
        ny, nx = self.shape
        t[:, :G] = t[:, -G:] = 1.0
        t[:G, :] = t[-G:, :] = 1.0
        if self._kinds[0] == PERIODIC:
            t[G:-G, :G] = t[G:-G, nx:nx + G]
            t[G:-G, -G:] = t[G:-G, G:2 * G]
        if self._kinds[2] == PERIODIC:
            t[:G, :] = t[ny:ny + G, :]
            t[-G:, :] = t[G:2 * G, :]

    def run_until(self, t):
        """Sub-step to land exactly on absolute time ``t``; returns the step count."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"t: must be finite, got {t}")
        if t < self.time:
            raise ValueError(f"t: cannot run backwards from time {self.time} to {t}")
        n = 0
        while self.time < t:
            self.step(until=t)
            n += 1
        return n
