"""Starting a decomposed run: whether an MPI launcher started this process,
the tile of a run configuration, and errors that end every rank."""

from __future__ import annotations

import array
import contextlib
import os
import sys
import time
import traceback

__all__ = ["abort_on_error", "abort_on_uncaught_error", "build_distributed_solver", "mpi_world_size"]

# Set in every rank by mpiexec (MPICH/Intel MPI hydra: PMI_*; Open MPI:
# OMPI_*; PMIx launchers such as srun --mpi=pmix: PMIX_RANK).
_LAUNCHER_VARIABLES = ("PMI_SIZE", "PMI_RANK", "OMPI_COMM_WORLD_SIZE", "PMIX_RANK")


def mpi_world_size() -> int:
    """How many ranks this process was launched with.

    1 -- without importing mpi4py -- unless an MPI launcher (``mpiexec``,
    ``srun``) started the process; then ``MPI.COMM_WORLD.size`` (which may
    still be 1). A command line runs the decomposed solver when this is > 1.
    """
    if not any(name in os.environ for name in _LAUNCHER_VARIABLES):
        return 1
    from ._mpi import MPI

    return MPI.COMM_WORLD.size


def build_distributed_solver(config, domain=None, *, comm=None, layout=None, root=0):
    """This rank's :class:`~bmi_cspk.parallel.DistributedCsphTvd` tile of
    the run ``config`` describes. Collective.

    The root rank builds the serial solver with
    :func:`bmi_cspk.config.build_solver` (``domain`` defaults to
    :func:`~bmi_cspk.config.load_domain` of ``config``; only the root reads
    the DEM and rasters, other ranks may pass ``None``), so checks and
    messages are the serial run's; an error there is raised on every rank as
    a :class:`~bmi_cspk.parallel.CollectiveValueError`. The tiles then take
    over its state (:meth:`~bmi_cspk.parallel.DistributedCsphTvd.from_solver`).
    """
    from bmi_cspk.config import build_solver

    from ._mpi import MPI
    from .solver import DistributedCsphTvd, on_root

    comm = MPI.COMM_WORLD if comm is None else comm
    serial = on_root(comm, root, lambda: build_solver(config, domain))
    return DistributedCsphTvd.from_solver(serial, comm=comm, layout=layout, root=root)


# How long an aborting rank waits for mpiexec's proxy to read its error
# message, and then for the proxy to pass it on to mpiexec, which prints it.
ABORT_DRAIN_S = 5.0
ABORT_FORWARD_S = 1.0


def _abort(comm, error: BaseException, status: int) -> None:
    """Print ``error`` with this rank's number, then end every rank of the job."""
    print(f"rank {comm.rank} of {comm.size}:", file=sys.stderr)
    traceback.print_exception(error)
    sys.stderr.flush()
    _wait_until_read(sys.stderr, ABORT_DRAIN_S)
    # what the proxy has read still goes on to mpiexec, over a socket: a
    # second for that hop (an abort is the end of the job; it may take longer)
    time.sleep(ABORT_FORWARD_S)
    comm.Abort(status)


def _wait_until_read(stream, timeout: float) -> None:
    """Wait, up to ``timeout`` s, until the reader of ``stream`` has taken
    all that was written to it, where ``stream`` is a pipe (mpiexec's proxy
    forwards a rank's output through one). MPI_Abort ends every rank at
    once, and what the proxy had not read yet was lost: the test suite saw
    an aborting rank's traceback cut off after its first line, or missing,
    on a loaded 2-core host. Elsewhere (a file, a terminal) it returns at
    once."""
    import fcntl
    import termios

    try:
        fd = stream.fileno()
    except (AttributeError, OSError, ValueError):
        return
    pending = array.array("i", [0])
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            fcntl.ioctl(fd, termios.FIONREAD, pending)
        except OSError:
            return
        if pending[0] <= 0:
            return
        time.sleep(0.01)


def _status(error: BaseException) -> int:
    # a shell's status for an interrupt (128 + SIGINT), 1 for a failure
    return 130 if isinstance(error, KeyboardInterrupt) else 1


@contextlib.contextmanager
def abort_on_error(comm=None):
    """Run a block of a decomposed run so that an error on some ranks ends
    them all instead of leaving the others waiting for a message.

    A :class:`~bmi_cspk.parallel.CollectiveValueError` is raised alike on
    every rank and propagates. Any other exception, ``KeyboardInterrupt``
    included, is printed with its rank and aborts the job (``MPI_Abort``,
    exit status 1, or 130 for an interrupt): mpiexec then ends every rank.
    ``cspk run`` runs a decomposed run inside this.
    """
    from ._mpi import MPI
    from .solver import CollectiveValueError

    comm = MPI.COMM_WORLD if comm is None else comm
    try:
        yield
    except CollectiveValueError:
        raise
    except (Exception, KeyboardInterrupt) as error:
        _abort(comm, error, _status(error))
        raise  # MPI_Abort does not return; should it, the error still stops this rank


def abort_on_uncaught_error() -> None:
    """Make an exception that nothing catches end every rank of the job.

    Installs a :data:`sys.excepthook` that prints the traceback with the
    rank and calls ``MPI.COMM_WORLD.Abort`` (exit status 1, 130 for
    ``KeyboardInterrupt``), so that ``if comm.rank == 1: raise RuntimeError``
    between two collective calls ends the job within seconds instead of
    leaving the other ranks waiting forever. A
    :class:`~bmi_cspk.parallel.CollectiveValueError`, raised alike on every
    rank, goes to the hook that was there before (every rank stops by
    itself). :class:`~bmi_cspk.parallel.DistributedCsphTvd` installs it when
    constructed; it is installed once per process. ``sys.excepthook =
    sys.__excepthook__`` takes it out again.
    """
    if getattr(sys.excepthook, "_bmi_cspk_aborts", False):
        return
    from ._mpi import MPI
    from .solver import CollectiveValueError

    previous = sys.excepthook

    def abort_hook(kind, error, trace):
        if issubclass(kind, CollectiveValueError):
            previous(kind, error, trace)
            return
        _abort(MPI.COMM_WORLD, error, _status(error))

    abort_hook._bmi_cspk_aborts = True
    sys.excepthook = abort_hook
