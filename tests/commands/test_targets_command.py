"""``radarcli targets``: the table, CSV and JSON lines of a process output; errors as one line."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest
from click.testing import CliRunner

from radarcli.cli import main
from tests._process_outputs import OUTPUT_CYCLES, write_mcap_tracks

LAST = str(OUTPUT_CYCLES - 1)


def _run(*args: str):
    return CliRunner().invoke(main, ["targets", *args])


@pytest.mark.parametrize("fmt", ["h5", "mcap"])
def test_table_has_units_and_the_cars(sbs_outputs, fmt):
    res = _run(str(sbs_outputs[fmt]), "--cycle", LAST)
    assert res.exit_code == 0, res.output
    head, *rows = res.stdout.splitlines()
    assert head.split() == [
        "cycle", "time_s", "track_id", "range_m", "azimuth_deg", "x_m", "y_m", "power_db",
        "snr_db", "radial_velocity_mps", "cluster_size",
    ]  # fmt: skip
    assert len(rows) == 2  # the two cars, 50 m ahead at 0 and -4 deg, each in its own track
    cells = [r.split() for r in rows]
    assert [c[0] for c in cells] == [LAST, LAST]
    ids = {int(c[2]) for c in cells}
    assert len(ids) == 2 and min(ids) >= 0
    assert all(abs(float(c[3]) - 50.0) < 0.4 for c in cells)
    assert sorted(round(float(c[4])) for c in cells) == [-4, 0]
    # aligned: every column ends where its header ends
    ends = [head.index(name) + len(name) for name in head.split()]
    for r in rows:
        assert all(r[e - 1] != " " and (e == len(r) or r[e] == " ") for e in ends)


def test_csv_and_json_carry_the_same_numbers(sbs_outputs):
    res_csv = _run(str(sbs_outputs["h5"]), "--format", "csv")
    res_json = _run(str(sbs_outputs["mcap"]), "--format", "json")
    assert res_csv.exit_code == 0 and res_json.exit_code == 0
    rows = list(csv.DictReader(io.StringIO(res_csv.stdout)))
    objs = [json.loads(line) for line in res_json.stdout.splitlines()]
    assert len(rows) == len(objs) > 2 * (OUTPUT_CYCLES - 5)
    assert list(objs[0]) == list(rows[0])
    for row, obj in zip(rows, objs, strict=True):
        assert int(row["cycle"]) == obj["cycle"]
        assert float(row["range_m"]) == pytest.approx(obj["range_m"], abs=0.005)
        if obj["radial_velocity_mps"] is None:  # JSON null, empty CSV field
            assert row["radial_velocity_mps"] == ""


def test_time_range(sbs_outputs):
    res = _run(str(sbs_outputs["h5"]), "--time-range", "0.5:0.6", "--format", "csv")
    cycles = {int(r["cycle"]) for r in csv.DictReader(io.StringIO(res.stdout))}
    assert cycles == {10, 11, 12}


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["--cycle", "99"], 2, "--cycle 99: no such cycle (cycles 0..19)"),
        (["--cycle", "1", "--time-range", "0:1"], 2, "exclude each other"),
        (["--time-range", "x"], 2, "--time-range 'x': expected A:B"),
    ],
)
def test_errors_are_one_line(sbs_outputs, args, code, message):
    res = _run(str(sbs_outputs["h5"]), *args)
    assert res.exit_code == code
    assert res.stderr.count("\n") == 1 and message in res.stderr
    assert res.stdout == ""  # no header before the error


def test_a_recording_is_refused(sbs_outputs, tmp_path):
    res = _run(str(sbs_outputs["recording"]))
    assert res.exit_code == 1 and "not a radarcli process output" in res.stderr
    res = _run(str(tmp_path / "missing.h5"))
    assert res.exit_code == 1 and "missing.h5: no such file" in res.stderr


def test_tracks_table_of_a_real_output(sbs_outputs):
    res = _run(str(sbs_outputs["h5"]), "--tracks", "--cycle", LAST)
    assert res.exit_code == 0, res.output
    head, *rows = res.stdout.splitlines()
    assert head.split()[:4] == ["cycle", "time_s", "track_id", "status"]
    assert head.split()[-1] == "target_index"
    confirmed = [r.split() for r in rows if r.split()[3] == "confirmed"]
    assert len(confirmed) == 2 and all(abs(float(c[8]) - 50.0) < 1.0 for c in confirmed)
    res = _run(str(sbs_outputs["h5"]), "--tracks", "--format", "json", "--time-range", "0:0")
    objs = [json.loads(line) for line in res.stdout.splitlines()]
    assert objs and all(o["cycle"] == 0 and o["status"] == 0 for o in objs)  # all tentative


def test_tracks_table_of_an_mcap_file(tmp_path):
    mc = tmp_path / "tracked.mcap"
    write_mcap_tracks(mc)
    res = _run(str(mc), "--tracks")
    assert res.exit_code == 0, res.output
    _, *rows = res.stdout.splitlines()
    assert [r.split()[3] for r in rows] == ["confirmed", "tentative", "coasting"]
    res = _run(str(mc), "--tracks", "--format", "json", "--cycle", "5")
    (obj,) = [json.loads(line) for line in res.stdout.splitlines()]
    assert obj["track_id"] == 0 and obj["status"] == 2
    assert np.isclose(obj["range_m"], 50.0)


@pytest.mark.parametrize("name", ["untracked.h5"])
def test_no_tracks_is_one_line_exit_2(sbs_outputs, name):
    res = _run(str(sbs_outputs[name]), "--tracks")
    assert res.exit_code == 2 and res.stdout == ""
    assert res.stderr.count("\n") == 1 and "has no tracks" in res.stderr
    assert 'tracker = "none"' in res.stderr  # the reason, not "no group" (it has an empty one)
