"""``radarcli simulate``: run a built-in or TOML scenario into an MCAP recording."""

from __future__ import annotations

import sys
from pathlib import Path

import click

#: runs with at least this many cycles show a progress bar even when stderr is not a tty
LONG_RUN_CYCLES = 2000


@click.command("simulate")
@click.argument("scenario", required=False)
@click.option(
    "-o",
    "--output",
    metavar="OUT",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Output .mcap recording (written atomically).",
)
@click.option(
    "--cycles",
    type=click.IntRange(min=1, max=1_000_000),
    default=None,
    help="Number of radar cycles to simulate [default: the scenario's].",
)
@click.option(
    "--seed",
    type=click.IntRange(min=0),
    default=None,
    help="Random seed (integer >= 0); same seed, same bytes [default: the scenario's, 0].",
)
@click.option(
    "--start-time",
    default=None,
    metavar="ISO8601",
    help="Time of the first cycle, e.g. 2024-05-01T12:00:00Z (no zone: UTC) "
    "[default: 2007-01-01T00:00:00Z].",
)
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
@click.option("--list", "list_only", is_flag=True, help="List the built-in scenarios and exit.")
def command(
    scenario: str | None,
    output: Path | None,
    cycles: int | None,
    seed: int | None,
    start_time: str | None,
    force: bool,
    list_only: bool,
) -> None:
    """Simulate SCENARIO (a built-in name or a TOML file) into the recording -o OUT.

    Synthesises FMCW ADC cycles (chirps, channels, samples) with thermal noise and
    ADC quantization, plus per-cycle ground truth (range m, azimuth deg positive
    left, radial velocity m/s relative to the host). Objects beyond the maximum
    range, outside the scene's field of view or behind the radar are silent and
    left out of that cycle's truth. ADC clipping is reported once, at the end,
    with the cycles it happened in. See docs/scenario-format.md for the TOML
    format and `radarcli simulate --list` for the built-ins.
    """
    from radarcli.sim.scenario import builtin_scenarios, load_scenario

    if list_only:
        for s in builtin_scenarios():
            click.echo(f"{s.name:<14} {s.description}")
        return
    if scenario is None:
        raise click.UsageError("missing argument SCENARIO (or use --list)")
    if output is None:
        raise click.UsageError("missing option -o / --output")

    from radarcli.io.atomic import check_not_input, check_output
    from radarcli.sim.run import SIM_EPOCH_S, parse_start_time, simulate_to_file

    start_s = SIM_EPOCH_S if start_time is None else parse_start_time(start_time)

    if output.suffix.lower() != ".mcap":
        from radarcli.errors import UsageError

        raise UsageError(f"{output}: a recording is an MCAP file: give a name ending in .mcap")
    if Path(scenario).is_file():  # a scenario TOML: never the output, even with --force
        check_not_input(output, [scenario])
    check_output(output, force=force)  # fail before any work
    scen = load_scenario(scenario)
    n = scen.cycles if cycles is None else cycles
    if sys.stderr.isatty() or n >= LONG_RUN_CYCLES:
        with click.progressbar(length=n, label=f"simulating {scen.name}", file=sys.stderr) as bar:
            result = simulate_to_file(
                scen,
                output,
                cycles=n,
                seed=seed,
                force=force,
                on_cycle=lambda _i: bar.update(1),
                start_time_s=start_s,
            )
    else:
        result = simulate_to_file(
            scen, output, cycles=n, seed=seed, force=force, start_time_s=start_s
        )
    cfg = scen.radar
    click.echo(
        f"wrote {result.path}: scenario {result.scenario}, {result.cycles} cycles "
        f"({result.duration_s:.2f} s), seed {result.seed}, "
        f"(N, K, S) = ({cfg.chirps_per_cycle}, {cfg.num_channels}, {cfg.samples_per_chirp}), "
        f"{cfg.adc_kind} ADC {cfg.adc_bits} bits"
    )
