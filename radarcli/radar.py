"""The radar configuration: one frozen, validated object, units in every name.

Array contract used across radarcli (written once, here):

- ADC cycle: ``(chirps, channels, samples)`` = ``(N, K, S)``; complex64 for
  complex ADC, float32 for real ADC, in ADC full-scale units (volts).
- Range cube after the range FFT: ``(chirps, channels, bins)`` = ``(N, K, bins)``;
  snapshot matrices of each bin: ``(bins, K, N)``.
- Covariance: ``(bins, K, K)``.
- Azimuth is in degrees at every interface, positive to the left
  (counter-clockwise, ROS REP 103: x forward, y left).

Signal model (the simulator writes it, the DSP assumes it, record maps to it):
a point echo at range ``R`` (m), radial velocity ``v`` (m/s, > 0 receding) and
azimuth ``theta`` gives, on chirp ``n``, channel ``k``, fast-time sample ``t``,

    x[n, k, t] = A * exp(j * (2 pi f_b t + 4 pi (R + v n T_c) / lambda - k mu))

with beat frequency ``f_b = 2 R slope / c`` (> 0; real ADC keeps the real part),
``T_c = chirp_period_s`` and ``mu = 2 pi d sin(theta) / lambda`` (paper
eq. 13-14); the array is the paper's ``a(mu) = [1, e^{-j mu}, ..., e^{-j (K-1) mu}]``.
With the phase growing with path length (+4 pi R / lambda), this places
element ``k`` at ``y = k d``: channel 0 is the rightmost element and the
index grows to the left (+y), so a wave from the left (theta > 0) reaches the
higher channels first.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from typing import Any, get_args

from radarcli.checks import Rule, check_rules, is_finite_real, is_real
from radarcli.errors import ConfigError
from radarcli.options import AdcKind

SPEED_OF_LIGHT_MPS = 299_792_458.0


#: the float fields; each must be a finite real number (``None`` allowed where the type says
#: so). ``field_of_view_deg`` has its own check, with its range in the message.
_FLOAT_FIELDS = (
    "carrier_hz",
    "bandwidth_hz",
    "chirp_duration_s",
    "chirp_period_s",
    "sample_rate_hz",
    "cycle_period_s",
    "element_spacing_wavelengths",
    "adc_full_scale_v",
    "snr_ref_db",
    "ref_range_m",
    "ref_rcs_dbsm",
    "noise_figure_db",
)
_OPTIONAL_FIELDS = ("noise_figure_db",)
#: the integer fields (a whole float in a file is taken as the integer)
INT_FIELDS = ("samples_per_chirp", "chirps_per_cycle", "num_channels", "adc_bits")
_INT_GE = "must be an integer >= {}"
#: Upper bounds of fields that are otherwise only positive: generous physical limits, so
#: that a value such as 1e300 is refused here, not met as an overflow in the simulation
#: (cycle times as int64 ns, noise power, the radar equation).
MAX_CYCLE_PERIOD_S = 3600.0
MAX_FULL_SCALE_V = 1000.0
MAX_REF_RANGE_M = 100_000.0
#: What a file (a scenario's [radar] table) must give for each field.
FIELD_KINDS: dict[str, str] = {
    **{name: "a number" for name in (*_FLOAT_FIELDS, "field_of_view_deg", "array_model_error_db")},
    **{name: "an integer" for name in INT_FIELDS},
    "adc_kind": "a string",
}


@dataclass(frozen=True)
class RadarConfig:
    """FMCW radar with a uniform linear receive array.

    Noise model: thermal noise is set by ``snr_ref_db``, the per-element SNR
    after the range FFT (coherent over the samples of one chirp, with a
    rectangular window) of a point target of ``ref_rcs_dbsm`` at
    ``ref_range_m``; the radar equation scales echo power as
    ``rcs / range**4`` from there. This is equivalent to fixing transmit
    power, antenna gain and noise figure, and is what a simulation needs to
    control; ``noise_figure_db`` is kept for provenance of real captures.

    Field of view: ``field_of_view_deg`` is the half-angle (deg) of the
    azimuth field of view the antenna covers (60 for TI's xWR BOOST/ISK
    boards); None when not known, and then :attr:`azimuth_limit_deg` falls
    back to the array's unambiguous region. Use ``azimuth_limit_deg``, never
    the raw field, for the azimuth span to search.

    Array model error: ``array_model_error_db`` is the relative power (dB, < 0)
    that an uncalibrated array's model errors (per-channel gain and phase
    mismatch, coupling) leak out of every wave's steering vector into the
    other covariance eigenvalues; None for an exact array (the simulator's).
    It is the default of the order rule's floor (``model_error_db`` of the
    pipeline configuration, which overrides it). ``record`` sets -10 for TI
    boards' raw ADC captures (see ``radarcli.capture.devices``).
    """

    carrier_hz: float = 76.5e9
    bandwidth_hz: float = 200e6
    chirp_duration_s: float = 25.6e-6
    chirp_period_s: float = 40e-6
    sample_rate_hz: float = 10e6
    samples_per_chirp: int = 256
    chirps_per_cycle: int = 3
    cycle_period_s: float = 0.05
    num_channels: int = 8
    element_spacing_wavelengths: float = 0.5
    adc_kind: AdcKind = "complex"
    adc_bits: int = 16
    adc_full_scale_v: float = 1.0
    snr_ref_db: float = 30.0
    ref_range_m: float = 30.0
    ref_rcs_dbsm: float = 10.0
    noise_figure_db: float | None = None
    field_of_view_deg: float | None = None
    array_model_error_db: float | None = None

    def __post_init__(self) -> None:
        check_rules(self, "radar config", self._rules())
        if self.element_spacing_wavelengths > 0.5 + 1e-12:
            warnings.warn(
                f"radar config: element_spacing_wavelengths = {self.element_spacing_wavelengths} "
                "> 0.5 gives grating lobes: azimuths beyond "
                f"+-{self.unambiguous_azimuth_deg:.1f} deg alias",
                GratingLobeWarning,
                stacklevel=3,
            )

    def _rules(self) -> list[Rule]:
        """The checks of the fields, in order (a rule may rely on the ones before it)."""
        finite = [
            Rule(name, is_finite_real, "must be a finite number")
            for name in _FLOAT_FIELDS
            if not (name in _OPTIONAL_FIELDS and getattr(self, name) is None)
        ]
        return [
            *finite,
            Rule("carrier_hz", lambda v: v > 0, "must be > 0"),
            Rule("bandwidth_hz", lambda v: v != 0, "must be non-zero"),
            Rule("chirp_duration_s", lambda v: v > 0, "must be > 0"),
            Rule(
                "chirp_period_s",
                lambda v: v >= self.chirp_duration_s,
                f"must be >= chirp_duration_s ({self.chirp_duration_s})",
            ),
            Rule("sample_rate_hz", lambda v: v > 0, "must be > 0"),
            Rule("samples_per_chirp", lambda v: isinstance(v, int) and v >= 2, _INT_GE.format(2)),
            Rule(
                "samples_per_chirp",
                lambda v: v / self.sample_rate_hz <= self.chirp_duration_s * (1 + 1e-9),
                f"sampling {self.samples_per_chirp} samples at {self.sample_rate_hz} Hz takes "
                f"longer than chirp_duration_s = {self.chirp_duration_s}",
            ),
            Rule("chirps_per_cycle", lambda v: isinstance(v, int) and v >= 1, _INT_GE.format(1)),
            Rule(
                "cycle_period_s",
                lambda v: v <= MAX_CYCLE_PERIOD_S,
                f"must be <= {MAX_CYCLE_PERIOD_S:g} s (a radar cycle is milliseconds)",
            ),
            Rule(
                "cycle_period_s",
                lambda v: v >= self.chirps_per_cycle * self.chirp_period_s,
                lambda: (
                    "must be >= chirps_per_cycle * chirp_period_s "
                    f"({self.chirps_per_cycle * self.chirp_period_s:g})"
                ),
            ),
            Rule("num_channels", lambda v: isinstance(v, int) and v >= 2, _INT_GE.format(2)),
            Rule("element_spacing_wavelengths", lambda v: v > 0, "must be > 0"),
            Rule(
                "adc_kind", lambda v: v in get_args(AdcKind), f"must be one of {get_args(AdcKind)}"
            ),
            Rule(
                "adc_bits",
                lambda v: isinstance(v, int) and 0 <= v <= 32,
                "must be an integer in 0..32 (0 = float samples, no quantization)",
            ),
            Rule(
                "adc_full_scale_v",
                lambda v: 0 < v <= MAX_FULL_SCALE_V,
                f"must be in (0, {MAX_FULL_SCALE_V:g}] V",
            ),
            Rule(
                "ref_range_m",
                lambda v: 0 < v <= MAX_REF_RANGE_M,
                f"must be in (0, {MAX_REF_RANGE_M:g}] m",
            ),
            Rule(
                "snr_ref_db",
                lambda v: math.isfinite(v) and -200 <= v <= 300,
                "must be a finite number of dB in -200..300",
            ),
            Rule(
                "field_of_view_deg",
                lambda v: v is None or (is_real(v) and 0 < v <= 90),
                "must be a number of degrees, 0 < field_of_view_deg <= 90 (half-angle), or None "
                "(the array's unambiguous region)",
            ),
            Rule(
                "array_model_error_db",
                lambda v: v is None or (is_real(v) and -100 < v < 0),
                "must be a number of dB, -100 < array_model_error_db < 0, or None "
                "(an exact, calibrated array)",
            ),
        ]

    # ---- derived values -------------------------------------------------
    @property
    def wavelength_m(self) -> float:
        return SPEED_OF_LIGHT_MPS / self.carrier_hz

    @property
    def slope_hz_per_s(self) -> float:
        return self.bandwidth_hz / self.chirp_duration_s

    @property
    def sampled_bandwidth_hz(self) -> float:
        """Sweep bandwidth covered while the ADC samples (sets the range bin size)."""
        return abs(self.slope_hz_per_s) * self.samples_per_chirp / self.sample_rate_hz

    @property
    def range_resolution_m(self) -> float:
        """Range bin spacing c / (2 B_sampled)."""
        return SPEED_OF_LIGHT_MPS / (2.0 * self.sampled_bandwidth_hz)

    @property
    def num_range_bins(self) -> int:
        """Bins after the range FFT: S for complex ADC, S // 2 (one-sided) for real."""
        return self.samples_per_chirp if self.adc_kind == "complex" else self.samples_per_chirp // 2

    @property
    def max_beat_hz(self) -> float:
        """Highest unambiguous beat frequency: fs (complex) or fs / 2 (real)."""
        return self.sample_rate_hz if self.adc_kind == "complex" else self.sample_rate_hz / 2

    @property
    def max_range_m(self) -> float:
        return self.num_range_bins * self.range_resolution_m

    @property
    def max_velocity_mps(self) -> float:
        """Maximum unambiguous radial velocity lambda / (4 T_chirp)."""
        return self.wavelength_m / (4.0 * self.chirp_period_s)

    @property
    def unambiguous_azimuth_deg(self) -> float:
        """Largest |azimuth| free of grating lobes, asin(1 / (2 d)) (90 for d <= lambda/2)."""
        x = 1.0 / (2.0 * self.element_spacing_wavelengths)
        return 90.0 if x >= 1 else math.degrees(math.asin(x))

    @property
    def azimuth_limit_deg(self) -> float:
        """Half-angle of the azimuth span to search, deg: ``field_of_view_deg`` when set,
        else :attr:`unambiguous_azimuth_deg` (never None)."""
        if self.field_of_view_deg is None:
            return self.unambiguous_azimuth_deg
        return float(self.field_of_view_deg)

    def beat_hz(self, range_m: float) -> float:
        """Beat frequency of a static target at ``range_m``."""
        return 2.0 * range_m * abs(self.slope_hz_per_s) / SPEED_OF_LIGHT_MPS

    def derived(self) -> dict[str, float]:
        return {
            "wavelength_m": self.wavelength_m,
            "slope_hz_per_s": self.slope_hz_per_s,
            "range_resolution_m": self.range_resolution_m,
            "num_range_bins": self.num_range_bins,
            "max_range_m": self.max_range_m,
            "max_velocity_mps": self.max_velocity_mps,
            "unambiguous_azimuth_deg": self.unambiguous_azimuth_deg,
            "azimuth_limit_deg": self.azimuth_limit_deg,
        }

    # ---- (de)serialization ---------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "radar config") -> RadarConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ConfigError(
                f"{source}: unknown field {unknown[0]!r} (known: {', '.join(sorted(names))})"
            )
        kwargs = dict(data)
        for name in INT_FIELDS:
            if isinstance(kwargs.get(name), float) and kwargs[name].is_integer():
                kwargs[name] = int(kwargs[name])
        try:
            return cls(**kwargs)
        except ConfigError as err:
            raise ConfigError(f"{source}: {err.reason or err}") from None
        except TypeError as err:
            raise ConfigError(f"{source}: {err}") from None


class GratingLobeWarning(UserWarning):
    """Element spacing above half a wavelength: the array has grating lobes."""
