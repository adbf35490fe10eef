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
import numbers
import warnings
from dataclasses import dataclass
from typing import Any, Literal, get_args

from radarcli.errors import ConfigError

SPEED_OF_LIGHT_MPS = 299_792_458.0
BOLTZMANN_J_PER_K = 1.380649e-23

AdcKind = Literal["complex", "real"]


def _require(cond: bool, field: str, value: Any, limit: str) -> None:
    if not cond:
        raise ConfigError(f"radar config: {field} = {value!r} is invalid: {limit}")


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


def _is_finite_real(value: Any) -> bool:
    """A finite int or float (numpy scalars too), not a bool."""
    return (
        isinstance(value, numbers.Real)
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )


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

    def __post_init__(self) -> None:
        for name in _FLOAT_FIELDS:
            value = getattr(self, name)
            if value is None and name in _OPTIONAL_FIELDS:
                continue
            _require(_is_finite_real(value), name, value, "must be a finite number")
        _require(self.carrier_hz > 0, "carrier_hz", self.carrier_hz, "must be > 0")
        _require(self.bandwidth_hz != 0, "bandwidth_hz", self.bandwidth_hz, "must be non-zero")
        _require(
            self.chirp_duration_s > 0, "chirp_duration_s", self.chirp_duration_s, "must be > 0"
        )
        _require(
            self.chirp_period_s >= self.chirp_duration_s,
            "chirp_period_s",
            self.chirp_period_s,
            f"must be >= chirp_duration_s ({self.chirp_duration_s})",
        )
        _require(self.sample_rate_hz > 0, "sample_rate_hz", self.sample_rate_hz, "must be > 0")
        _require(
            isinstance(self.samples_per_chirp, int) and self.samples_per_chirp >= 2,
            "samples_per_chirp",
            self.samples_per_chirp,
            "must be an integer >= 2",
        )
        _require(
            self.samples_per_chirp / self.sample_rate_hz <= self.chirp_duration_s * (1 + 1e-9),
            "samples_per_chirp",
            self.samples_per_chirp,
            f"sampling {self.samples_per_chirp} samples at {self.sample_rate_hz} Hz takes longer "
            f"than chirp_duration_s = {self.chirp_duration_s}",
        )
        _require(
            isinstance(self.chirps_per_cycle, int) and self.chirps_per_cycle >= 1,
            "chirps_per_cycle",
            self.chirps_per_cycle,
            "must be an integer >= 1",
        )
        _require(
            self.cycle_period_s >= self.chirps_per_cycle * self.chirp_period_s,
            "cycle_period_s",
            self.cycle_period_s,
            f"must be >= chirps_per_cycle * chirp_period_s "
            f"({self.chirps_per_cycle * self.chirp_period_s:g})",
        )
        _require(
            isinstance(self.num_channels, int) and self.num_channels >= 2,
            "num_channels",
            self.num_channels,
            "must be an integer >= 2",
        )
        _require(
            self.element_spacing_wavelengths > 0,
            "element_spacing_wavelengths",
            self.element_spacing_wavelengths,
            "must be > 0",
        )
        _require(
            self.adc_kind in get_args(AdcKind),
            "adc_kind",
            self.adc_kind,
            f"must be one of {get_args(AdcKind)}",
        )
        _require(
            isinstance(self.adc_bits, int) and 0 <= self.adc_bits <= 32,
            "adc_bits",
            self.adc_bits,
            "must be an integer in 0..32 (0 = float samples, no quantization)",
        )
        _require(
            self.adc_full_scale_v > 0, "adc_full_scale_v", self.adc_full_scale_v, "must be > 0"
        )
        _require(self.ref_range_m > 0, "ref_range_m", self.ref_range_m, "must be > 0")
        _require(
            math.isfinite(self.snr_ref_db) and -200 <= self.snr_ref_db <= 300,
            "snr_ref_db",
            self.snr_ref_db,
            "must be a finite number of dB in -200..300",
        )
        fov = self.field_of_view_deg
        _require(
            fov is None
            or (isinstance(fov, int | float) and not isinstance(fov, bool) and 0 < fov <= 90),
            "field_of_view_deg",
            fov,
            "must be a number of degrees, 0 < field_of_view_deg <= 90 (half-angle), or None "
            "(the array's unambiguous region)",
        )
        if self.element_spacing_wavelengths > 0.5 + 1e-12:
            warnings.warn(
                f"radar config: element_spacing_wavelengths = {self.element_spacing_wavelengths} "
                "> 0.5 gives grating lobes: azimuths beyond "
                f"+-{self.unambiguous_azimuth_deg:.1f} deg alias",
                GratingLobeWarning,
                stacklevel=3,
            )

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
        for f in dataclasses.fields(cls):
            if f.name in kwargs and f.type in ("int",) and isinstance(kwargs[f.name], float):
                if kwargs[f.name].is_integer():
                    kwargs[f.name] = int(kwargs[f.name])
        try:
            return cls(**kwargs)
        except ConfigError as err:
            raise ConfigError(f"{source}: {err}".replace("radar config: ", "")) from None
        except TypeError as err:
            raise ConfigError(f"{source}: {err}") from None


class GratingLobeWarning(UserWarning):
    """Element spacing above half a wavelength: the array has grating lobes."""
