"""Landlab component for the cSPH-TVD shallow-water scheme.

:class:`CsphTvdFlow` puts the numerical core :class:`bmi_cspk.core.solver.CsphTvd`
behind Landlab's component interface, as a drop-in alternative to
:class:`landlab.components.OverlandFlow`: it conserves mass to round-off, never
makes a depth negative, handles wet/dry fronts and steps in the bed, and needs
neither a ``h_init`` film nor a ``steep_slopes`` switch.

The adapter adds no physics. Each node of the :class:`~landlab.RasterModelGrid`
is one cell of the core (node fields reshaped to ``grid.shape`` are the core's
``(ny, nx)`` arrays, row 0 south); the node status decides the boundaries
(see :class:`CsphTvdFlow`).
"""

import math
import numbers

import numpy as np
from landlab import Component, NodeStatus, RasterModelGrid

from bmi_cspk.core.solver import CsphTvd
from bmi_cspk.core.specs import friction_law, parse_boundaries, parse_boundary

# Landlab's edge names (as in ``set_closed_boundaries_at_grid_edges``) -> the core's sides.
_EDGE_TO_SIDE = {"right": "east", "top": "north", "left": "west", "bottom": "south"}


def _edge_slices(shape):
    """Index of each edge's nodes in a ``(ny, nx)`` array, corners excluded."""
    return {
        "bottom": (0, slice(1, shape[1] - 1)),
        "top": (shape[0] - 1, slice(1, shape[1] - 1)),
        "left": (slice(1, shape[0] - 1), 0),
        "right": (slice(1, shape[0] - 1), shape[1] - 1),
    }


def _corner_edges(shape):
    """The two edges each corner node of a ``(ny, nx)`` array belongs to."""
    ny, nx = shape
    return {
        (0, 0): ("bottom", "left"),
        (0, nx - 1): ("bottom", "right"),
        (ny - 1, 0): ("top", "left"),
        (ny - 1, nx - 1): ("top", "right"),
    }


def _side_spec(edge, statuses):
    """The core's boundary spec for one grid edge from its (non-corner, not closed) node statuses."""
    kinds = {NodeStatus(s) for s in np.unique(statuses)}
    if NodeStatus.LOOPED in kinds:
        if kinds != {NodeStatus.LOOPED}:
            raise ValueError(
                f"the {edge} edge mixes LOOPED nodes with "
                f"{sorted(k.name for k in kinds - {NodeStatus.LOOPED})} nodes; "
                "a looped edge must be looped along its whole length"
            )
        return "periodic"
    if NodeStatus.FIXED_GRADIENT in kinds:
        if NodeStatus.CORE in kinds:
            raise ValueError(
                f"the {edge} edge mixes FIXED_GRADIENT (open) and CORE perimeter nodes; "
                "the core takes one boundary kind per side, so make them all open or "
                f"close some of them, or pass boundaries={{{edge!r}: ...}}"
            )
        return "open"
    # CORE perimeter nodes have no link across the edge in Landlab, and FIXED_VALUE
    # nodes are held cells whose state is reset every step: a wall serves both.
    return "wall"


def boundary_layout(status, boundaries=None):
    """Map Landlab node statuses to the core's boundaries.

    Parameters
    ----------
    status : ndarray of int, shape (ny, nx)
        ``grid.status_at_node`` reshaped to the grid's shape.
    boundaries : dict, optional
        Per-edge overrides, keys ``"right"``, ``"top"``, ``"left"``, ``"bottom"``,
        values the core's boundary specs.

    Returns
    -------
    closed : ndarray of bool, shape (ny, nx)
        CLOSED nodes: inactive cells, walls to their neighbours.
    held : ndarray of bool, shape (ny, nx)
        FIXED_VALUE nodes whose depth and velocity are held (not on an overridden edge).
    sides : dict
        The core's ``boundaries`` argument, keys ``"west"``, ``"east"``, ``"south"``,
        ``"north"``.
    """
    status = np.asarray(status, dtype=np.uint8)  # a plain copy, not Landlab's live array
    overrides = dict(boundaries or {})
    unknown = sorted(set(overrides) - set(_EDGE_TO_SIDE))
    if unknown:
        raise ValueError(
            f"boundaries: unknown edge(s) {unknown}; use {sorted(_EDGE_TO_SIDE)}"
        )
    closed = status == NodeStatus.CLOSED
    held = status == NodeStatus.FIXED_VALUE

    interior = status[1:-1, 1:-1]
    for kind in (NodeStatus.FIXED_GRADIENT, NodeStatus.LOOPED):
        if np.any(interior == kind):
            rows, cols = np.nonzero(interior == kind)
            nodes = (rows + 1) * status.shape[1] + cols + 1
            raise ValueError(
                f"{kind.name} status at interior node(s) {nodes[:5].tolist()}"
                f"{' ...' if nodes.size > 5 else ''}: only perimeter nodes can be "
                "open or looped; close them (NODATA) or make them FIXED_VALUE (held)"
            )

    sides = {}
    for edge, index in _edge_slices(status.shape).items():
        side = _EDGE_TO_SIDE[edge]
        if edge in overrides:
            parse_boundary(overrides[edge], f"boundaries.{edge}")  # the message names the edge given
            sides[side] = overrides[edge]
            held[index] = False
        else:
            edge_status = status[index]
            sides[side] = _side_spec(edge, edge_status[edge_status != NodeStatus.CLOSED])
    for corner, edges in _corner_edges(status.shape).items():
        if any(edge in overrides for edge in edges):
            held[corner] = False

    parse_boundaries(sides, "boundaries and looped edges (grid.set_looped_boundaries)")
    return closed, held, sides


def _node_values(value, grid, name, *, nonnegative):
    """A scalar or a node array, validated, as a float array of one value per node."""
    values = np.asarray(value, dtype=float)
    if values.ndim != 0 and values.shape != (grid.number_of_nodes,):
        raise ValueError(
            f"{name} must be a scalar or an array of one value per node "
            f"({grid.number_of_nodes},), got shape {values.shape}"
        )
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{name} must be finite")
    if nonnegative and np.any(values < 0.0):
        raise ValueError(f"{name} must be non-negative")
    return np.broadcast_to(values, (grid.number_of_nodes,))


class CsphTvdFlow(Component):
    """Surface-water dynamics with the cSPH-TVD scheme of Khrapov et al. (2011).

    Solves the 2-D shallow-water equations with rain and losses, bed friction,
    external forces, Coriolis and wind on a :class:`~landlab.RasterModelGrid`,
    with the combined SPH (Lagrangian) and TVD (Eulerian) scheme of
    :class:`bmi_cspk.CsphTvd`. Depths stay non-negative, the water volume is
    conserved to round-off, and dry cells need no artificial film of water.

    Mapping to the core
    -------------------
    Every node is a cell of the core, the perimeter nodes included; the node
    status decides what each cell is:

    * ``CLOSED`` (NODATA nodes closed by ``set_watershed_boundary_condition`` or
      ``set_nodata_nodes_to_closed``, closed edges): an inactive cell, a wall to
      its neighbours. Its fields are left as they are.
    * ``FIXED_VALUE`` (Landlab's default perimeter, a watershed outlet): a held
      cell. Its depth and velocity are taken from the fields at the start of every
      :meth:`run_one_step` and reset to them after every sub-step; whatever the
      flow puts into (or draws from) the cell in between leaves (enters) the
      domain and is booked as boundary outflow (inflow). A held cell at zero
      depth is a free outfall, as in ``OverlandFlow``; one at a positive depth is
      a reservoir at fixed stage. Rain on held cells is not applied.
    * ``FIXED_GRADIENT`` on the perimeter: an ordinary cell on a transmissive
      (``"open"``) side.
    * ``LOOPED``: an ordinary cell on a ``"periodic"`` side (both opposite edges
      must be looped); the period is the whole grid, ``nx * dx`` or ``ny * dy``.
    * ``CORE``: an ordinary cell; on the perimeter, behind a wall.

    A grid with no node left to carry flow (all ``CLOSED`` or ``FIXED_VALUE``,
    as Landlab makes a grid of fewer than 3 rows or columns by default) is
    refused. A 1-D channel of N cells is ``RasterModelGrid((3, N + 2))``: one
    row of core nodes between two edges (Landlab itself cannot build a grid of
    one row).

    The side kind of each edge (``"wall"``, ``"open"`` or ``"periodic"``) comes
    from the statuses of its non-corner, not-closed nodes; an edge that mixes
    ``FIXED_GRADIENT`` with ``CORE`` nodes, or ``LOOPED`` with anything, raises
    ``ValueError`` (the core takes one kind per side). ``boundaries`` replaces the
    kind of an edge with any of the core's specs (inflow discharge, depth,
    stage, ...); on such an edge ``CLOSED`` nodes stay walls and every other node
    (corners included) is an ordinary cell. Interior ``FIXED_GRADIENT`` or
    ``LOOPED`` nodes raise ``ValueError``. The component never changes the grid's
    node status, and raises ``ValueError`` if the status changes after it was
    created.

    Time stepping
    -------------
    :meth:`run_one_step` calls the core's ``step(until=end of the call)`` until the
    time left is used up, so a call of ``dt`` seconds lands on ``dt`` exactly;
    after every sub-step the held cells are reset. ``dt=None`` takes one
    stable step. ``surface_water__discharge`` [m**2/s] is the discharge *per unit
    width* (unit discharge) normal to each link, positive in the link direction:
    the face flux averaged over all sub-steps of the call, so ``q * width * dt``
    is the exact volume [m**3] that crossed a link during it.

    Coupling
    --------
    Every :meth:`run_one_step` reads ``topographic__elevation``, the Manning
    coefficient (when given as a field name), ``water__unit_flux_in`` and the
    accelerations afresh, so other components may edit them between calls. The
    source of the core is ``rainfall_intensity + water__unit_flux_in`` (they
    add). Edits of ``surface_water__depth`` or of the velocity fields by other
    components (infiltration, say) are taken up at the next call, node by node,
    with the momentum rebuilt from the edited depth and velocity; the volume they
    add or remove is booked in ``mass_balance["external_edits"]``. Where nobody
    touched the fields the core's state carries over exactly, so splitting a run
    into many calls changes nothing.

    Examples
    --------
    >>> import numpy as np
    >>> from landlab import RasterModelGrid
    >>> from bmi_cspk import CsphTvdFlow

    Rain on a flat, walled box: the water stays where it falls.

    >>> grid = RasterModelGrid((5, 6), xy_spacing=10.0)
    >>> z = grid.add_zeros("topographic__elevation", at="node")
    >>> h = grid.add_zeros("surface_water__depth", at="node")
    >>> grid.set_closed_boundaries_at_grid_edges(True, True, True, True)
    >>> flow = CsphTvdFlow(grid, rainfall_intensity=1.0e-5)
    >>> flow.run_one_step(60.0)
    >>> flow.time
    60.0
    >>> np.allclose(h[grid.core_nodes], 6.0e-4, rtol=1e-12, atol=0.0)
    True
    >>> bool(np.all(grid.at_link["surface_water__discharge"] == 0.0))
    True
    >>> balance = flow.mass_balance
    >>> round(balance["sources"], 9), round(balance["storage"], 9)
    (0.72, 0.72)
    >>> bool(balance["closure_error"] < 1e-13)
    True

    A pond behind the west half of a sloping plane drains through a single
    outlet node on the south edge; no water leaves anywhere else.

    >>> grid = RasterModelGrid((6, 8), xy_spacing=5.0)
    >>> z = grid.add_field("topographic__elevation", 0.01 * grid.y_of_node, at="node")
    >>> h = grid.add_zeros("surface_water__depth", at="node")
    >>> h[(grid.x_of_node < 20.0) & (grid.status_at_node == 0)] = 0.2
    >>> grid.set_closed_boundaries_at_grid_edges(True, True, True, True)
    >>> outlet = 3
    >>> grid.status_at_node[outlet] = grid.BC_NODE_IS_FIXED_VALUE
    >>> flow = CsphTvdFlow(grid, mannings_n=0.03)
    >>> for _ in range(10):
    ...     flow.run_one_step(30.0)
    >>> bool(h.min() >= 0.0)
    True
    >>> balance = flow.mass_balance
    >>> bool(balance["boundary_outflow"] > 0.0), balance["boundary_inflow"]
    (True, 0.0)
    >>> bool(balance["closure_error"] < 1e-12)
    True

    The outflow equals the discharge through the outlet node's links.

    >>> q = grid.at_link["surface_water__discharge"]
    >>> links = grid.links_at_node[outlet]
    >>> inflow_to_outlet = np.sum(
    ...     (q[links] * grid.link_dirs_at_node[outlet])[links >= 0]
    ... )
    >>> bool(inflow_to_outlet > 0.0)
    True

    References
    ----------
    **Required Software Citation(s) Specific to this Component**

    Khrapov, S. S., Khoperskov, A. V., Kuz'min, N. M., Pisarev, A. V.,
    Kobelev, I. A. (2011). A numerical scheme for simulating the dynamics of
    surface water on the basis of the combined SPH-TVD approach. Numerical
    Methods and Programming 12, 282-297.
    """

    _name = "CsphTvdFlow"

    _unit_agnostic = False

    _cite_as = """@article{khrapov2011numerical,
        title={A numerical scheme for simulating the dynamics of surface
            water on the basis of the combined {SPH--TVD} approach},
        author={Khrapov, Sergey S and Khoperskov, Alexander V and
            Kuz'min, Nikolay M and Pisarev, Andrey V and
            Kobelev, Ivan A},
        journal={Numerical Methods and Programming},
        volume={12},
        pages={282--297},
        year={2011}
        }
    """

    _info = {
        "surface_water__depth": {
            "dtype": float,
            "intent": "inout",
            "optional": False,
            "units": "m",
            "mapping": "node",
            "doc": "Depth of water on the surface",
        },
        "surface_water__discharge": {
            "dtype": float,
            "intent": "out",
            "optional": True,
            "units": "m**2/s",
            "mapping": "link",
            # Landlab's shared doc string (every component that writes this
            # field uses it); the per-unit-width meaning is in the units and
            # in the class docstring ("Time stepping").
            "doc": "Volumetric discharge of surface water",
        },
        "surface_water__x_acceleration": {
            "dtype": float,
            "intent": "in",
            "optional": True,
            "units": "m/s**2",
            "mapping": "node",
            "doc": (
                "External body force per unit mass on the surface water, x "
                "component (added to friction, Coriolis and wind)"
            ),
        },
        "surface_water__x_velocity": {
            "dtype": float,
            "intent": "inout",
            "optional": True,
            "units": "m/s",
            "mapping": "node",
            "doc": "Depth-averaged velocity of the surface water, x component",
        },
        "surface_water__y_acceleration": {
            "dtype": float,
            "intent": "in",
            "optional": True,
            "units": "m/s**2",
            "mapping": "node",
            "doc": (
                "External body force per unit mass on the surface water, y "
                "component (added to friction, Coriolis and wind)"
            ),
        },
        "surface_water__y_velocity": {
            "dtype": float,
            "intent": "inout",
            "optional": True,
            "units": "m/s",
            "mapping": "node",
            "doc": "Depth-averaged velocity of the surface water, y component",
        },
        "topographic__elevation": {
            "dtype": float,
            "intent": "in",
            "optional": False,
            "units": "m",
            "mapping": "node",
            "doc": "Land surface topographic elevation",
        },
        "water__unit_flux_in": {
            "dtype": float,
            "intent": "in",
            "optional": True,
            "units": "m/s",
            "mapping": "node",
            "doc": (
                "External volume water per area per time input to each node "
                "(e.g., rainfall rate)"
            ),
        },
        "water_surface__elevation": {
            "dtype": float,
            "intent": "out",
            "optional": False,
            "units": "m",
            "mapping": "node",
            "doc": "Elevation of the water surface.",
        },
    }

    def __init__(
        self,
        grid,
        *,
        mannings_n=0.0,
        rainfall_intensity=0.0,
        courant=0.5,
        limiter="minmod",
        riemann="hll",
        boundaries=None,
        g=9.81,
        chezy=None,
        coriolis=None,
        wind=None,
        viscosity=0.0,
    ):
        """Create the component and its core solver.

        Parameters
        ----------
        grid : RasterModelGrid
            The grid; ``topographic__elevation`` and ``surface_water__depth``
            must exist at nodes (zeros are fine: a dry domain is legal).
        mannings_n : float, array of float, or str, optional
            Manning's n [s m^-1/3]: a scalar, one value per node, or the name
            of a node field read afresh at every call. Zero: no Manning friction.
        rainfall_intensity : float or array of float, optional
            Rain [m/s], scalar or one value per node, added to
            ``water__unit_flux_in``; see the property of that name.
        courant : float, optional
            Courant number ``K`` of the time step (eq. 26), ``0 < K < 1``.
        limiter : str, optional
            Slope limiter of the TVD stage (``"minmod"`` and the core's others).
        riemann : str, optional
            Riemann solver of the TVD stage (``"hll"`` and the core's others).
        boundaries : dict, optional
            Per-edge override of the boundary kind, keys ``"right"``, ``"top"``,
            ``"left"``, ``"bottom"``, values the core's specs: ``"wall"``,
            ``"open"``, ``"periodic"``, ``{"discharge": q}`` (inflow, m^2/s into
            the domain), ``{"depth": h}``, ``{"stage": eta}``,
            ``{"discharge": q, "depth": h}``.
        g : float, optional
            Acceleration due to gravity [m/s^2].
        chezy : float or array of float, optional
            Chezy coefficient [m^0.5/s], scalar or one value per node.
        coriolis : float, optional
            Coriolis parameter ``f`` [1/s].
        wind : tuple of (float or array of float), optional
            10-m wind ``(wx, wy)`` [m/s], scalars or one value per node.
        viscosity : float, optional
            Turbulent viscosity [m^2/s].
        """
        if not isinstance(grid, RasterModelGrid):
            raise TypeError(
                f"CsphTvdFlow needs a RasterModelGrid, got {type(grid).__name__}"
            )
        super().__init__(grid)
        self.initialize_output_fields()
        for name in (
            "surface_water__x_velocity",
            "surface_water__y_velocity",
            "surface_water__discharge",
        ):
            at = self._info[name]["mapping"]
            if name not in grid[at]:
                grid.add_zeros(name, at=at, units=self._info[name]["units"])

        self._shape = grid.shape
        self._area = grid.dx * grid.dy
        self._status = grid.status_at_node.copy()
        closed, held, sides = boundary_layout(
            self._status.reshape(self._shape), boundaries
        )
        if not np.any(~closed & ~held):
            # Landlab's perimeter nodes are FIXED_VALUE by default, and a grid of
            # fewer than 3 rows or columns is all perimeter.
            raise ValueError(
                f"CsphTvdFlow: no node of the grid of shape {grid.shape} can carry flow: every one "
                "is CLOSED or FIXED_VALUE (held). A 1-D channel of N cells is "
                "RasterModelGrid((3, N + 2)), with one row of core nodes"
            )
        self._active = ~closed.reshape(-1)
        self._held = np.flatnonzero(held)
        friction_law(None if np.ndim(mannings_n) == 0 and mannings_n == 0.0 else mannings_n, chezy,
                     ("mannings_n", "chezy"))
        self._mannings_n = None if chezy is not None else self._check_mannings_n(mannings_n)
        self.rainfall_intensity = rainfall_intensity
        self._link_faces = self._map_links_to_faces()

        depth, u, v = self._fields_state()
        depth = np.where(self._active, depth, 0.0)
        hu = np.where(self._active, u * depth, 0.0)
        hv = np.where(self._active, v * depth, 0.0)
        self._core = CsphTvd(
            self._bed_for_core(),
            grid.dx,
            grid.dy,
            depth=depth.reshape(self._shape),
            hu=hu.reshape(self._shape),
            hv=hv.reshape(self._shape),
            boundaries=sides,
            closed=closed,
            courant=courant,
            limiter=limiter,
            riemann=riemann,
            gravity=g,
            manning_n=None if chezy is not None else self._mannings_n_values().reshape(self._shape),
            chezy=self._reshape_optional(chezy, "chezy"),
            coriolis=coriolis,
            wind=self._reshape_wind(wind),
            viscosity=viscosity,
        )
        self._time = 0.0
        self._substeps = 0
        self._write_fields(np.zeros(self._core.face_flux_x.shape),
                           np.zeros(self._core.face_flux_y.shape))

    # -- parameters ---------------------------------------------------------

    @property
    def rainfall_intensity(self):
        """Rain [m/s] on every node (scalar or one value per node), >= 0.

        Set it between calls, as with ``OverlandFlow``. It adds to the
        ``water__unit_flux_in`` field (which may be negative, for losses).
        """
        return self._rainfall_intensity

    @rainfall_intensity.setter
    def rainfall_intensity(self, new_val):
        _node_values(new_val, self._grid, "rainfall_intensity", nonnegative=True)
        self._rainfall_intensity = new_val

    def _check_mannings_n(self, mannings_n):
        if isinstance(mannings_n, str):
            if mannings_n not in self._grid.at_node:
                raise ValueError(
                    f"mannings_n: no node field named {mannings_n!r} on the grid"
                )
            return mannings_n
        return _node_values(mannings_n, self._grid, "mannings_n", nonnegative=True)

    def _mannings_n_values(self):
        if isinstance(self._mannings_n, str):
            return _node_values(
                self._grid.at_node[self._mannings_n], self._grid,
                f"mannings_n (field {self._mannings_n!r})", nonnegative=True,
            )
        return self._mannings_n

    def _reshape_optional(self, value, name):
        if value is None:
            return None
        values = np.asarray(value, dtype=float)
        if values.ndim == 0:
            return float(values)
        return _node_values(values, self._grid, name, nonnegative=False).reshape(
            self._shape
        )

    def _reshape_wind(self, wind):
        if wind is None:
            return None
        try:
            wx, wy = wind
        except (TypeError, ValueError):
            raise ValueError("wind must be a pair (wx, wy) of 10-m wind speeds") from None
        return self._reshape_optional(wx, "wind[0]"), self._reshape_optional(wy, "wind[1]")

    # -- grid <-> core ------------------------------------------------------

    def _map_links_to_faces(self):
        """Flat indices into the core's x- and y-face arrays of every link."""
        nx = self._shape[1]
        tail, head = self._grid.nodes_at_link.T
        row, col = np.divmod(tail, nx)
        horizontal = head == tail + 1
        x_links = np.flatnonzero(horizontal)
        y_links = np.flatnonzero(~horizontal)
        x_faces = row[x_links] * (nx + 1) + col[x_links] + 1
        y_faces = (row[y_links] + 1) * nx + col[y_links]
        return x_links, x_faces, y_links, y_faces

    def _fields_state(self):
        at = self._grid.at_node
        return (
            at["surface_water__depth"],
            at["surface_water__x_velocity"],
            at["surface_water__y_velocity"],
        )

    def _bed_for_core(self):
        bed = self._grid.at_node["topographic__elevation"]
        if not np.all(np.isfinite(bed[self._active])):
            raise ValueError(
                "topographic__elevation must be finite at every node that is not CLOSED"
            )
        return bed.reshape(self._shape).astype(float)

    def _read_fields(self):
        """Bring the grid's fields into the core before a call."""
        if not np.array_equal(self._grid.status_at_node, self._status):
            raise ValueError(
                "grid.status_at_node changed since this CsphTvdFlow was created; "
                "create a new component for the new boundaries"
            )
        core = self._core
        core.bed[...] = self._bed_for_core()
        if self._mannings_n is not None:
            core.manning_n[...] = self._mannings_n_values().reshape(self._shape)

        source = _node_values(
            self._rainfall_intensity, self._grid, "rainfall_intensity", nonnegative=True
        ).copy()
        if "water__unit_flux_in" in self._grid.at_node:
            source += _node_values(
                self._grid.at_node["water__unit_flux_in"], self._grid,
                "water__unit_flux_in", nonnegative=False,
            )
        source[~self._active] = 0.0
        source[self._held] = 0.0
        core.source[...] = source.reshape(self._shape)

        for name, force in (
            ("surface_water__x_acceleration", core.force_x),
            ("surface_water__y_acceleration", core.force_y),
        ):
            if name in self._grid.at_node:
                force[...] = _node_values(
                    self._grid.at_node[name], self._grid, name, nonnegative=False
                ).reshape(self._shape)
            else:
                force[...] = 0.0

        self._take_edits()
        h, hu, hv = (a.reshape(-1) for a in (core.depth, core.hu, core.hv))
        self._hold_h = h[self._held].copy()
        self._hold_hu = hu[self._held].copy()
        self._hold_hv = hv[self._held].copy()

    def _take_edits(self):
        """Rebuild the core's state at nodes whose depth or velocity fields were edited."""
        depth, u, v = self._fields_state()
        edited = self._active & (
            (depth != self._last_depth) | (u != self._last_u) | (v != self._last_v)
        )
        if not np.any(edited):
            return
        new_h, new_u, new_v = depth[edited], u[edited], v[edited]
        if not np.all(np.isfinite(new_h)) or np.any(new_h < 0.0):
            raise ValueError("surface_water__depth must be finite and non-negative")
        if not (np.all(np.isfinite(new_u)) and np.all(np.isfinite(new_v))):
            raise ValueError(
                "surface_water__x_velocity and surface_water__y_velocity must be finite"
            )
        # the core books the volume this adds as an external edit at its next step
        h, hu, hv = (a.reshape(-1) for a in (self._core.depth, self._core.hu, self._core.hv))
        h[edited] = new_h
        hu[edited] = new_u * new_h
        hv[edited] = new_v * new_h

    def _hold(self):
        """Reset the held cells after a sub-step, booking the exchanged volume."""
        h, hu, hv = (a.reshape(-1) for a in (self._core.depth, self._core.hu, self._core.hv))
        gained = (h[self._held] - self._hold_h) * self._area
        h[self._held] = self._hold_h
        hu[self._held] = self._hold_hu
        hv[self._held] = self._hold_hv
        self._core.book_boundary_exchange(-float(np.sum(gained[gained < 0.0])),
                                          float(np.sum(gained[gained > 0.0])))

    def _write_fields(self, flux_x, flux_y):
        """Write the core's state and the mean face fluxes back to the grid."""
        at = self._grid.at_node
        depth, u, v = self._fields_state()
        active = self._active
        depth[active] = self._core.depth.reshape(-1)[active]
        core_u, core_v = self._core.velocity()
        u[active] = core_u.reshape(-1)[active]
        v[active] = core_v.reshape(-1)[active]
        at["water_surface__elevation"][:] = depth + at["topographic__elevation"]
        self._last_depth = depth.copy()
        self._last_u = u.copy()
        self._last_v = v.copy()

        x_links, x_faces, y_links, y_faces = self._link_faces
        q = self._grid.at_link["surface_water__discharge"]
        q[x_links] = flux_x.reshape(-1)[x_faces]
        q[y_links] = flux_y.reshape(-1)[y_faces]

    # -- running --------------------------------------------------------------

    def run_one_step(self, dt=None):
        """Advance the flow by ``dt`` seconds, in as many stable sub-steps as needed.

        Parameters
        ----------
        dt : float, optional
            Duration [s]; the last sub-step is shortened to land exactly on it.
            ``None``: a single stable step (CFL, eq. 26) of the core's choosing.
        """
        if dt is not None:
            if isinstance(dt, (bool, np.bool_)) or not isinstance(dt, numbers.Real):
                raise TypeError(f"dt must be a number of seconds (or None), got {dt!r} "
                                f"({type(dt).__name__})")
            if not (math.isfinite(dt) and dt > 0.0):
                raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
        self._read_fields()
        core = self._core
        flux_x = np.zeros(core.face_flux_x.shape)
        flux_y = np.zeros(core.face_flux_y.shape)
        substeps = 0
        elapsed = 0.0
        target = None if dt is None else core.time + dt
        while True:
            taken = core.step(until=target)
            self._hold()
            flux_x += core.face_flux_x * taken
            flux_y += core.face_flux_y * taken
            substeps += 1
            elapsed += taken
            if dt is None or core.time == target:
                break
        duration = elapsed if dt is None else dt
        self._time += duration
        self._substeps = substeps
        self._write_fields(flux_x / duration, flux_y / duration)

    @property
    def time(self):
        """Simulated time [s] since the component was created."""
        return self._time

    @property
    def last_dt(self):
        """Length [s] of the last sub-step taken (0.0 before the first)."""
        return self._core.last_dt

    @property
    def substeps(self):
        """Number of sub-steps the last :meth:`run_one_step` took."""
        return self._substeps

    @property
    def core(self):
        """The :class:`bmi_cspk.CsphTvd` solver underneath (its state is the grid's)."""
        return self._core

    @property
    def mass_balance(self):
        """Cumulative water budget [m^3] since the component was created.

        Keys: ``storage`` (volume now in the active cells), ``initial``,
        ``sources`` (net volume added by rain and ``water__unit_flux_in``),
        ``boundary_inflow`` and ``boundary_outflow`` (through the sides and the
        held cells), ``external_edits`` (net volume added by edits of
        ``surface_water__depth`` between calls, or of ``core.depth``) and
        ``closure_error``, the relative error ``|storage - initial - sources -
        external_edits - boundary_inflow + boundary_outflow|`` over the largest
        of those terms: the core's budget (:attr:`CsphTvd.mass_balance`).
        """
        return self._core.mass_balance
