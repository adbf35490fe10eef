"""What every radarcli figure shares: a matplotlib Figure, and saving it as PNG, SVG or PDF.

matplotlib (the ``plot`` extra) is imported lazily and used through its
object-oriented API (``Figure`` with the Agg, SVG or PDF canvas chosen by the
format), so no GUI backend and no global pyplot state is involved. Figures are
written atomically (:func:`radarcli.io.atomic.atomic_path`).
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any, get_args

from radarcli.errors import RadarcliError, UsageError
from radarcli.io.atomic import atomic_path, check_output
from radarcli.options import FigureFormat

FIGURE_FORMATS: tuple[str, ...] = get_args(FigureFormat)

#: PNG resolution: 150 dpi, enough for a slide or a report at full width.
PNG_DPI = 150


def figure(width_in: float, height_in: float) -> Any:
    """A new matplotlib ``Figure`` with constrained layout (labels do not overlap)."""
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise RadarcliError(
            "plotting needs matplotlib, which is not installed: pip install 'radarcli[plot]'"
        ) from None
    return Figure(figsize=(width_in, height_in), dpi=PNG_DPI, layout="constrained")


def require_matplotlib() -> None:
    """Raise the ``pip install 'radarcli[plot]'`` error now when matplotlib is missing."""
    figure(1, 1)


def figure_format(path: str | Path) -> FigureFormat:
    """The format of a figure file from its extension (.png, .svg, .pdf)."""
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in FIGURE_FORMATS:
        raise UsageError(
            f"{path}: figure extension {('.' + suffix) if suffix else '(none)'!r} is not "
            ".png, .svg or .pdf"
        )
    return suffix  # type: ignore[return-value]


def check_format(fmt: str) -> FigureFormat:
    """``fmt`` when it is one of :data:`FIGURE_FORMATS`, else a UsageError."""
    if fmt not in FIGURE_FORMATS:
        raise UsageError(f"figure format {fmt!r} is not one of {', '.join(FIGURE_FORMATS)}")
    return fmt  # type: ignore[return-value]


def check_figures(paths: Sequence[Path], *, force: bool) -> None:
    """Refuse a bad extension, an existing figure (unless ``force``) and a missing matplotlib.

    Every path is checked and nothing is written: call it before the work too.
    """
    for path in paths:
        figure_format(path)
        check_output(path, force=force)
    require_matplotlib()


def save(fig: Any, path: Path, force: bool) -> Path:
    """Write ``fig`` to ``path`` (format from the extension), atomically; return ``path``."""
    return save_all([(fig, path)], force)[0]


def save_all(figures: Sequence[tuple[Any, Path]], force: bool) -> list[Path]:
    """Write each ``(fig, path)``, all or none; return the paths.

    Every path is checked (:func:`check_figures`) before any is written; each
    figure goes to a temporary beside its path, and the temporaries are renamed
    only when all are written, so a failure while writing leaves no figure and
    no temporary. (A rename that fails, a name another run created meanwhile,
    discards the figures not yet renamed; those renamed before it stay.)
    """
    check_figures([path for _, path in figures], force=force)
    with contextlib.ExitStack() as stack:
        for fig, path in figures:
            fmt = figure_format(path)
            tmp = stack.enter_context(atomic_path(path, force=force))
            # svg and pdf embed the date unless told not to: the same figure, the same bytes
            metadata = {"Date": None} if fmt in ("svg", "pdf") else None
            fig.savefig(tmp, format=fmt, dpi=PNG_DPI, metadata=metadata)
    return [path for _, path in figures]
