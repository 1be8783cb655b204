"""Dam-break flow against an isolated building, against the UCL measurements.

Runs the laboratory case of Soares-Frazão & Zech (2007), J. Hydraulic
Research 45 sup1, 27-36, doi:10.1080/00221686.2007.9521830 (see
``bmi_cspk.cases.isolated_building``) at one or more cell sizes, prints the
gauge scores and saves a figure of measured against modelled series::

    python examples/isolated_building.py --dx 0.1 0.05 --figure examples/isolated_building.png

The measured gauges are read from ``../shared/data/isolated_building``
relative to the checkout, or from ``--data``.
"""

import argparse

from bmi_cspk.cases import isolated_building as ib


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dx", type=float, nargs="+", default=[0.1], help="cell sizes [m] (0.1 / k)")
    parser.add_argument("--outfall", choices=ib.OUTFALLS, default="open", help="downstream end at x = 28.25 m")
    parser.add_argument("--dry", action="store_true", help="start dry downstream of the gate (default: 0.02 m)")
    parser.add_argument("--data", default=None, help="folder of the measured gauge files")
    parser.add_argument("--figure", default="isolated_building.png", help="where to save the figure")
    args = parser.parse_args(argv)

    measured = ib.load_measurements(args.data)
    print(f"Measurements: {ib.CITATION}")
    runs = {}
    for dx in args.dx:
        options = {"dx": dx, "outfall": args.outfall}
        if args.dry:
            options["downstream_level"] = 0.0
        run = ib.run_case(options)
        ny, nx = run.shape
        label = f"dx = {dx:g} m ({nx} x {ny})"
        runs[label] = run
        print(f"\n{label}, {args.outfall} outfall, downstream level {run.options.downstream_level} m: "
              f"{run.steps} steps in {run.wall_seconds:.1f} s, budget closure {run.closure_error:.1e}, "
              f"outfall inflow {run.inflow:.3g} m^3, outflow {run.outflow:.3f} m^3")
        print(ib.format_table(*ib.compare(run, measured)))
    ib.plot_comparison(runs, measured, args.figure)
    print(f"\nfigure: {args.figure}")


if __name__ == "__main__":
    main()
