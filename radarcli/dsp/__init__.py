"""Pure numerical functions: ndarray in, ndarray out. No file I/O, no click, no printing.

The DSP facade of radarcli, in the order of the paper's processing chain:

- range processing: :func:`range_fft` ``(N, K, S) -> (N, K, bins)`` (or a block of
  cycles ``(B, N, K, S)``) and :func:`range_axis_m`;
- covariance of every range bin at once: :func:`snapshots` ``-> (bins, K, N)``,
  :func:`sample_covariance` (eq. 5) ``-> (bins, K, K)`` complex, the unitary
  transform :func:`unitary_matrix`, :func:`unitary_covariance` and
  :func:`unitary_sample_covariance` (eq. 19-22) ``-> (bins, K, K)`` real,
  :func:`forward_backward`, :func:`spatial_smoothing`;
- time averaging (eq. 23) with explicit state: :func:`time_average` (``state=None``
  starts or resets) and :func:`time_average_block` over consecutive cycles
  (optionally with the normalized warm-up of :func:`warmup_alpha`), :func:`should_reset`,
  :func:`effective_snapshots`;
- direction finding: :func:`steering_matrix`, :class:`DoaPlan` (BF, Capon,
  MUSIC spectra over an azimuth grid, batched over bins, with off-grid peaks),
  the grid-free :func:`esprit` (unitary ESPRIT, real-valued) and :func:`root_music`,
  :func:`estimate_num_sources` (MDL/AIC);
- detection in range x azimuth (:mod:`radarcli.dsp.detection`: beam maps, their
  time average, CFAR thresholds from the looks; :mod:`radarcli.dsp.detection_theory`:
  the ideal detector's exact Pd), radial velocity (:mod:`radarcli.dsp.doppler`) and
  one target per object (:mod:`radarcli.dsp.cluster`), used by the pipeline's stages
  :mod:`radarcli.detector` and :mod:`radarcli.velocity`;
- the physical limit: :func:`crb_stochastic_deg`;
- option: signal-subspace tracking :func:`track_subspace` (warm-started orthogonal
  iteration, explicit state) passed to the plan as ``subspace=`` instead of ``eigh``.

Single precision in gives single precision out throughout. Bad arguments raise
:class:`radarcli.errors.DspError` (a ``ValueError``) naming the argument and value.
"""

from radarcli.dsp.averaging import (
    effective_snapshots,
    should_reset,
    time_average,
    time_average_block,
    warmup_alpha,
)
from radarcli.dsp.covariance import (
    forward_backward,
    sample_covariance,
    snapshots,
    spatial_smoothing,
    unitary_covariance,
    unitary_cube_covariance,
    unitary_matrix,
    unitary_sample_covariance,
)
from radarcli.dsp.crb import crb_stochastic_deg
from radarcli.dsp.doa import DoaPlan, Method
from radarcli.dsp.gridfree import esprit, root_music
from radarcli.dsp.order import OrderRule, estimate_num_sources, estimate_num_sources_partial
from radarcli.dsp.rangefft import range_axis_m, range_fft
from radarcli.dsp.steering import electrical_angle_rad, steering_matrix
from radarcli.dsp.tracking import subspace_angle_deg, track_subspace
from radarcli.options import GridFreeMethod

__all__ = [
    "DoaPlan",
    "GridFreeMethod",
    "Method",
    "OrderRule",
    "crb_stochastic_deg",
    "effective_snapshots",
    "electrical_angle_rad",
    "esprit",
    "estimate_num_sources",
    "estimate_num_sources_partial",
    "forward_backward",
    "range_axis_m",
    "range_fft",
    "root_music",
    "sample_covariance",
    "should_reset",
    "snapshots",
    "spatial_smoothing",
    "steering_matrix",
    "subspace_angle_deg",
    "time_average",
    "time_average_block",
    "track_subspace",
    "unitary_covariance",
    "unitary_cube_covariance",
    "unitary_matrix",
    "unitary_sample_covariance",
    "warmup_alpha",
]
