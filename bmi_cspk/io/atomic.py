"""Replacing an output file so that no reader ever sees it half written."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

__all__ = ["replaced_atomically"]


@contextlib.contextmanager
def replaced_atomically(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` to write the new file to; on a
    normal exit it is renamed over ``path``.

    The rename (:func:`os.replace`, atomic within one file system) means that
    ``path`` holds the old file or the new one whole, also when the process
    is killed mid-write (SIGKILL): a run's maps and budget, rewritten at every
    record, survive as those of a record. On an error the temporary file is
    removed and ``path`` is left as it was. The temporary name is fixed
    (``.<name>.partial``), so a write cut short by a kill leaves at most one
    such file, which the next write replaces.
    """
    path = Path(path)
    partial = path.with_name(f".{path.name}.partial")
    try:
        yield partial
        os.replace(partial, path)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
