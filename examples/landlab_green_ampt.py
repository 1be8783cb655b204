"""Landlab's SoilInfiltrationGreenAmpt and CsphTvdFlow in one loop.

A storm falls on a walled hillslope that drains through one outlet node. In
every iteration of the loop Landlab's ``SoilInfiltrationGreenAmpt`` first
moves water from ``surface_water__depth`` into the soil (its field
``soil_water_infiltration__depth``, the cumulative infiltrated depth [m]),
then ``CsphTvdFlow`` rains on and routes what is left: it takes up the edited
depths node by node and books the volume they removed in its
``mass_balance["external_edits"]``. So the volumes close between the two
components: what Landlab's component put into the soil is what ours lost, and
``rain = stored + infiltrated + outflow``.

Usage::

    python examples/landlab_green_ampt.py
    python examples/landlab_green_ampt.py --intensity 80 --conductivity 5 --duration 3600

(intensity and conductivity in mm/h). ``bmi_cspk``'s own per-cell
infiltration (``bmi_cspk.core.infiltration``) does the same inside the solver;
this script shows the Landlab way.
"""

import argparse

from landlab import RasterModelGrid
from landlab.components import SoilInfiltrationGreenAmpt

from bmi_cspk import CsphTvdFlow

MM_PER_HOUR = 1e-3 / 3600.0


def hillslope(shape=(12, 8), spacing=10.0, slope=0.02):
    """A plane sloping south to one outlet node on the south edge; returns (grid, outlet)."""
    grid = RasterModelGrid(shape, xy_spacing=spacing)
    grid.add_field("topographic__elevation", 10.0 + slope * grid.y_of_node, at="node")
    grid.add_zeros("surface_water__depth", at="node")
    grid.set_closed_boundaries_at_grid_edges(True, True, True, True)
    outlet = shape[1] // 2
    grid.status_at_node[outlet] = grid.BC_NODE_IS_FIXED_VALUE
    return grid, outlet


def run(*, intensity=60.0, storm=1200.0, duration=2400.0, dt=30.0, conductivity=10.0,
        initial_infiltration=1e-3, mannings_n=0.05, shape=(12, 8), spacing=10.0):
    """Run the coupled loop; return the volumes [m^3] of the budget."""
    grid, outlet = hillslope(shape, spacing)
    soil = grid.add_full("soil_water_infiltration__depth", initial_infiltration, at="node")
    infiltration = SoilInfiltrationGreenAmpt(
        grid, hydraulic_conductivity=conductivity * MM_PER_HOUR, soil_type="sandy loam"
    )
    flow = CsphTvdFlow(grid, mannings_n=mannings_n)
    active = grid.status_at_node != grid.BC_NODE_IS_CLOSED
    area = grid.dx * grid.dy
    soil_before = float(soil[active].sum())
    n_steps = int(round(duration / dt))
    for k in range(n_steps):
        flow.rainfall_intensity = intensity * MM_PER_HOUR if k * dt < storm else 0.0
        infiltration.run_one_step(dt)
        flow.run_one_step(dt)
    budget = flow.mass_balance
    return {
        "rain": budget["sources"],
        "stored": budget["storage"] - budget["initial"],
        "outflow": budget["boundary_outflow"] - budget["boundary_inflow"],
        "infiltrated_landlab": (float(soil[active].sum()) - soil_before) * area,
        "lost_from_flow": -budget["external_edits"],
        "closure_error": budget["closure_error"],
        "min_depth": float(grid.at_node["surface_water__depth"].min()),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--intensity", type=float, default=60.0, help="rain [mm/h] (default 60)")
    parser.add_argument("--storm", type=float, default=1200.0, help="storm length [s] (default 1200)")
    parser.add_argument("--duration", type=float, default=2400.0, help="run length [s] (default 2400)")
    parser.add_argument("--dt", type=float, default=30.0, help="coupling interval [s] (default 30)")
    parser.add_argument("--conductivity", type=float, default=10.0,
                        help="saturated hydraulic conductivity [mm/h] (default 10)")
    args = parser.parse_args(argv)
    result = run(intensity=args.intensity, storm=args.storm, duration=args.duration, dt=args.dt,
                 conductivity=args.conductivity)
    print(f"rain                            {result['rain']:12.6f} m^3")
    print(f"stored on the surface           {result['stored']:12.6f} m^3")
    print(f"outflow at the outlet           {result['outflow']:12.6f} m^3")
    print(f"into the soil (Landlab's field) {result['infiltrated_landlab']:12.6f} m^3")
    print(f"lost from CsphTvdFlow           {result['lost_from_flow']:12.6f} m^3")
    mismatch = abs(result["infiltrated_landlab"] - result["lost_from_flow"]) / result["infiltrated_landlab"]
    print(f"soil vs flow mismatch           {mismatch:.1e} (relative)")
    print(f"CsphTvdFlow closure error       {result['closure_error']:.1e}")
    return result


if __name__ == "__main__":
    main()
