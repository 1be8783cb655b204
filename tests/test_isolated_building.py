"""The isolated-building dam break (Soares-Frazão & Zech 2007, J. Hydraulic
Research 45 sup1, 27-36, doi:10.1080/00221686.2007.9521830) against the UCL
measurements.

The geometry tests need no data. The measured-gauge tests read
``../shared/data/isolated_building`` relative to the checkout and skip when it
is missing. The bounds of the 0.1 m run hold with margin (the measured values
are in the README's table); a wrong reservoir level (0.30 m) or a flume
without the building fails them (checked by hand, see the README).
"""

import math

import numpy as np
import pytest

from bmi_cspk.cases import isolated_building as ib

DATA = ib.default_data_dir()
needs_data = pytest.mark.skipif(not (DATA / ib.DEPTH_FILE).is_file() or not (DATA / ib.VELOCITY_FILE).is_file(),
                                reason=f"isolated-building measurements not found in {DATA}")


# ----------------------------------------------------------------- geometry
def test_building_corners_match_the_data_set():
    # b1 exact, b2-b4 to the README's 4 decimals (from the Kratos mesh)
    readme = [(3.4400, -0.0500), (3.7995, -0.2253), (4.1502, 0.4937), (3.7907, 0.6690)]
    np.testing.assert_allclose(ib.building_corners(), readme, atol=6e-5)


def test_building_area_and_closed_cells():
    c = ib.building_corners()
    x, y = c[:, 0], c[:, 1]
    shoelace = 0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    assert shoelace == pytest.approx(0.32, rel=1e-12)  # counter-clockwise, 0.8 m x 0.4 m
    g = ib.build_geometry(0.05)
    assert g.building.sum() == 127  # the data set README's count of centres inside b1-b4
    assert g.building.sum() * 0.05**2 == pytest.approx(0.32, abs=0.005)
    # every closed building cell is near the centroid (3.7951, 0.2218), none elsewhere
    jj, ii = np.nonzero(g.building)
    assert np.hypot(g.x[ii] - 3.7951, g.y[jj] - 0.2218).max() < math.hypot(0.4, 0.2)
    assert ib.build_geometry(0.05, building=False).building.sum() == 0


@pytest.mark.parametrize("dx", [0.1, 0.05])
def test_dam_wall_and_gate(dx):
    g = ib.build_geometry(dx)
    assert g.shape == (round(3.6 / dx), round(35.8 / dx))
    band = g.dam_wall.any(axis=0)
    assert band.sum() == round(0.8 / dx)  # the wall is 0.80 m thick
    assert g.dam_wall.sum() == round(0.8 / dx) * round(2.6 / dx)  # two blocks of 1.30 m; 832 at 0.05 m
    for col in np.flatnonzero(band):
        open_cells = ~g.dam_wall[:, col]
        assert open_cells.sum() == round(1.0 / dx)  # the 1.00 m gate
        assert np.all(np.abs(g.y[open_cells]) < 0.5)
    if dx == 0.05:  # cell edges on the wall's faces x = -0.80 and 0
        xs = g.x[band]
        assert xs.min() - dx / 2 == pytest.approx(-0.80) and xs.max() + dx / 2 == pytest.approx(0.0, abs=1e-12)


def test_bed_is_the_trapezoidal_cross_section():
    assert ib.bed_elevation([0.0, 1.0, -1.46, 1.46]).tolist() == [0.0, 0.0, 0.0, 0.0]
    np.testing.assert_allclose(ib.bed_elevation([1.80, -1.80, 1.63, -1.63]), [0.155, 0.155, 0.0775, 0.0775],
                               rtol=1e-12)
    g = ib.build_geometry(0.05)
    assert np.all(g.bed == g.bed[:, :1])  # no slope along the flume
    yc = g.y[np.abs(g.y) > 1.46]
    np.testing.assert_allclose(g.bed[np.abs(g.y) > 1.46, 0], 0.155 * (np.abs(yc) - 1.46) / 0.34, rtol=1e-12)
    assert g.bed.max() == pytest.approx(0.155 * (1.775 - 1.46) / 0.34)


@pytest.mark.parametrize("level", [0.02, 0.0])
def test_initial_state(level):
    opts = ib.parse_options({"dx": 0.05, "downstream_level": level})
    g = ib.build_geometry(0.05)
    h = ib.initial_depth(g, opts)
    up = g.x < 0.0
    reservoir = np.broadcast_to(up, g.shape) & ~g.closed
    np.testing.assert_allclose((h + g.bed)[reservoir], 0.40, rtol=1e-15)  # level 0.40 m, the passage too
    channel = np.broadcast_to(~up, g.shape) & ~g.closed
    assert np.all(h[channel] == np.maximum(level - g.bed[channel], 0.0))  # a level: the slopes above it dry
    assert np.all(h[g.closed] == 0.0)
    flat = channel & (np.abs(g.y) < 1.46)[:, np.newaxis]
    assert np.all(h[flat] == level)


@pytest.mark.parametrize("spec, key", [
    ({"dx": 0.2}, "dx"),  # 0.2 m puts no cell edge on the gate's sides
    ({"dx": -0.1}, "dx"),
    ({"dx": "fine"}, "dx"),
    ({"outfall": "weir"}, "outfall"),
    ({"downstream_level": 0.5}, "downstream_level"),
    ({"downstream_level": -0.01}, "downstream_level"),
    ({"reservoir_level": math.nan}, "reservoir_level"),
    ({"manning_n": -0.01}, "manning_n"),
    ({"building": "yes"}, "building"),
    ({"interval": 0.07}, "interval"),
    ({"t_end": 0.0}, "t_end"),
    ({"gauge": "G7"}, "gauge"),
])
def test_bad_options_are_refused(spec, key):
    with pytest.raises(ValueError, match=key):
        ib.parse_options(spec)


def test_options_defaults_are_the_sketch():
    o = ib.parse_options()
    assert (o.dx, o.outfall, o.downstream_level, o.reservoir_level, o.manning_n, o.building, o.t_end) == \
        (0.1, "open", 0.02, 0.40, 0.01, True, 30.0)
    assert ib.parse_options({"dx": 0.05}).outputs == 600


def test_sampler_is_bilinear_between_cell_centres():
    g = ib.build_geometry(0.05)
    points = [ib.GAUGES[name] for name in ib.DEPTH_GAUGES]
    sample = ib._BilinearSampler(g, points)
    xc, yc = np.meshgrid(g.x, g.y)
    out = np.empty(len(points))
    sample(3.0 * xc - 2.0 * yc + 1.0, out)  # bilinear interpolation is exact on a linear field
    np.testing.assert_allclose(out, [3 * x - 2 * y + 1 for x, y in points], atol=1e-12)
    # G1 (2.65, 1.15) lies on a cell corner: the mean of its four cells
    field = np.arange(g.bed.size, dtype=float).reshape(g.shape) ** 2
    i, j = round((2.65 + 7.55) / 0.05), round((1.15 + 1.80) / 0.05)
    assert out[0] != 0.0
    sample(field, out)
    assert out[0] == pytest.approx(field[j - 1:j + 1, i - 1:i + 1].mean(), rel=1e-12)
    with pytest.raises(ValueError, match="closed"):
        ib._BilinearSampler(g, [(3.7951, 0.2218)])
    with pytest.raises(ValueError, match="points"):
        ib._BilinearSampler(g, [(28.25, 0.0)])


def test_missing_data_names_the_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match=str(tmp_path)):
        ib.load_measurements(tmp_path)


# ------------------------------------------------------------- measurements
@pytest.fixture(scope="module")
def measured():
    return ib.load_measurements(DATA)


@needs_data
def test_measurements_match_the_data_readme(measured):
    m = measured
    assert m.depth.shape == (3001, 6) and m.u.shape == m.v.shape == (703, 5)
    assert m.depth_time[0] == 0.0 and m.depth_time[-1] == 30.0
    assert m.velocity_time[0] == 1.92 and m.velocity_time[-1] == 30.0
    first = [m.velocity_time[np.isfinite(m.u[:, k])][0] for k in range(5)]
    np.testing.assert_allclose(first, [4.88, 1.92, 3.08, 5.76, 10.32])
    assert np.all(np.isfinite(m.u) == np.isfinite(m.v))
    # the scoring of a "model" that repeats the measured depths (and has no velocity)
    # gives the README's table of peaks, arrivals and window means
    zeros = np.zeros_like(m.depth)
    echo = ib.ModelRun(ib.CaseOptions(), m.depth_time, m.depth, zeros, zeros, 0, 0.0, 0.0, 0.0, 0.0)
    scores, means = ib.compare(echo, m)
    depth = {s.gauge: s for s in scores if s.quantity == "h"}
    for g, peak, t_peak, arrival in [("G1", 0.125, 2.11, 1.09), ("G2", 0.118, 19.05, 0.85), ("G3", 0.116, 5.22, 1.80),
                                     ("G4", 0.132, 5.60, 1.66), ("G5", 0.108, 5.42, 2.71)]:
        s = depth[g]
        assert (s.peak_measured, s.peak_time_measured, s.arrival_measured) == pytest.approx((peak, t_peak, arrival))
        assert (s.peak_model, s.arrival_model, s.rmse) == (s.peak_measured, s.arrival_measured, 0.0)
    assert math.isnan(depth["G6"].arrival_measured)  # the reservoir gauge only falls
    for s in scores:
        if s.quantity != "h":
            k = ib.VELOCITY_GAUGES.index(s.gauge)
            series = (m.u if s.quantity == "u" else m.v)[:, k]
            assert s.rmse == pytest.approx(np.sqrt(np.nanmean(series**2)), rel=1e-12)
    readme_means = {"G1": 0.082, "G2": 0.099, "G4": 0.093, "G6": 0.211}
    assert [w.gauge for w in means] == list(readme_means)
    for w in means:
        assert w.measured == pytest.approx(readme_means[w.gauge], abs=5e-4)
        assert w.model == w.measured


# --------------------------------------------------------- the run at 0.1 m
# Bounds the 0.1 m run (358 x 36 cells, the defaults) meets with margin; the
# README gives its values. A reservoir at 0.30 m instead of 0.40 m fails the
# G6 window mean (-0.043 m) and the arrivals (1.5 s late at G5); a flume
# without the building fails the G2 and G4 window means (-0.077, -0.040 m),
# the G2 depth RMSE (0.053 m) and the G1, G2 velocity RMSEs (0.92, 0.71 m/s).
DEPTH_RMSE = {"G1": 0.03, "G2": 0.03, "G3": 0.03, "G4": 0.03, "G5": 0.03, "G6": 0.01}  # m
ARRIVAL_LAG = 1.2  # s; the modelled fronts come 0.6-0.9 s after the measured ones (see the README)
U_RMSE = {"G1": 0.45, "G2": 0.45, "G3": 0.45, "G4": 0.45}  # m/s; the wake at G5 is not resolved at 0.1 m
WINDOW_MEAN = {"G1": 0.02, "G2": 0.02, "G4": 0.02, "G6": 0.01}  # m


@pytest.fixture(scope="module")
def run_coarse():
    return ib.run_case({"dx": 0.1})


@needs_data
@pytest.mark.slow
def test_coarse_run_against_the_measured_gauges(run_coarse, measured):
    r = run_coarse
    assert r.time[-1] == 30.0 and r.depth.shape == (601, 6)
    assert r.closure_error < 1e-12
    assert r.inflow == 0.0 and r.outflow > 0.0  # the front leaves through the outfall within 30 s
    scores, means = ib.compare(r, measured)
    depth = {s.gauge: s for s in scores if s.quantity == "h"}
    for g, bound in DEPTH_RMSE.items():
        assert depth[g].rmse <= bound, (g, depth[g])
    for g in ib.VELOCITY_GAUGES:
        assert abs(depth[g].arrival_model - depth[g].arrival_measured) <= ARRIVAL_LAG, (g, depth[g])
    u = {s.gauge: s for s in scores if s.quantity == "u"}
    for g, bound in U_RMSE.items():
        assert u[g].rmse <= bound, (g, u[g])
    assert [w.gauge for w in means] == list(WINDOW_MEAN)
    for w in means:
        assert abs(w.model - w.measured) <= WINDOW_MEAN[w.gauge], w


@pytest.mark.slow
def test_the_downstream_end_has_no_influence_within_30_s(run_coarse):
    # The sketch: "weir or wall - no influence during the 30 s of the test".
    wall = ib.run_case({"dx": 0.1, "outfall": "wall"})
    assert wall.outflow == 0.0 and run_coarse.outflow > 0.0
    for name in ("depth", "u", "v"):
        np.testing.assert_allclose(getattr(wall, name), getattr(run_coarse, name), rtol=0.0, atol=1e-12)


@needs_data
def test_a_short_run_is_scored_over_the_times_it_covers(measured):
    r = ib.run_case({"dx": 0.1, "t_end": 2.0})
    assert r.time[-1] == 2.0 and r.depth.shape == (41, 6)
    scores, means = ib.compare(r, measured)
    assert [(s.gauge, s.quantity) for s in scores] == [(g, "h") for g in ib.DEPTH_GAUGES] + [("G2", "u"), ("G2", "v")]
    assert means == []  # every window ends after 2 s
