"""Infiltration (``bmi_cspk.core.infiltration``) against exact solutions.

Green-Ampt and Horton under ponding from t = 0 against their closed forms
(the step integrates the ponded law exactly, so only round-off is left at any
step), Green-Ampt with the ponded head against its closed form for a pond
that drains into the soil (first order in the step), rain on dry soil to
ponding (Mein-Larson, and Horton's time compression) within bounds derived
from the step, the constant loss exactly; a cell never loses more than it
holds; rasters; bad specs; and the coupling of Landlab's
``SoilInfiltrationGreenAmpt`` with ``CsphTvdFlow``.
"""

import importlib.util
import math
from pathlib import Path

import numba
import numpy as np
import pytest
from scipy.optimize import brentq

from bmi_cspk import CsphTvd
from bmi_cspk.core.infiltration import Infiltration, parse_infiltration

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "landlab_green_ampt.py"

K, PSI, DTHETA = 1e-5, 0.1, 0.3  # a sandy loam: 36 mm/h, 10 cm suction, 0.3 deficit
A = PSI * DTHETA
GREEN_AMPT = {"model": "green_ampt", "hydraulic_conductivity": K, "suction_head": PSI,
              "moisture_deficit": DTHETA}
F0, FC, DECAY = 3e-5, 5e-6, 2e-3
HORTON = {"model": "horton", "initial_rate": F0, "final_rate": FC, "decay": DECAY}


def root(fun, upper):
    """The root in (0, upper) of an increasing ``fun``, to round-off."""
    return brentq(fun, 0.0, upper, xtol=1e-300, rtol=8.9e-16, maxiter=500)


def green_ampt_ponded(t, k=K, a=A):
    """F(t) of Green-Ampt ponded from t = 0: t = (F - a ln(1 + F / a)) / k."""
    return root(lambda f: (f - a * math.log1p(f / a)) / k - t, 10.0)


def horton_ponded(t):
    """Horton's F(t) ponded from t = 0."""
    return FC * t + (F0 - FC) * (-math.expm1(-DECAY * t)) / DECAY


def box(depth, dx=1000.0, shape=(3, 3), **options):
    """A walled box with a flat bed: the water stays where it is (no flow)."""
    return CsphTvd(np.zeros(shape), dx, depth=depth, **options)


def run(s, end, dt):
    """Steps of ``dt`` (the stable step is longer) up to ``end``."""
    while s.time < end:
        s.step(max_dt=dt, until=end)
        assert s.last_dt <= dt


# ------------------------------------------------------------ green-ampt
@pytest.mark.parametrize("dt", [60.0, 30.0, 15.0])
def test_green_ampt_ponded_follows_the_analytic_curve(dt):
    # A 0.5 m pond from t = 0 on a flat closed box: F(t) solves
    # t = (F - psi dtheta ln(1 + F / (psi dtheta))) / K. Each step solves that
    # same relation between its two times (the ponded ODE is autonomous), so
    # the step length leaves no error: what is left is the rounding of F += dF
    # over at most 240 steps and of the Newton root, far below 1e-12. Measured
    # (x86-64): 1.1e-15, 1.9e-15, 1.9e-15 at dt = 60, 30, 15 s.
    s = box(0.5)
    s.infiltration = Infiltration(GREEN_AMPT, s.shape)
    for end in (600.0, 1800.0, 3600.0):
        run(s, end, dt)
        exact = green_ampt_ponded(end)
        assert np.allclose(s.infiltration.cumulative, exact, rtol=1e-12, atol=0.0)
        assert np.allclose(s.depth, 0.5 - exact, rtol=1e-12, atol=0.0)
    mb = s.mass_balance
    assert mb["infiltration"] == pytest.approx(9 * 1000.0**2 * green_ampt_ponded(3600.0), rel=1e-12)
    assert mb["closure_error"] <= 1e-12


def test_green_ampt_ponded_head_converges_at_first_order():
    # With the head of the pond in the suction, a pond of h0 on a closed box
    # drains into the soil: f = K (1 + (psi + h0 - F) dtheta / F), separable:
    # K t = F / a - b / a^2 ln(1 + a F / b), a = 1 - dtheta, b = (psi + h0) dtheta.
    # The step holds the head at its start, a first-order error in dt: halving
    # dt halves it. Measured: 2.56e-3, 1.26e-3, 6.23e-4 relative at dt = 120,
    # 60, 30 s (ratios 2.03, 2.02).
    h0, end = 0.2, 3600.0
    a, b = 1.0 - DTHETA, (PSI + h0) * DTHETA
    exact = root(lambda f: (f / a - b / a**2 * math.log1p(a * f / b)) / K - end, h0)
    errors = []
    for dt in (120.0, 60.0, 30.0):
        s = box(h0)
        s.infiltration = Infiltration({**GREEN_AMPT, "ponded_head": True}, s.shape)
        run(s, end, dt)
        errors.append(float(s.infiltration.cumulative[1, 1]) / exact - 1.0)
        assert s.mass_balance["closure_error"] <= 1e-12
        assert np.ptp(s.infiltration.cumulative) == 0.0  # the same in every cell
    assert 0.0 < errors[-1] < 1e-3
    assert 1.9 < errors[0] / errors[1] < 2.1 and 1.9 < errors[1] / errors[2] < 2.1
    # the classic relation (no head) would be off by far more: the head matters here
    assert green_ampt_ponded(end) < 0.8 * exact


@pytest.mark.parametrize("dt", [16.0, 8.0, 4.0, 2.0])
def test_green_ampt_rain_on_dry_soil_ponds_as_mein_larson(dt):
    # Rain r > K on dry soil: all of it infiltrates until the capacity falls to
    # r at F_p = K A / (r - K), t_p = F_p / r (Mein & Larson 1973); then the
    # soil is ponded from F_p. Before and after, the steps are exact; the step
    # that holds t_p infiltrates as if ponded from its start, which the water
    # available then limits, an excess of at most int_0^s (f(F_p - r u) - f(F_p)) du
    # <= K A r dt^2 / (2 F_p (F_p - r dt)) (s <= dt the part of the step before
    # t_p), and the ponded flow after it only shrinks an error (dF(t)/dF(t_p) =
    # f(F(t)) / f(F(t_p)) < 1). Measured: 2.1e-6, 9.9e-7, 1.3e-7, 1.0e-7
    # relative at dt = 16, 8, 4, 2 s (the bound: 5.8e-5 ... 7.0e-7).
    k, r, end = 1.1e-5, 3e-5, 3600.0
    f_p = k * A / (r - k)
    t_p = f_p / r

    def g(f):
        return f - A * math.log1p(f / A)

    exact = brentq(lambda f: (g(f) - g(f_p)) / k - (end - t_p), f_p, 10.0, xtol=1e-300, rtol=8.9e-16)
    s = box(0.0, dx=1e4)
    s.source[...] = r
    s.infiltration = Infiltration({**GREEN_AMPT, "hydraulic_conductivity": k}, s.shape)
    run(s, 0.9 * t_p, dt)
    assert np.allclose(s.infiltration.cumulative, r * s.time, rtol=1e-13, atol=0.0)  # all of it
    assert (s.depth == 0.0).all()
    run(s, end, dt)
    bound = k * A * r * dt**2 / (2.0 * f_p * (f_p - r * dt))
    error = s.infiltration.cumulative - exact
    assert (error > 0.0).all() and (error <= bound).all()  # the step of t_p takes a little too much
    assert np.allclose(s.depth, r * end - s.infiltration.cumulative, rtol=1e-12, atol=0.0)
    assert s.mass_balance["closure_error"] <= 1e-12


# ---------------------------------------------------------------- horton
@pytest.mark.parametrize("dt", [60.0, 15.0])
def test_horton_ponded_follows_its_closed_form(dt):
    # Ponded from t = 0: F = fc t + (f0 - fc)(1 - exp(-k t)) / k; the ponded
    # time advances by the step and each increment is that difference exactly.
    s = box(0.5)
    s.infiltration = Infiltration(HORTON, s.shape)
    for end in (300.0, 3600.0):
        run(s, end, dt)
        assert np.allclose(s.infiltration.cumulative, horton_ponded(end), rtol=1e-12, atol=0.0)
        assert np.allclose(s.infiltration.ponded_time, end, rtol=1e-12, atol=0.0)
    assert s.mass_balance["closure_error"] <= 1e-12


def test_horton_dry_cell_keeps_its_capacity():
    # Dry for 1000 s, then flooded: with time compression the capacity is
    # still f0, so F follows the closed form from the flooding on (a clock
    # running from t = 0 would have decayed it to fc + (f0 - fc) e^-2).
    s = box(0.0)
    s.infiltration = Infiltration(HORTON, s.shape)
    run(s, 1000.0, 60.0)
    assert (s.infiltration.cumulative == 0.0).all() and (s.infiltration.ponded_time == 0.0).all()
    s.depth[...] = 0.5
    run(s, 2000.0, 60.0)
    assert np.allclose(s.infiltration.cumulative, horton_ponded(1000.0), rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("dt", [16.0, 4.0])
def test_horton_rain_to_ponding_by_time_compression(dt):
    # Rain fc < r < f0: all of it infiltrates until the capacity, a function of
    # F by time compression, falls to r: at the ponded time t_e with f(t_e) = r,
    # F_p = F_h(t_e), at t_p = F_p / r; then F(t) = F_h(t_e + t - t_p). The
    # step that holds t_p errs by at most int_0^s (f(F_p - r u) - f(F_p)) du
    # <= k r dt^2 / 2 (|df/dF| = k (f - fc) / f <= k).
    r, end = 1.5e-5, 3600.0
    t_e = math.log((F0 - FC) / (r - FC)) / DECAY
    t_p = horton_ponded(t_e) / r
    s = box(0.0, dx=1e4)
    s.source[...] = r
    s.infiltration = Infiltration(HORTON, s.shape)
    run(s, 0.9 * t_p, dt)
    assert np.allclose(s.infiltration.cumulative, r * s.time, rtol=1e-13, atol=0.0)
    run(s, end, dt)
    error = s.infiltration.cumulative - horton_ponded(t_e + end - t_p)
    assert (error > 0.0).all() and (error <= DECAY * r * dt**2 / 2.0).all()
    assert s.mass_balance["closure_error"] <= 1e-12


# -------------------------------------------------------------- constant
def test_constant_loss_is_exact_and_stops_at_an_empty_cell():
    rate, h0 = 1e-5, 0.02  # the pond is gone at t = 2000 s
    s = box(h0)
    s.infiltration = Infiltration({"model": "constant", "rate": rate}, s.shape)
    run(s, 1000.0, 50.0)
    assert np.allclose(s.infiltration.cumulative, rate * 1000.0, rtol=1e-13, atol=0.0)
    assert np.allclose(s.depth, h0 - rate * 1000.0, rtol=1e-13, atol=0.0)
    run(s, 3000.0, 50.0)
    assert (s.depth == 0.0).all()
    assert np.allclose(s.infiltration.cumulative, h0, rtol=1e-13, atol=0.0)
    assert s.mass_balance["infiltration"] == pytest.approx(s.mass_balance["initial"], rel=1e-13)
    assert s.mass_balance["closure_error"] <= 1e-12


# ------------------------------------------------- never more than it holds
@pytest.mark.parametrize("spec", [
    {**GREEN_AMPT, "hydraulic_conductivity": 1.0},
    {"model": "horton", "initial_rate": 1.0, "final_rate": 0.5, "decay": 1e-3},
    {"model": "constant", "rate": 1.0},
])
def test_a_cell_never_loses_more_than_it_holds(spec):
    # A 0.1 mm film with rain of 36 mm/h under a capacity of 1 m/s: every step
    # takes exactly the film and the step's rain, no more.
    h0, rain = 1e-4, 1e-5
    s = box(h0, dx=1.0)
    s.source[...] = rain
    s.infiltration = Infiltration(spec, s.shape)
    s.step()
    assert (s.depth == 0.0).all()
    assert (s.infiltration.cumulative == h0 + rain * s.time).all()  # what was there, as it was there
    for _ in range(20):
        s.step()
        assert (s.depth == 0.0).all() and (s.hu == 0.0).all()
    assert np.allclose(s.infiltration.cumulative, h0 + rain * s.time, rtol=1e-13, atol=0.0)
    mb = s.mass_balance
    assert mb["storage"] == 0.0
    assert mb["infiltration"] == pytest.approx(mb["initial"] + mb["sources"], rel=1e-13)
    assert mb["closure_error"] <= 1e-12


def test_flow_over_infiltrating_ground_stays_positive_and_closed():
    # A dam break on a sloping bed over Green-Ampt soil with a large K: wet and
    # dry fronts move, cells empty; depth never negative, the budget closes.
    ny, nx = 4, 40
    x = np.arange(nx)
    bed = np.tile(-0.01 * x, (ny, 1))
    depth = np.where(x < 10, 0.3, 0.0) * np.ones((ny, 1))
    s = CsphTvd(bed, 1.0, depth=depth, boundaries={"east": "open"}, manning_n=0.03)
    s.infiltration = Infiltration({**GREEN_AMPT, "hydraulic_conductivity": 1e-3}, s.shape)
    for _ in range(300):
        s.step()
        assert s.depth.min() >= 0.0 and np.isfinite(s.hu).all()
    mb = s.mass_balance
    assert mb["infiltration"] > 0.1 * mb["initial"]
    assert mb["closure_error"] <= 1e-12
    assert mb["infiltration"] == pytest.approx(s.infiltration.cumulative.sum() * 1.0, rel=1e-13)


def test_the_water_left_keeps_its_velocity():
    # Uniform flow in a periodic channel, no friction: the loss lowers H and HU
    # together, u = HU / H stays 0.5 m/s.
    s = CsphTvd(np.zeros((2, 8)), 1.0, depth=0.5, hu=0.25, boundaries="periodic")
    s.infiltration = Infiltration({"model": "constant", "rate": 1e-3}, s.shape)
    s.run_until(10.0)
    assert np.allclose(s.depth, 0.49, rtol=1e-12, atol=0.0)
    assert np.allclose(s.hu / s.depth, 0.5, rtol=1e-12, atol=0.0)


def test_results_do_not_depend_on_the_numba_thread_count():
    # Above SERIAL_BELOW_CELLS the step runs on all threads; the kernel's rows
    # are independent and each row's loss is summed in the order of its cells.
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has a single thread here")
    ny, nx = 130, 130
    y, x = np.mgrid[0:ny, 0:nx]
    bed = 0.01 * x + 0.2 * np.sin(0.3 * y)
    conductivity = 1e-4 * (1.0 + (x + y) % 7)
    threads = numba.get_num_threads()
    results = []
    for n in (1, 2):
        numba.set_num_threads(n)
        try:
            s = CsphTvd(bed, 1.0, depth=np.maximum(0.5 - bed, 0.0))
            s.source[...] = 1e-4
            s.infiltration = Infiltration({**GREEN_AMPT, "hydraulic_conductivity": conductivity}, s.shape)
            for _ in range(10):
                s.step()
        finally:
            numba.set_num_threads(threads)
        results.append((np.stack([s.depth, s.hu, s.hv, s.infiltration.cumulative]),
                        s.mass_balance["infiltration"]))
    assert np.array_equal(results[0][0], results[1][0]) and results[0][1] == results[1][1]


# ----------------------------------------------------------------- rasters
def test_parameter_rasters_act_per_cell():
    # K and psi differ by column; each cell follows its own ponded curve.
    conductivity = np.array([[1e-6, 1e-5, 1e-4]] * 3)
    suction = np.array([[0.05, 0.1, 0.2]] * 3)
    s = box(1.0)
    s.infiltration = Infiltration({**GREEN_AMPT, "hydraulic_conductivity": conductivity,
                                   "suction_head": suction}, s.shape)
    run(s, 1800.0, 60.0)
    for i in range(3):
        exact = green_ampt_ponded(1800.0, k=conductivity[0, i], a=suction[0, i] * DTHETA)
        assert np.allclose(s.infiltration.cumulative[:, i], exact, rtol=1e-12, atol=0.0)
    assert s.mass_balance["closure_error"] <= 1e-12


def test_a_raster_may_be_nan_in_closed_cells_only():
    closed = np.zeros((3, 3), dtype=bool)
    closed[0, 0] = True
    rate = np.full((3, 3), 1e-6)
    rate[0, 0] = np.nan
    law = Infiltration({"model": "constant", "rate": rate}, (3, 3), closed=closed)
    assert law.parameters["rate"][0, 0] == 0.0 and np.isnan(rate[0, 0])  # a copy, the input untouched
    s = CsphTvd(np.zeros((3, 3)), 10.0, depth=0.1, closed=closed)
    s.infiltration = law
    n = s.run_until(100.0)
    assert law.cumulative[0, 0] == 0.0 and s.depth[0, 0] == 0.0
    # F adds up what the depth lost, each step exact for the depth: it differs
    # from rate * tau by the rounding of the depth, half an ulp of 0.1 at most
    assert np.allclose(law.cumulative[~closed], 1e-4, rtol=1e-15, atol=n * np.spacing(0.1) / 2)
    with pytest.raises(ValueError, match=r"infiltration\['rate'\]: 1 value\(s\) are NaN.*row 0, column 0"):
        Infiltration({"model": "constant", "rate": rate}, (3, 3))


# -------------------------------------------------------------- bad specs
GRID = (3, 4)


@pytest.mark.parametrize("spec, message", [
    ([1.0], r"infiltration: expected a dict"),
    ({"rate": 1.0}, r"infiltration: missing 'model'"),
    ({"model": "philip", "rate": 1.0}, r"infiltration\['model'\]: unknown model 'philip'"),
    ({"model": "constant", "rate": 1.0, "decay": 1.0}, r"unknown key\(s\) \['decay'\] for model 'constant'"),
    ({"model": "horton", "initial_rate": 1.0, "final_rate": 0.5},
     r"model 'horton' needs \['decay'\]"),
    ({**GREEN_AMPT, "hydraulic_conductivity": -1e-5},
     r"infiltration\['hydraulic_conductivity'\]: must be >= 0.*value -1e-05"),
    ({**GREEN_AMPT, "suction_head": np.nan}, r"infiltration\['suction_head'\]: 12 value\(s\) are NaN"),
    ({**GREEN_AMPT, "moisture_deficit": 1.5}, r"infiltration\['moisture_deficit'\]: must be >= 0.0 and <= 1.0"),
    ({**GREEN_AMPT, "moisture_deficit": np.ones((4, 3))},
     r"infiltration\['moisture_deficit'\]: expected a number \[-\] or an array of shape \(3, 4\), "
     r"got an array of shape \(4, 3\)"),
    ({**GREEN_AMPT, "hydraulic_conductivity": "fast"}, r"infiltration\['hydraulic_conductivity'\].*'fast'"),
    ({**GREEN_AMPT, "ponded_head": "yes"}, r"infiltration\['ponded_head'\]: expected true or false, got 'yes'"),
    ({"model": "constant", "rate": True}, r"infiltration\['rate'\].*got True"),
    ({"model": "constant", "rate": np.inf}, r"infiltration\['rate'\]: 12 value\(s\) are NaN or infinite"),
    ({**HORTON, "decay": 0.0}, r"infiltration\['decay'\]: must be > 0.0"),
    ({**HORTON, "final_rate": 2 * F0}, r"infiltration\['final_rate'\]: must not exceed 'initial_rate'"),
])
def test_bad_specs_raise_naming_the_value(spec, message):
    with pytest.raises(ValueError, match=message):
        parse_infiltration(spec, GRID)
    with pytest.raises(ValueError, match=message):
        Infiltration(spec, GRID)


def test_a_bad_grid_shape_and_edits_of_the_checked_parameters_are_refused():
    with pytest.raises(ValueError, match=r"shape: expected the grid's \(ny, nx\).*got \(9,\)"):
        Infiltration({"model": "constant", "rate": 0.0}, (9,))
    law = Infiltration(GREEN_AMPT, GRID)
    with pytest.raises(ValueError, match="read-only"):
        law.parameters["hydraulic_conductivity"][0, 0] = -1.0
    with pytest.raises(TypeError):
        law.parameters["hydraulic_conductivity"] = np.zeros(GRID)


def test_a_law_keeps_f_in_the_array_given_and_starts_from_its_values():
    # Green-Ampt ponded from F(0) = F_0: t = (F - F_0 - a ln((F + a) / (F_0 + a))) / K,
    # integrated exactly by each step as from F = 0 (round-off only).
    start = np.full((3, 3), 0.02)
    s = box(0.5)
    s.infiltration = Infiltration(GREEN_AMPT, s.shape, cumulative=start)
    assert s.infiltration.cumulative is start
    run(s, 1800.0, 60.0)
    exact = root(lambda f: (f - 0.02 - A * math.log((f + A) / (0.02 + A))) / K - 1800.0, 10.0)
    assert np.allclose(start, exact, rtol=1e-12, atol=0.0)
    assert s.mass_balance["infiltration"] == pytest.approx(9 * 1000.0**2 * (exact - 0.02), rel=1e-12)
    for bad, message in ((np.zeros((3, 3), dtype=np.float32), "writeable C-contiguous float64"),
                         (np.zeros((3, 4)), "of shape \\(3, 3\\)"),
                         (np.full((3, 3), -1.0), "the initial F must be finite and >= 0; 9 value")):
        with pytest.raises(ValueError, match=message):
            Infiltration(GREEN_AMPT, (3, 3), cumulative=bad)
    nan_closed = np.zeros((3, 3))
    nan_closed[0, 0] = np.nan
    closed = np.zeros((3, 3), bool)
    closed[0, 0] = True
    Infiltration(GREEN_AMPT, (3, 3), closed=closed, cumulative=nan_closed)  # NaN where closed is fine


def test_the_solver_refuses_a_law_of_another_grid():
    s = box(0.1)
    with pytest.raises(ValueError, match=r"infiltration: expected None or an Infiltration of shape \(3, 3\)"):
        s.infiltration = Infiltration({"model": "constant", "rate": 0.0}, (3, 4))
    with pytest.raises(ValueError, match=r"infiltration: expected None or an Infiltration"):
        s.infiltration = {"model": "constant", "rate": 0.0}
    assert s.infiltration is None and s.mass_balance["infiltration"] == 0.0


# ------------------------------------------------------------------ landlab
def test_landlab_green_ampt_and_csph_tvd_flow_in_one_loop(capsys):
    # Landlab's SoilInfiltrationGreenAmpt takes water from surface_water__depth
    # into soil_water_infiltration__depth, CsphTvdFlow routes the rest and
    # books the water taken as external edits: the two volumes are one.
    spec = importlib.util.spec_from_file_location("landlab_green_ampt", EXAMPLE)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    result = example.main(["--duration", "1200", "--storm", "900"])
    assert "lost from CsphTvdFlow" in capsys.readouterr().out
    assert result["infiltrated_landlab"] > 0.2 * result["rain"] and result["outflow"] > 0.0
    assert result["lost_from_flow"] == pytest.approx(result["infiltrated_landlab"], rel=1e-12)
    assert result["closure_error"] <= 1e-12
    total = result["stored"] + result["outflow"] + result["infiltrated_landlab"]
    assert total == pytest.approx(result["rain"], rel=1e-12)
    assert result["min_depth"] >= 0.0
