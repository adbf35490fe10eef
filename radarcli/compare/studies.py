"""Seeded Monte Carlo studies of the paper's claims, directly on the DSP facade.

No recording: array snapshots ``x = A s + n`` are drawn for every trial at
once, and the trials are the "bins" axis of the DSP functions, so one study of
500 trials takes well under a second.

- :func:`snapshot_study` (paper Fig. 4/5): probability that conventional
  MUSIC resolves two waves against the number of snapshots N, and that the
  proposed method (unitary transform + time averaging, eq. 22-23) does with
  N = 3 per cycle after a number of cycles, for several forgetting factors alpha.
- :func:`snr_study`: azimuth RMSE of both against SNR, beside the stochastic
  Cramér-Rao bound.

Signal model (the one of :mod:`radarcli.radar`): channel k of a wave from
azimuth theta has phase ``-k mu``; waves are complex Gaussian of power
``10^(snr_db/10)`` per element, unit-power white noise; ``coherent`` makes
all waves carry the same signal (fully correlated). "Resolved" means two
(or L) spectrum peaks, each within ``tolerance_deg`` of a different true direction.
The estimator is ``StudyConfig.method``: spectral MUSIC (refined peaks of eq. 18
on the grid), unitary ESPRIT or root-MUSIC (grid-free, :mod:`radarcli.dsp.gridfree`;
on the proposed method's real covariance both are real-valued), always with the
true number of waves; "conventional" is the same estimator on the eq. 5 covariance.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, get_args

import numpy as np
from numpy.typing import NDArray

from radarcli import dsp
from radarcli.checks import invalid
from radarcli.errors import UsageError
from radarcli.options import StudyMethod

#: Most Monte Carlo trials per point and array elements of a study (memory grows with both).
MAX_TRIALS = 1_000_000
MAX_CHANNELS = 1024


def _bad(name: str, value: Any, limit: str, label: str | None = None) -> UsageError:
    flag = f"--{name.replace('_', '-')}" if label is None else label
    return invalid(UsageError, "", name, value, limit, label=flag)


@dataclass(frozen=True)
class StudyConfig:
    """Geometry and statistics shared by the studies.

    Attributes
    ----------
    trials : int
        Monte Carlo trials per point (>= 1).
    seed : int
        Seed (>= 0); point j of a study draws from ``default_rng([seed, j])``.
    num_channels : int
        K >= 2 array elements.
    spacing_wavelengths : float
        Element spacing d / lambda (> 0).
    azimuth_deg : tuple of float
        True directions (deg, positive left), distinct, at most K - 1.
    snr_db : float
        Per-element SNR of every wave (dB); the snapshot study's SNR.
    coherent : bool
        All waves carry the same signal (fully correlated).
    tolerance_deg : float
        A peak within this of a true direction counts (deg, > 0).
    grid_min_deg, grid_max_deg, grid_step_deg : float
        Azimuth grid of the spectra (deg), as in the pipelines.
    method : {"music", "esprit", "root-music"}
        The DOA estimator of both methods (see the module docstring).
    """

    trials: int = 500
    seed: int = 0
    num_channels: int = 8
    spacing_wavelengths: float = 0.5
    azimuth_deg: tuple[float, ...] = (0.0, 2.0)
    snr_db: float = 30.0
    coherent: bool = False
    tolerance_deg: float = 1.0
    grid_min_deg: float = -30.0
    grid_max_deg: float = 30.0
    grid_step_deg: float = 0.1
    method: StudyMethod = "music"

    def __post_init__(self) -> None:
        if self.method not in get_args(StudyMethod):
            raise _bad("method", self.method, f"one of {', '.join(get_args(StudyMethod))}")
        t = self.trials
        if isinstance(t, bool) or not isinstance(t, int) or not 1 <= t <= MAX_TRIALS:
            raise _bad("trials", t, f"must be an integer in 1..{MAX_TRIALS}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise _bad("seed", self.seed, "must be an integer >= 0")
        k = self.num_channels
        if isinstance(k, bool) or not isinstance(k, int) or not 2 <= k <= MAX_CHANNELS:
            raise _bad("K", k, f"must be an integer in 2..{MAX_CHANNELS}", label="-K/--channels")
        if not (self.spacing_wavelengths > 0):
            raise _bad("spacing", self.spacing_wavelengths, "must be > 0 (wavelengths)")
        az = self.azimuth_deg
        if not 1 <= len(az) <= self.num_channels - 1:
            raise _bad("angles", az, f"need 1..K-1 = {self.num_channels - 1} directions")
        if any(not -90 < a < 90 for a in az) or len(set(az)) != len(az):
            raise _bad("angles", az, "directions must be distinct and inside (-90, 90) deg")
        if any(not self.grid_min_deg < a < self.grid_max_deg for a in az):
            raise _bad(
                "angles", az, f"must lie inside the grid {self.grid_min_deg}..{self.grid_max_deg}"
            )
        if not math.isfinite(self.snr_db):
            raise _bad("snr_db", self.snr_db, "must be finite")
        if not (self.tolerance_deg > 0):
            raise _bad("tolerance_deg", self.tolerance_deg, "must be > 0")
        if not (0 < self.grid_step_deg < self.grid_max_deg - self.grid_min_deg):
            raise _bad("grid_step_deg", self.grid_step_deg, "must be > 0 and inside the grid")

    @property
    def grid_deg(self) -> NDArray[np.float64]:
        n = round((self.grid_max_deg - self.grid_min_deg) / self.grid_step_deg) + 1
        return np.linspace(self.grid_min_deg, self.grid_max_deg, n)


def draw_snapshots(
    cfg: StudyConfig, rng: np.random.Generator, num_snapshots: int, snr_db: float
) -> NDArray[np.complex128]:
    """Snapshots of every trial, ``(trials, K, N)`` complex128, noise power 1."""
    A = dsp.steering_matrix(cfg.num_channels, cfg.azimuth_deg, cfg.spacing_wavelengths)
    L = A.shape[1]
    shape_s = (cfg.trials, 1 if cfg.coherent else L, num_snapshots)
    s = (rng.standard_normal(shape_s) + 1j * rng.standard_normal(shape_s)) / math.sqrt(2)
    s = s * 10.0 ** (snr_db / 20.0)
    if cfg.coherent:
        s = np.broadcast_to(s, (cfg.trials, L, num_snapshots))
    n_shape = (cfg.trials, cfg.num_channels, num_snapshots)
    noise = (rng.standard_normal(n_shape) + 1j * rng.standard_normal(n_shape)) / math.sqrt(2)
    return np.matmul(A, s) + noise


def _plan(cfg: StudyConfig, unitary: bool) -> dsp.DoaPlan:
    return dsp.DoaPlan(
        cfg.num_channels,
        cfg.grid_deg,
        cfg.spacing_wavelengths,
        unitary=unitary,
        method="music",
        sources=len(cfg.azimuth_deg),
    )


def estimate(cfg: StudyConfig, R: NDArray[Any], unitary: bool) -> NDArray[np.floating[Any]]:
    """Azimuths (trials, L) of ``cfg.method`` with the true L from covariances (trials, K, K)."""
    L = len(cfg.azimuth_deg)
    if cfg.method == "esprit":
        return dsp.esprit(R, L, cfg.spacing_wavelengths)
    plan = _plan(cfg, unitary)
    if cfg.method == "root-music":
        _, Ls, c, _ = plan.analyse(R)
        return dsp.root_music(c, Ls, cfg.spacing_wavelengths)
    az, _, _ = plan.estimate(R)
    return az


def _errors(cfg: StudyConfig, az: NDArray[np.floating[Any]]) -> NDArray[np.float64]:
    """(trials, L) sorted-peak minus sorted-truth errors (deg), NaN for missing peaks."""
    truth = np.sort(np.asarray(cfg.azimuth_deg, dtype=np.float64))
    peaks = np.sort(np.asarray(az, dtype=np.float64)[:, : truth.size], axis=1)  # NaN sort last
    return peaks - truth


def _resolved(cfg: StudyConfig, err: NDArray[np.float64]) -> NDArray[np.bool_]:
    with np.errstate(invalid="ignore"):
        return np.all(np.abs(err) <= cfg.tolerance_deg, axis=1)


def conventional_trials(
    cfg: StudyConfig, rng: np.random.Generator, num_snapshots: int, snr_db: float
) -> NDArray[np.float64]:
    """``cfg.method`` on the eq. 5 covariance of one cycle of N snapshots: errors (trials, L)."""
    x = draw_snapshots(cfg, rng, num_snapshots, snr_db)
    return _errors(cfg, estimate(cfg, dsp.sample_covariance(x), unitary=False))


def proposed_trials(
    cfg: StudyConfig,
    rng: np.random.Generator,
    num_snapshots: int,
    alpha: float,
    cycles: int,
    snr_db: float,
) -> NDArray[np.float64]:
    """Proposed method: unitary covariance time-averaged over ``cycles`` cycles of N snapshots.

    Each cycle draws new signals and noise (the waves keep their directions);
    the estimate is made after the last cycle. Returns errors (trials, L), deg.
    """
    state: NDArray[Any] | None = None
    for _ in range(cycles):
        r = dsp.unitary_sample_covariance(draw_snapshots(cfg, rng, num_snapshots, snr_db))
        state = dsp.time_average(state, r, alpha)
    assert state is not None
    return _errors(cfg, estimate(cfg, state, unitary=True))


def _check_alphas(alphas: tuple[float, ...]) -> None:
    for a in alphas:
        if not 0 <= a < 1:
            raise _bad("alpha", a, "must satisfy 0 <= alpha < 1")


def _check_positive_ints(name: str, values: tuple[int, ...]) -> None:
    if not values or any(isinstance(v, bool) or not isinstance(v, int) or v < 1 for v in values):
        raise _bad(name, values, "need one or more integers >= 1")


@dataclass(frozen=True)
class SnapshotStudy:
    """Resolution probability (dimensionless, 0..1) of the snapshot study.

    ``conventional[i]`` is for ``snapshots[i]`` snapshots in one cycle;
    ``proposed[j]`` for ``alphas[j]`` with ``proposed_snapshots`` per cycle
    after ``cycles`` cycles.
    """

    config: StudyConfig
    snapshots: tuple[int, ...]
    conventional: tuple[float, ...]
    proposed_snapshots: int
    cycles: int
    alphas: tuple[float, ...]
    proposed: tuple[float, ...]
    seconds: float = field(default=0.0, compare=False)


def _stepper(total: int, on_step: Callable[[int, int], None] | None) -> Callable[[], None]:
    """A function that reports one more of ``total`` steps to ``on_step`` (if any)."""
    done = 0

    def step() -> None:
        nonlocal done
        done += 1
        if on_step is not None:
            on_step(done, total)

    return step


def snapshot_study(
    cfg: StudyConfig,
    snapshots: tuple[int, ...] = (1, 2, 3, 5, 10, 15, 20, 30),
    *,
    alphas: tuple[float, ...] = (0.5, 0.8, 0.9),
    proposed_snapshots: int = 3,
    cycles: int = 30,
    on_step: Callable[[int, int], None] | None = None,
) -> SnapshotStudy:
    """Resolution probability of conventional MUSIC against N, and of the proposed method.

    ``on_step(done, total)`` is called after each point (progress).
    """
    import time

    _check_positive_ints("snapshots", snapshots)
    _check_positive_ints("proposed_snapshots", (proposed_snapshots,))
    _check_positive_ints("cycles", (cycles,))
    _check_alphas(alphas)
    t0 = time.perf_counter()
    step = _stepper(len(snapshots) + len(alphas), on_step)
    conv = []
    for j, n in enumerate(snapshots):
        rng = np.random.default_rng([cfg.seed, j])
        conv.append(float(_resolved(cfg, conventional_trials(cfg, rng, n, cfg.snr_db)).mean()))
        step()
    prop = []
    for j, a in enumerate(alphas):
        rng = np.random.default_rng([cfg.seed, 1000 + j])
        err = proposed_trials(cfg, rng, proposed_snapshots, a, cycles, cfg.snr_db)
        prop.append(float(_resolved(cfg, err).mean()))
        step()
    return SnapshotStudy(
        cfg,
        tuple(snapshots),
        tuple(conv),
        proposed_snapshots,
        cycles,
        tuple(alphas),
        tuple(prop),
        time.perf_counter() - t0,
    )


@dataclass(frozen=True)
class SnrCurve:
    """One method of the SNR study; arrays have one value per SNR point.

    ``rmse_deg``: RMS azimuth error over every wave of every trial that gave
    all L peaks (deg); ``resolved``: resolution probability; ``crb_deg``: the
    stochastic CRB for ``crb_snapshots`` independent snapshots, RMS over the
    waves (deg).
    """

    label: str
    rmse_deg: tuple[float, ...]
    resolved: tuple[float, ...]
    crb_snapshots: float
    crb_deg: tuple[float, ...]


@dataclass(frozen=True)
class SnrStudy:
    """Azimuth RMSE against SNR for conventional MUSIC and the proposed method."""

    config: StudyConfig
    snr_db: tuple[float, ...]
    snapshots: int
    cycles: int
    curves: tuple[SnrCurve, ...]
    seconds: float = field(default=0.0, compare=False)


def _rmse(err: NDArray[np.float64]) -> float:
    ok = np.all(np.isfinite(err), axis=1)
    return float(np.sqrt(np.mean(err[ok] ** 2))) if ok.any() else math.nan


def _crb(cfg: StudyConfig, snr_db: float, n: float) -> float:
    std = dsp.crb_stochastic_deg(
        cfg.num_channels, cfg.azimuth_deg, snr_db, n, cfg.spacing_wavelengths
    )
    return float(np.sqrt(np.mean(std**2)))


def snr_study(
    cfg: StudyConfig,
    snr_db: tuple[float, ...] = (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0),
    *,
    snapshots: int = 3,
    alphas: tuple[float, ...] = (0.9,),
    cycles: int = 30,
    on_step: Callable[[int, int], None] | None = None,
) -> SnrStudy:
    """Azimuth RMSE (deg) of each method against per-element SNR (dB), beside the CRB.

    The conventional curve's CRB is for ``snapshots``; the proposed curve's for
    the exponential window's equivalent ``N (1 + alpha) / (1 - alpha)``
    independent snapshots (forward-backward averaging adds no information, so
    the factor 2 of :func:`radarcli.dsp.effective_snapshots` is left out).
    ``on_step(done, total)`` is called after each point (progress).
    """
    import time

    if not snr_db or any(not math.isfinite(s) for s in snr_db):
        raise _bad("snr", snr_db, "need one or more finite values (dB)")
    _check_positive_ints("snapshots", (snapshots,))
    _check_positive_ints("cycles", (cycles,))
    _check_alphas(alphas)
    t0 = time.perf_counter()
    methods: list[tuple[str, float | None, float]] = [
        (f"conventional N={snapshots}", None, snapshots)
    ]
    for a in alphas:
        methods.append((f"proposed N={snapshots} alpha={a:g}", a, snapshots * (1 + a) / (1 - a)))
    curves = []
    step = _stepper(len(methods) * len(snr_db), on_step)
    for m, (label, alpha, n_crb) in enumerate(methods):
        rmse, res, crb = [], [], []
        for j, s in enumerate(snr_db):
            rng = np.random.default_rng([cfg.seed, 2000 + 100 * m + j])
            if alpha is None:
                err = conventional_trials(cfg, rng, snapshots, s)
            else:
                err = proposed_trials(cfg, rng, snapshots, alpha, cycles, s)
            rmse.append(_rmse(err))
            res.append(float(_resolved(cfg, err).mean()))
            crb.append(_crb(cfg, s, n_crb))
            step()
        curves.append(SnrCurve(label, tuple(rmse), tuple(res), float(n_crb), tuple(crb)))
    return SnrStudy(cfg, tuple(snr_db), snapshots, cycles, tuple(curves), time.perf_counter() - t0)
