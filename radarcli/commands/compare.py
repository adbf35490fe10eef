"""``radarcli compare``: pipelines side by side on one recording, or the paper's studies."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, get_args

import click

from radarcli.options import FigureFormat, StudyMethod


def _floats(name: str, text: str | None) -> tuple[float, ...] | None:
    from radarcli.errors import UsageError

    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise UsageError(
            f"--{name} = {text!r} is invalid: expected comma-separated numbers"
        ) from None
    if not values:
        raise UsageError(f"--{name} = {text!r} is invalid: expected comma-separated numbers")
    return values


def _ints(name: str, text: str | None) -> tuple[int, ...] | None:
    from radarcli.errors import UsageError

    values = _floats(name, text)
    if values is None:
        return None
    if any(not v.is_integer() for v in values):
        raise UsageError(f"--{name} = {text!r} is invalid: expected comma-separated integers")
    return tuple(int(v) for v in values)


def run_detection_study(
    opts: dict[str, Any], pipelines: tuple[str, ...]
) -> tuple[str, dict[str, Any], Any]:
    """Run ``--study detection``: (table, JSON object, result)."""
    from radarcli.compare import report
    from radarcli.compare.detection_study import DetectionStudyConfig, detection_study
    from radarcli.compare.run import load_pipelines
    from radarcli.errors import UsageError

    if len(pipelines) > 1:
        raise UsageError("compare --study detection takes at most one --pipeline")
    (pipeline,) = load_pipelines(pipelines or ("proposed",))
    swerling = (0, 1) if opts["swerling"] is None else (int(opts["swerling"]),)
    cfg = DetectionStudyConfig(
        pipeline=pipeline,
        swerling=swerling,
        pfa=opts["pfa"],
        cycles=1000 if opts["trials"] is None else opts["trials"],
        seed=opts["seed"],
        snr_db=_floats("snr", opts["snr"]),
        noise_cells=opts["noise_cells"],
    )
    from radarcli.commands._feedback import progress

    with progress("detection study") as on_step:
        s = detection_study(cfg, on_step=on_step)
    return report.format_detection_study(s), report.detection_study_json(s), s


def run_study(study: str, opts: dict[str, Any]) -> tuple[str, dict[str, Any], Any]:
    """Run ``--study snapshots|snr`` with the command-line options: (table, JSON, result)."""
    from radarcli.commands._feedback import progress
    from radarcli.compare import report, studies

    base = studies.StudyConfig()
    cfg = studies.StudyConfig(
        trials=500 if opts["trials"] is None else opts["trials"],
        seed=opts["seed"],
        num_channels=opts["channels"],
        spacing_wavelengths=opts["spacing"],
        azimuth_deg=_floats("angles", opts["angles"]) or base.azimuth_deg,
        snr_db=opts["snr_db"],
        coherent=opts["coherent"],
        method=opts["method"],
    )
    cycles = opts["cycles"]
    if study == "snapshots":
        with progress("snapshot study") as on_step:
            s = studies.snapshot_study(
                cfg,
                _ints("snapshots", opts["snapshots"]) or (1, 2, 3, 5, 10, 15, 20, 30),
                alphas=_floats("alpha", opts["alpha"]) or (0.5, 0.8, 0.9),
                proposed_snapshots=opts["proposed_snapshots"],
                cycles=cycles,
                on_step=on_step,
            )
        return report.format_snapshot_study(s), report.snapshot_study_json(s), s
    with progress("SNR study") as on_step:
        t = studies.snr_study(
            cfg,
            _floats("snr", opts["snr"]) or (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0),
            snapshots=opts["proposed_snapshots"],
            alphas=_floats("alpha", opts["alpha"]) or (0.9,),
            cycles=cycles,
            on_step=on_step,
        )
    return report.format_snr_study(t), report.snr_study_json(t), t


def _wrote(paths: list[Path]) -> None:
    """List the figures written, one line each on stderr (stdout keeps the table or JSON)."""
    for path in paths:
        click.echo(f"wrote {path}", err=True)


@click.command("compare")
@click.argument("recording", required=False, type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--pipeline",
    "pipelines",
    multiple=True,
    help="Preset (proposed, conventional, bf, capon, proposed-esprit, proposed-root-music) or "
    "pipeline TOML file; repeat to compare. "
    "Default: conventional and proposed.",
)
@click.option(
    "--json", "as_json", is_flag=True, help="Print one JSON object (docs/compare-json.md)."
)
@click.option(
    "--plot",
    "plot_dir",
    type=click.Path(file_okay=False, path_type=Path),
    help="Write the figures into this directory (created if missing; needs the plot extra: "
    "matplotlib) and list them on stderr.",
)
@click.option(
    "--plot-format",
    type=click.Choice(get_args(FigureFormat)),
    default="png",
    show_default=True,
    help="Figure format: PNG at 150 dpi, or SVG / PDF (vector, for papers).",
)
@click.option(
    "--plot-cycle", type=int, default=None, help="Cycle index of the pictures (default: last)."
)
@click.option("--force", is_flag=True, help="Overwrite existing figure files.")
@click.option(
    "--gate-range-m", type=float, default=2.0, show_default=True, help="Matching gate in range (m)."
)
@click.option(
    "--gate-azimuth-deg",
    type=float,
    default=2.0,
    show_default=True,
    help="Matching gate in azimuth (deg).",
)
@click.option(
    "--strict",
    is_flag=True,
    help="A damaged recording (truncated, a corrupt chunk, a malformed message) is an error, "
    "not a warning.",
)
@click.option(
    "--study",
    type=click.Choice(["snapshots", "snr", "detection"]),
    default=None,
    help="Run a seeded Monte Carlo study instead of comparing a recording.",
)
@click.option(
    "--trials",
    type=int,
    default=None,
    help="Study: trials per point [500]; detection: steady-state cycles per SNR point [1000].",
)
@click.option("--seed", type=int, default=0, show_default=True, help="Study: random seed.")
@click.option(
    "-K", "--channels", type=int, default=8, show_default=True, help="Study: array elements K."
)
@click.option(
    "--spacing",
    type=float,
    default=0.5,
    show_default=True,
    help="Study: element spacing (wavelengths).",
)
@click.option("--angles", default=None, help="Study: true directions, deg, comma-separated [0,2].")
@click.option(
    "--snr-db",
    type=float,
    default=30.0,
    show_default=True,
    help="Snapshot study: per-element SNR (dB).",
)
@click.option(
    "--snr",
    default=None,
    help="SNR study: SNR points, dB, comma-separated [0,5,..,40]; detection study: "
    "per-element SNR points [every 0.5 dB from 2 below to 2.5 above the ideal's Pd 0.9].",
)
@click.option(
    "--snapshots",
    default=None,
    help="Snapshot study: N values of conventional MUSIC [1,2,3,5,10,15,20,30].",
)
@click.option(
    "--alpha", default=None, help="Study: forgetting factors of the proposed method [0.5,0.8,0.9]."
)
@click.option(
    "--proposed-snapshots",
    type=int,
    default=3,
    show_default=True,
    help="Study: N per cycle of the proposed method.",
)
@click.option(
    "--cycles",
    type=int,
    default=30,
    show_default=True,
    help="Study: cycles averaged by the proposed method.",
)
@click.option("--coherent", is_flag=True, help="Study: the waves are fully coherent (same signal).")
@click.option(
    "--method",
    type=click.Choice(get_args(StudyMethod)),
    default="music",
    show_default=True,
    help="Snapshot/SNR study: the DOA estimator (spectral MUSIC, unitary ESPRIT, root-MUSIC).",
)
@click.option(
    "--swerling",
    type=click.Choice(["0", "1"]),
    default=None,
    help="Detection study: target model, 0 (constant) or 1 (new amplitude every cycle) [both].",
)
@click.option(
    "--pfa",
    type=float,
    default=None,
    help="Detection study: false-alarm probability per range-beam cell [the pipeline's].",
)
@click.option(
    "--noise-cells",
    type=int,
    default=None,
    help="Detection study: noise-only range-beam cells for the measured Pfa [100/pfa, <= 3e7].",
)
def command(
    recording: Path | None,
    pipelines: tuple[str, ...],
    as_json: bool,
    plot_dir: Path | None,
    plot_format: str,
    plot_cycle: int | None,
    force: bool,
    gate_range_m: float,
    gate_azimuth_deg: float,
    strict: bool,
    study: str | None,
    **study_opts: Any,
) -> None:
    """Compare pipelines on one RECORDING, or reproduce the paper's studies.

    With ground truth (simulated recordings) the table gives, per pipeline,
    detection rate, azimuth bias and RMSE (also on the object-cycles that every
    pipeline detects, the same cases for all), range RMSE, false targets, the
    resolution rate of pairs at the same range, the longest run each object is
    held and the time per cycle; the better value of each row is marked `*`.
    Without ground truth it gives targets per cycle and the agreement between
    pipelines. `--study snapshots` (paper Fig. 4/5), `--study snr` and
    `--study detection` (Pd against per-element SNR of the pipeline's detector
    and of the ideal detector, measured Pfa; one --pipeline, default proposed)
    need no recording.

    Exit codes: 0 the comparison ran; 1 a recording or plotting error; 2 bad usage.
    """
    from radarcli.errors import UsageError

    if study_opts["method"] != "music" and study not in ("snapshots", "snr"):
        raise UsageError("compare --method is for --study snapshots|snr (a pipeline sets its own)")
    plot = None if plot_dir is None else _Plot(plot_dir, plot_format, force)
    if study is not None:
        if recording is not None:
            raise UsageError("compare --study takes no RECORDING")
        if pipelines and study != "detection":
            raise UsageError(f"compare --study {study} takes no --pipeline")
        _study(study, study_opts, pipelines, plot, as_json)
        return
    if recording is None:
        raise UsageError("compare: give a RECORDING (.mcap) or --study snapshots|snr|detection")
    _compare(
        recording, pipelines, (gate_range_m, gate_azimuth_deg), plot_cycle, strict, plot, as_json
    )


@dataclass(frozen=True)
class _Plot:
    """Where and how the figures go (--plot, --plot-format, --force)."""

    folder: Path
    fmt: str
    force: bool

    def check(self, paths: list[Path]) -> None:
        """Fail before the work when a figure exists (without --force), the folder is a file or
        matplotlib is missing; nothing is written."""
        from radarcli.compare.plots import check_plot

        check_plot(paths, force=self.force)


def _study(
    study: str, opts: dict[str, Any], pipelines: tuple[str, ...], plot: _Plot | None, as_json: bool
) -> None:
    """Run one --study, write its figure, print its table or JSON."""
    import json

    if plot is not None:
        from radarcli.compare.plots import study_path

        plot.check([study_path(study, plot.folder, plot.fmt)])
    if study == "detection":
        text, obj, result = run_detection_study(opts, pipelines)
    else:
        text, obj, result = run_study(study, opts)
    if plot is not None:
        from radarcli.compare import plots

        where: dict[str, Any] = {"force": plot.force, "fmt": plot.fmt}
        if study == "snapshots":
            path = plots.plot_snapshot_study(result, plot.folder, **where)
        elif study == "snr":
            path = plots.plot_snr_study(result, plot.folder, **where)
        else:
            path = plots.plot_detection_study(result, plot.folder, **where)
        _wrote([path])
    click.echo(json.dumps(obj, indent=2, allow_nan=False) if as_json else text)


def _compare(
    recording: Path,
    pipelines: tuple[str, ...],
    gate_m_deg: tuple[float, float],
    plot_cycle: int | None,
    strict: bool,
    plot: _Plot | None,
    as_json: bool,
) -> None:
    """Compare the pipelines on the recording, write its figures, print its table or JSON."""
    import json

    from radarcli.commands._feedback import progress
    from radarcli.compare import report
    from radarcli.compare.matching import Gate
    from radarcli.compare.run import compare_recording, load_pipelines
    from radarcli.errors import ConfigError, UsageError

    configs = load_pipelines(pipelines or ("conventional", "proposed"))
    try:
        gate = Gate(*gate_m_deg)
    except ConfigError as err:
        raise UsageError(f"--gate-range-m/--gate-azimuth-deg: {err}") from None
    if plot is not None:  # before the recording is processed
        from radarcli.compare.plots import comparison_paths, tracking

        plot.check(comparison_paths(recording, plot.folder, plot.fmt, tracks=tracking(configs)))
    with progress(recording.name) as on_cycle:
        result = compare_recording(
            recording,
            configs,
            gate,
            images=plot is not None,
            plot_cycle=plot_cycle,
            strict=strict,
            on_cycle=on_cycle,
        )
    if plot is not None:
        from radarcli.compare.plots import plot_comparison

        _wrote(plot_comparison(result, plot.folder, force=plot.force, fmt=plot.fmt))
    if as_json:
        click.echo(json.dumps(report.comparison_json(result), indent=2, allow_nan=False))
    else:
        click.echo(report.format_comparison(result))
