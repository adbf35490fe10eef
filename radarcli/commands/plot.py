"""``radarcli plot``: a quick-look figure of a process output, without reprocessing."""

from __future__ import annotations

from pathlib import Path

import click


@click.command("plot")
@click.argument("output", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "-o",
    "--figure",
    "figure_path",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="Figure file: .png (150 dpi), .svg or .pdf (vector, for papers).",
)
@click.option(
    "--cycle", type=int, default=None, help="Cycle index of the radar image (default: the last)."
)
@click.option("--force", is_flag=True, help="Overwrite an existing figure.")
def command(output: Path, figure_path: Path, cycle: int | None, force: bool) -> None:
    """Draw a quick look at OUTPUT, an HDF5 or MCAP output of `radarcli process`.

    Panels: the radar image of one cycle (range up, azimuth positive to the
    left, colour bar in dB with its reference, the 40 dB below the cycle's
    peak; grey bins have no wave), with that cycle's targets (x) and ground
    truth (o); the bird's-eye view of every target of the output (x forward
    up, y positive left, colour = time since the first cycle); and the ground
    truth the same way beside it when the output carries it. Needs the plot
    extra (matplotlib).
    """
    from radarcli.quicklook import plot_output

    path = plot_output(output, figure_path, cycle=cycle, force=force)
    click.echo(f"wrote {path}", err=True)
