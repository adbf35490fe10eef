"""``radarcli record`` errors: usage (exit 2) versus data (exit 1), one line, nothing written."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest
from _capture_synth import TiSetup, dca_packets, pack, simulate_frames, write_pcap, write_pcapng
from click.testing import CliRunner

from radarcli.capture.convert import is_pcap_header, record_capture
from radarcli.cli import main
from radarcli.errors import CaptureError, UsageError
from radarcli.io.recording import open_recording

REAL_PCAP = (
    Path(__file__).resolve().parents[2]
    / ".."
    / "shared"
    / "data"
    / "dca1000-pcap"
    / "one_frame.pcap"
)


def _run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, list(args))
    return result.exit_code, result.stdout, result.stderr


def _one_line_error(stderr: str) -> str:
    """The single ``radarcli: error:`` line (no traceback, nothing else)."""
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("radarcli: error: "), stderr
    return lines[0]


def _setup(frames: int = 2) -> TiSetup:
    return TiSetup(device="xwr18xx", chirp_tx=(0, 2), frames=frames)


def _raw(tmp_path: Path, setup: TiSetup, num_frames: int = 2) -> tuple[Path, Path]:
    """``adc_data.bin`` with ``num_frames`` frames and ``radar.cfg`` (its numFrames: setup)."""
    cfg = tmp_path / "radar.cfg"
    cfg.write_text(setup.cfg_text())
    capture = TiSetup(**{**setup.__dict__, "frames": num_frames})
    raw = tmp_path / "adc_data.bin"
    raw.write_bytes(pack(capture, simulate_frames(capture, 3.0, 10.0)))
    return raw, cfg


def _pcap(tmp_path: Path, setup: TiSetup, num_frames: int = 2, *, ng: bool = False) -> Path:
    raw, _ = _raw(tmp_path, setup, num_frames)
    pcap = tmp_path / ("dca.pcapng" if ng else "dca.pcap")
    (write_pcapng if ng else write_pcap)(pcap, dca_packets(raw.read_bytes()))
    raw.unlink()
    return pcap


# --- 1. a pcap file given as DCA1000 raw data --------------------------------------------


@pytest.mark.parametrize("ng", [False, True], ids=["libpcap", "pcapng"])
def test_pcap_given_as_dca1000_raw_data_is_refused(tmp_path: Path, ng: bool) -> None:
    setup = _setup()
    pcap = _pcap(tmp_path, setup, ng=ng)
    _, cfg = _raw(tmp_path, setup)
    out = tmp_path / "b.mcap"
    args = ["record", str(pcap), "--config", str(cfg), "-o", str(out), "--from", "dca1000"]
    code, _, stderr = _run(*args)
    assert code == 2, stderr
    assert _one_line_error(stderr) == (
        f"radarcli: error: {pcap}: looks like a pcap capture; use --from pcap"
    )
    assert not out.exists()
    with pytest.raises(UsageError, match="looks like a pcap capture"):
        record_capture([pcap], out, config_path=cfg, source_format="dca1000")
    # the name does not matter, the content does; without --from it is read as pcap
    renamed = pcap.rename(tmp_path / "capture.bin")
    code, _, stderr = _run(*args[:1], str(renamed), *args[2:])
    assert code == 2 and f"{renamed}: looks like a pcap capture" in _one_line_error(stderr)
    code, stdout, stderr = _run(*args[:1], str(renamed), *args[2:-2])
    assert code == 0, stderr
    assert "2 cycles" in stdout and "from pcap" in stdout


def test_real_pcap_given_as_dca1000_is_refused(tmp_path: Path) -> None:
    if not REAL_PCAP.is_file():
        pytest.skip(f"real test data {REAL_PCAP} not present (see ../shared/data/README.md)")
    setup = TiSetup(device="xwr18xx", chirp_tx=(0, 2), loops=8, sample_swap=1, frames=0)
    cfg = tmp_path / "r.cfg"
    cfg.write_text(setup.cfg_text())
    out = tmp_path / "b.mcap"
    code, _, stderr = _run(
        "record", str(REAL_PCAP), "--config", str(cfg), "--from", "dca1000", "-o", str(out)
    )
    assert code == 2
    assert "looks like a pcap capture; use --from pcap" in _one_line_error(stderr)
    assert not out.exists()


def test_pcap_header_detection_needs_the_version_field_too() -> None:
    for endian in "<>":
        for magic in (0xA1B2C3D4, 0xA1B23C4D):
            assert is_pcap_header(struct.pack(endian + "IHHi", magic, 2, 4, 0))
            assert not is_pcap_header(struct.pack(endian + "IHHi", magic, 7, 4, 0))
    ng = struct.pack("<II", 0x0A0D0D0A, 28)
    assert is_pcap_header(ng + struct.pack("<I", 0x1A2B3C4D))
    assert is_pcap_header(ng + struct.pack(">I", 0x1A2B3C4D))
    assert not is_pcap_header(ng + b"\x01\x02\x03\x04")
    assert not is_pcap_header(b"\x00" * 12) and not is_pcap_header(b"")


def test_raw_data_starting_like_a_pcap_magic_still_converts(tmp_path: Path) -> None:
    """ADC samples that happen to spell a magic number (not a version) are not refused."""
    setup = _setup()
    raw, cfg = _raw(tmp_path, setup)
    data = bytearray(raw.read_bytes())
    data[:6] = struct.pack("<IH", 0xA1B2C3D4, 0x1234)
    raw.write_bytes(bytes(data))
    result = record_capture([raw], tmp_path / "b.mcap", config_path=cfg, source_format="dca1000")
    assert result.num_cycles == 2


# --- 2. numFrames for pcap input --------------------------------------------------------


_MORE_THAN = "holds 2 frames of 8192 bytes, more than numFrames = 1 of the configuration"


@pytest.mark.parametrize("ng", [False, True], ids=["libpcap", "pcapng"])
def test_pcap_with_more_frames_than_num_frames_is_rejected(tmp_path: Path, ng: bool) -> None:
    setup = _setup(frames=1)
    pcap = _pcap(tmp_path, setup, num_frames=2, ng=ng)
    cfg = tmp_path / "radar.cfg"
    out = tmp_path / "b.mcap"
    with pytest.raises(CaptureError, match=_MORE_THAN) as info:
        record_capture([pcap], out, config_path=cfg)
    assert not isinstance(info.value, UsageError)
    assert str(info.value).startswith(f"{pcap} ")
    code, _, stderr = _run("record", str(pcap), "--config", str(cfg), "-o", str(out))
    assert code == 1
    assert _MORE_THAN in _one_line_error(stderr)
    assert list(tmp_path.glob("*.mcap*")) == []


def test_raw_and_pcap_report_too_many_frames_alike(tmp_path: Path) -> None:
    setup = _setup(frames=1)
    raw, cfg = _raw(tmp_path, setup, num_frames=2)
    with pytest.raises(CaptureError) as from_raw:
        record_capture([raw], tmp_path / "a.mcap", config_path=cfg)
    pcap = tmp_path / "dca.pcap"
    write_pcap(pcap, dca_packets(raw.read_bytes()))
    with pytest.raises(CaptureError) as from_pcap:
        record_capture([pcap], tmp_path / "b.mcap", config_path=cfg)
    raw_msg, pcap_msg = str(from_raw.value), str(from_pcap.value)
    assert raw_msg == f"{raw}: 16384 bytes {_MORE_THAN}"
    assert pcap_msg == f"{pcap} (reassembled DCA1000 stream): 16384 bytes {_MORE_THAN}"


@pytest.mark.parametrize("num_frames", [0, 2, 5])
def test_pcap_within_num_frames_or_infinite_records(tmp_path: Path, num_frames: int) -> None:
    """numFrames = 0 (TI: until stopped) or >= the frames captured: all frames recorded."""
    setup = _setup(frames=num_frames)
    pcap = _pcap(tmp_path, setup, num_frames=2)
    out = tmp_path / "b.mcap"
    code, stdout, stderr = _run("record", str(pcap), "--config", str(tmp_path / "radar.cfg"),
                                "-o", str(out))  # fmt: skip
    assert code == 0, stderr
    assert "2 cycles" in stdout
    assert open_recording(out).num_cycles == 2


# --- 3. the output must be .mcap -------------------------------------------------------


@pytest.mark.parametrize("name", ["b.h5", "b", "b.mcap.tmp", "b.hdf5"])
def test_output_must_have_mcap_extension(tmp_path: Path, name: str) -> None:
    raw, cfg = _raw(tmp_path, _setup())
    out = tmp_path / name
    code, _, stderr = _run("record", str(raw), "--config", str(cfg), "-o", str(out))
    assert code == 2
    line = _one_line_error(stderr)
    assert f"{out}: output extension" in line and "is not .mcap" in line
    assert {p.name for p in tmp_path.iterdir()} == {"adc_data.bin", "radar.cfg"}
    with pytest.raises(UsageError, match=r"is not \.mcap"):
        record_capture([raw], out, config_path=cfg)


def test_upper_case_mcap_extension_is_accepted(tmp_path: Path) -> None:
    raw, cfg = _raw(tmp_path, _setup())
    assert record_capture([raw], tmp_path / "B.MCAP", config_path=cfg).num_cycles == 2


# --- 4./5./6. command-line mistakes exit 2, data problems exit 1 ---------------------------


def _usage_case(tmp_path: Path, case: str) -> tuple[list[str], str]:
    setup = _setup()
    raw, cfg = _raw(tmp_path, setup)
    pcap = _pcap(tmp_path, setup)
    _raw(tmp_path, setup)  # _pcap removed adc_data.bin
    nodev = tmp_path / "nodev.cfg"
    nodev.write_text(TiSetup(device="xwr18xx", chirp_tx=(0, 2), platform=None).cfg_text())
    npy = tmp_path / "a.npy"
    npy.write_bytes(b"\x93NUMPY")
    toml = tmp_path / "r.toml"
    toml.write_text("samples_per_chirp = 64\n")
    out = str(tmp_path / "o.mcap")
    c = ["--config", str(cfg)]
    cases = {
        "no-config-dca1000": (["record", str(raw), "-o", out],
                              "--from dca1000: --config is required"),
        "no-config-pcap": (["record", str(pcap), "-o", out], "--from pcap: --config is required"),
        "no-config-array": (["record", str(npy), "-o", out], "--from array: --config is required"),
        "unknown-device": (["record", str(raw), "-o", out, *c, "--device", "xwr99"],
                           "--device: unknown device family 'xwr99'"),
        "two-pcaps": (["record", str(pcap), str(pcap), "-o", out, *c],
                      "--from pcap: give one pcap file, got 2"),
        "two-arrays": (["record", str(npy), str(npy), "-o", out, "--config", str(toml)],
                       "--from array: give one array file, got 2"),
        "missing-source": (["record", str(tmp_path / "nope.bin"), "-o", out, *c],
                           "nope.bin: capture file not found"),
        "missing-config": (["record", str(raw), "-o", out, "--config", str(tmp_path / "nope.cfg")],
                           "nope.cfg: configuration file not found"),
        "no-device-family": (["record", str(raw), "-o", out, "--config", str(nodev)],
                             "no '% Platform:' comment; pass --device"),
        "no-output-dir": (["record", str(raw), "-o", str(tmp_path / "no" / "o.mcap"), *c],
                          "output directory"),
        "bad-axes": (["record", str(npy), "-o", out, "--config", str(toml), "--axes", "chirp"],
                     "--axes 'chirp': missing axis"),
        "axes-typo": (["record", str(npy), "-o", out, "--config", str(toml),
                       "--axes", "frame,chirp,chanel,sample"],
                      "--axes 'frame,chirp,chanel,sample': unknown axis 'chanel' (the names are"),
        "axes-twice": (["record", str(npy), "-o", out, "--config", str(toml),
                        "--axes", "chirp,chirp,channel,sample"],
                       "--axes 'chirp,chirp,channel,sample': axis 'chirp' named twice"),
    }  # fmt: skip
    return cases[case]


@pytest.mark.parametrize(
    "case",
    [
        "no-config-dca1000",
        "no-config-pcap",
        "no-config-array",
        "unknown-device",
        "two-pcaps",
        "two-arrays",
        "missing-source",
        "missing-config",
        "no-device-family",
        "no-output-dir",
        "bad-axes",
        "axes-typo",
        "axes-twice",
    ],
)
def test_command_line_mistakes_exit_2_with_one_line(tmp_path: Path, case: str) -> None:
    args, expect = _usage_case(tmp_path, case)
    code, _, stderr = _run(*args)
    assert code == 2, stderr
    assert expect in _one_line_error(stderr)
    assert list(tmp_path.rglob("*.mcap*")) == []


def test_device_error_names_the_option_not_the_cfg(tmp_path: Path) -> None:
    raw, cfg = _raw(tmp_path, _setup())
    out = tmp_path / "o.mcap"
    code, _, stderr = _run("record", str(raw), "-o", str(out), "--config", str(cfg),
                           "--device", "xwr99")  # fmt: skip
    assert code == 2
    line = _one_line_error(stderr)
    assert line.startswith("radarcli: error: --device: unknown device family 'xwr99' (known: ")
    assert str(cfg) not in line
    # an unknown '% Platform:' in the file is a problem of the file: named, exit 1
    cfg.write_text(cfg.read_text().replace("% Platform:xwr18xx", "% Platform:xwr99"))
    code, _, stderr = _run("record", str(raw), "-o", str(out), "--config", str(cfg))
    assert code == 1
    assert f"{cfg}: unknown device family 'xwr99'" in _one_line_error(stderr)


@pytest.mark.parametrize("port", ["99999", "0", "-1", "65536"])
def test_port_outside_1_to_65535_is_a_usage_error(tmp_path: Path, port: str) -> None:
    setup = _setup()
    pcap = _pcap(tmp_path, setup)
    out = tmp_path / "o.mcap"
    args = ["record", str(pcap), "-o", str(out), "--config", str(tmp_path / "radar.cfg")]
    code, _, stderr = _run(*args, "--port", port)
    assert code == 2, stderr
    assert "--port" in stderr and "Traceback" not in stderr
    assert not out.exists()
    code, _, stderr = _run(*args, "--port", "65535")  # valid, but no packets there: data error
    assert code == 1 and "no DCA1000 data packets (UDP port 65535)" in _one_line_error(stderr)


def test_port_checked_by_the_python_api_too(tmp_path: Path) -> None:
    pcap = _pcap(tmp_path, _setup())
    with pytest.raises(UsageError, match=r"--port 70000: must be a UDP port, 1\.\.65535"):
        record_capture([pcap], tmp_path / "o.mcap", config_path=tmp_path / "radar.cfg", port=70000)


def test_data_problems_stay_capture_errors_exit_1(tmp_path: Path) -> None:
    setup = _setup()
    raw, cfg = _raw(tmp_path, setup)
    out = str(tmp_path / "o.mcap")
    raw.write_bytes(raw.read_bytes()[:100])
    bad_cfg = tmp_path / "bad.cfg"
    bad_cfg.write_text(cfg.read_text().replace("adcCfg 2 1", "adcCfg 2 x"))
    no_data = tmp_path / "nodata.pcap"
    write_pcap(no_data, dca_packets(b"")[:1])  # one configuration packet (port 4096)
    cases = [
        (["record", str(raw), "-o", out, "--config", str(cfg)], "less than one frame"),
        (["record", str(raw), "-o", out, "--config", str(bad_cfg)], "adcCfg"),
        (["record", str(no_data), "-o", out, "--config", str(cfg)], "no DCA1000 data packets"),
    ]
    for args, expect in cases:
        code, _, stderr = _run(*args)
        assert code == 1, (args, stderr)
        assert expect in _one_line_error(stderr), (args, stderr)
    assert list(tmp_path.glob("*.mcap*")) == []


def test_existing_output_is_refused_before_the_capture_is_read(tmp_path: Path) -> None:
    setup = _setup()
    raw, cfg = _raw(tmp_path, setup)
    raw.write_bytes(raw.read_bytes()[:100])  # would be a data error if it were read
    out = tmp_path / "o.mcap"
    out.write_bytes(b"keep")
    code, _, stderr = _run("record", str(raw), "-o", str(out), "--config", str(cfg))
    assert code == 2 and "output exists" in _one_line_error(stderr)
    assert out.read_bytes() == b"keep"


# --- every error is one line: malformed files never escape as a traceback ----------------


def _pcapng_block(btype: int, body: bytes) -> bytes:
    body += b"\x00" * (-len(body) % 4)
    return struct.pack("<II", btype, len(body) + 12) + body + struct.pack("<I", len(body) + 12)


_SHB = _pcapng_block(0x0A0D0D0A, struct.pack("<IHHq", 0x1A2B3C4D, 1, 0, -1))
_IDB = _pcapng_block(1, struct.pack("<HHI", 1, 0, 65535))


def _malformed(tmp_path: Path, case: str) -> tuple[Path, str]:
    """A malformed source file and the words its one-line error must contain."""
    if case == "pcapng-short-interface-block":
        data, expect = _SHB + struct.pack("<III", 1, 12, 12), "malformed pcapng interface block"
    elif case == "pcapng-short-section-header":
        data = struct.pack("<III", 0x0A0D0D0A, 4, 0x1A2B3C4D) + bytes(20)
        expect = "malformed pcapng section header"
    elif case == "pcapng-truncated-option":
        data = _SHB + _pcapng_block(1, struct.pack("<HHIHH", 1, 0, 65535, 9, 1))
        expect = "no DCA1000 data packets"
    elif case == "pcapng-huge-block":
        data, expect = _SHB + _IDB + struct.pack("<II", 6, 0x7FFFFFF0), "malformed pcapng block"
    elif case == "pcap-huge-caplen":
        data = struct.pack("<IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, 1)
        data += struct.pack("<IIII", 0, 0, 0xFFFFFFF0, 0xFFFFFFF0)
        expect = "claims 4294967280 captured bytes"
    elif case == "pcap-byte-count-jump":
        raw, _ = _raw(tmp_path, _setup())
        packets = dca_packets(raw.read_bytes())
        time_s, frame = packets[3]
        packets[3] = (time_s, frame[:46] + (1 << 40).to_bytes(6, "little") + frame[52:])
        path = tmp_path / "jump.pcap"
        write_pcap(path, packets)
        return path, f"sequence number 3) jumps {(1 << 40) - 2 * 1456} bytes ahead"
    elif case == "npz-not-a-zip":
        data, expect = b"PK\x03\x04garbage", "not a readable .npz file"
    elif case == "npz-object-member":
        import numpy as np

        path = tmp_path / "obj.npz"
        np.savez(path, adc=np.array([1, "a"], dtype=object))
        return path, "not a readable .npz file"
    elif case == "npy-strings":
        import numpy as np

        path = tmp_path / "str.npy"
        np.save(path, np.full((2, 3, 4, 64), "ab"))
        return path, "is not numeric"
    elif case == "npy-as-dca1000":
        import numpy as np

        path = tmp_path / "a.npy"
        np.save(path, np.zeros((2, 3, 4, 64), np.complex64))
        return path, "looks like a NumPy .npy file; use --from array"
    else:
        raise AssertionError(case)
    suffix = ".npz" if case.startswith("npz") else ".pcapng" if "pcapng" in case else ".pcap"
    path = tmp_path / f"bad{suffix}"
    path.write_bytes(data)
    return path, expect


@pytest.mark.parametrize(
    "case",
    [
        "pcapng-short-interface-block",
        "pcapng-short-section-header",
        "pcapng-truncated-option",
        "pcapng-huge-block",
        "pcap-huge-caplen",
        "pcap-byte-count-jump",
        "npz-not-a-zip",
        "npz-object-member",
        "npy-strings",
        "npy-as-dca1000",
    ],
)
def test_malformed_sources_are_one_line_errors(tmp_path: Path, case: str) -> None:
    path, expect = _malformed(tmp_path, case)
    _, cfg = _raw(tmp_path, _setup())
    toml = tmp_path / "r.toml"
    toml.write_text(
        "samples_per_chirp = 64\nchirps_per_cycle = 3\nnum_channels = 4\nsample_rate_hz = 10e6\n"
    )
    is_array = path.suffix in (".npz", ".npy") and case != "npy-as-dca1000"
    args = ["record", str(path), "-o", str(tmp_path / "o.mcap")]
    args += ["--config", str(toml if is_array else cfg)]
    args += ["--from", "dca1000"] if case == "npy-as-dca1000" else []
    code, _, stderr = _run(*args)
    assert code == (2 if case == "npy-as-dca1000" else 1), stderr
    assert expect in _one_line_error(stderr)
    assert list(tmp_path.glob("*.mcap*")) == []


def test_toml_that_is_not_utf8_is_one_line_error(tmp_path: Path) -> None:
    import numpy as np

    src = tmp_path / "a.npy"
    np.save(src, np.zeros((2, 3, 4, 64), np.complex64))
    toml = tmp_path / "r.toml"
    toml.write_bytes(b"\xff\xfe\x00samples_per_chirp = 64\n")
    code, _, stderr = _run(
        "record", str(src), "-o", str(tmp_path / "o.mcap"), "--config", str(toml)
    )
    assert code == 1
    assert f"{toml}: not a TOML file: byte 0 is not UTF-8" in _one_line_error(stderr)


_ARRAY_TOML = "samples_per_chirp = 16\nchirps_per_cycle = 3\nnum_channels = 4\n"


def _array_case(tmp_path: Path, name: str, data: object, dataset: str = "adc") -> Path:
    """Save ``data`` as ``name`` (.npy, or an HDF5 dataset ``dataset``)."""
    import h5py
    import numpy as np

    path = tmp_path / name
    if path.suffix == ".npy":
        np.save(path, data)
    else:
        with h5py.File(path, "w") as fh:
            fh[dataset] = data
    return path


@pytest.mark.parametrize(
    ("name", "axes", "shape"),
    [
        ("zero.npy", "frame,chirp,channel,sample", (0, 3, 4, 16)),
        ("zero_inner.npy", "chirp,sample,frame,channel", (3, 16, 0, 4)),
        ("zero.h5", "frame,chirp,channel,sample", (0, 3, 4, 16)),
    ],
)
def test_array_with_no_frames_is_refused_like_a_short_raw_capture(
    tmp_path: Path, name: str, axes: str, shape: tuple[int, ...]
) -> None:
    """An array of 0 frames is "less than one frame", as for a .bin: a data error (exit 1,
    CaptureError), naming the array, its shape and the frame axis; nothing written (it was
    a 0-cycle recording that ``process`` turned into an output ``info`` and ``plot`` refuse)."""
    import numpy as np

    src = _array_case(tmp_path, name, np.zeros(shape, np.complex64))
    toml = tmp_path / "radar.toml"
    toml.write_text(_ARRAY_TOML)
    out = tmp_path / "o.mcap"
    args = ["record", str(src), "--config", str(toml), "-o", str(out), "--axes", axes]
    code, stdout, stderr = _run(*args)
    assert code == 1, stderr
    assert _one_line_error(stderr) == (
        f"radarcli: error: {src}: array of shape {shape} ({axes}) has 0 frames "
        "(axis 'frame' of length 0), less than one frame"
    )
    assert stdout == ""
    assert list(tmp_path.glob("*.mcap*")) == []
    from radarcli.capture.arrays import ArrayOptions

    with pytest.raises(CaptureError, match="less than one frame"):
        record_capture([src], out, config_path=toml, array_options=ArrayOptions(axes=axes))
    assert list(tmp_path.glob("*.mcap*")) == []


def _nonfinite_case(tmp_path: Path, case: str) -> tuple[Path, list[str], str]:
    """An array with a NaN or infinity: its path, extra options, the expected message tail."""
    import numpy as np

    data = np.zeros((3, 3, 4, 16), np.complex64)  # frame, chirp, channel, sample
    if case == "nan-frame-0":
        data[0, 1, 2, 3] = np.nan
        return (
            _array_case(tmp_path, "nan.npy", data),
            [],
            "frame 0: sample [0, 1, 2, 3] (frame,chirp,channel,sample) is (nan+0j)",
        )
    if case == "inf-frame-2-other-axes":
        data[2, 0, 3, 5] = complex(0, np.inf)
        return (
            _array_case(tmp_path, "inf.npy", data.transpose(1, 3, 0, 2)),
            ["--axes", "chirp,sample,frame,channel"],
            "frame 2: sample [0, 5, 2, 3] (chirp,sample,frame,channel) is infj",
        )
    if case == "real-float":
        real = np.zeros((3, 3, 4, 16), np.float32)
        real[1, 2, 0, 15] = -np.inf
        return (
            _array_case(tmp_path, "real.npy", real),
            [],
            "frame 1: sample [1, 2, 0, 15] (frame,chirp,channel,sample) is -inf",
        )
    if case == "codes":
        data[1, 0, 0, 0] = np.nan  # used to say "not 16-bit integer codes (use --units volts?)"
        return (
            _array_case(tmp_path, "codes.npy", data),
            ["--units", "codes"],
            "frame 1: sample [1, 0, 0, 0] (frame,chirp,channel,sample) is (nan+0j)",
        )
    assert case == "hdf5-compound"
    compound = np.zeros((3, 3, 4, 16), [("r", "<f4"), ("i", "<f4")])
    compound["i"][0, 2, 1, 7] = np.nan
    return (
        _array_case(tmp_path, "compound.h5", compound),
        [],
        "frame 0: sample [0, 2, 1, 7] (frame,chirp,channel,sample) is nanj",  # h5py: complex
    )


@pytest.mark.parametrize(
    "case", ["nan-frame-0", "inf-frame-2-other-axes", "real-float", "codes", "hdf5-compound"]
)
def test_array_with_nan_or_infinity_names_the_input_and_the_sample(
    tmp_path: Path, case: str
) -> None:
    """A NaN or infinity is the source's fault: the message names the array file, the frame
    and the first bad index in the file's own axis order, not the output (it used to say
    "o.mcap: /radar/adc cycle 0: samples contain NaN or infinity"); nothing written, even
    when earlier frames were fine."""
    src, extra, expect = _nonfinite_case(tmp_path, case)
    toml = tmp_path / "radar.toml"
    real = case == "real-float"
    toml.write_text(_ARRAY_TOML + ('adc_kind = "real"\n' if real else ""))
    out = tmp_path / "o.mcap"
    code, stdout, stderr = _run("record", str(src), "--config", str(toml), "-o", str(out), *extra)
    assert code == 1, stderr
    assert _one_line_error(stderr) == (
        f"radarcli: error: {src}: {expect}; samples must be finite (no NaN or infinity)"
    )
    assert str(out) not in stderr
    assert stdout == ""
    assert list(tmp_path.glob("*.mcap*")) == []


# The 365-byte TI .cfg of issue 12: chirp range 1e7 (29 s and 3.2 GB before a clean
# error) or 1e8 (still running after 60 s). The indices are checked before expanding.
_HUGE_CHIRP_CFG = """\
% ***************************************************************
% Platform:xWR18xx
sensorStop
flushCfg
dfeDataOutputMode 1
channelCfg 15 5 0
adcCfg 2 1
adcbufCfg -1 0 1 1 1
profileCfg 0 77 100 6 60 0 0 29.982 1 64 2000 0 0 30
chirpCfg 0 {end} 0 0 0 0 0 1
frameCfg 0 {end} 4 3 40 1 0
lowPower 0 0
guiMonitor -1 1 1 0 0 0 1
sensorStart
"""


@pytest.mark.parametrize("end", ["10000000", "100000000", "1e300"])
def test_ti_cfg_with_a_huge_chirp_range_fails_at_once(tmp_path: Path, end: str) -> None:
    import time

    raw, _ = _raw(tmp_path, _setup())
    cfg = tmp_path / "huge.cfg"
    cfg.write_text(_HUGE_CHIRP_CFG.format(end=end))
    out = tmp_path / "o.mcap"
    t0 = time.perf_counter()
    code, _, stderr = _run("record", str(raw), "--config", str(cfg), "-o", str(out))
    assert time.perf_counter() - t0 < 5
    assert code == 1 and not out.exists()
    line = _one_line_error(stderr)
    assert f"{cfg} line 11: frameCfg: chirpEndIdx = " in line and "must be in 0..511" in line


@pytest.mark.parametrize(("loops", "ok"), [("255", True), ("256", False), ("100000000", False)])
def test_ti_cfg_num_loops_is_bounded(tmp_path: Path, loops: str, ok: bool) -> None:
    from radarcli.capture.tiparams import parse_cfg

    cfg = tmp_path / "loops.cfg"
    cfg.write_text(
        _HUGE_CHIRP_CFG.format(end="0").replace("frameCfg 0 0 4", f"frameCfg 0 0 {loops}")
    )
    if ok:
        assert parse_cfg(cfg).num_loops == 255
    else:
        with pytest.raises(
            CaptureError, match=rf"numLoops = {loops} is invalid: must be in 1\.\.255"
        ):
            parse_cfg(cfg)


def test_studio_json_with_a_huge_chirp_range_fails_at_once(tmp_path: Path) -> None:
    import json

    from _capture_synth import studio_json

    setup = _setup()
    raw, _ = _raw(tmp_path, setup)
    doc = studio_json(setup)
    doc["mmWaveDevices"][0]["rfConfig"]["rlFrameCfg_t"]["chirpEndIdx"] = 10**8
    cfg = tmp_path / "setup.mmwave.json"
    cfg.write_text(json.dumps(doc))
    code, _, stderr = _run("record", str(raw), "--config", str(cfg), "-o", str(tmp_path / "o.mcap"))
    assert code == 1
    assert "chirpEndIdx = 100000000 is invalid: must be in 0..511" in _one_line_error(stderr)


@pytest.mark.parametrize("depth", [1_000, 100_000])
def test_studio_json_nested_too_deeply(tmp_path: Path, depth: int) -> None:
    raw, _ = _raw(tmp_path, _setup())
    cfg = tmp_path / "deep.mmwave.json"
    cfg.write_text('{"mmWaveDevices": ' + "[" * depth + "]" * depth + "}")
    out = tmp_path / "o.mcap"
    code, _, stderr = _run("record", str(raw), "--config", str(cfg), "-o", str(out))
    assert code == 1 and not out.exists()
    assert f"{cfg}: not valid JSON: nested too deeply" in _one_line_error(stderr)
