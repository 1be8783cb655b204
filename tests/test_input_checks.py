"""Bad inputs are refused with a message that names them, and edits from
outside the solver are booked in its budget (issue 12, defect 7)."""

import numpy as np
import pytest
from landlab import NodeStatus, RasterModelGrid

from bmi_cspk import BmiCsphTvd
from bmi_cspk.bmi import DEPTH
from bmi_cspk.component import CsphTvdFlow
from bmi_cspk.core.solver import CsphTvd


def _bmi():
    model = BmiCsphTvd()
    model.initialize(None)  # a closed 10 x 20 tray, still water 0.1 m deep
    return model


# ------------------------------------------------------------------- BMI
@pytest.mark.parametrize("dtype", [np.int32, np.int64, np.float32, np.float16])
def test_get_value_refuses_a_buffer_that_cannot_hold_float64(dtype):
    model = _bmi()
    n = model.get_grid_size(0)
    model.set_value(DEPTH, np.full(n, 0.125))
    dest = np.zeros(n, dtype=dtype)
    with pytest.raises(TypeError, match=rf"get_value\('{DEPTH}'\) needs a buffer of dtype float64 "
                                        rf"\(the variable's type\); a {np.dtype(dtype)} buffer "
                                        "cannot hold its values exactly"):
        model.get_value(DEPTH, dest)
    assert not dest.any()  # nothing was written
    with pytest.raises(TypeError, match=r"get_value_at_indices\(.*\) needs a buffer of dtype float64"):
        model.get_value_at_indices(DEPTH, np.zeros(2, dtype=dtype), np.array([0, 1]))
    with pytest.raises(TypeError, match="needs a numpy array buffer of dtype float64; got list"):
        model.get_value(DEPTH, [0.0] * n)
    assert model.get_value(DEPTH, np.zeros(n))[0] == 0.125


@pytest.mark.parametrize("src", [np.array(["1.0"] * 200), ["0.2"] * 200, np.array([None] * 200),
                                 np.ones(200, dtype=bool)],
                         ids=["str-array", "str-list", "object", "bool"])
def test_set_value_refuses_values_that_are_not_numbers(src):
    model = _bmi()
    before = model.get_value(DEPTH, np.empty(200)).copy()
    with pytest.raises(TypeError, match=rf"set {DEPTH}: values must be numbers \(float64\); got an "
                                        "array of dtype"):
        model.set_value(DEPTH, src)
    with pytest.raises(TypeError, match=rf"set {DEPTH}: values must be numbers"):
        model.set_value_at_indices(DEPTH, np.array([3]), np.array(["1.0"]))
    assert np.array_equal(model.get_value(DEPTH, np.empty(200)), before)
    model.set_value(DEPTH, np.full(200, 2, dtype=np.int32))  # integers are numbers
    assert model.get_value(DEPTH, np.empty(200))[0] == 2.0


def test_set_value_of_depth_is_booked_and_the_budget_still_closes():
    model = _bmi()
    n = model.get_grid_size(0)
    depth = model.get_value(DEPTH, np.empty(n))
    model.update()
    depth[:] = 1.0
    model.set_value(DEPTH, depth)  # 0.9 m more on 200 m2
    budget = model._model.mass_balance
    assert budget["external_edits"] == pytest.approx(0.9 * n, rel=1e-14)
    assert budget["closure_error"] < 1e-15
    model.set_value_at_indices(DEPTH, np.array([5, 6]), np.array([0.0, 0.0]))
    for _ in range(5):
        model.update()
    budget = model._model.mass_balance
    assert budget["external_edits"] == pytest.approx(0.9 * n - 2.0, rel=1e-14)
    assert budget["storage"] == pytest.approx(1.0 * n - 2.0, rel=1e-14)
    assert budget["closure_error"] < 1e-15


# ------------------------------------------------------------------- core
def test_direct_edits_of_depth_are_booked_between_steps():
    s = CsphTvd(np.zeros((6, 8)), 2.0, depth=0.5, boundaries={"east": "open"})
    s.source[...] = 1e-4
    s.run_until(3.0)
    s.depth[2, 3] += 0.4
    s.depth[4, :] = 0.0
    budget = s.mass_balance  # read before the next step: already booked
    assert budget["closure_error"] < 1e-15
    added = budget["external_edits"]
    s.depth[0, 0] += 0.1
    s.run_until(6.0)
    budget = s.mass_balance
    assert budget["external_edits"] == pytest.approx(added + 0.1 * 4.0, rel=1e-14)
    assert budget["boundary_outflow"] > 0.0
    assert budget["closure_error"] < 1e-15


def test_a_bed_edit_is_no_volume_edit():
    s = CsphTvd(np.zeros((4, 4)), 1.0, depth=0.3)
    s.bed[1, 1] = 0.1
    s.step()
    assert s.mass_balance["external_edits"] == 0.0


@pytest.mark.parametrize("dry_depth", [1e300, 1e-300, 2.0, 1e-13])
def test_dry_depth_outside_its_range_is_a_value_error(dry_depth):
    with pytest.raises(ValueError, match=r"dry_depth: the depth below which velocities are "
                                         r"desingularised must be in \[1e-12, 1\] m, got"):
        CsphTvd(np.zeros((3, 3)), 1.0, dry_depth=dry_depth)


@pytest.mark.parametrize("dry_depth", [1e-12, 1e-6, 1.0])
def test_dry_depth_in_its_range_runs(dry_depth):
    s = CsphTvd(np.zeros((3, 3)), 1.0, depth=[[0.5, 0.0, 0.0]] * 3, dry_depth=dry_depth)
    s.run_until(1.0)
    assert np.isfinite(s.depth).all() and np.isfinite(s.hu).all()


def test_closed_mask_is_read_only():
    closed = np.zeros((4, 5), bool)
    closed[1, 1] = True
    s = CsphTvd(np.zeros((4, 5)), 1.0, depth=0.2, closed=closed)
    with pytest.raises(ValueError, match="read-only"):
        s.closed[2, 2] = True
    with pytest.raises(AttributeError, match="closed: the mask of inactive cells is fixed at "
                                             "construction.*create a new CsphTvd"):
        s.closed = np.ones((4, 5), bool)
    closed[2, 2] = True  # the caller's array stays the caller's
    assert not s.closed[2, 2] and s.closed[1, 1]


# -------------------------------------------------------------- component
def _grid(shape):
    grid = RasterModelGrid(shape)
    grid.add_zeros("topographic__elevation", at="node")
    grid.add_zeros("surface_water__depth", at="node")
    return grid


@pytest.mark.parametrize("dt", ["1.0", b"1", [1.0], None.__class__, True])
def test_run_one_step_refuses_a_dt_that_is_not_a_number(dt):
    flow = CsphTvdFlow(_grid((4, 5)))
    with pytest.raises(TypeError, match=r"dt must be a number of seconds \(or None\), got"):
        flow.run_one_step(dt)
    assert flow.time == 0.0


def test_component_books_edits_of_its_core_depth():
    grid = _grid((5, 6))
    grid.set_closed_boundaries_at_grid_edges(True, True, True, True)
    grid.at_node["surface_water__depth"][grid.core_nodes] = 0.3
    flow = CsphTvdFlow(grid)
    flow.run_one_step(1.0)
    flow.core.depth[2, 2] += 0.2  # past the grid fields, straight into the core
    assert flow.mass_balance["closure_error"] < 1e-15
    flow.run_one_step(1.0)
    budget = flow.mass_balance
    assert budget["external_edits"] == pytest.approx(0.2, rel=1e-14)
    assert budget["closure_error"] < 1e-15


def test_a_channel_of_one_row_of_core_nodes_runs_as_a_1d_channel():
    """Landlab itself cannot build a grid of one row (RasterModelGrid((1, 5))
    fails inside Landlab); a channel of N cells is a grid of 3 x (N + 2)."""
    grid = _grid((3, 12))
    grid.set_closed_boundaries_at_grid_edges(True, True, True, True)
    h = grid.at_node["surface_water__depth"]
    h[grid.core_nodes] = np.where(np.arange(10) < 5, 1.0, 0.2)  # a dam break
    initial = h.reshape(3, 12).copy()
    flow = CsphTvdFlow(grid)
    flow.run_one_step(1.5)
    assert flow.mass_balance["closure_error"] < 1e-14
    assert np.all(grid.at_node["surface_water__y_velocity"] == 0.0)
    assert grid.at_node["surface_water__x_velocity"][grid.core_nodes].max() > 0.5
    closed = np.ones((3, 12), bool)
    closed[1, 1:-1] = False
    core = CsphTvd(np.zeros((3, 12)), 1.0, depth=initial, closed=closed)
    core.run_until(1.5)
    assert np.array_equal(h.reshape(3, 12)[1, 1:-1], core.depth[1, 1:-1])


@pytest.mark.parametrize("shape", [(2, 5), (5, 2), (2, 2)])
def test_a_grid_without_a_node_to_carry_flow_is_refused_naming_its_shape(shape):
    with pytest.raises(ValueError, match=rf"no node of the grid of shape \({shape[0]}, {shape[1]}\) "
                                         r"can carry flow.*RasterModelGrid\(\(3, N \+ 2\)\)"):
        CsphTvdFlow(_grid(shape))  # Landlab's default perimeter: every node held
    grid = _grid((4, 5))
    grid.set_closed_boundaries_at_grid_edges(True, True, True, True)
    grid.status_at_node[grid.core_nodes] = NodeStatus.CLOSED
    with pytest.raises(ValueError, match=r"no node of the grid of shape \(4, 5\) can carry flow"):
        CsphTvdFlow(grid)


def test_a_grid_of_two_rows_with_open_edges_runs():
    grid = _grid((2, 6))
    grid.status_at_node[:] = NodeStatus.FIXED_GRADIENT  # open north and south sides
    grid.at_node["surface_water__depth"][:] = 0.1
    flow = CsphTvdFlow(grid)
    flow.run_one_step(1.0)
    np.testing.assert_allclose(grid.at_node["surface_water__depth"], 0.1, rtol=0, atol=1e-15)
