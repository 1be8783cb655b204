"""Gauges (CsphTvd.sample, bmi_cspk.gauges.Gauges) and discharge lines (DischargeLines)."""

import json

import numpy as np
import pytest
from matplotlib.path import Path as PolygonPath

from bmi_cspk.core.solver import CsphTvd
from bmi_cspk.gauges import (
    DischargeLines,
    GaugeOutputSpec,
    Gauges,
    build_gauge_outputs,
    discharge_lines_for_grid,
    gauges_for_grid,
    parse_gauge_output,
)
from bmi_cspk.io import dem_from_array


def island_lake(eta=1.0):
    """A lake at rest over a bumpy bed with an emerged island and a building."""
    ny, nx = 12, 16
    yy, xx = np.mgrid[0:ny, 0:nx]
    bed = 0.2 * np.sin(0.7 * xx) * np.cos(0.5 * yy) + 0.1
    bed[5:7, 9:11] = 1.3  # an island above the lake
    closed = np.zeros((ny, nx), bool)
    closed[2:4, 3:5] = True  # a building
    return CsphTvd(bed, 1.0, depth=np.maximum(eta - bed, 0.0), closed=closed)


def centres(s):
    yy, xx = np.mgrid[0:s.shape[0], 0:s.shape[1]]
    return (xx + 0.5) * s.dx, (yy + 0.5) * s.dy


def random_open_points(s, n, rng):
    """Points in open cells (solver coordinates), with their cells."""
    x = rng.uniform(0.0, s.shape[1] * s.dx, 4 * n)
    y = rng.uniform(0.0, s.shape[0] * s.dy, 4 * n)
    i, j = (x // s.dx).astype(int), (y // s.dy).astype(int)
    keep = ~s.closed[j, i]
    return x[keep][:n], y[keep][:n], j[keep][:n], i[keep][:n]


# ------------------------------------------------------------------- gauges
def test_gauges_on_a_lake_at_rest_read_the_cell_depth_and_a_flat_stage():
    s = island_lake()
    for _ in range(20):
        s.step()
    x, y, j, i = random_open_points(s, 40, np.random.default_rng(1))
    gauges = Gauges([(f"g{k}", xk, yk) for k, (xk, yk) in enumerate(zip(x, y))], s)
    gauges.update(s)
    assert np.array_equal(gauges["depth"][0], s.depth[j, i])
    assert np.array_equal(gauges["stage"][0], s.stage[j, i])
    assert np.array_equal(s.sample(x, y)["depth"], s.depth[j, i])

    wet = (s.depth > 0.0) & ~s.closed
    spread = np.abs(s.stage[wet] - 1.0).max()
    assert spread <= 1e-12  # the lake is at rest
    wet_points = wet[j, i]
    assert wet_points.sum() > 20
    bilinear = s.sample(x[wet_points], y[wet_points], method="bilinear")
    # the stage over the wet centres only: flat next to the island and the building too
    assert np.abs(bilinear["stage"] - 1.0).max() <= spread
    assert np.abs(bilinear["u"]).max() <= 1e-12 and np.abs(bilinear["v"]).max() <= 1e-12

    # at the cell centres bilinear sampling is the cell's value
    cx, cy = centres(s)
    at_centres = s.sample(cx[~s.closed], cy[~s.closed], method="bilinear")
    assert np.array_equal(at_centres["depth"], s.depth[~s.closed])


def test_bilinear_stage_beside_the_island_ignores_the_dry_bed():
    s = island_lake()
    # between a wet centre (5, 8) and the island's dry centre (5, 9)
    x, y = 9.0, 5.5
    assert s.depth[5, 8] > 0.0 and s.depth[5, 9] == 0.0
    sample = s.sample(x, y, method="bilinear")
    assert sample["stage"] == pytest.approx(1.0, abs=1e-15)
    # the depth goes to zero towards the dry cell: half of the wet cell's
    assert sample["depth"] == pytest.approx(0.5 * s.depth[5, 8], rel=1e-14)


def test_bilinear_is_exact_on_a_linear_field_and_constant_beyond_the_last_centres():
    ny, nx, dx, dy = 9, 13, 2.0, 3.0
    s = CsphTvd(np.zeros((ny, nx)), dx, dy)
    cx, cy = centres(s)
    depth = lambda x, y: 3.0 + 0.3 * x + 0.1 * y  # noqa: E731
    s.depth[...] = depth(cx, cy)
    rng = np.random.default_rng(2)
    # inside the hull of the centres
    x = rng.uniform(0.5 * dx, (nx - 0.5) * dx, 200)
    y = rng.uniform(0.5 * dy, (ny - 0.5) * dy, 200)
    got = s.sample(x, y, method="bilinear")["depth"]
    np.testing.assert_allclose(got, depth(x, y), rtol=1e-14, atol=0)
    # within half a cell of the west edge: the value of the first column's centres
    edge = s.sample(np.full(5, 0.25 * dx), y[:5], method="bilinear")["depth"]
    np.testing.assert_allclose(edge, depth(0.5 * dx, y[:5]), rtol=1e-14, atol=0)
    # in another origin: the same points shifted
    shifted = s.sample(x + 1000.0, y - 50.0, method="bilinear", xy_of_lower_left=(1000.0 + dx / 2, dy / 2 - 50.0))
    np.testing.assert_allclose(shifted["depth"], got, rtol=1e-12, atol=0)


def test_bilinear_renormalises_over_open_cells_next_to_a_closed_one():
    closed = np.zeros((4, 4), bool)
    closed[2, 2] = True
    s = CsphTvd(np.zeros((4, 4)), 1.0, depth=1.0, closed=closed)
    s.depth[1, 1], s.depth[1, 2], s.depth[2, 1] = 1.0, 2.0, 3.0
    # the point at the middle of the four centres (1, 1), (1, 2), (2, 1), (2, 2)
    got = s.sample(1.75, 2.0, method="bilinear")["depth"]
    # the point is in cell (2, 1); bilinear weights 3/8, 1/8, 3/8 and 1/8 for the closed
    # centre, which is dropped, the others renormalised
    assert got == (0.375 * 1.0 + 0.125 * 2.0 + 0.375 * 3.0) / 0.875 == 2.0


def test_gauges_record_at_their_interval_when_the_steps_land_there(tmp_path):
    s = island_lake()
    s.depth[4:8, 1:3] += 0.2  # a wave
    gauges = Gauges([("a", 1.7, 5.2), ("b", 12.4, 9.9)], s, interval=0.25)
    gauges.update(s)
    expected = [s.sample([1.7, 12.4], [5.2, 9.9])]
    while s.time < 1.0:
        s.step(until=min(gauges.next_time(s.time), 1.0))
        if gauges.update(s):
            expected.append(s.sample([1.7, 12.4], [5.2, 9.9]))
    assert s.n_steps > 4  # more steps than intervals: some steps end between the records
    np.testing.assert_array_equal(gauges.times, [0.0, 0.25, 0.5, 0.75, 1.0])
    for field in Gauges.FIELDS:
        np.testing.assert_array_equal(gauges[field], [e[field] for e in expected])
    assert np.ptp(gauges["depth"][:, 0]) > 0.01  # the wave passed


def test_gauges_refuse_a_solver_on_another_grid():
    s = island_lake()
    gauges = Gauges([("a", 1.7, 5.2)], s)
    other = CsphTvd(s.bed, 1.0, depth=s.depth)  # the same grid without the building
    with pytest.raises(ValueError, match="closed cells differ"):
        gauges.update(other)
    with pytest.raises(ValueError, match=r"built for a grid of \(12, 16\) cells"):
        gauges.update(CsphTvd(np.zeros((3, 3)), 1.0))


def test_gauges_record_every_step_by_default():
    s = island_lake()
    gauges = Gauges([("a", 1.7, 5.2)], s)
    gauges.update(s)
    gauges.update(s)  # the same time again records nothing
    for _ in range(3):
        s.step()
        gauges.update(s)
    assert gauges.times.size == 4 and gauges.times[-1] == s.time


def test_gauges_in_the_dem_crs_and_cf_netcdf(tmp_path):
    xr = pytest.importorskip("xarray")
    bed = np.zeros((6, 8))
    dem = dem_from_array(bed, 10.0, 10.0, x0=500005.0, y0=4000005.0, crs="EPSG:32633")
    s = CsphTvd(dem.elevation, dem.dx, dem.dy, depth=1.0)
    s.depth[2, 3] = 1.5
    csv = tmp_path / "g.csv"
    csv.write_text("name,x,y\nbridge,500031.0,4000022.0\nweir,500071.5,4000055.0\n")
    gauges = Gauges(csv, dem)
    gauges.update(s)
    assert gauges["depth"][0].tolist() == [1.5, 1.0]  # bridge in row 2, column 3
    s.step()
    gauges.update(s)
    path = gauges.to_netcdf(tmp_path / "g.nc")
    with xr.open_dataset(path) as ds:
        assert ds.attrs["featureType"] == "timeSeries"
        assert ds.attrs["Conventions"] == "CF-1.8"
        assert ds["station_name"].attrs["cf_role"] == "timeseries_id"
        assert list(ds["station_name"].values) == ["bridge", "weir"]
        assert ds["depth"].dims == ("station", "time")
        np.testing.assert_array_equal(ds["depth"].values, gauges["depth"].T)
        np.testing.assert_array_equal(ds["x"].values, [500031.0, 500071.5])
        assert ds["depth"].attrs["grid_mapping"] == "crs"
        assert set(ds["depth"].coords) == {"time", "x", "y", "lon", "lat", "station_name"}
        assert ds["lon"].values[0] == pytest.approx(15.0, abs=0.01)  # the zone's central meridian
    rows = (tmp_path / "g_out.csv")
    gauges.to_csv(rows)
    lines = rows.read_text().splitlines()
    assert lines[0] == "time,gauge,depth,stage,u,v"
    assert len(lines) == 1 + 2 * 2 and lines[1].startswith("0.0,bridge,1.5,1.5,")


# -------------------------------------------------------------------- lines
def uniform_channel(q=0.5, ny=5, nx=12):
    """Uniform flow along x: periodic in x, walls in y, flat bed (stays uniform)."""
    return CsphTvd(np.zeros((ny, nx)), 2.0, 1.5, depth=1.0, hu=q,
                   boundaries={"west": "periodic", "east": "periodic", "south": "wall", "north": "wall"})


def test_discharge_through_a_channel_is_q_times_width_with_its_sign():
    s = uniform_channel()
    width = s.shape[0] * s.dy
    lines = DischargeLines({
        "south_to_north": [(7.3, -1.0), (7.3, 20.0)],
        "north_to_south": [(9.1, 20.0), (9.1, -3.0)],
        "skew": [(3.2, -0.4), (21.7, 7.9)],
        "zigzag": [(4.1, -1.0), (11.3, 2.2), (6.7, 4.9), (8.8, 8.0)],
    }, s)
    lines.update(s)
    for _ in range(5):
        s.step()
        lines.update(s)
    assert lines.times.size == 5
    expected = np.array([1.0, -1.0, 1.0, 1.0]) * 0.5 * width
    np.testing.assert_allclose(lines["discharge"], np.broadcast_to(expected, (5, 4)), rtol=1e-14, atol=0)
    # the line's discharge is the column's face fluxes summed
    assert lines["discharge"][-1, 0] == pytest.approx(s.face_flux_x[:, 4].sum() * s.dy, rel=1e-15)
    np.testing.assert_allclose(lines.volume, expected * s.time, rtol=1e-14)


def ring_region(s, ring, shift=(0.0, 0.0)):
    cx, cy = centres(s)
    points = np.c_[cx.ravel() + shift[0], cy.ravel() + shift[1]]
    return PolygonPath(ring).contains_points(points).reshape(s.shape)


def draining_basin():
    """A hump of water in a basin that drains through an open east side."""
    ny, nx = 18, 26
    s0 = CsphTvd(np.zeros((ny, nx)), 1.0)
    cx, cy = centres(s0)
    bed = 0.02 * (nx - cx) + 0.05 * np.cos(0.9 * cy)
    depth = 0.3 + 0.4 * np.exp(-((cx - 9.0) ** 2 + (cy - 8.0) ** 2) / 8.0)
    closed = np.zeros((ny, nx), bool)
    closed[10:12, 14:16] = True
    return CsphTvd(bed, 1.0, depth=depth, closed=closed, manning_n=0.03,
                   boundaries={"west": "wall", "east": "open", "south": "wall", "north": "wall"})


def _volumes_around_steps(s, lines, region, steps=80):
    """The volume in ``region`` before and after ``steps`` steps, ``lines``
    updated before the first and after each."""
    def volume():
        return float(np.sum(s.depth[region & ~s.closed])) * s.dx * s.dy
    before = volume()
    lines.update(s)
    for _ in range(steps):
        s.step()
        lines.update(s)
    return before, volume()


@pytest.mark.parametrize("ring", [
    # counter-clockwise, around the closed building, vertices between centres
    [(5.3, 3.2), (20.7, 4.1), (18.2, 15.6), (6.1, 13.3)],
    # vertices on cell centres and edges along rows and columns of centres
    [(4.5, 2.5), (17.5, 2.5), (17.5, 12.5), (10.5, 12.5), (10.5, 8.5), (4.5, 8.5)],
])
def test_a_ring_closes_the_budget_of_the_cells_inside(ring):
    s = draining_basin()
    inside = ring_region(s, ring + ring[:1], shift=(1e-7, 1e-13))
    assert inside.sum() > 40
    lines = DischargeLines({"ring": ring + ring[:1]}, s)
    before, after = _volumes_around_steps(s, lines, inside)
    change = after - before
    assert abs(change) > 0.05 * before  # water moved through the ring
    assert abs(change + lines.volume[0]) <= 1e-12 * before


def test_an_outlet_section_closes_the_budget_upstream_and_counts_downstream_flow_positive():
    s = draining_basin()
    a, b = np.array([16.3, -0.5]), np.array([19.8, 18.6])  # south to north across the domain
    cx, cy = centres(s)
    upstream = (b[0] - a[0]) * (cy - a[1]) - (b[1] - a[1]) * (cx - a[0]) > 0  # left of the line
    lines = DischargeLines({"outlet": [tuple(a), tuple(b)], "reversed": [tuple(b), tuple(a)]}, s)
    before, after = _volumes_around_steps(s, lines, upstream)
    loss = before - after
    assert loss > 0.02 * before
    assert abs(loss - lines.volume[0]) <= 1e-12 * before
    assert lines.volume[1] == -lines.volume[0]
    assert (lines["discharge"][:, 0] > 0.0).all()  # eastward, from the line's left to its right


def test_a_line_in_csv_and_in_geojson_gives_the_same_faces(tmp_path):
    s = draining_basin()
    a = [(2.2, 1.1), (9.5, 6.5), (12.0, 6.5), (14.5, 17.9)]
    b = [[(3.3, 15.2), (8.8, 11.1)], [(20.1, 2.2), (24.9, 9.9)]]
    csv = tmp_path / "lines.csv"
    csv.write_text("name,x,y\n" + "".join(f"a,{x},{y}\n" for x, y in a) + "b,3.3,15.2\nb,8.8,11.1\n")
    geojson = tmp_path / "lines.geojson"
    geojson.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "a"},
         "geometry": {"type": "LineString", "coordinates": [list(p) for p in a]}},
        {"type": "Feature", "properties": {"name": "b"},
         "geometry": {"type": "MultiLineString", "coordinates": [[list(p) for p in part] for part in b]}},
    ]}))
    from_csv, from_geojson = DischargeLines(csv, s), DischargeLines(geojson, s)
    assert from_csv.faces("a") == from_geojson.faces("a") == DischargeLines({"a": a}, s).faces("a")
    # the second part of b adds its own faces to the first's
    first = DischargeLines({"b": b[0]}, s).faces("b")
    assert from_csv.faces("b") == first
    assert set(first) < set(from_geojson.faces("b"))
    # a staircase: every row and column the line spans is crossed once, with its sign
    faces = from_csv.faces("a")
    assert all(abs(n) == 1 for n in faces.values())


def test_lines_record_at_their_interval_and_refuse_a_missed_step():
    s = uniform_channel()
    lines = DischargeLines({"x": [(7.3, -1.0), (7.3, 20.0)]}, s, interval=0.5)
    lines.update(s)
    while s.time < 1.5:
        s.step(until=min(lines.next_time(s.time), 1.5))
        lines.update(s)
    np.testing.assert_array_equal(lines.times, [0.5, 1.0, 1.5])
    np.testing.assert_allclose(lines["volume"][:, 0], 0.5 * 7.5 * lines.times, rtol=1e-14)
    s.step()
    s.step()
    with pytest.raises(ValueError, match="missed 1 step"):
        lines.update(s)


def test_lines_cf_netcdf_has_the_line_geometry(tmp_path):
    xr = pytest.importorskip("xarray")
    s = uniform_channel()
    lines = DischargeLines({"x": [(7.3, -1.0), (7.3, 20.0)], "y": [[(1.0, 1.0), (5.0, 5.0)], [(9, 1), (9, 3)]]}, s)
    lines.update(s)
    s.step()
    lines.update(s)
    with xr.open_dataset(lines.to_netcdf(tmp_path / "l.nc")) as ds:
        assert ds.attrs["featureType"] == "timeSeries"
        assert ds["line_name"].attrs["cf_role"] == "timeseries_id"
        assert ds["discharge"].dims == ("line", "time")
        np.testing.assert_array_equal(ds["discharge"].values, lines["discharge"].T)
        assert ds["geometry"].attrs["geometry_type"] == "line"
        assert ds["node_count"].values.tolist() == [2, 4]
        assert ds["part_node_count"].values.tolist() == [2, 2, 2]


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize("points, message", [
    ([("far", 100.0, 5.0)], "'far'.*outside the domain"),
    ([("roof", 3.5, 2.5)], "'roof'.*closed cell"),
    ([("a", 1.0, 1.0), ("a", 2.0, 1.0)], "duplicate name 'a'"),
    ([("a", "east", 1.0)], "gauge 'a', x: expected a number"),
    ([], "no points"),
])
def test_bad_gauges_are_refused_by_name(points, message):
    with pytest.raises(ValueError, match=message):
        Gauges(points, island_lake())


def test_bad_gauge_csv_and_sampling_are_refused(tmp_path):
    s = island_lake()
    path = tmp_path / "g.csv"
    path.write_text("name,x,y,z\na,1,1,0\n")
    with pytest.raises(ValueError, match=r"unknown column\(s\) \['z'\]"):
        Gauges(path, s)
    path.write_text("name,x\na,1\n")
    with pytest.raises(ValueError, match=r"missing column\(s\) \['y'\]"):
        Gauges(path, s)
    path.write_text("name,x,y\n")
    with pytest.raises(ValueError, match="no rows"):
        Gauges(path, s)
    with pytest.raises(ValueError, match="unknown sampling method 'nearest'"):
        Gauges([("a", 1.0, 1.0)], s, method="nearest")
    with pytest.raises(ValueError, match="interval must be in"):
        Gauges([("a", 1.0, 1.0)], s, interval=0.0)


@pytest.mark.parametrize("text, message", [
    ("name,x,y\na,1,1\n", "line 'a' has a single point"),
    ("name,x,y\na,1,1\na,2,2\nb,1,3\nb,2,3\na,4,4\n", "duplicate line name 'a'"),
    ("name,x,y,kind\na,1,1,weir\n", r"unknown column\(s\) \['kind'\]"),
    ("name,x,y\n,1,1\n,2,2\n", "a name must be a non-empty string"),
])
def test_bad_line_csv_is_refused_by_name(tmp_path, text, message):
    path = tmp_path / "lines.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        DischargeLines(path, island_lake())


@pytest.mark.parametrize("feature, message", [
    ({"properties": {"name": "e"}, "geometry": {"type": "LineString", "coordinates": []}}, "line 'e'.* empty"),
    ({"properties": {"name": "p"}, "geometry": {"type": "LineString", "coordinates": [[1, 1]]}}, "'p' has a single"),
    ({"properties": {"name": "q"}, "geometry": {"type": "Point", "coordinates": [1, 1]}}, "'q'.*LineString"),
    ({"properties": {}, "geometry": {"type": "LineString", "coordinates": [[1, 1], [2, 2]]}}, "property 'name'"),
    ({"properties": {"name": "v"}, "geometry": {"type": "LineString", "coordinates": [1, 2]}}, "'v'.*vertex"),
])
def test_bad_line_geojson_is_refused_by_name(tmp_path, feature, message):
    path = tmp_path / "lines.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [{"type": "Feature", **feature}]}))
    with pytest.raises(ValueError, match=message):
        DischargeLines(path, island_lake())


def test_bad_lines_given_in_python_are_refused_by_name(tmp_path):
    s = island_lake()
    with pytest.raises(ValueError, match="'e' is empty"):
        DischargeLines({"e": []}, s)
    with pytest.raises(ValueError, match="'one' has a single point"):
        DischargeLines({"one": [(1.0, 2.0)]}, s)
    with pytest.raises(ValueError, match="'inside' crosses no cell face"):
        DischargeLines({"inside": [(1.2, 1.2), (1.4, 1.3)]}, s)
    with pytest.raises(ValueError, match=r"'bent': expected vertices of shape \(m, 2\)"):
        DischargeLines({"bent": [(1.0, 2.0, 3.0), (2.0, 3.0, 4.0)]}, s)
    with pytest.raises(ValueError, match="'nan': vertices must be finite"):
        DischargeLines({"nan": [(1.0, 2.0), (np.nan, 3.0)]}, s)
    with pytest.raises(ValueError, match="'far' crosses no cell face"):
        DischargeLines({"far": [(100.0, 1.0), (120.0, 30.0)]}, s)
    path = tmp_path / "lines.geojson"
    feature = {"type": "Feature", "properties": {"name": "d"},
               "geometry": {"type": "LineString", "coordinates": [[1, 1], [2, 2]]}}
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [feature, feature]}))
    with pytest.raises(ValueError, match="duplicate line name 'd'"):
        DischargeLines(path, s)


# ------------------------------------------------------------- config, Landlab
def test_gauge_output_spec(tmp_path):
    (tmp_path / "g.csv").write_text("name,x,y\na,1.5,1.5\n")
    (tmp_path / "l.csv").write_text("name,x,y\nq,3.3,-1\nq,3.3,20\n")
    spec = parse_gauge_output({"gauges": "g.csv", "discharge_lines": "l.csv", "gauge_interval": 60,
                               "gauge_sampling": "bilinear"}, "output", tmp_path)
    assert spec == GaugeOutputSpec(tmp_path / "g.csv", tmp_path / "l.csv", 60.0, "bilinear")
    gauges, lines = build_gauge_outputs(spec, dem_from_array(np.zeros((12, 16)), 1.0))
    assert gauges.method == "bilinear" and gauges.interval == 60.0 and lines.names == ("q",)
    with pytest.raises(ValueError, match="unknown key 'output.gauge'"):
        parse_gauge_output({"gauge": "g.csv"}, "output", tmp_path)
    with pytest.raises(ValueError, match="output.gauge_interval must be in"):
        parse_gauge_output({"gauges": "g.csv", "gauge_interval": -1}, "output", tmp_path)
    with pytest.raises(ValueError, match="output.gauge_sampling must be one of cell, bilinear; got 'mean'"):
        parse_gauge_output({"gauges": "g.csv", "gauge_sampling": "mean"}, "output", tmp_path)
    with pytest.raises(FileNotFoundError, match="output.gauges"):
        parse_gauge_output({"gauges": "missing.csv"}, "output", tmp_path)


def test_gauges_and_lines_on_a_landlab_grid_use_node_coordinates():
    landlab = pytest.importorskip("landlab")
    from bmi_cspk.component import CsphTvdFlow

    grid = landlab.RasterModelGrid((6, 9), xy_spacing=(2.0, 3.0), xy_of_lower_left=(100.0, 200.0))
    grid.add_zeros("topographic__elevation", at="node")
    depth = grid.add_ones("surface_water__depth", at="node")
    depth[grid.x_of_node > 108.0] = 1.5
    grid.status_at_node[grid.nodes[3, 2]] = grid.BC_NODE_IS_CLOSED
    flow = CsphTvdFlow(grid)
    node = grid.nodes[2, 4]
    gauges = gauges_for_grid(grid, [("n", grid.x_of_node[node] + 0.9, grid.y_of_node[node] - 1.4)])
    gauges.update(flow.core)
    assert gauges["depth"][0, 0] == depth[node]
    with pytest.raises(ValueError, match="'shut'.*closed cell"):
        gauges_for_grid(grid, [("shut", grid.x_of_node[grid.nodes[3, 2]], grid.y_of_node[grid.nodes[3, 2]])])
    lines = discharge_lines_for_grid(grid, {"s": [(109.0, 190.0), (109.0, 230.0)]})
    assert set(lines.faces("s")) == {(0, j, 5) for j in range(6)}  # between node columns 4 and 5
