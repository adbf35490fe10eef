"""What the two ``process`` output writers share: their arguments and atomic lifecycle.

A product writer is a context manager: entering opens a temporary file beside
the target (:func:`radarcli.io.atomic.atomic_path`), ``write(result, truth)``
appends one cycle, and leaving finishes the file and renames it into place on
success, or removes it on any exception, so nothing partial ever appears under
the output name. The two steps are one ``ExitStack`` (the temporary, then the
file's own finish), kept open between ``__enter__`` and ``__exit__``.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from radarcli.errors import WriterClosedError, output_error
from radarcli.io.atomic import atomic_path
from radarcli.products import CycleResult


class ProductWriter:
    """Base of :class:`Hdf5ProductWriter` and :class:`McapProductWriter`.

    Parameters
    ----------
    path : the output file.
    range_m : (bins,) range of each bin, m.
    azimuth_deg : (A,) the azimuth grid, deg.
    radar_config, pipeline_config : the resolved configurations (JSON-able dicts).
    source : the input file name.
    image : whether results carry the radar image.
    force : overwrite an existing output.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        range_m: NDArray[np.float64],
        azimuth_deg: NDArray[np.float64],
        radar_config: dict[str, Any],
        pipeline_config: dict[str, Any],
        source: str,
        image: bool,
        force: bool = False,
    ) -> None:
        self.path = Path(path)
        self.range_m = np.asarray(range_m, dtype=np.float64)
        self.azimuth_deg = np.asarray(azimuth_deg, dtype=np.float64)
        self.radar_config = radar_config
        self.pipeline_config = pipeline_config
        self.source = source
        self.image = image
        self.force = force
        self._stack: contextlib.ExitStack | None = None

    # -- what subclasses implement -----------------------------------------
    def _open(self, tmp: Path) -> None:
        raise NotImplementedError

    def _close(self, ok: bool) -> None:
        """Finish the file (``ok``) or just release it (an exception is on its way)."""
        raise NotImplementedError

    def _write(self, result: CycleResult, truth: Any) -> None:
        raise NotImplementedError

    def write(self, result: CycleResult, truth: Any = None) -> None:
        """Append one cycle; ``truth`` is the input's ground truth (TruthObjects) or None.

        A file-system error (disk full...) becomes an :class:`OutputError` naming
        the output.
        """
        self.require_open()
        try:
            self._write(result, truth)
        except OSError as err:
            raise output_error(self.path, err) from err

    # -- the shared lifecycle ------------------------------------------------
    def __enter__(self) -> ProductWriter:
        with contextlib.ExitStack() as stack:
            tmp = stack.enter_context(atomic_path(self.path, force=self.force))
            stack.push(self._finish)  # before the rename (or removal) of the temporary
            self._open(tmp)
            self._stack = stack.pop_all()
        return self

    def __exit__(self, *exc_info: Any) -> None:
        stack, self._stack = self._stack, None
        if stack is not None:
            stack.__exit__(*exc_info)  # the ExitStack idiom of a class's own with block

    def _finish(self, exc_type: Any, exc: Any, tb: Any) -> bool:
        """Finish the file, or only release it when an error is on its way (which then
        stays the one reported: an error of the release is dropped)."""
        try:
            self._close(exc_type is None)
        except OSError as err:
            if exc_type is None:
                raise output_error(self.path, err) from err
        except BaseException:
            if exc_type is None:
                raise
        return False

    def require_open(self) -> None:
        """Raise :class:`WriterClosedError` outside the ``with`` block."""
        if self._stack is None:
            raise WriterClosedError(
                f"{self.path}: write() outside the with block (use "
                f"{type(self).__name__} as a context manager)"
            )
