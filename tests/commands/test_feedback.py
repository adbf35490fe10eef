"""Progress bars and warning lines: a warning never lands on a progress bar's line."""

from __future__ import annotations

import io
import sys

import pytest

from radarcli.commands._feedback import progress, warning_line


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize("tty", [True, False])
def test_warning_between_bar_updates_is_on_its_own_line(monkeypatch, tty):
    err = _Tty() if tty else io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    with progress("cycles") as on_cycle:
        on_cycle(1, 4)
        warning_line("grating lobes")
        on_cycle(4, 4)
    text = err.getvalue()
    if tty:
        before, after = text.split("radarcli: warning: grating lobes\n")
        assert "cycles  [####" in before and before.endswith("\r\x1b[K")  # the bar line erased
        assert "100%" in after
    else:
        assert text == "radarcli: warning: grating lobes\n"  # no bar drawn off a terminal


def test_compare_reports_every_cycle(synthetic_recording):
    from radarcli.compare.run import compare_recording, load_pipelines

    seen: list[tuple[int, int | None]] = []
    c = compare_recording(
        synthetic_recording.path,
        load_pipelines(("bf",)),
        on_cycle=lambda done, total: seen.append((done, total)),
    )
    assert seen == [(i, 12) for i in range(1, 13)]
    assert c.time_span_s == pytest.approx((0.0, 11 * synthetic_recording.config.cycle_period_s))
    assert c.runs[0].target_time_s.size == c.runs[0].targets


def test_studies_report_every_point():
    from radarcli.compare.studies import StudyConfig, snapshot_study, snr_study

    cfg = StudyConfig(trials=5)
    seen: list[tuple[int, int]] = []
    snapshot_study(cfg, (3, 15), alphas=(0.9,), cycles=3, on_step=lambda d, t: seen.append((d, t)))
    assert seen == [(1, 3), (2, 3), (3, 3)]
    seen.clear()
    snr_study(cfg, (10.0, 20.0), cycles=3, on_step=lambda d, t: seen.append((d, t)))
    assert seen == [(i, 4) for i in range(1, 5)]  # conventional and proposed, 2 points each
