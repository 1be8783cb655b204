"""Rain from raster time series (bmi_cspk.io.rain): regridding onto the DEM with the volume kept."""

import numpy as np
import pytest
import rasterio
import xarray as xr
from affine import Affine
from rasterio.crs import CRS
from rasterio.warp import transform as warp_points

from bmi_cspk.core.solver import CsphTvd
from bmi_cspk.io import dem_from_array
from bmi_cspk.io.rain import RainSeries, parse_rain_series

UTM = "EPSG:32633"
NY, NX, DX = 10, 14, 50.0
X0, Y0 = 500_025.0, 5_000_025.0  # centre of the south-west DEM cell (about 45.1 N, 15 E)
TIMES = np.array([0.0, 300.0, 600.0])  # frame starts [s]; the last frame ends at 900 s
MM_H = 1e-3 / 3600.0


@pytest.fixture
def dem():
    bed = np.zeros((NY, NX))
    closed = np.zeros((NY, NX), dtype=bool)
    closed[4:6, 5:8] = True  # a building: no rain is applied there
    return dem_from_array(bed, DX, x0=X0, y0=Y0, crs=UTM, closed=closed)


def _lonlat_grid(dem, pad=0.004, cell=0.003):
    """A coarse EPSG:4326 grid (about 240 x 330 m cells) covering the DEM; north-up transform."""
    west, south, east, north = _dem_bounds_lonlat(dem)
    cols = int(np.ceil((east - west + 2 * pad) / cell))
    rows = int(np.ceil((north - south + 2 * pad) / cell))
    return Affine(cell, 0.0, west - pad, 0.0, -cell, north + pad), rows, cols


def _dem_bounds_lonlat(dem):
    west, south = X0 - 0.5 * DX, Y0 - 0.5 * DX
    east, north = west + NX * DX, south + NY * DX
    lon, lat = warp_points(dem.crs, "EPSG:4326", [west, east, west, east], [south, south, north, north])
    return min(lon), min(lat), max(lon), max(lat)


def _frames(rows, cols, seed=0):
    """Three non-uniform rain frames in mm/h, file order."""
    rng = np.random.default_rng(seed)
    return rng.uniform(0.0, 60.0, size=(TIMES.size, rows, cols))


def _write_netcdf(path, frames, transform, *, units="mm/h", crs_wkt=None, with_time=True, bounds=None):
    rows, cols = frames.shape[1:]
    xs = transform.c + transform.a * (np.arange(cols) + 0.5)
    ys = transform.f + transform.e * (np.arange(rows) + 0.5)
    names = ("y", "x") if crs_wkt else ("lat", "lon")
    coords = {names[1]: (names[1], xs), names[0]: (names[0], ys)}
    if with_time:
        coords["time"] = ("time", np.datetime64("2021-07-14T00:00") + TIMES.astype("timedelta64[s]"))
    attrs = {"units": units}
    if crs_wkt:
        attrs["grid_mapping"] = "crs"
    ds = xr.Dataset({"rain": (("time", *names), frames, attrs)}, coords=coords)
    if bounds is not None:
        stamps = np.datetime64("2021-07-14T00:00") + np.asarray(bounds).astype("timedelta64[s]")
        ds["time_bnds"] = (("time", "nv"), stamps)
        ds["time"].attrs["bounds"] = "time_bnds"
    if crs_wkt:
        ds["crs"] = ((), 0, {"crs_wkt": crs_wkt})
    else:
        ds["lon"].attrs.update(units="degrees_east", standard_name="longitude")
        ds["lat"].attrs.update(units="degrees_north", standard_name="latitude")
    encoding = {"time": {"units": "minutes since 2021-07-14 00:00:00"}} if with_time else {}
    ds.to_netcdf(path, encoding=encoding)
    return path


def _write_geotiffs(folder, frames, transform, crs, *, units=None):
    pairs = []
    for k, frame in enumerate(frames):
        path = folder / f"rain_{k}.tif"
        with rasterio.open(path, "w", driver="GTiff", width=frame.shape[1], height=frame.shape[0],
                           count=1, dtype="float64", crs=crs, transform=transform) as ds:
            ds.write(frame, 1)
            if units:
                ds.update_tags(1)
                ds.units = [units]
        pairs.append((float(TIMES[k]), path))
    return pairs


def _open_area(dem):
    return float((~dem.closed).sum()) * DX * DX


# ------------------------------------------------------------------ volume kept
def test_same_crs_shifted_grid_keeps_the_exact_overlap_volume(dem, tmp_path):
    """A coarser UTM grid, shifted and covering only part of the DEM: each frame's
    regridded volume is the exact volume of the source on the DEM's open cells."""
    cell = 70.0
    transform = Affine(cell, 0.0, X0 - 0.5 * DX + 113.0, 0.0, -cell, Y0 - 0.5 * DX + NY * DX - 41.0)
    rows, cols = 5, 12  # reaches past the east side, leaves the west and south
    frames = _frames(rows, cols)
    pairs = _write_geotiffs(tmp_path, frames, transform, UTM)
    series = RainSeries.from_geotiffs(pairs, dem, units="mm/h", end=900.0)

    # truth: overlap area of every source cell with every open DEM cell, cell by cell
    dem_x = X0 - 0.5 * DX + DX * np.arange(NX)
    dem_y = Y0 - 0.5 * DX + DX * np.arange(NY)  # south edges, south-up rows
    truth = np.zeros(TIMES.size)
    for r in range(rows):
        top = transform.f - cell * r
        for c in range(cols):
            left = transform.c + cell * c
            wx = np.clip(np.minimum(dem_x + DX, left + cell) - np.maximum(dem_x, left), 0, None)
            wy = np.clip(np.minimum(dem_y + DX, top) - np.maximum(dem_y, top - cell), 0, None)
            area = float((np.outer(wy, wx) * ~dem.closed).sum())
            truth += frames[:, r, c] * MM_H * area
    out = np.empty(dem.shape)
    for k, t in enumerate(TIMES):
        series.rate_at(t + 1.0, out)
        assert out.sum() * DX * DX == pytest.approx(truth[k], rel=1e-12)
        assert (out[dem.closed] == 0.0).all() and out.min() >= 0.0
    assert out[:, 0].max() == 0.0  # the west column is beyond the source: no rain
    assert series.volume(0.0, 900.0) == pytest.approx(300.0 * truth.sum(), rel=1e-12)


@pytest.mark.parametrize("grid", ["lonlat", "rotated_utm"])
def test_uniform_rain_on_another_crs_is_uniform_on_the_dem(dem, tmp_path, grid):
    if grid == "lonlat":
        transform, rows, cols = _lonlat_grid(dem)
        crs = "EPSG:4326"
    else:  # a UTM grid of 90 m cells rotated by 30 degrees about the DEM's centre
        centre = Affine.translation(X0 - 0.5 * DX + 0.5 * NX * DX, Y0 - 0.5 * DX + 0.5 * NY * DX)
        transform = centre @ Affine.rotation(30.0) @ Affine.translation(-900.0, -900.0) @ Affine.scale(90.0)
        rows, cols = 20, 20
        crs = UTM
    frames = np.full((TIMES.size, rows, cols), 36.0)
    frames[1] = 0.0
    series = RainSeries.from_geotiffs(_write_geotiffs(tmp_path, frames, transform, crs), dem,
                                      units="mm/h")
    out = np.empty(dem.shape)
    series.rate_at(10.0, out)
    np.testing.assert_allclose(out[~dem.closed], 36.0 * MM_H, rtol=1e-12)
    assert series.rate_at(310.0, out).max() == 0.0
    assert series.volume(0.0, 900.0) == pytest.approx(2 * 300.0 * 36.0 * MM_H * _open_area(dem), rel=1e-12)


def test_lonlat_series_reference_volume_is_close_to_a_fine_quadrature(dem, tmp_path):
    """The reference volume of a cross-CRS frame (exact overlaps of the source
    cells, their corners projected) against a 64 x 64 points-per-cell midpoint
    rule of the source field on the open cells (which converges to it at first
    order: 5.8e-4 apart with 64 points, 1.3e-4 with 256)."""
    transform, rows, cols = _lonlat_grid(dem)
    frames = _frames(rows, cols, seed=3)
    series = RainSeries.from_geotiffs(_write_geotiffs(tmp_path, frames, transform, "EPSG:4326"), dem,
                                      units="mm/h")
    n = 64
    f = (np.arange(n) + 0.5) / n
    jj, ii = np.nonzero(~dem.closed)
    x, y = np.broadcast_arrays(X0 - 0.5 * DX + DX * (ii[:, None, None] + f[None, None, :]),
                               Y0 - 0.5 * DX + DX * (jj[:, None, None] + f[None, :, None]))
    lon, lat = warp_points(UTM, "EPSG:4326", x.ravel(), y.ravel())
    col, row = ~transform @ (np.array(lon), np.array(lat))
    sampled = frames[:, np.floor(row).astype(int), np.floor(col).astype(int)]
    fine = sampled.mean(axis=1) * MM_H * _open_area(dem)  # every point falls inside the source
    out = np.empty(dem.shape)
    for k in range(TIMES.size):
        series.rate_at(TIMES[k], out)
        assert out.sum() * DX * DX == pytest.approx(series.frame_volume_rates[k], rel=1e-12)
    np.testing.assert_allclose(series.frame_volume_rates, fine, rtol=1e-3)


# ----------------------------------------------------------- applied to a solver
@pytest.mark.parametrize("resampling", ["average", "bilinear"])
def test_rain_series_into_a_closed_box_stores_its_integral(dem, tmp_path, resampling):
    transform, rows, cols = _lonlat_grid(dem)
    nc = _write_netcdf(tmp_path / "rain.nc", _frames(rows, cols, seed=1), transform)
    series = RainSeries.from_netcdf(nc, dem, end=900.0, resampling=resampling)
    rng = np.random.default_rng(2)
    bed = rng.uniform(0.0, 0.05, dem.shape)
    solver = CsphTvd(bed, DX, depth=0.1, closed=dem.closed, boundaries="wall")
    end = 1000.0  # past the last frame: no rain from 900 s on
    frames_seen = set()
    while solver.time < end:
        stop = min(end, series.next_change(solver.time))
        series.rate_at(solver.time, solver.source)
        frames_seen.add(series.frame_index(solver.time))
        start = solver.time
        solver.step(until=stop)
        assert series.frame_index(start) == series.frame_index(np.nextafter(solver.time, -np.inf))
    assert frames_seen == {0, 1, 2, -1}
    rain = series.volume(0.0, end)
    assert rain > 0.0
    stored = solver.volume() - 0.1 * _open_area(dem)
    assert stored == pytest.approx(rain, rel=1e-12)
    assert solver.mass_balance["sources"] == pytest.approx(rain, rel=1e-12)


# ------------------------------------------------------------ the two file kinds
def test_netcdf_and_geotiff_list_give_the_same_field(dem, tmp_path):
    transform, rows, cols = _lonlat_grid(dem)
    frames = _frames(rows, cols, seed=4)
    from_nc = RainSeries.from_netcdf(_write_netcdf(tmp_path / "r.nc", frames, transform), dem)
    from_tif = RainSeries.from_geotiffs(_write_geotiffs(tmp_path, frames, transform, "EPSG:4326",
                                                        units="mm/h"), dem)
    np.testing.assert_array_equal(from_nc.edges, [0.0, 300.0, 600.0, 900.0])
    np.testing.assert_array_equal(from_tif.edges, from_nc.edges)
    np.testing.assert_allclose(from_nc.frame_volume_rates, from_tif.frame_volume_rates, rtol=1e-13)
    a, b = np.empty(dem.shape), np.empty(dem.shape)
    for t in TIMES + 1.0:
        # the NetCDF's grid is rebuilt from cell-centre coordinates, an ulp off the GeoTIFF's
        # geotransform, which GDAL's warp turns into differences of about 1e-11
        np.testing.assert_allclose(from_nc.rate_at(t, a), from_tif.rate_at(t, b), rtol=1e-9, atol=0)
        assert a.max() > 0.0


def test_projected_netcdf_with_grid_mapping_and_accumulations(dem, tmp_path):
    """A UTM NetCDF (crs_wkt grid mapping, y ascending) in kg m-2 per 5-minute
    frame gives the rates of the same data in mm/h times 12."""
    cell = 100.0
    transform = Affine(cell, 0.0, X0 - 300.0, 0.0, -cell, Y0 + NY * DX + 200.0)
    frames = _frames(9, 11, seed=5)
    wkt = CRS.from_string(UTM).to_wkt()
    per_frame = RainSeries.from_netcdf(_write_netcdf(tmp_path / "acc.nc", frames, transform, units="kg m-2",
                                                     crs_wkt=wkt), dem)
    rates = RainSeries.from_netcdf(_write_netcdf(tmp_path / "rate.nc", 12.0 * frames, transform,
                                                 units="mm h-1", crs_wkt=wkt), dem)
    np.testing.assert_allclose(per_frame.frame_volume_rates, rates.frame_volume_rates, rtol=1e-12)
    assert rates.frame_volume_rates.min() > 0.0


def test_time_origin_and_end_of_a_netcdf_series(dem, tmp_path):
    transform, rows, cols = _lonlat_grid(dem)
    nc = _write_netcdf(tmp_path / "r.nc", _frames(rows, cols), transform)
    series = RainSeries.from_netcdf(nc, dem, reference_time="2021-07-13 23:50:00",
                                    end="2021-07-14 00:20:00")
    np.testing.assert_array_equal(series.edges, [600.0, 900.0, 1200.0, 1800.0])
    out = np.empty(dem.shape)
    assert series.rate_at(599.0, out).max() == 0.0 and series.frame_index(599.0) == -1
    assert series.next_change(0.0) == 600.0 and series.next_change(1800.0) == np.inf
    assert series.volume(0.0, 600.0) == 0.0


def test_cf_time_bounds_give_the_frame_intervals(dem, tmp_path):
    """Accumulations labelled at the end of their interval, with CF bounds."""
    transform, rows, cols = _lonlat_grid(dem)
    frames = _frames(rows, cols)
    bounds = [[-300, 0], [0, 600], [600, 900]]
    nc = _write_netcdf(tmp_path / "b.nc", frames, transform, units="mm", bounds=bounds)
    series = RainSeries.from_netcdf(nc, dem, reference_time="2021-07-14 00:00:00")
    np.testing.assert_array_equal(series.edges, [-300.0, 0.0, 600.0, 900.0])
    rates = RainSeries.from_netcdf(_write_netcdf(tmp_path / "r.nc", frames, transform), dem)
    # 300 s, 600 s and 300 s frames: a depth in mm over 600 s is half the rate of one over 300 s
    np.testing.assert_allclose(series.frame_volume_rates,
                               rates.frame_volume_rates * 3600.0 / np.array([300.0, 600.0, 300.0]),
                               rtol=1e-12)
    gap = _write_netcdf(tmp_path / "gap.nc", frames, transform, units="mm",
                        bounds=[[-300, 0], [60, 600], [600, 900]])
    with pytest.raises(ValueError, match="time bounds are not contiguous"):
        RainSeries.from_netcdf(gap, dem)


def test_parse_rain_series_spec(dem, tmp_path):
    transform, rows, cols = _lonlat_grid(dem)
    _write_geotiffs(tmp_path, _frames(rows, cols), transform, "EPSG:4326")
    spec = {"geotiffs": [[0, "rain_0.tif"], {"time": 300, "path": "rain_1.tif"}], "units": "mm/h",
            "end": 600, "resampling": "bilinear"}
    series = parse_rain_series(spec, dem, tmp_path)
    np.testing.assert_array_equal(series.edges, [0.0, 300.0, 600.0])
    with pytest.raises(ValueError, match="unknown key 'rain.rate'"):
        parse_rain_series({**spec, "rate": 3}, dem, tmp_path)
    with pytest.raises(ValueError, match="rain.resampling"):
        parse_rain_series({**spec, "resampling": "nearest"}, dem, tmp_path)
    with pytest.raises(ValueError, match=r"rain.variable does not go with rain.geotiffs \(it goes with rain.netcdf\)"):
        parse_rain_series({**spec, "variable": "rr"}, dem, tmp_path)
    with pytest.raises(FileNotFoundError, match=r"rain.geotiffs\[1\].path.*nothere.tif"):
        parse_rain_series({**spec, "geotiffs": [[0, "rain_0.tif"], [300, "nothere.tif"]]}, dem, tmp_path)
    with pytest.raises(FileNotFoundError, match="rain.netcdf.*absent.nc"):
        parse_rain_series({"netcdf": "absent.nc"}, dem, tmp_path)


# ------------------------------------------------------------------- bad inputs
def test_bad_rain_series_inputs_name_the_problem(dem, tmp_path):
    transform, rows, cols = _lonlat_grid(dem)
    frames = _frames(rows, cols)
    no_time = _write_netcdf(tmp_path / "no_time.nc", frames, transform, with_time=False)
    with pytest.raises(ValueError, match="no time coordinate 'time'"):
        RainSeries.from_netcdf(no_time, dem)
    no_units = _write_netcdf(tmp_path / "no_units.nc", frames, transform, units="")
    with pytest.raises(ValueError, match="units"):
        RainSeries.from_netcdf(no_units, dem)
    with pytest.raises(ValueError, match="unknown unit 'furlong'"):
        RainSeries.from_netcdf(_write_netcdf(tmp_path / "f.nc", frames, transform, units="furlong/h"), dem)
    with pytest.raises(ValueError, match="neither a rain rate"):
        RainSeries.from_netcdf(_write_netcdf(tmp_path / "q.nc", frames, transform, units="m3/s"), dem)
    with pytest.raises(FileNotFoundError, match="absent.nc"):
        RainSeries.from_netcdf(tmp_path / "absent.nc", dem)

    pairs = _write_geotiffs(tmp_path, frames, transform, None)
    with pytest.raises(ValueError, match="has no CRS.*look like longitude/latitude"):
        RainSeries.from_geotiffs(pairs, dem, units="mm/h")
    assert RainSeries.from_geotiffs(pairs, dem, units="mm/h", crs="EPSG:4326").frame_volume_rates.min() > 0
    with pytest.raises(ValueError, match="has no units"):
        RainSeries.from_geotiffs(pairs, dem, crs="EPSG:4326")
    with pytest.raises(ValueError, match="strictly increasing.*0 s after 300 s"):
        RainSeries.from_geotiffs([(0.0, pairs[0][1]), (300.0, pairs[1][1]), (0.0, pairs[2][1])], dem,
                                 units="mm/h", crs="EPSG:4326")
    with pytest.raises(ValueError, match="single frame needs an end"):
        RainSeries.from_geotiffs(pairs[:1], dem, units="mm/h", crs="EPSG:4326")
    with pytest.raises(FileNotFoundError, match="gone.tif"):
        RainSeries.from_geotiffs([(0.0, tmp_path / "gone.tif")], dem, units="mm/h")

    small = tmp_path / "small"
    small.mkdir()
    (odd,) = _write_geotiffs(small, frames[:1, :-1, :], transform, "EPSG:4326")
    with pytest.raises(ValueError, match=rf"rain frame 1 .*small.*shape \({rows - 1}, {cols}\)"):
        RainSeries.from_geotiffs([pairs[0], (300.0, odd[1])], dem, units="mm/h", crs="EPSG:4326")

    holes = frames.copy()
    holes[1, rows // 2, cols // 2] = np.nan
    with pytest.raises(ValueError, match=r"frame 1 \(t = 300 s\) has NODATA on 1 source cell"):
        RainSeries.from_netcdf(_write_netcdf(tmp_path / "holes.nc", holes, transform), dem)
    negative = frames.copy()
    negative[2, 0, 0] = -1.0
    with pytest.raises(ValueError, match=r"frame 2 \(t = 600 s\) has negative rain"):
        RainSeries.from_netcdf(_write_netcdf(tmp_path / "neg.nc", negative, transform), dem)
    far = Affine(0.003, 0.0, 40.0, 0.0, -0.003, 10.0)
    with pytest.raises(ValueError, match="does not overlap"):
        RainSeries.from_netcdf(_write_netcdf(tmp_path / "far.nc", frames, far), dem)
