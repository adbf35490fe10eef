import math
from pathlib import Path

import numpy as np
import pytest

from radarcli.compare.matching import Gate
from radarcli.compare.run import compare_recording, load_pipelines
from radarcli.errors import ConfigError, RecordingError, UsageError
from radarcli.io.recording import open_recording
from radarcli.pipeline import Pipeline
from radarcli.process import run_pipeline


def test_compare_equals_running_each_pipeline_alone(side_by_side: Path) -> None:
    cfgs = load_pipelines(["conventional", "proposed"])
    c = compare_recording(side_by_side, cfgs)
    assert (
        c.has_truth and c.cycles == 12 and [r.name for r in c.runs] == ["conventional", "proposed"]
    )
    for run, cfg in zip(c.runs, cfgs, strict=True):
        with open_recording(side_by_side) as rec:
            alone = [
                res.targets for res, _, _ in run_pipeline(Pipeline(rec.config, cfg), rec.cycles())
            ]
        assert run.targets == sum(len(t) for t in alone)
        np.testing.assert_array_equal(run.target_x_m, np.concatenate([t.x for t in alone]))
        assert run.seconds_per_cycle > 0


def test_side_by_side_truth_metrics_favour_the_proposed_method(side_by_side: Path) -> None:
    c = compare_recording(side_by_side, load_pipelines(["conventional", "proposed"]))
    conv, prop = (r.truth for r in c.runs)
    assert conv is not None and prop is not None
    assert [o.object_id for o in prop.objects] == ["vehicle1", "vehicle2"]
    assert prop.pair_cycles == 12  # the two cars share a range bin in every cycle
    assert prop.pair_resolution_rate > conv.pair_resolution_rate
    assert prop.azimuth_rmse_deg < 1.0
    for t in (conv, prop):
        det = sum(o.cycles_detected for o in t.objects)
        assert t.detection_rate == pytest.approx(det / 24)


def test_recording_without_truth_gives_the_agreement_report(no_truth: Path) -> None:
    c = compare_recording(no_truth, load_pipelines(["conventional", "proposed", "bf"]))
    assert not c.has_truth and all(r.truth is None for r in c.runs)
    assert [(a.a, a.b) for a in c.agreements] == [
        ("conventional", "proposed"),
        ("conventional", "bf"),
        ("proposed", "bf"),
    ]
    ag = c.agreements[0]
    assert ag.cycles == 8
    assert ag.targets_a == c.runs[0].targets and ag.targets_b == c.runs[1].targets
    assert 0 < ag.matched <= min(ag.targets_a, ag.targets_b)
    assert ag.azimuth_diff_max_deg <= c.gate.azimuth_deg
    assert math.isfinite(ag.range_diff_rms_m)


def test_a_pipeline_agrees_with_itself_exactly(no_truth: Path, tmp_path: Path) -> None:
    toml = tmp_path / "mine.toml"
    toml.write_text('preset = "proposed"\n')
    c = compare_recording(no_truth, load_pipelines(["proposed", str(toml)]), Gate(1.0, 1.0))
    ag = c.agreements[0]
    assert (ag.a, ag.b) == ("proposed", "mine")
    assert ag.matched == ag.targets_a == ag.targets_b
    assert ag.azimuth_diff_rms_deg == 0.0


def test_pipeline_names_must_be_unique(tmp_path: Path) -> None:
    (tmp_path / "proposed.toml").write_text('preset = "conventional"\n')
    with pytest.raises(UsageError, match="'proposed' is already used"):
        load_pipelines(["proposed", str(tmp_path / "proposed.toml")])
    with pytest.raises(ConfigError, match="unknown pipeline 'fancy'"):
        load_pipelines(["fancy"])


def test_a_pipeline_the_recording_cannot_run_names_the_file(
    side_by_side: Path, tmp_path: Path
) -> None:
    bad = tmp_path / "wide.toml"
    bad.write_text("spatial_smoothing = 12\n")  # subarray larger than the K = 8 array
    with pytest.raises(
        ConfigError,
        match=r"^.*wide\.toml: spatial_smoothing = 12 is invalid: .*side-by-side\.mcap's radar",
    ):
        compare_recording(side_by_side, load_pipelines([str(bad)]))


def test_not_a_recording(tmp_path: Path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(RecordingError):
        compare_recording(junk, load_pipelines(["proposed"]))


def test_plot_cycle_keeps_that_cycles_images(side_by_side: Path) -> None:
    c = compare_recording(
        side_by_side, load_pipelines(["conventional", "proposed"]), images=True, plot_cycle=5
    )
    s = c.snapshot
    assert s is not None and s.index == 5
    assert s.image_db["proposed"].shape == (s.range_m.size, s.azimuth_deg["proposed"].size)
    with pytest.raises(UsageError, match="--plot-cycle = 99"):
        compare_recording(side_by_side, load_pipelines(["proposed"]), images=True, plot_cycle=99)


def test_velocity_rmse_compares_the_target_list_with_the_recorded_truth(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Truth velocities written as 2 m/s (vehicle1) and 0 m/s (vehicle2); every target
    reports 0.5 m/s, except in odd cycles, where it reports NaN (not estimated).
    The RMSE is then exactly 1.5 and 0.5 m/s over the even cycles' matches."""
    from dataclasses import replace

    from radarcli.io.recording import RecordingWriter
    from radarcli.products import TruthObject
    from radarcli.sim.run import simulate_cycles
    from radarcli.sim.scenario import load_scenario

    path = tmp_path / "moving.mcap"
    scenario = load_scenario("side-by-side")
    truth_v = {"vehicle1": 2.0, "vehicle2": 0.0}
    with RecordingWriter(path, scenario.radar) as writer:
        for cyc in simulate_cycles(scenario, 6, 1):
            writer.write_cycle(cyc.index, cyc.time_s, cyc.adc)
            objs = [
                TruthObject(
                    t.object_id, t.x_m, t.y_m, t.range_m, t.azimuth_deg, truth_v[t.object_id]
                )
                for t in cyc.truth
            ]
            writer.write_truth(cyc.index, cyc.time_s, objs)
    step = Pipeline.step

    def step_with_velocity(self: Pipeline, index: int, *args: object) -> object:
        res, state = step(self, index, *args)  # type: ignore[arg-type]
        v = np.full(len(res.targets), math.nan if index % 2 else 0.5)
        return replace(res, targets=replace(res.targets, radial_velocity=v)), state

    monkeypatch.setattr(Pipeline, "step", step_with_velocity)
    c = compare_recording(path, load_pipelines(["proposed"]))
    t = c.runs[0].truth
    assert t is not None
    v1, v2 = t.objects
    assert v1.cycles_detected > 0 and v2.cycles_detected > 0
    assert v1.radial_velocity_rmse_mps == pytest.approx(1.5)
    assert v2.radial_velocity_rmse_mps == pytest.approx(0.5)
    # pooled over both objects' matches: between the two (exact values in test_metrics.py)
    assert 0.5 < t.radial_velocity_rmse_mps < 1.5
