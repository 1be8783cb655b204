"""Tests of the Landlab component CsphTvdFlow (bmi_cspk/component.py)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from landlab import HexModelGrid, NodeStatus, RasterModelGrid
from landlab.components import (
    COMPONENTS,
    LinearDiffuser,
    PrecipitationDistribution,
)
from landlab.io import esri_ascii

from bmi_cspk import CsphTvd, CsphTvdFlow
from bmi_cspk.component import boundary_layout

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "landlab_rainfall_runoff.py"

_REQUIRED_ATTRS = {"doc", "mapping", "dtype", "intent", "optional", "units"}
_VALID_LOCS = {"grid", "node", "link", "patch", "corner", "face", "cell"}

C, FV, FG, LOOP, CORE = (
    NodeStatus.CLOSED,
    NodeStatus.FIXED_VALUE,
    NodeStatus.FIXED_GRADIENT,
    NodeStatus.LOOPED,
    NodeStatus.CORE,
)


def _grid(shape=(6, 7), spacing=10.0, z=0.0, h=0.0):
    grid = RasterModelGrid(shape, xy_spacing=spacing)
    grid.add_field("topographic__elevation", np.broadcast_to(z, grid.number_of_nodes).astype(float), at="node")
    grid.add_field("surface_water__depth", np.broadcast_to(h, grid.number_of_nodes).astype(float), at="node")
    return grid


def _volume(grid):
    active = grid.status_at_node != C
    return float(grid.at_node["surface_water__depth"][active].sum()) * grid.dx * grid.dy


def _inflow_to_node(grid, node):
    """Discharge [m^3/s] into ``node`` from the unit discharges on its links."""
    links = grid.links_at_node[node]
    dirs = grid.link_dirs_at_node[node]
    present = links >= 0
    links, dirs = links[present], dirs[present]
    width = np.where(np.isin(links, grid.horizontal_links), grid.dy, grid.dx)
    return float(np.sum(grid.at_link["surface_water__discharge"][links] * dirs * width))


def _load(name):
    path = DATA / name
    if not path.exists():
        pytest.skip(f"{path} not available")
    with open(path) as stream:
        nodata = esri_ascii.parse(stream.read())["nodata_value"]
    with open(path) as stream:
        grid = esri_ascii.load(stream, name="topographic__elevation", at="node")
    return grid, nodata


# -- Landlab's component conventions (as landlab/tests/components/test_components.py) --


def test_info_has_exactly_the_six_keys_valid_dtypes_and_locations():
    for name, meta in CsphTvdFlow._info.items():
        assert set(meta) == _REQUIRED_ATTRS, name
        np.dtype(meta["dtype"])
        assert meta["mapping"] in _VALID_LOCS, name
        assert meta["intent"] in ("in", "out", "inout"), name
        assert isinstance(meta["optional"], bool), name


def test_fields_as_specified():
    expected = {
        "topographic__elevation": ("node", "in", False, "m"),
        "surface_water__depth": ("node", "inout", False, "m"),
        "water_surface__elevation": ("node", "out", False, "m"),
        "surface_water__x_velocity": ("node", "inout", True, "m/s"),
        "surface_water__y_velocity": ("node", "inout", True, "m/s"),
        "surface_water__discharge": ("link", "out", True, "m**2/s"),
        "water__unit_flux_in": ("node", "in", True, "m/s"),
        "surface_water__x_acceleration": ("node", "in", True, "m/s**2"),
        "surface_water__y_acceleration": ("node", "in", True, "m/s**2"),
        "soil_water_infiltration__depth": ("node", "inout", True, "m"),
    }
    got = {
        name: (m["mapping"], m["intent"], m["optional"], m["units"])
        for name, m in CsphTvdFlow._info.items()
    }
    assert got == expected
    assert all(m["dtype"] is float for m in CsphTvdFlow._info.values())


def test_name_citation_and_unit_agnostic_flag():
    assert CsphTvdFlow.name == "CsphTvdFlow"
    assert CsphTvdFlow._unit_agnostic is False
    assert CsphTvdFlow.unit_agnostic is False
    cite = CsphTvdFlow.cite_as
    assert cite.lstrip().startswith("@article{")
    for word in ("Khrapov", "Khoperskov", "SPH--TVD", "2011", "Numerical Methods and Programming"):
        assert word in cite


def test_doc_strings_identical_to_landlab_for_shared_names():
    landlab_docs = {}
    for comp in COMPONENTS:
        for name, meta in comp._info.items():
            landlab_docs.setdefault(name, set()).add(meta["doc"])
    shared = set(CsphTvdFlow._info) & set(landlab_docs)
    assert {
        "surface_water__discharge",
        "topographic__elevation",
        "surface_water__depth",
        "water_surface__elevation",
        "water__unit_flux_in",
        "soil_water_infiltration__depth",
    } <= shared
    for name in shared:
        assert landlab_docs[name] == {CsphTvdFlow._info[name]["doc"]}, name


def test_discharge_is_documented_per_unit_width():
    # Landlab's doc string is shared; the per-unit-width meaning lives in the
    # units and in the component's docstring.
    assert CsphTvdFlow.var_units("surface_water__discharge") == "m**2/s"
    assert "*per unit\n    width* (unit discharge)" in CsphTvdFlow.__doc__


# Landlab's own component conventions (tests/components/test_components.py in
# Landlab's repository), run with CsphTvdFlow among Landlab's components.
_REQUIRED_INFO = {"doc", "mapping", "dtype", "intent", "optional", "units"}
_VALID_LOCATIONS = ("grid", "node", "link", "patch", "corner", "face", "cell")


def test_landlab_component_metadata_convention():
    grid = RasterModelGrid((10, 10))
    assert CsphTvdFlow._unit_agnostic in (True, False)
    for name, info in CsphTvdFlow._info.items():
        if "in" in info["intent"]:
            grid.add_zeros(name, at=info["mapping"], dtype=info["dtype"])
        assert set(info) == _REQUIRED_INFO, name
        assert info["mapping"] in _VALID_LOCATIONS, name
    CsphTvdFlow(grid)
    for name, info in CsphTvdFlow._info.items():
        if "out" in info["intent"] and not info["optional"]:
            assert name in grid[info["mapping"]], name
            assert grid[info["mapping"]][name].dtype == info["dtype"], name


def test_landlab_consistent_doc_names_with_csphtvdflow_appended():
    docs = {}
    for comp in [*COMPONENTS, CsphTvdFlow]:
        for name, info in comp._info.items():
            docs.setdefault(name, {}).setdefault(info["doc"], []).append(comp.__name__)
    inconsistent = {name: by_doc for name, by_doc in docs.items() if len(by_doc) > 1}
    assert not inconsistent, inconsistent
    assert CsphTvdFlow.var_units("surface_water__discharge") == "m**2/s"


@pytest.mark.parametrize("optional_inputs", [True, False])
def test_zeroed_inputs_create_outputs_and_a_dry_domain_runs(optional_inputs):
    grid = RasterModelGrid((10, 10))
    for name, meta in CsphTvdFlow._info.items():
        if meta["intent"].startswith("in") and (optional_inputs or not meta["optional"]):
            grid.add_zeros(name, at=meta["mapping"], dtype=meta["dtype"])
    flow = CsphTvdFlow(grid)
    for name, meta in CsphTvdFlow._info.items():
        if meta["intent"].endswith("out"):
            assert name in grid[meta["mapping"]], name
            assert grid[meta["mapping"]][name].dtype == meta["dtype"], name
    flow.run_one_step(5.0)
    assert flow.time == 5.0
    assert np.all(grid.at_node["surface_water__depth"] == 0.0)
    assert np.all(grid.at_link["surface_water__discharge"] == 0.0)
    assert flow.mass_balance["storage"] == 0.0


def test_missing_required_input_is_reported_by_landlab():
    grid = RasterModelGrid((4, 4))
    grid.add_zeros("topographic__elevation", at="node")
    with pytest.raises(Exception, match="missing required input field: surface_water__depth"):
        CsphTvdFlow(grid)


# -- bad input ------------------------------------------------------------------------


def test_bad_arguments_raise_with_the_argument_named():
    grid = _grid()
    with pytest.raises(ValueError, match="rainfall_intensity must be non-negative"):
        CsphTvdFlow(grid, rainfall_intensity=-1.0)
    flow = CsphTvdFlow(grid)
    with pytest.raises(ValueError, match="rainfall_intensity must be non-negative"):
        flow.rainfall_intensity = -np.ones(grid.number_of_nodes)
    with pytest.raises(ValueError,
                       match=r"rainfall_intensity must be a scalar or an array of one value per node \(42,\)"):
        flow.rainfall_intensity = np.ones(3)
    with pytest.raises(ValueError, match="mannings_n: no node field named 'roughness'"):
        CsphTvdFlow(grid, mannings_n="roughness")
    with pytest.raises(ValueError, match="mannings_n must be finite"):
        CsphTvdFlow(grid, mannings_n=np.nan)
    with pytest.raises(ValueError, match=r"boundaries: unknown edge\(s\) \['west'\]"):
        CsphTvdFlow(grid, boundaries={"west": "open"})
    with pytest.raises(ValueError, match="wind must be a pair"):
        CsphTvdFlow(grid, wind=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="dt must be a positive finite number"):
        flow.run_one_step(0.0)
    with pytest.raises(ValueError, match="dt must be a positive finite number"):
        flow.run_one_step(np.inf)
    with pytest.raises(ValueError, match="mannings_n and chezy: give one bed-friction law"):
        CsphTvdFlow(grid, mannings_n=0.03, chezy=40.0)
    hexgrid = HexModelGrid((3, 3))
    hexgrid.add_zeros("topographic__elevation", at="node")
    hexgrid.add_zeros("surface_water__depth", at="node")
    with pytest.raises(TypeError, match="needs a RasterModelGrid, got HexModelGrid"):
        CsphTvdFlow(hexgrid)


def test_bad_fields_between_calls_raise():
    grid = _grid(h=0.1)
    flow = CsphTvdFlow(grid)
    grid.at_node["surface_water__depth"][10] = -0.5
    with pytest.raises(ValueError, match="surface_water__depth must be finite and non-negative"):
        flow.run_one_step(1.0)
    grid.at_node["surface_water__depth"][10] = 0.1
    grid.at_node["topographic__elevation"][10] = np.nan
    with pytest.raises(ValueError, match="topographic__elevation must be finite at every node that is not CLOSED"):
        flow.run_one_step(1.0)
    grid.at_node["topographic__elevation"][10] = 0.0
    grid.add_field("water__unit_flux_in", np.full(grid.number_of_nodes, np.inf), at="node")
    with pytest.raises(ValueError, match="water__unit_flux_in must be finite"):
        flow.run_one_step(1.0)
    grid.at_node["water__unit_flux_in"][:] = 0.0
    grid.at_node["surface_water__x_velocity"][10] = np.nan
    with pytest.raises(ValueError, match="surface_water__x_velocity and surface_water__y_velocity must be finite"):
        flow.run_one_step(1.0)


def test_status_change_after_creation_raises_and_status_is_never_touched():
    grid = _grid()
    grid.set_closed_boundaries_at_grid_edges(True, False, True, False)
    before = grid.status_at_node.copy()
    flow = CsphTvdFlow(grid, boundaries={"bottom": {"discharge": 0.1}})
    flow.run_one_step(2.0)
    assert np.array_equal(grid.status_at_node, before)
    grid.status_at_node[8] = C
    with pytest.raises(ValueError, match="status_at_node changed since this CsphTvdFlow was created"):
        flow.run_one_step(1.0)


# -- the mapping of node status to the core's boundaries -----------------------------


def _status(rows):
    return np.array(rows, dtype=np.uint8)


def test_layout_landlab_default_perimeter_is_held():
    status = RasterModelGrid((4, 5)).status_at_node.reshape(4, 5)
    closed, held, sides = boundary_layout(status)
    assert not closed.any()
    assert np.array_equal(held, status == FV)
    assert sides == dict.fromkeys(("south", "north", "west", "east"), "wall")


def test_layout_watershed_outlet_closed_mask_and_open_edges():
    status = _status(
        [
            [C, C, FV, C, C],
            [C, CORE, CORE, CORE, FG],
            [C, CORE, C, CORE, FG],
            [C, C, C, C, C],
        ]
    )
    closed, held, sides = boundary_layout(status)
    assert np.array_equal(closed, status == C)
    assert np.flatnonzero(held).tolist() == [2]
    assert sides == {"south": "wall", "north": "wall", "west": "wall", "east": "open"}


def test_layout_looped_edges_are_periodic_in_pairs():
    grid = RasterModelGrid((4, 5))
    grid.set_looped_boundaries(True, False)
    closed, held, sides = boundary_layout(grid.status_at_node.reshape(4, 5))
    assert sides["south"] == sides["north"] == "periodic"
    assert sides["west"] == sides["east"] == "wall"
    assert held[1:-1, 0].all() and not held[0].any() and not held[-1].any()

    one_sided = np.array(grid.status_at_node.reshape(4, 5))
    one_sided[-1, 1:-1] = C
    with pytest.raises(ValueError, match="the south side is periodic but the north side is not"):
        boundary_layout(one_sided)


def test_layout_overrides_replace_an_edge_and_release_its_held_nodes():
    status = RasterModelGrid((4, 5)).status_at_node.reshape(4, 5)
    spec = {"discharge": 0.2, "depth": 0.1}
    closed, held, sides = boundary_layout(status, {"left": spec, "top": "open"})
    assert sides == {"west": spec, "north": "open", "south": "wall", "east": "wall"}
    assert not held[:, 0].any() and not held[-1].any()
    assert held[0, 1:].all() and held[:-1, -1].all()


@pytest.mark.parametrize(
    "rows, message",
    [
        (
            [[C, FG, CORE, FG, C], [C, CORE, CORE, CORE, C], [C, C, C, C, C]],
            "the bottom edge mixes FIXED_GRADIENT \\(open\\) and CORE perimeter nodes",
        ),
        (
            [[C, LOOP, FV, LOOP, C], [C, CORE, CORE, CORE, C], [C, LOOP, LOOP, LOOP, C]],
            "the bottom edge mixes LOOPED nodes with \\['FIXED_VALUE'\\] nodes",
        ),
        (
            [[C, C, C, C, C], [C, CORE, FG, CORE, C], [C, C, C, C, C]],
            "FIXED_GRADIENT status at interior node\\(s\\) \\[7\\]",
        ),
        (
            [[C, C, C, C, C], [C, LOOP, CORE, CORE, C], [C, C, C, C, C]],
            "LOOPED status at interior node\\(s\\) \\[6\\]",
        ),
    ],
)
def test_layout_inexpressible_statuses_raise(rows, message):
    with pytest.raises(ValueError, match=message):
        boundary_layout(_status(rows))


def test_links_map_to_core_faces_with_link_sign():
    """Flow east and north: every active link carries positive discharge."""
    grid = _grid((5, 6), h=1.0)
    grid.set_looped_boundaries(True, True)
    grid.at_node["surface_water__x_velocity"] = np.full(grid.number_of_nodes, 0.3)
    grid.at_node["surface_water__y_velocity"] = np.full(grid.number_of_nodes, 0.2)
    flow = CsphTvdFlow(grid)
    flow.run_one_step(5.0)
    q = grid.at_link["surface_water__discharge"]
    np.testing.assert_allclose(q[grid.horizontal_links], 0.3, rtol=1e-12)
    np.testing.assert_allclose(q[grid.vertical_links], 0.2, rtol=1e-12)
    x_faces = flow.core.face_flux_x
    np.testing.assert_array_equal(
        q[grid.horizontal_links].reshape(5, 5), x_faces[:, 1:-1]
    )


# -- boundary behaviour -------------------------------------------------------------


def _tilted_watershed(interior_outlet=False):
    """A plane tilted south and towards the middle; walls all round but one outlet.

    The outlet is on the south edge, or (``interior_outlet``) in the row above
    it with the rest of that row closed, as ``set_watershed_boundary_condition``
    leaves an outlet next to NODATA.
    """
    grid = _grid((8, 7), spacing=5.0)
    x, y = grid.x_of_node, grid.y_of_node
    grid.at_node["topographic__elevation"][:] = 0.02 * y + 0.01 * np.abs(x - 15.0)
    grid.set_closed_boundaries_at_grid_edges(True, True, True, True)
    outlet = 3
    if interior_outlet:
        grid.status_at_node[7:14] = C
        outlet = 10
    grid.status_at_node[outlet] = FV
    return grid, outlet


@pytest.mark.parametrize("interior_outlet", [False, True])
def test_water_leaves_only_through_the_outlet(interior_outlet):
    grid, outlet = _tilted_watershed(interior_outlet)
    flow = CsphTvdFlow(grid, mannings_n=0.03, rainfall_intensity=2e-5)
    closed = grid.status_at_node == C
    tail, head = grid.nodes_at_link.T
    into_wall = closed[tail] ^ closed[head]
    outflow = 0.0
    for _ in range(20):
        flow.run_one_step(15.0)
        assert np.all(grid.at_link["surface_water__discharge"][into_wall] == 0.0)
        outflow += _inflow_to_node(grid, outlet) * 15.0
    budget = flow.mass_balance
    assert budget["boundary_inflow"] == 0.0
    assert outflow > 0.1 * budget["sources"]
    assert budget["boundary_outflow"] == pytest.approx(outflow, rel=1e-12)
    assert grid.at_node["surface_water__depth"][outlet] == 0.0
    rain = 2e-5 * 300.0 * (np.count_nonzero(~closed) - 1) * grid.dx * grid.dy
    assert budget["sources"] == pytest.approx(rain, rel=1e-13)
    assert abs(_volume(grid) + outflow - rain) <= 1e-12 * rain
    assert budget["closure_error"] < 1e-13


def test_nan_topography_is_allowed_at_closed_nodes():
    grid, outlet = _tilted_watershed()
    z = grid.at_node["topographic__elevation"]
    z[grid.status_at_node == C] = np.nan  # NODATA kept as NaN
    z[24] = np.nan
    grid.status_at_node[24] = C  # an interior NODATA hole
    grid.at_node["surface_water__depth"][grid.status_at_node == CORE] = 0.05
    flow = CsphTvdFlow(grid, mannings_n=0.03)
    flow.run_one_step(30.0)
    assert np.all(np.isfinite(grid.at_node["surface_water__depth"]))
    assert grid.at_node["surface_water__depth"][24] == 0.0
    assert flow.mass_balance["boundary_outflow"] > 0.0
    assert flow.mass_balance["closure_error"] < 1e-13


def test_fixed_value_edge_is_a_reservoir_at_held_depth():
    grid = _grid((5, 8), spacing=10.0)
    grid.set_closed_boundaries_at_grid_edges(True, True, False, True)
    left = np.flatnonzero(grid.status_at_node == FV)
    grid.at_node["surface_water__depth"][left] = 0.5
    flow = CsphTvdFlow(grid)
    for _ in range(4):
        flow.run_one_step(10.0)
        np.testing.assert_array_equal(grid.at_node["surface_water__depth"][left], 0.5)
    budget = flow.mass_balance
    assert budget["boundary_inflow"] > 0.0
    assert budget["storage"] - budget["initial"] == pytest.approx(
        budget["boundary_inflow"] - budget["boundary_outflow"], rel=1e-12
    )
    assert budget["closure_error"] < 1e-13


def test_fixed_gradient_edge_is_open():
    grid = _grid((5, 8), spacing=10.0, h=0.2)
    grid.at_node["topographic__elevation"][:] = -0.01 * grid.x_of_node
    grid.set_closed_boundaries_at_grid_edges(False, True, True, True)
    grid.status_at_node[grid.nodes_at_right_edge[1:-1]] = FG
    flow = CsphTvdFlow(grid, mannings_n=0.03)
    for _ in range(5):
        flow.run_one_step(20.0)
    budget = flow.mass_balance
    assert budget["boundary_outflow"] > 0.2 * budget["initial"]
    assert budget["boundary_inflow"] == 0.0
    assert budget["closure_error"] < 1e-13


def test_inflow_override_delivers_its_discharge():
    q_in, t = 0.05, 60.0
    grid = _grid((5, 8), spacing=10.0)
    grid.set_closed_boundaries_at_grid_edges(True, True, False, True)
    flow = CsphTvdFlow(grid, boundaries={"left": {"discharge": q_in}})
    flow.run_one_step(t)
    width = 3 * grid.dy  # three open rows between the closed corners
    budget = flow.mass_balance
    assert budget["boundary_inflow"] == pytest.approx(q_in * width * t, rel=1e-12)
    assert _volume(grid) == pytest.approx(q_in * width * t, rel=1e-12)


def test_periodic_uniform_current_and_force_are_exact():
    """Flat periodic bed: a uniform current accelerates by exactly F t."""
    force, t = 0.01, 50.0
    grid = _grid((5, 6), h=1.0)
    grid.set_looped_boundaries(True, True)
    grid.at_node["surface_water__x_velocity"] = np.full(grid.number_of_nodes, 0.5)
    grid.add_field("surface_water__x_acceleration", np.full(grid.number_of_nodes, force), at="node")
    flow = CsphTvdFlow(grid)
    flow.run_one_step(t)
    np.testing.assert_allclose(grid.at_node["surface_water__x_velocity"], 0.5 + force * t, rtol=1e-12)
    np.testing.assert_allclose(grid.at_node["surface_water__y_velocity"], 0.0, atol=1e-13)
    np.testing.assert_allclose(grid.at_node["surface_water__depth"], 1.0, rtol=1e-13)
    budget = flow.mass_balance
    assert budget["boundary_inflow"] == budget["boundary_outflow"] == 0.0


def test_manning_field_is_read_afresh_and_gives_terminal_velocity():
    """Uniform force against Manning friction: F = g n^2 u^2 / h^(4/3)."""
    force, h, g = 0.01, 1.0, 9.81
    grid = _grid((4, 4), spacing=100.0, h=h)
    grid.set_looped_boundaries(True, True)
    grid.add_field("surface_water__x_acceleration", np.full(grid.number_of_nodes, force), at="node")
    n = grid.add_field("roughness", np.full(grid.number_of_nodes, 0.03), at="node")
    flow = CsphTvdFlow(grid, mannings_n="roughness", g=g)
    u = grid.at_node["surface_water__x_velocity"]
    for n_value in (0.03, 0.06):
        n[:] = n_value
        terminal = np.sqrt(force * h ** (4.0 / 3.0) / g) / n_value
        for _ in range(4):
            flow.run_one_step(500.0)
        np.testing.assert_allclose(u, terminal, rtol=1e-12)


def test_rain_and_unit_flux_in_add_and_a_sink_stops_at_dry():
    grid = _grid((5, 5))
    grid.set_closed_boundaries_at_grid_edges(True, True, True, True)
    core = grid.core_nodes
    flux = grid.add_zeros("water__unit_flux_in", at="node")
    flux[:] = 3e-6
    flow = CsphTvdFlow(grid, rainfall_intensity=1e-6)
    flow.run_one_step(100.0)
    h = grid.at_node["surface_water__depth"]
    np.testing.assert_allclose(h[core], 4e-4, rtol=1e-12)
    flow.rainfall_intensity = 0.0
    flux[:] = -1e-5  # losses larger than the water held
    flow.run_one_step(100.0)
    assert np.all(h == 0.0)
    budget = flow.mass_balance
    assert budget["storage"] == 0.0
    assert budget["sources"] == pytest.approx(0.0, abs=1e-15 * 4e-4 * 900.0)


def test_edits_of_depth_between_calls_are_booked():
    grid = _grid((5, 5), h=0.3)
    grid.set_closed_boundaries_at_grid_edges(True, True, True, True)
    flow = CsphTvdFlow(grid)
    flow.run_one_step(10.0)
    node = grid.core_nodes[4]
    grid.at_node["surface_water__depth"][node] -= 0.1  # e.g. infiltration
    flow.run_one_step(10.0)
    budget = flow.mass_balance
    assert budget["external_edits"] == pytest.approx(-0.1 * grid.dx * grid.dy, rel=1e-12)
    assert budget["storage"] == pytest.approx(budget["initial"] - 0.1 * grid.dx * grid.dy, rel=1e-13)
    assert budget["closure_error"] < 1e-13
    assert np.any(grid.at_node["surface_water__x_velocity"] != 0.0)  # the dent fills in


# -- the adapter adds no physics ------------------------------------------------------


def _bump_problem():
    """A current past a bump and its island, walls on three sides, open to the east."""
    grid = _grid((9, 11), spacing=4.0)
    x, y = grid.x_of_node, grid.y_of_node
    z = 0.5 * np.exp(-((x - 20.0) ** 2 + (y - 16.0) ** 2) / 50.0) + 0.01 * x
    h0 = np.maximum(0.6 - z, 0.0)
    grid.at_node["topographic__elevation"][:] = z
    grid.at_node["surface_water__depth"][:] = h0
    grid.at_node["surface_water__x_velocity"] = np.full(grid.number_of_nodes, 0.3)
    grid.set_closed_boundaries_at_grid_edges(False, True, True, True)
    grid.status_at_node[grid.nodes_at_right_edge[1:-1]] = FG
    closed = (grid.status_at_node == C).reshape(grid.shape)
    flow = CsphTvdFlow(grid, mannings_n=0.02, rainfall_intensity=1e-5)
    core = CsphTvd(
        z.reshape(grid.shape), 4.0, 4.0, depth=np.where(closed, 0.0, h0.reshape(grid.shape)),
        hu=np.where(closed, 0.0, 0.3 * h0.reshape(grid.shape)),
        boundaries={"west": "wall", "south": "wall", "north": "wall", "east": "open"},
        closed=closed, manning_n=0.02,
    )
    core.source[...] = np.where(closed, 0.0, 1e-5)
    return grid, flow, core, ~closed.reshape(-1)


def _assert_same_state(grid, core, active):
    at = grid.at_node
    u, v = core.velocity()
    for field, value in (("surface_water__depth", core.depth),
                         ("surface_water__x_velocity", u), ("surface_water__y_velocity", v)):
        np.testing.assert_array_equal(at[field][active], value.reshape(-1)[active], err_msg=field)


@pytest.mark.parametrize("dt", [8.0, None])
def test_same_answer_as_the_core_directly(dt):
    """The component's sub-steps are the core's ``run_until`` (``step(until=...)``), nothing more."""
    grid, flow, core, active = _bump_problem()
    for _ in range(12):
        flow.run_one_step(dt)
        if dt is None:
            core.step()
            assert flow.substeps == 1
        else:
            steps = core.run_until(core.time + dt)
            assert flow.substeps == steps > 1
        assert flow.last_dt == core.last_dt
        _assert_same_state(grid, core, active)
    if dt is not None:
        assert flow.time == 12 * dt
        assert core.time == pytest.approx(12 * dt, rel=1e-14)
    budget, core_budget = flow.mass_balance, core.mass_balance
    for key in ("storage", "sources", "boundary_inflow", "boundary_outflow"):
        assert budget[key] == core_budget[key], key
    assert budget["boundary_outflow"] > 0.0  # the open side was exercised


# -- coupling with Landlab components --------------------------------------------------


def test_storm_generator_and_diffuser_in_one_loop():
    grid = _grid((12, 10), spacing=10.0)
    x, y = grid.x_of_node, grid.y_of_node
    z = grid.at_node["topographic__elevation"]
    z[:] = 0.03 * y + 0.02 * np.abs(x - 45.0) + 0.3 * np.sin(x / 7.0) * np.cos(y / 9.0)
    grid.set_closed_boundaries_at_grid_edges(True, True, True, True)
    grid.status_at_node[4] = FV
    flux = grid.add_zeros("water__unit_flux_in", at="node")
    storms = PrecipitationDistribution(
        mean_storm_duration=0.05, mean_interstorm_duration=0.05,
        mean_storm_depth=3.0, total_t=0.5, random_seed=7,
    )  # hours and mm
    diffuser = LinearDiffuser(grid, linear_diffusivity=0.05)
    flow = CsphTvdFlow(grid, mannings_n=0.03)
    area = grid.dx * grid.dy
    wet = np.count_nonzero(grid.status_at_node == CORE)
    rain = 0.0
    for duration_h, rate_mm_h in storms.yield_storm_interstorm_duration_intensity():
        dt = duration_h * 3600.0
        flux[:] = rate_mm_h / 3.6e6
        flow.run_one_step(dt)
        rain += rate_mm_h / 3.6e6 * dt * wet * area
        # the flow ran on the bed the diffuser left at the end of the last call
        np.testing.assert_array_equal(flow.core.bed.reshape(-1), z)
        bed = z.copy()
        diffuser.run_one_step(dt)
        assert np.any(z != bed)
    assert rain > 0.0
    budget = flow.mass_balance
    assert budget["sources"] == pytest.approx(rain, rel=1e-12)
    assert budget["closure_error"] < 1e-12
    assert budget["boundary_outflow"] > 0.0


def test_flow_reacts_to_a_bed_edited_by_a_diffuser():
    def run(diffuse):
        grid = _grid((9, 9), spacing=5.0)
        x, y = grid.x_of_node, grid.y_of_node
        z = grid.at_node["topographic__elevation"]
        z[:] = 0.4 * np.exp(-((x - 20.0) ** 2 + (y - 20.0) ** 2) / 40.0)
        grid.at_node["surface_water__depth"][:] = 1.0 - z
        grid.set_closed_boundaries_at_grid_edges(True, True, True, True)
        flow = CsphTvdFlow(grid)
        diffuser = LinearDiffuser(grid, linear_diffusivity=0.5)
        flow.run_one_step(5.0)
        speed_before = np.abs(grid.at_node["surface_water__x_velocity"]).max()
        if diffuse:
            diffuser.run_one_step(5.0)
        flow.run_one_step(5.0)
        return speed_before, np.abs(grid.at_node["surface_water__x_velocity"]).max()

    before, after_still = run(False)
    assert before < 1e-12 and after_still < 1e-12  # lake at rest stays at rest
    _, after_diffused = run(True)
    assert after_diffused > 1e-3  # the new bed tilts the lake surface: it moves


# -- real terrain --------------------------------------------------------------------


def test_hugo_site_storm_budget_closes_and_hydrograph():
    """A 3-minute storm of 200 mm/h, then recession, on the real DEM with its outlet."""
    grid, nodata = _load("hugo_site.asc")
    z = grid.at_node["topographic__elevation"]
    outlet = int(np.ravel(grid.set_watershed_boundary_condition(z, nodata_value=nodata, return_outlet_id=True))[0])
    h = grid.add_zeros("surface_water__depth", at="node")
    closed = grid.status_at_node == C
    assert np.count_nonzero(z == nodata) > 0 and np.all(closed[z == nodata])
    intensity = 200.0 / 3.6e6
    flow = CsphTvdFlow(grid, mannings_n=0.03)
    area = grid.dx * grid.dy
    raining = np.count_nonzero(~closed) - 1  # the held outlet gets no rain
    rain, outflow, hydrograph = 0.0, 0.0, []
    dt = 30.0
    for call in range(20):
        flow.rainfall_intensity = intensity if call < 6 else 0.0
        flow.run_one_step(dt)
        assert h.min() >= 0.0
        rain += flow.rainfall_intensity * dt * raining * area
        q_out = _inflow_to_node(grid, outlet)
        outflow += q_out * dt
        hydrograph.append(q_out)
    storage = float(h[~closed].sum()) * area
    assert abs(storage + outflow - rain) <= 1e-10 * rain
    budget = flow.mass_balance
    assert budget["closure_error"] < 1e-10
    assert budget["boundary_inflow"] == 0.0
    assert budget["boundary_outflow"] == pytest.approx(outflow, rel=1e-10)
    hydrograph = np.array(hydrograph)
    assert hydrograph[0] > 0.0 and np.all(np.diff(hydrograph[:6]) > 0.0)  # rising limb
    peak = int(np.argmax(hydrograph))
    assert 6 <= peak < 19 and hydrograph[-1] < hydrograph[peak]  # peak after the storm, recession


def test_west_bijou_gully_lake_at_rest():
    grid, nodata = _load("west_bijou_gully.asc")
    z = grid.at_node["topographic__elevation"]
    grid.set_nodata_nodes_to_closed(z, nodata)
    grid.set_closed_boundaries_at_grid_edges(True, True, True, True)
    active = grid.status_at_node != C
    level = np.quantile(z[active], 0.4)  # islands and shores emerge
    h = grid.at_node["surface_water__depth"] = np.where(active, np.maximum(level - z, 0.0), 0.0)
    h0 = h.copy()
    assert 0.2 < np.count_nonzero(h0[active] > 0) / np.count_nonzero(active) < 0.6
    flow = CsphTvdFlow(grid, mannings_n=0.03)
    for _ in range(2):
        flow.run_one_step(10.0)
    np.testing.assert_allclose(grid.at_node["surface_water__depth"], h0, rtol=0.0, atol=1e-12)
    assert np.abs(grid.at_node["surface_water__x_velocity"]).max() < 1e-12
    assert np.abs(grid.at_node["surface_water__y_velocity"]).max() < 1e-12


# -- the example ------------------------------------------------------------------------


def test_example_compares_with_overland_flow(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("landlab_rainfall_runoff", EXAMPLE)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    png = tmp_path / "hydrograph.png"
    results = example.main(["--storm", "300", "--duration", "600", "--interval", "60",
                            "--output", str(png)])
    out = capsys.readouterr().out
    assert png.stat().st_size > 0
    assert "CsphTvdFlow" in out and "OverlandFlow" in out and "mass error" in out
    ours, theirs = results["CsphTvdFlow"], results["OverlandFlow"]
    assert ours["rain"] == pytest.approx(theirs["rain"], rel=1e-12)  # same storm, same nodes
    # two schemes, one problem: the peaks agree in size (a units or sign slip would not)
    assert 0.5 < ours["discharge"].max() / theirs["discharge"].max() < 2.0
    assert ours["mass_error"] < 1e-12
    assert ours["min_depth"] >= 0.0
    assert ours["storage"] + ours["outflow"] == pytest.approx(ours["rain"], rel=1e-12)
    assert ours["discharge"].max() > 0.0 and theirs["discharge"].max() > 0.0
    assert len(ours["times"]) == len(theirs["times"]) == 11
