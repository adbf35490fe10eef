"""radarcli.dsp.windows against scipy.signal.get_window, and the imports it saves."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import scipy.signal
import scipy.stats

from radarcli.dsp import detection
from radarcli.dsp.kalman import gate_threshold
from radarcli.dsp.windows import COSINE_SUMS, get_window

LENGTHS = [1, 2, 3, 4, 7, 8, 16, 63, 64, 100, 128, 255, 256, 512, 1024]


@pytest.mark.parametrize("name", sorted(COSINE_SUMS))
def test_cosine_sums_equal_scipy_bit_for_bit(name: str) -> None:
    for n in LENGTHS:
        ours = get_window(name, n)
        ref = scipy.signal.get_window(name, n)
        assert ours.dtype == np.float64 and ours.shape == (n,)
        assert ours.tobytes() == np.asarray(ref, dtype=np.float64).tobytes(), (name, n)
    assert get_window(name, np.int64(64)).tobytes() == get_window(name, 64).tobytes()


def test_hann_is_the_periodic_window() -> None:
    w = get_window("hann", 8)
    np.testing.assert_allclose(w, 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(8) / 8), atol=1e-15)
    assert w[0] == 0.0 and w[4] == 1.0


@pytest.mark.parametrize("spec", ["bartlett", "triang", ("kaiser", 8.0), ("tukey", 0.25)])
def test_other_specs_go_to_scipy(spec: object) -> None:
    ours = get_window(spec, 256)
    assert ours.tobytes() == np.asarray(scipy.signal.get_window(spec, 256), np.float64).tobytes()


@pytest.mark.parametrize(
    ("spec", "n"),
    [("no-such-window", 8), ("Hann", 8), ("hann", 0), ("hann", -1), ("hann", 8.0)],
)
def test_bad_specs_raise_as_scipy_does(spec: str, n: float) -> None:
    with pytest.raises((ValueError, TypeError)):
        scipy.signal.get_window(spec, n)
    with pytest.raises((ValueError, TypeError)):
        get_window(spec, n)


def test_replacements_of_scipy_stats_give_the_same_floats() -> None:
    for p in (0.5, 0.9, 0.99, 0.999, 0.9999):
        for dof in (2, 3):
            assert gate_threshold(p, dof) == float(scipy.stats.chi2.ppf(p, dof))
    detection._normal_nodes.cache_clear()
    u, weights = detection._normal_nodes()
    s = np.linspace(-8.0, 8.0, 401)
    ref = scipy.stats.norm.pdf(s) * (s[1] - s[0])
    assert u.tobytes() == scipy.stats.norm.cdf(s).tobytes()
    assert weights.tobytes() == (ref / ref.sum()).tobytes()


def test_process_imports_neither_scipy_signal_nor_scipy_stats(tmp_path: Path) -> None:
    """Their import is a quarter of a short ``radarcli process`` run (radarcli.dsp.windows)."""
    code = textwrap.dedent(
        f"""
        import sys
        from radarcli.cli import main
        from radarcli.sim.run import simulate_to_file
        from radarcli.sim.scenario import load_scenario
        rec = {str(tmp_path / "rec.mcap")!r}
        simulate_to_file(load_scenario("side-by-side"), rec, cycles=3, seed=0)
        for out in ("o.h5", "o.mcap"):
            sys.argv = ["radarcli", "process", rec, "-o", {str(tmp_path)!r} + "/" + out]
            try:
                main()
            except SystemExit as e:
                assert not e.code, e.code
        print(sorted(m for m in sys.modules if m in ("scipy.signal", "scipy.stats")))
        """
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip().splitlines()[-1] == "[]", res.stdout + res.stderr
