"""Hot start: ``CsphTvd.save`` / ``load`` and ``cspk run --resume`` continue a
run bit for bit, serially and under MPI."""

import json
import subprocess
import sys
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import rasterio
from test_parallel import MPIEXEC, needs_mpi

from bmi_cspk.cli import main
from bmi_cspk.core.infiltration import Infiltration
from bmi_cspk.core.solver import CHECKPOINT_VERSION, CsphTvd, read_checkpoint_extra
from bmi_cspk.run import run_config

STATE = ("depth", "hu", "hv")
INPUTS = ("bed", "closed", "source", "force_x", "force_y", "manning_n", "wind_stress_x",
          "wind_stress_y")
OPTIONS = ("dx", "dy", "courant", "limiter", "riemann", "gravity", "coriolis", "viscosity",
           "dry_depth", "boundaries", "time", "last_dt", "n_steps")


def _solver(friction="manning"):
    """A run that exercises every part of the state: a wet/dry front, closed
    cells, an inflow and an open side, rain and a sink, wind, Coriolis, and
    Horton infiltration with a raster parameter (its ponded time is state)."""
    ny, nx = 9, 16
    x = np.arange(nx) * 2.0
    bed = np.tile(0.02 * x, (ny, 1)) + 0.05 * np.sin(np.arange(ny))[:, None]
    closed = np.zeros((ny, nx), bool)
    closed[4, 6] = closed[2, 11] = True
    bed[closed] = np.nan
    friction_law = {"manning": {"manning_n": 0.03}, "chezy": {"chezy": 40.0}}[friction]
    s = CsphTvd(bed, 2.0, 1.5, depth=np.where(x < 12.0, 0.4, 0.0) * np.ones((ny, 1)), closed=closed,
                boundaries={"west": {"discharge": 0.05}, "east": "open", "south": "wall",
                            "north": "wall"},
                wind=(4.0, -2.0), coriolis=1e-4, viscosity=0.01, courant=0.45, **friction_law)
    s.source[:, : nx // 2] = 2e-5
    s.source[:, nx // 2:] = -1e-6
    s.force_x[...] = 1e-4
    s.infiltration = Infiltration({"model": "horton", "initial_rate": np.linspace(1e-5, 4e-5, nx) * np.ones((ny, 1)),
                                   "final_rate": 2e-6, "decay": 0.05}, s.shape, closed=closed)
    return s


def _steps_until(s, target):
    dts = []
    while s.time < target:
        dts.append(s.step(until=target))
    return dts


@pytest.mark.parametrize("friction", ["manning", "chezy"])
def test_saved_and_loaded_run_continues_bit_for_bit(tmp_path, friction):
    whole, part = _solver(friction), _solver(friction)
    for s in (whole, part):
        for _ in range(25):
            s.step()
        s.bed[3, 3] += 0.01  # an edited bed is part of the state
    part.save(tmp_path / "run.npz")
    resumed = CsphTvd.load(tmp_path / "run.npz")
    for name in STATE + INPUTS:
        assert np.array_equal(getattr(resumed, name), getattr(part, name), equal_nan=True), name
    for name in OPTIONS:
        assert getattr(resumed, name) == getattr(part, name), name
    assert resumed.mass_balance == part.mass_balance
    # free steps, then steps that land on a time (the last two split what is left)
    target = whole.time + 3.1
    assert _steps_until(resumed, target) == _steps_until(whole, target)
    for name in STATE:
        assert np.array_equal(getattr(resumed, name), getattr(whole, name)), name
    for name in ("cumulative", "ponded_time"):
        assert np.array_equal(getattr(resumed.infiltration, name), getattr(whole.infiltration, name)), name
    assert resumed.mass_balance["infiltration"] > 0.0
    assert (resumed.time, resumed.n_steps, resumed.last_dt) == (whole.time, whole.n_steps, whole.last_dt)
    assert resumed.mass_balance == whole.mass_balance
    assert resumed.mass_balance["closure_error"] < 1e-14


def test_checkpoint_keeps_external_edits_in_the_budget(tmp_path):
    s = _solver()
    s.run_until(1.0)
    s.depth[5, 2] += 0.25
    s.save(tmp_path / "run.npz")
    resumed = CsphTvd.load(tmp_path / "run.npz")
    added = 0.25 * s.dx * s.dy
    assert resumed.mass_balance["external_edits"] == pytest.approx(added, rel=1e-12)
    resumed.run_until(2.0)
    assert resumed.mass_balance["closure_error"] < 1e-14


def test_extra_arrays_come_back_by_name(tmp_path):
    s = _solver()
    s.save(tmp_path / "run.npz", extra={"maxima": np.arange(6.0).reshape(2, 3), "count": 7})
    extra = read_checkpoint_extra(tmp_path / "run.npz")
    assert sorted(extra) == ["count", "maxima"]
    assert np.array_equal(extra["maxima"], np.arange(6.0).reshape(2, 3)) and extra["count"] == 7
    with pytest.raises(ValueError, match=r"extra\['names'\]: a checkpoint holds arrays of numbers"):
        s.save(tmp_path / "run.npz", extra={"names": [{"a": 1}]})


def _rewrite(source, target, change):
    with np.load(source) as archive:
        arrays = {name: archive[name] for name in archive.files}
    change(arrays)
    np.savez(target, **arrays)


def test_load_refuses_other_files_with_the_reason(tmp_path):
    path = tmp_path / "run.npz"
    _solver().save(path)

    def version(arrays):
        meta = json.loads(str(arrays["meta"]))
        meta["version"] = CHECKPOINT_VERSION + 1
        arrays["meta"] = np.array(json.dumps(meta))

    _rewrite(path, tmp_path / "v2.npz", version)
    with pytest.raises(ValueError, match=rf"v2.npz: checkpoint version {CHECKPOINT_VERSION + 1}"):
        CsphTvd.load(tmp_path / "v2.npz")

    def shape(arrays):
        arrays["depth"] = arrays["depth"][:, :-1]

    _rewrite(path, tmp_path / "cut.npz", shape)
    with pytest.raises(ValueError, match=r"cut.npz: damaged checkpoint: depth is \(9, 15\), expected "
                                         r"shape \(9, 16\)"):
        CsphTvd.load(tmp_path / "cut.npz")

    np.savez(tmp_path / "other.npz", depth=np.zeros(3))
    with pytest.raises(ValueError, match="other.npz: not a bmi_cspk checkpoint"):
        CsphTvd.load(tmp_path / "other.npz")
    (tmp_path / "text.npz").write_text("not an archive")
    with pytest.raises(ValueError, match="text.npz: not a bmi_cspk checkpoint"):
        CsphTvd.load(tmp_path / "text.npz")
    (tmp_path / "broken.npz").write_bytes(path.read_bytes()[:5000])  # a copy that broke off
    with pytest.raises(ValueError, match="broken.npz: not a bmi_cspk checkpoint"):
        CsphTvd.load(tmp_path / "broken.npz")
    with pytest.raises(FileNotFoundError, match="missing.npz"):
        CsphTvd.load(tmp_path / "missing.npz")


def test_save_replaces_the_file_whole(tmp_path):
    path = tmp_path / "run.npz"
    s = _solver()
    s.save(path)
    s.run_until(1.0)
    s.save(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.npz"]  # no partial file left
    assert CsphTvd.load(path).time == 1.0


# ---------------------------------------------------------------- cspk run
CONFIG = """
grid: {{shape: [8, 14], spacing: [3.0, 3.0]}}
initial: {{depth: 0.05}}
boundaries: {{west: wall, east: open}}
manning_n: 0.04
rain: {{times: [0, 5, 9], rates: [0, 80, 10], units: mm/h, interpolation: linear}}
end_time: 12.0
output: {{path: out/run.nc, interval: 2.0, checkpoint: {{interval: {every}, keep: {keep}}}}}
"""


class _Stop(Exception):
    """Stands for whatever ended the first run."""


def _case(folder, every=4.0, keep=2):
    folder.mkdir()
    config = folder / "run.yaml"
    config.write_text(CONFIG.format(every=every, keep=keep), encoding="utf-8")
    return config


def _outputs(folder):
    out = folder / "out"
    with netCDF4.Dataset(out / "run.nc") as nc:
        nc.set_auto_mask(False)
        records = {name: nc[name][:] for name in ("time", "depth", "stage", "u", "v")}
    maps = {}
    for name in ("max_depth", "max_speed", "arrival_time", "final_depth", "hazard"):
        with rasterio.open(out / f"run_{name}.tif") as ds:
            maps[name] = ds.read(1)
    return records, maps, (out / "run_budget.csv").read_text()


def _run_stopped_at(config, t_stop):
    """Run ``config`` as ``cspk run`` would and stop it at its record at ``t_stop``."""
    def on_output(simulation, t):
        if t == t_stop:
            raise _Stop
    with pytest.raises(_Stop):
        run_config(config, progress=False, on_output=on_output)


def test_cspk_run_stopped_and_resumed_writes_the_outputs_of_the_run_that_never_stopped(tmp_path):
    whole = _case(tmp_path / "whole")
    assert main(["-q", "run", str(whole)]) == 0
    stopped = _case(tmp_path / "stopped")
    _run_stopped_at(stopped, 10.0)
    out = stopped.parent / "out"
    # records at 0, 2, ..., 12: checkpoints after records 2 (t = 4) and 4 (t = 8)
    assert sorted(p.name for p in out.glob("*.npz")) == ["run_checkpoint_000002.npz",
                                                          "run_checkpoint_000004.npz"]
    assert main(["-q", "run", str(stopped), "--resume", str(out / "run_checkpoint_000004.npz")]) == 0
    records, maps, budget = _outputs(stopped.parent)
    expected_records, expected_maps, expected_budget = _outputs(whole.parent)
    assert list(records["time"]) == [0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0]
    for name, values in expected_records.items():
        assert np.array_equal(records[name], values), name
    for name, values in expected_maps.items():
        assert np.array_equal(maps[name], values, equal_nan=True), name
    assert budget == expected_budget
    for folder in (whole.parent, stopped.parent):
        assert sorted(p.name for p in (folder / "out").glob("*.npz")) == [
            "run_checkpoint_000002.npz", "run_checkpoint_000004.npz"]
    assert not list(out.glob("*.before-resume"))


def test_checkpoints_keep_the_newest(tmp_path):
    config = _case(tmp_path / "run", every=2.0, keep=3)
    assert main(["-q", "run", str(config)]) == 0
    # a checkpoint after every record but the first and the last (t = 12)
    assert sorted(p.name for p in (config.parent / "out").glob("*.npz")) == [
        "run_checkpoint_000003.npz", "run_checkpoint_000004.npz", "run_checkpoint_000005.npz"]


def test_a_resumed_run_keeps_the_newest_of_both_parts(tmp_path):
    config = _case(tmp_path / "run", every=2.0, keep=2)
    out = config.parent / "out"
    _run_stopped_at(config, 10.0)
    assert sorted(p.name for p in out.glob("*.npz")) == ["run_checkpoint_000003.npz",
                                                          "run_checkpoint_000004.npz"]
    assert main(["-q", "run", str(config), "--resume", str(out / "run_checkpoint_000004.npz")]) == 0
    assert sorted(p.name for p in out.glob("*.npz")) == ["run_checkpoint_000004.npz",
                                                          "run_checkpoint_000005.npz"]


def test_resumed_run_takes_the_rain_of_its_config(tmp_path):
    config = _case(tmp_path / "run")
    _run_stopped_at(config, 10.0)
    text = config.read_text()
    config.write_text("\n".join(line for line in text.splitlines() if not line.startswith("rain:")))
    assert main(["-q", "run", str(config), "--resume",
                 str(config.parent / "out" / "run_checkpoint_000004.npz")]) == 0
    sources = np.loadtxt(config.parent / "out" / "run_budget.csv", delimiter=",", skiprows=1)[:, 2]
    assert sources[4] > 0.0 and list(sources[4:]) == [sources[4]] * 3  # no rain after t = 8 s


@pytest.mark.parametrize("checkpoint, message", [
    ("{every: 5}", "unknown key 'output.checkpoint.every'"),
    ("{keep: 2}", "output.checkpoint.interval is required"),
    ("{interval: 0}", r"output.checkpoint.interval must be in \(0, inf\)"),
    ("{interval: 5, keep: 0}", "output.checkpoint.keep must be a whole number of files >= 1"),
    ("{interval: 5, keep: 1.5}", "output.checkpoint.keep must be a whole number of files >= 1"),
])
def test_bad_checkpoint_spec_is_one_clear_line(tmp_path, capsys, checkpoint, message):
    config = tmp_path / "run.yaml"
    config.write_text(f"grid: {{shape: [3, 3]}}\nend_time: 1.0\noutput: {{checkpoint: {checkpoint}}}\n")
    assert main(["run", str(config)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert __import__("re").search(message, err), err


def test_resume_refuses_a_checkpoint_of_another_run(tmp_path, capsys):
    config = _case(tmp_path / "run")
    _run_stopped_at(config, 6.0)
    checkpoint = config.parent / "out" / "run_checkpoint_000002.npz"

    other = tmp_path / "other.yaml"
    other.write_text(CONFIG.format(every=4.0, keep=2).replace("[8, 14]", "[8, 15]"))
    assert main(["run", str(other), "--resume", str(checkpoint)]) == 2
    assert "the checkpoint's grid is (8, 14) cells, the config's (8, 15)" in capsys.readouterr().err

    other.write_text(CONFIG.format(every=4.0, keep=2).replace("interval: 2.0", "interval: 3.0"))
    assert main(["run", str(other), "--resume", str(checkpoint)]) == 2
    assert "the checkpoint's record times" in capsys.readouterr().err

    solver_only = tmp_path / "solver.npz"
    CsphTvd(np.zeros((8, 14)), 3.0).save(solver_only)
    assert main(["run", str(config), "--resume", str(solver_only)]) == 2
    assert "a solver's checkpoint, not one of a cspk run" in capsys.readouterr().err

    (config.parent / "out" / "run.nc").unlink()
    assert main(["run", str(config), "--resume", str(checkpoint)]) == 2
    assert "run.nc holds 0 records; the run's first 3, up to the checkpoint, are needed" in (
        capsys.readouterr().err)


# -------------------------------------------------------------------- MPI
# Under mpiexec -n 2: save a decomposed run at t = 2.5, load it on the same
# ranks and continue; the gathered state is written for the serial check.
_DISTRIBUTED = """
import sys
import numpy as np
from mpi4py import MPI
from bmi_cspk.parallel import DistributedCsphTvd
sys.path.insert(0, {tests!r})
from test_checkpoint import _solver

rank = MPI.COMM_WORLD.rank
tile = DistributedCsphTvd.from_solver(_solver() if rank == 0 else None)
tile.run_until(2.5)
tile.save({saved!r})
resumed = DistributedCsphTvd.load({saved!r})
resumed.run_until(6.0)
state = resumed.gather_state()
budget = resumed.mass_balance
if rank == 0:
    np.savez({out!r}, time=resumed.time, steps=resumed.n_steps,
             closure=budget["closure_error"], **state)
"""


@needs_mpi
@pytest.mark.mpi
def test_decomposed_run_saved_and_loaded_continues_bit_for_bit(tmp_path):
    import os

    saved, out = tmp_path / "tiles.npz", tmp_path / "state.npz"
    code = _DISTRIBUTED.format(tests=str(Path(__file__).parent), saved=str(saved), out=str(out))
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    done = subprocess.run([MPIEXEC, "-n", "2", sys.executable, "-c", code], capture_output=True,
                          text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr[-4000:]
    whole = _solver()
    whole.run_until(2.5)
    # the file of the decomposed run holds the whole grid: a serial run resumes it too
    serial = CsphTvd.load(saved)
    for name in STATE + INPUTS:
        assert np.array_equal(getattr(serial, name), getattr(whole, name), equal_nan=True), name
    whole.run_until(6.0)
    serial.run_until(6.0)
    with np.load(out) as state:
        assert float(state["time"]) == whole.time and int(state["steps"]) == whole.n_steps
        assert float(state["closure"]) < 1e-14
        for name in STATE:
            assert np.array_equal(state[name], getattr(whole, name)), name
            assert np.array_equal(getattr(serial, name), getattr(whole, name)), name


def _assert_outputs_equal(folder, reference):
    records, maps, budget = _outputs(folder)
    expected_records, expected_maps, expected_budget = _outputs(reference)
    for name, values in expected_records.items():
        assert np.array_equal(records[name], values), name
    for name, values in expected_maps.items():
        assert np.array_equal(maps[name], values, equal_nan=True), name
    # volume sums of a decomposed run are reduced over ranks: equal to round-off
    values = [np.loadtxt(text.splitlines()[1:], delimiter=",") for text in (budget, expected_budget)]
    np.testing.assert_allclose(values[0][:, :5], values[1][:, :5], rtol=1e-13, atol=1e-12)
    assert values[0][:, 5].max() < 1e-13
    return budget, expected_budget


def _mpiexec_cspk_run(*args):
    cmd = [MPIEXEC, "-n", "2", sys.executable, "-m", "bmi_cspk", "--quiet", "run", *map(str, args)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-4000:]


@needs_mpi
@pytest.mark.mpi
def test_checkpoints_move_between_serial_and_decomposed_runs_bit_for_bit(tmp_path):
    whole = _case(tmp_path / "whole")
    assert main(["-q", "run", str(whole)]) == 0

    # a serial run stopped after t = 8 s, resumed under mpiexec -n 2
    stopped = _case(tmp_path / "stopped")
    _run_stopped_at(stopped, 10.0)
    _mpiexec_cspk_run(stopped, "--resume", stopped.parent / "out" / "run_checkpoint_000004.npz")
    budget, expected_budget = _assert_outputs_equal(stopped.parent, whole.parent)
    # the records before the checkpoint are the serial run's, as it wrote them
    assert budget.splitlines()[:6] == expected_budget.splitlines()[:6]

    # the checkpoints of a decomposed run (gathered to the root) resumed serially
    decomposed = _case(tmp_path / "decomposed")
    _mpiexec_cspk_run(decomposed)
    _assert_outputs_equal(decomposed.parent, whole.parent)
    out = decomposed.parent / "out"
    assert main(["-q", "run", str(decomposed), "--resume", str(out / "run_checkpoint_000002.npz")]) == 0
    _assert_outputs_equal(decomposed.parent, whole.parent)
