"""``radarcli record --live`` throughput against the emulated DCA1000 on localhost (issue 17).

Workload: an xWR18xx profile of 512 KiB frames (64 loops x 2 TX x 4 RX x 256 complex
samples), noise-like int16 codes, streamed by the emulator (its own process) at
80 MB/s in 1,456-byte packets, as the board sends them, for ``RADARCLI_BENCH_LIVE_S``
seconds (default 60; the target: >= 75 MB/s sustained with no packet lost, the
DCA1000's practical LVDS rate of 600 Mbit/s). Reported: the MB/s of ADC bytes
written as cycles, packets lost, the recorder's CPU time per second of data (its main process;
the receiver and the emulator are processes of their own) and its peak memory (constant: it
does not grow with the duration). The emulator keeps its pace without bursts, so on a loaded
machine it sends less than 80 MB/s, and the MB/s shows it.
"""

from __future__ import annotations

import os
import resource
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from radarcli.capture.dca_control import DcaAddress
from radarcli.capture.emulator import EmulatorProcess, emulator_config
from radarcli.capture.live import LiveOptions, record_live

RATE_MB_S = float(os.environ.get("RADARCLI_BENCH_LIVE_RATE", "80"))
TARGET_MB_S = 75.0
FRAMES_IN_FILE = 16

CFG = """\
% Platform:xWR18xx
sensorStop
flushCfg
dfeDataOutputMode 1
channelCfg 15 5 0
adcCfg 2 1
adcbufCfg -1 0 1 1 1
profileCfg 0 77 7 6 60 0 0 60 1 256 5000 0 0 30
chirpCfg 0 0 0 0 0 0 0 1
chirpCfg 1 1 0 0 0 0 0 4
frameCfg 0 1 64 0 10 1 0
lowPower 0 0
sensorStart
"""


def _capture(d: Path) -> tuple[Path, Path]:
    cfg = d / "bench.cfg"
    cfg.write_text(CFG)
    rng = np.random.default_rng(0)
    words = 64 * 2 * 4 * 256 * 2 * FRAMES_IN_FILE
    source = d / "bench.bin"
    source.write_bytes(rng.integers(-2000, 2000, words, dtype=np.int16).tobytes())
    return source, cfg


def _free_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _cpu_s() -> float:
    """CPU seconds of this process (the recorder's main process and its writer thread)."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def main() -> list[dict[str, Any]]:
    duration = float(os.environ.get("RADARCLI_BENCH_LIVE_S", "60"))
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        source, cfg = _capture(d)
        addr = DcaAddress("127.0.0.1", "127.0.0.2", _free_port(), _free_port(), 2.0)
        board = emulator_config(source, cfg, addr, rate_bytes_per_s=RATE_MB_S * 1e6)
        options = LiveOptions(address=addr, duration_s=duration)
        cpu0 = _cpu_s()
        with EmulatorProcess(board):
            r = record_live(cfg, d / "live.mcap", options)
        cpu = (_cpu_s() - cpu0) / r.duration_s
        size_mb = (d / "live.mcap").stat().st_size / 1e6
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    ok = r.mb_per_s >= TARGET_MB_S and r.lost_packets == 0
    print(
        f"record --live, emulator at {RATE_MB_S:g} MB/s for {duration:g} s: "
        f"{r.mb_per_s:.1f} MB/s ({r.num_cycles} cycles, {r.stream_bytes / 1e6:.0f} MB), "
        f"{r.lost_packets} packets lost, {r.late_packets} late; MCAP {size_mb:.0f} MB; "
        f"recorder main process {cpu:.2f} CPU s per s; "
        f"peak memory {peak_mb:.0f} MB (target >= {TARGET_MB_S:g} MB/s, no loss: "
        f"{'ok' if ok else 'NOT MET'})",
        flush=True,
    )
    return [
        {
            "stage": "record --live throughput",
            "mb_per_s": r.mb_per_s,
            "lost_packets": r.lost_packets,
            "duration_s": r.duration_s,
            "peak_mb": peak_mb,
            "main_cpu_s_per_s": cpu,
            "target": TARGET_MB_S,
        }
    ]
