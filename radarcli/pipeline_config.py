"""Pipeline configuration: presets, TOML files and command-line overrides.

A pipeline is one frozen :class:`PipelineConfig` (with a nested
:class:`DetectionConfig`). Presets:

``proposed``
    The paper's method: unitary transform (forward-backward averaging, real
    covariance, eq. 19-22) and exponential time averaging (eq. 23) with
    ``alpha = 0.9``, number of waves by MDL on the effective snapshots, MUSIC.
    alpha = 0.9 is the default because, measured on the ``two-sources`` and
    ``side-by-side`` scenes (see the README), it resolves both pairs in every
    cycle after warm-up, where alpha = 0.5 resolves about 87% (summary of the
    paper's statistics); larger alpha slows the response to a manoeuvre: the
    time constant is 1 / (1 - alpha) = 10 cycles.
``conventional``
    Eq. 5 sample covariance of one cycle, MUSIC, no time averaging.
``bf``
    Bartlett beamforming on the eq. 5 covariance (the pre-MUSIC product).
``capon``
    Capon / MVDR on the eq. 5 covariance.
``proposed-esprit``, ``proposed-root-music``
    ``proposed`` with grid-free directions of the targets: unitary ESPRIT
    (real-valued, least squares) or root-MUSIC on the same averaged real
    covariance (:mod:`radarcli.dsp.gridfree`); the radar image is still the
    MUSIC spectrum on the grid.

A TOML file may set any field at top level (and detection fields in a
``[detection]`` table), optionally starting from another preset with
``preset = "conventional"``.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, get_args

from radarcli.checks import Rule, check_rules, int_in, invalid, is_real
from radarcli.errors import ConfigError
from radarcli.options import CfarKind, GridFreeMethod, Method, OrderRule, Warmup

if TYPE_CHECKING:
    from radarcli.radar import RadarConfig

#: Methods whose targets take grid-free directions; their image is the MUSIC spectrum.
GRID_FREE_METHODS = get_args(GridFreeMethod)
SourceRule = OrderRule
DetectionProfile = Literal["both", "averaged", "cycle"]
TrackerKind = Literal["gnn", "none"]

#: Longest M-of-N window of track confirmation accepted.
MAX_CONFIRM_WINDOW = 1000

PRESETS = ("proposed", "conventional", "bf", "capon", "proposed-esprit", "proposed-root-music")
#: Largest azimuth grid (0.01 deg steps over +-50 deg); a finer grid only costs time,
#: the peaks are refined off the grid anyway.
MAX_AZIMUTHS = 10_001


def _valid_window(name: str) -> bool:
    from radarcli.dsp.windows import get_window

    try:
        get_window(name, 8)
    except (ValueError, TypeError):
        return False
    return True


@dataclass(frozen=True)
class DetectionConfig:
    """Detection in range x azimuth, then the waves of the detected bins as targets.

    See :mod:`radarcli.detector` and docs/process.md ("Detection"). Beam maps
    (Bartlett power in beams ``beam_oversampling`` times denser than the
    array's beamwidth, over the pipeline's azimuth grid) are tested by a CFAR
    (``cfar``: ``"os"`` or ``"ca"``) along range in every beam, over
    ``training_cells`` independent cells either side beyond ``guard_cells``;
    the threshold gives ``pfa`` per range–beam cell for the looks in the map.
    ``profile``: ``"cycle"`` tests this cycle's map, ``"averaged"`` its time
    average with forgetting factor ``alpha`` (dimensionless, eq. 23 applied to
    the map; it keeps a fading echo detected, whatever the pipeline's own
    alpha), ``"both"`` (default) both at ``pfa / 2``, this cycle's detections
    first (the average lags behind a moving object). A cell is a detection
    when it exceeds the threshold and is a local maximum over 3 x 3 beams x
    bins; each detected bin is a candidate for the DOA.

    Each detected bin and its ``neighbour_bins`` neighbours on each side get
    L waves from the spectrum (an object between two bins, or two objects a bin
    apart, leak into both); a wave seen in adjacent bins less than
    ``merge_azimuth_deg`` apart counts once (the strongest copy). The strongest
    wave of a detected bin is always a target (the detection found an object
    there); every further wave must have an estimated SNR (least-squares
    power over the CFAR noise) of at least ``min_wave_snr_db`` and be within
    ``wave_dynamic_range_db`` of the strongest wave of its bin. This drops the
    spurious waves an order rule adds at very high SNR (model mismatch:
    window leakage, quantization), which carry almost no power.

    One target per object: targets of one cycle at most
    ``cluster_range_bins`` range bins apart in range, ``cluster_lateral_m``
    apart across the line of sight (``range * delta azimuth``) and
    ``cluster_velocity_mps`` apart in radial velocity (chained) are one
    object; the one strongest in this cycle's beam map is kept, with the
    count in ``cluster_size`` (0 in any of the three switches the merging
    off). The defaults are the scale of cars: a truck's scatterers 1 m apart
    merge, cars in adjacent 3.5 m lanes do not; for people or indoor scenes
    set ``cluster_lateral_m`` smaller. An object moving relative to the radar
    at radial velocity ``v`` leaves a trail along its line of sight in the
    time averages (the bins it has passed); peaks at its velocity within
    ``|v| * cluster_trail_time_constants / (1 - alpha)`` cycle periods of range
    (alpha the larger of the pipeline's and the detection's) are merged with it
    (7 time constants: the trail has decayed by 30 dB). Radial velocity: see
    :mod:`radarcli.velocity`; with few chirps its lag-one covariance is
    time-averaged with ``velocity_alpha`` (dimensionless).
    """

    cfar: CfarKind = "os"
    profile: DetectionProfile = "both"
    guard_cells: int = 2
    training_cells: int = 12
    alpha: float = 0.9
    pfa: float = 1e-6
    os_rank_fraction: float = 0.6
    beam_oversampling: float = 3.0
    min_range_m: float = 1.0
    max_detections: int = 64
    min_wave_snr_db: float = 3.0
    wave_dynamic_range_db: float = 30.0
    neighbour_bins: int = 0
    merge_azimuth_deg: float = 1.0
    cluster_range_bins: float = 3.0
    cluster_lateral_m: float = 2.0
    cluster_velocity_mps: float = 1.0
    cluster_trail_time_constants: float = 7.0
    velocity_alpha: float = 0.8

    def __post_init__(self) -> None:
        self.validate("pipeline")

    def validate(self, source: str) -> None:
        check_rules(self, f"{source}: detection", self._rules())

    def _rules(self) -> list[Rule]:
        cluster = (
            "cluster_range_bins",
            "cluster_lateral_m",
            "cluster_velocity_mps",
            "cluster_trail_time_constants",
        )
        return [
            Rule("cfar", lambda v: v in get_args(CfarKind), f"one of {get_args(CfarKind)}"),
            Rule(
                "guard_cells",
                lambda v: isinstance(v, int) and 0 <= v <= 1024,
                "an integer in 0..1024",
            ),
            Rule(
                "training_cells",
                lambda v: isinstance(v, int) and 1 <= v <= 1024,
                "an integer in 1..1024",
            ),
            Rule(
                "profile",
                lambda v: v in get_args(DetectionProfile),
                f"one of {get_args(DetectionProfile)}",
            ),
            Rule("alpha", lambda v: 0 <= v < 1, "must satisfy 0 <= alpha < 1"),
            Rule("velocity_alpha", lambda v: 0 <= v < 1, "must satisfy 0 <= velocity_alpha < 1"),
            Rule("pfa", lambda v: 0 < v < 1, "in (0, 1)"),
            Rule("beam_oversampling", lambda v: 1 <= v <= 16, "in 1..16"),
            *(
                Rule(name, lambda v: math.isfinite(v) and v >= 0, "finite and >= 0")
                for name in cluster
            ),
            Rule("os_rank_fraction", lambda v: 0 < v <= 1, "in (0, 1]"),
            Rule("min_range_m", lambda v: v >= 0, ">= 0"),
            Rule("min_wave_snr_db", math.isfinite, "finite"),
            Rule(
                "neighbour_bins",
                lambda v: isinstance(v, int) and 0 <= v <= 4,
                "an integer in 0..4",
            ),
            Rule("merge_azimuth_deg", lambda v: v >= 0, ">= 0"),
            Rule("wave_dynamic_range_db", lambda v: v > 0, "> 0"),
            Rule(
                "max_detections",
                lambda v: isinstance(v, int) and 1 <= v <= 1_000_000,
                "an integer in 1..1000000",
            ),
        ]


@dataclass(frozen=True)
class TrackingConfig:
    """Multi-target tracking (:mod:`radarcli.tracker`).

    ``tracker``: ``"gnn"`` (global nearest neighbour) or ``"none"`` (no
    tracks). ``confirm_hits`` M of ``confirm_window`` N: hits needed in a
    track's first N cycles to confirm it (``1 <= M <= N <= 1000``). 4 of 6
    because false targets without a radial velocity (noise peaks, whose lag
    product is below the velocity stage's threshold, are NaN) have only range
    and azimuth to gate on: with 5 uniform false targets per cycle over
    1-150 m and +-60 deg, 3 of 5 confirmed 8 false tracks in 10 runs of 200
    cycles, 4 of 6 none in 50 runs (none in 20 runs at 10 per cycle), while a
    car detected in 85 % of cycles is confirmed within 6 cycles with
    probability 0.97;
    ``max_coast_cycles``: consecutive misses a confirmed track survives;
    ``gate_probability``: probability that a track's own target falls inside
    its gate (the chi-square quantile of 3 degrees of freedom, 2 without
    radial velocity; 0.999 gives 16.3 and 13.8); ``max_gap_periods``: a cycle
    more than this many cycle periods after the previous one restarts the
    tracks.

    Noise (standard deviations). The measurement noise defaults are the radar's
    resolutions and the estimation errors measured on the built-in scenes
    (README, ``compare`` on two-sources, side-by-side, overtake) for the
    ``proposed`` pipeline, rounded up:

    - ``range_std_m = 0.3``: the quantisation floor of a 0.75 m range bin,
      ``0.75 / sqrt(12) = 0.22`` m, combined with the measured range RMSE of
      0.1-0.3 m (0.08-0.16 m overall, 0.37 m while two cars share a bin):
      ``sqrt(0.22^2 + 0.2^2) = 0.3`` m;
    - ``azimuth_std_deg = 0.3``: the measured 0.1-0.3 deg RMSE of the proposed
      pipeline (conventional MUSIC measures 0.4-1.2 deg: set about 1.0 there);
    - ``radial_velocity_std_mps = 0.2``: the measured 0.1-0.2 m/s (highway
      0.21 m/s); an unknown (NaN) radial velocity is simply not used.

    ``accel_std_mps2 = 2``: the process noise, a white acceleration per axis
    held over each cycle; 2 m/s^2 covers braking and lane changes of cars
    relative to the host. ``initial_velocity_std_mps = 10``: the prior of a
    new track's velocity across the line of sight (and along it when the
    target has no radial velocity), the scale of relative speeds on a road.
    """

    tracker: TrackerKind = "gnn"
    confirm_hits: int = 4
    confirm_window: int = 6
    max_coast_cycles: int = 5
    gate_probability: float = 0.999
    accel_std_mps2: float = 2.0
    range_std_m: float = 0.3
    azimuth_std_deg: float = 0.3
    radial_velocity_std_mps: float = 0.2
    initial_velocity_std_mps: float = 10.0
    max_gap_periods: float = 5.0
    confirm_needs_velocity: bool = True

    def __post_init__(self) -> None:
        self.validate("pipeline")

    def validate(self, source: str) -> None:
        """Raise ConfigError naming ``source``, the key and the value of the first bad field."""
        check_rules(self, f"{source}: tracking", self._rules())

    def _rules(self) -> list[Rule]:
        def finite(v: Any) -> bool:
            return is_real(v) and math.isfinite(v)

        return [
            Rule(
                "tracker", lambda v: v in get_args(TrackerKind), f"one of {get_args(TrackerKind)}"
            ),
            Rule(
                "confirm_window",
                int_in(1, MAX_CONFIRM_WINDOW),
                f"an integer in 1..{MAX_CONFIRM_WINDOW}",
            ),
            Rule(
                "confirm_hits",
                int_in(1, self.confirm_window),
                f"an integer in 1..confirm_window ({self.confirm_window})",
            ),
            Rule("max_coast_cycles", int_in(0), "an integer >= 0"),
            Rule("gate_probability", lambda v: is_real(v) and 0 < v < 1, "in (0, 1)"),
            *(
                Rule(name, lambda v: finite(v) and v >= 0, "finite and >= 0")
                for name in ("accel_std_mps2", "initial_velocity_std_mps")
            ),
            *(
                Rule(name, lambda v: finite(v) and v > 0, "finite and > 0")
                for name in ("range_std_m", "azimuth_std_deg", "radial_velocity_std_mps")
            ),
            Rule("max_gap_periods", lambda v: is_real(v) and v > 1, "a number > 1"),
        ]


@dataclass(frozen=True)
class PipelineConfig:
    """One processing pipeline, fully resolved.

    ``method``: the spectrum of the image and the targets' directions,
    ``music`` (eq. 18), ``bf``, ``capon``, or ``esprit`` / ``root-music``
    (targets from grid-free directions, the image from MUSIC).
    ``alpha`` is the dimensionless forgetting factor of eq. 23 (0 = no time
    averaging). ``sources`` is the number of waves L per range bin: a fixed
    integer or a rule (``mdl``, ``aic``) on the effective number of
    snapshots. ``spatial_smoothing`` is the subarray size (0 = off).
    ``azimuth_min_deg`` / ``azimuth_max_deg``: the azimuth grid of the image
    and of detection; None (the default) takes the radar's field of view
    (``RadarConfig.azimuth_limit_deg``): :meth:`for_radar` fills them in, and
    outputs carry the resolved values.
    ``model_error_db``: an optional floor of the order rule for array model
    errors (dB, <= 0): a wave's eigenvalue must exceed this fraction of the
    sum of the larger ones (:func:`radarcli.dsp.estimate_num_sources`). None
    (every preset) takes the radar's ``RadarConfig.array_model_error_db``
    (:meth:`for_radar`; -10 for TI raw captures, none for a simulated, exact
    array), and outputs carry the resolved value. A floor also drops the
    second of two waves closer than about a third of a beamwidth (their
    eigenvalues are -12 dB apart at 4 deg, -18 dB at 2 deg, K = 8), so it is
    not applied to an exact array.
    ``reset_gap_factor``: the time average restarts when two consecutive
    cycles are further apart than this many cycle periods (or their index
    jumps), since the old covariance no longer describes the scene.
    ``warmup``: how the average starts after a (re)start: ``"first-cycle"``
    (the default, eq. 23 from the first cycle's covariance, which keeps the
    weight ``alpha^(c-1)`` after c cycles) or ``"normalized"`` (the
    steady-state window normalized by the weight present,
    :func:`radarcli.dsp.warmup_alpha`: about twice the effective snapshots
    during the warm-up; docs/process.md).
    """

    name: str = "proposed"
    method: Method = "music"
    unitary: bool = True
    alpha: float = 0.9
    sources: int | SourceRule = "mdl"
    window: str = "hann"
    remove_dc: bool = False
    azimuth_min_deg: float | None = None
    azimuth_max_deg: float | None = None
    azimuth_step_deg: float = 0.1
    spatial_smoothing: int = 0
    reset_gap_factor: float = 2.5
    model_error_db: float | None = None
    warmup: Warmup = "first-cycle"
    detection: DetectionConfig = field(default_factory=DetectionConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    #: Where this configuration came from, for error messages: the pipeline TOML file
    #: (:func:`load_pipeline`), empty for a preset or one built in code (:meth:`where`).
    #: Provenance, not configuration: not compared, not a TOML key, not in :meth:`to_dict`.
    origin: str = field(default="", compare=False, repr=False)

    def __post_init__(self) -> None:
        self.validate()

    def where(self) -> str:
        """How an error names this configuration: its TOML file, else ``pipeline 'NAME'``."""
        return self.origin or f"pipeline {self.name!r}"

    def validate(self, source: str = "pipeline") -> None:
        s = f"{source} {self.name!r}"
        check_rules(self, s, self._rules())
        lo, hi = self.azimuth_min_deg, self.azimuth_max_deg
        if lo is not None and hi is not None and not lo < hi:
            limit = "need -90 <= min < max <= 90"
            raise invalid(ConfigError, s, "azimuth_min_deg/azimuth_max_deg", (lo, hi), limit)
        check_rules(self, s, self._grid_rules())
        check_rules(self, s, self._array_rules())
        self.detection.validate(s)
        self.tracking.validate(s)

    def _rules(self) -> list[Rule]:
        """The checks of the fields before the azimuth grid, in order."""
        if isinstance(self.sources, str):
            sources = Rule(
                "sources", lambda v: v in get_args(SourceRule), "an integer >= 1 or 'mdl' or 'aic'"
            )
        else:
            sources = Rule(
                "sources",
                int_in(1),
                "an integer >= 1 (a detected bin holds a wave) or 'mdl' or 'aic'",
            )
        azimuths = [
            Rule(
                name,
                lambda v: v is None or (isinstance(v, int | float) and -90 <= v <= 90),
                "an angle in -90..90 deg (omit it for the radar's field of view)",
            )
            for name in ("azimuth_min_deg", "azimuth_max_deg")
        ]
        return [
            Rule("method", lambda v: v in get_args(Method), f"one of {get_args(Method)}"),
            Rule("unitary", lambda v: isinstance(v, bool), "true or false"),
            Rule(
                "alpha",
                lambda v: isinstance(v, int | float) and 0 <= v < 1,
                "must satisfy 0 <= alpha < 1",
            ),
            sources,
            *azimuths,
        ]

    def _grid_rules(self) -> list[Rule]:
        lo, hi = self.azimuth_limits_deg()
        return [
            Rule(
                "azimuth_step_deg",
                lambda v: 0 < v <= (hi - lo),
                "must be > 0 and no wider than the grid",
            ),
            Rule(
                "azimuth_step_deg",
                lambda _: self.num_azimuths <= MAX_AZIMUTHS,
                lambda: (
                    f"the grid would have {self.num_azimuths} angles, more than "
                    f"{MAX_AZIMUTHS} (each cycle's image is bins x angles float32)"
                ),
            ),
        ]

    def _array_rules(self) -> list[Rule]:
        """The checks of the fields after the azimuth grid."""
        return [
            Rule(
                "spatial_smoothing",
                lambda v: isinstance(v, int) and v >= 0,
                "an integer >= 0 (subarray size, 0 = off)",
            ),
            Rule("reset_gap_factor", lambda v: v > 1, "must be > 1"),
            Rule("warmup", lambda v: v in get_args(Warmup), f"one of {get_args(Warmup)}"),
            Rule(
                "model_error_db",
                lambda v: v is None or (is_real(v) and -300 <= v <= 0),
                "a number in -300..0 dB (omit it for the radar's array_model_error_db)",
            ),
            Rule(
                "window",
                lambda v: isinstance(v, str) and _valid_window(v),
                "not a scipy.signal.get_window window name",
            ),
        ]

    def azimuth_limits_deg(self, field_of_view_deg: float = 90.0) -> tuple[float, float]:
        """(min, max) of the azimuth grid, a missing bound from ``+-field_of_view_deg``."""
        lo = -field_of_view_deg if self.azimuth_min_deg is None else float(self.azimuth_min_deg)
        hi = field_of_view_deg if self.azimuth_max_deg is None else float(self.azimuth_max_deg)
        return lo, hi

    def for_radar(
        self,
        field_of_view_deg: float,
        *,
        array_model_error_db: float | None = None,
        recording: str | None = None,
    ) -> PipelineConfig:
        """This configuration resolved for a radar: its field of view (deg) and array model error.

        A bound the configuration leaves out becomes ``+-field_of_view_deg``; a
        grid entirely outside the field of view (an empty grid there) is an error
        (:meth:`check_field_of_view`), one partly outside is kept as it is.
        ``model_error_db`` left out (None) becomes the radar's
        ``array_model_error_db`` (dB, None: no floor). ``recording`` names the
        file the radar is from in an error.
        """
        self.check_field_of_view(field_of_view_deg, recording)
        lo, hi = self.azimuth_limits_deg(field_of_view_deg)
        floor = self.model_error_db if self.model_error_db is not None else array_model_error_db
        return dataclasses.replace(
            self, azimuth_min_deg=lo, azimuth_max_deg=hi, model_error_db=floor
        )

    def check_for_radar(self, radar: RadarConfig, recording: str | None = None) -> None:
        """Raise ConfigError when this pipeline cannot run on ``radar`` or cannot detect anything.

        Checked against the radar: the array (:meth:`check_for_array`), the
        azimuth grid against its field of view (:meth:`check_field_of_view`),
        ``detection.min_range_m`` against its last range bin and the CFAR
        window (guard and training cells) against its range bins. The message
        names :meth:`where` first (the TOML file), then the key, its value and
        the radar's limit; ``recording`` (the file the radar is from) says whose
        radar.
        """
        self.check_for_array(radar.num_channels, recording)
        self.check_field_of_view(radar.azimuth_limit_deg, recording)
        self._check_range_bins(radar, recording)

    def check_field_of_view(self, field_of_view_deg: float, recording: str | None = None) -> None:
        """Raise ConfigError when the azimuth grid lies entirely outside ``+-field_of_view_deg``.

        Such a grid has no angle the antenna sees (an empty grid once a bound
        left out is the field of view's edge): no beam, no target. A grid
        partly outside the field of view is accepted.
        """
        fov = float(field_of_view_deg)
        lo, hi = self.azimuth_limits_deg(fov)
        if lo >= fov:
            key, value, edge = (
                "azimuth_min_deg",
                self.azimuth_min_deg,
                f"starts at or beyond +{fov:g}",
            )
        elif hi <= -fov:
            key, value, edge = "azimuth_max_deg", self.azimuth_max_deg, f"ends at or below -{fov:g}"
        else:
            return
        limit = (
            f"the azimuth grid {edge} deg, outside the field of view of {_radar_of(recording)} "
            f"(+-{fov:g} deg): an empty grid, nothing can be detected"
        )
        raise invalid(ConfigError, self.where(), key, value, limit)

    def _check_range_bins(self, radar: RadarConfig, recording: str | None) -> None:
        """``detection.min_range_m`` and the CFAR window against the radar's range bins."""
        from radarcli.dsp.detection import training_stride
        from radarcli.dsp.windows import get_window

        det, of = self.detection, _radar_of(recording)
        where = f"{self.where()}: detection"
        bins, res = radar.num_range_bins, radar.range_resolution_m
        # The first bin tested is ceil(min_range_m / res) (Pipeline.first_bin): past the last
        # bin nothing is tested.
        if det.min_range_m / res > bins - 1:
            limit = (
                f"no range bin is left to detect in: the last of the {bins} bins of {of} is at "
                f"{(bins - 1) * res:.2f} m (maximum range {radar.max_range_m:.2f} m)"
            )
            raise invalid(ConfigError, where, "min_range_m", det.min_range_m, limit)
        samples = radar.samples_per_chirp
        stride = training_stride(get_window(self.window, samples), samples)
        g, t = det.guard_cells, det.training_cells
        reach = g + 1 + stride * (t - 1)  # as radarcli.dsp.detection.training_table
        if reach < bins:
            return
        cfar = (
            f"the CFAR window (guard_cells = {g}, then training_cells = {t} every {stride} bins "
            f"for the {self.window!r} window) reaches +-{reach} bins, beyond the {bins} range "
            f"bins of {of}"
        )
        # The key to blame: the one set away from its default, else training_cells (unless
        # the guard cells alone leave no room).
        defaults = DetectionConfig()
        guard = g + 1 >= bins or (t == defaults.training_cells and g != defaults.guard_cells)
        if not guard:
            most = (bins - 2 - g) // stride + 1
            raise invalid(ConfigError, where, "training_cells", t, f"{cfar}: at most {most} here")
        most = bins - 2 - stride * (t - 1)
        hint = f"{most} with training_cells = {t}" if most >= 0 else f"{bins - 2}"
        raise invalid(ConfigError, where, "guard_cells", g, f"{cfar}: at most {hint}")

    @property
    def num_azimuths(self) -> int:
        lo, hi = self.azimuth_limits_deg()
        return round((hi - lo) / self.azimuth_step_deg) + 1

    def check_for_array(self, num_channels: int, recording: str | None = None) -> None:
        """Raise ConfigError when the pipeline cannot run on a K-element array.

        ``recording`` names the file the array's radar is from in the message.
        """
        of = _radar_of(recording)
        k_eff = self.spatial_smoothing or num_channels
        rules = [
            Rule(
                "spatial_smoothing",
                lambda v: v == 0 or 2 <= v <= num_channels,
                f"subarray size must be in 2..K = {num_channels}, the channels of {of} (0 = off)",
            )
        ]
        if isinstance(self.sources, int):
            size = (
                f"the subarray size spatial_smoothing = {k_eff}"
                if self.spatial_smoothing
                else f"the K = {k_eff} channels of {of}"
            )
            limit = f"the number of waves must be < {size}"
            rules.append(Rule("sources", lambda v: v < k_eff, limit))
        check_rules(self, self.where(), rules)

    def to_dict(self) -> dict[str, Any]:
        """The configuration's fields (what outputs record), without :attr:`origin`."""
        out = dataclasses.asdict(self)
        del out["origin"]
        return out


def _radar_of(recording: str | None) -> str:
    """How a message names the radar a pipeline is checked against."""
    return f"{recording}'s radar" if recording else "the radar"


def preset(name: str) -> PipelineConfig:
    """The named preset pipeline."""
    if name == "proposed":
        return PipelineConfig(name="proposed")
    if name == "conventional":
        # Conventional MUSIC's azimuth error measures 0.4-1.2 deg on the built-in
        # scenes (README); the tracker's measurement noise says so.
        return PipelineConfig(
            name="conventional",
            unitary=False,
            alpha=0.0,
            tracking=TrackingConfig(azimuth_std_deg=1.0),
        )
    if name == "bf":
        return PipelineConfig(name="bf", method="bf", unitary=False, alpha=0.0)
    if name == "capon":
        return PipelineConfig(name="capon", method="capon", unitary=False, alpha=0.0)
    if name == "proposed-esprit":
        return PipelineConfig(name=name, method="esprit")
    if name == "proposed-root-music":
        return PipelineConfig(name=name, method="root-music")
    raise ConfigError(f"unknown pipeline preset {name!r} (known: {', '.join(PRESETS)})")


#: The tables of a pipeline file: the nested configurations.
_TABLES: dict[str, type[Any]] = {"detection": DetectionConfig, "tracking": TrackingConfig}
_TOP_FIELDS = {f.name for f in dataclasses.fields(PipelineConfig)} - set(_TABLES) - {"origin"}
_TABLE_FIELDS = {name: {f.name for f in dataclasses.fields(cls)} for name, cls in _TABLES.items()}


def _coerce(base: Any, key: str, value: Any, source: str) -> Any:
    """Check a TOML/CLI value against the type of the field it replaces."""
    current = getattr(base, key)
    if key in ("azimuth_min_deg", "azimuth_max_deg", "model_error_db"):
        if isinstance(value, bool) or not isinstance(value, int | float):
            unit = "dB" if key == "model_error_db" else "deg"
            raise ConfigError(f"{source}: {key} = {value!r} must be a number ({unit})")
        return float(value)
    if isinstance(current, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{source}: {key} = {value!r} must be true or false")
        return value
    if key == "sources":
        if isinstance(value, str) and value.isdigit():
            return int(value)
        return value
    if isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(current, int) and isinstance(value, float) and value.is_integer():
        return int(value)
    if type(value) is not type(current):
        raise ConfigError(
            f"{source}: {key} = {value!r} has the wrong type "
            f"({type(value).__name__}; expected {type(current).__name__})"
        )
    return value


def apply_overrides(cfg: PipelineConfig, values: dict[str, Any], source: str) -> PipelineConfig:
    """A new config with ``values`` (top-level fields and ``detection``/``tracking`` dicts)."""
    top: dict[str, Any] = {}
    tables: dict[str, dict[str, Any]] = {name: {} for name in _TABLES}
    for key, value in values.items():
        if key in _TABLES:
            if not isinstance(value, dict):
                raise ConfigError(f"{source}: [{key}] must be a table")
            known = _TABLE_FIELDS[key]
            for dk, dv in value.items():
                if dk not in known:
                    raise ConfigError(
                        f"{source}: unknown key {key}.{dk} (known: {', '.join(sorted(known))})"
                    )
                tables[key][dk] = _coerce(getattr(cfg, key), dk, dv, f"{source}: {key}")
        elif key in _TOP_FIELDS:
            top[key] = _coerce(cfg, key, value, source)
        else:
            known_top = ", ".join(sorted(_TOP_FIELDS | set(_TABLES) | {"preset"}))
            raise ConfigError(f"{source}: unknown key {key!r} (known: {known_top})")
    try:
        nested = {name: dataclasses.replace(getattr(cfg, name), **v) for name, v in tables.items()}
        out = dataclasses.replace(cfg, **nested, **top)
    except ConfigError as err:
        raise ConfigError(f"{source}: {err}") from None
    return out


def load_pipeline(spec: str) -> PipelineConfig:
    """A preset name or a path to a pipeline TOML file."""
    if spec in PRESETS:
        return preset(spec)
    path = Path(spec)
    if path.suffix.lower() != ".toml":
        raise ConfigError(
            f"unknown pipeline {spec!r}: give a preset ({', '.join(PRESETS)}) or a .toml file"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(f"{path}: cannot read pipeline file: {err.strerror}") from None
    except UnicodeDecodeError as err:
        raise ConfigError(
            f"{path}: not a TOML file: byte {err.start} is not UTF-8 (pipeline files are UTF-8)"
        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: malformed TOML: {err}") from None
    except (RecursionError, MemoryError):
        raise ConfigError(f"{path}: malformed TOML: nested too deeply") from None
    base_name = data.pop("preset", "proposed")
    if not isinstance(base_name, str) or base_name not in PRESETS:
        raise ConfigError(f"{path}: preset = {base_name!r} is not one of {', '.join(PRESETS)}")
    data.setdefault("name", path.stem)
    cfg = apply_overrides(preset(base_name), data, str(path))
    return dataclasses.replace(cfg, origin=str(path))
