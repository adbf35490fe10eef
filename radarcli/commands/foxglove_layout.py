"""``radarcli foxglove-layout``: write the Foxglove layout for process outputs."""

from __future__ import annotations

from pathlib import Path

import click


@click.command("foxglove-layout")
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the layout to FILE.json (atomically) instead of stdout.",
)
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
def command(output: Path | None, force: bool) -> None:
    """Print (or write) the Foxglove layout of a `radarcli process` MCAP output.

    An Image panel on /radar/image (the colour image), a 3D panel seen from above in
    frame radar with /radar/grid (bird's-eye view), /radar/targets/points,
    /ground_truth/scene and /radar/tracks/scene, and a Plot of the targets per cycle.
    In Foxglove: Layouts, Import from file, then open the .mcap.
    """
    import json

    from radarcli.foxglove_layout import layout

    text = json.dumps(layout(), indent=2) + "\n"
    if output is None:
        click.echo(text, nl=False)
        return
    from radarcli.io.atomic import atomic_path

    with atomic_path(output, force=force) as tmp:
        tmp.write_text(text)
    click.echo(f"wrote {output}", err=True)
