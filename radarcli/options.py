"""The option sets of radarcli, each one ``Literal`` defined once (no imports: light).

The DSP functions, the pipeline configuration and the CLI's ``click.Choice`` lists all
take these (``typing.get_args`` gives the values), so a new option is added in one place.
"""

from __future__ import annotations

from typing import Literal

#: Complex (I/Q) or real ADC samples (:class:`radarcli.radar.RadarConfig`, the range FFT).
AdcKind = Literal["complex", "real"]
#: Spectra on an azimuth grid (:mod:`radarcli.dsp.doa`).
SpectrumMethod = Literal["bf", "capon", "music"]
#: Grid-free directions (:mod:`radarcli.dsp.gridfree`).
GridFreeMethod = Literal["esprit", "root-music"]
#: A pipeline's DOA method: a spectrum, or grid-free targets on the MUSIC image.
Method = Literal[SpectrumMethod, GridFreeMethod]
#: The DOA estimator of the snapshot and SNR studies (``compare --study --method``).
StudyMethod = Literal["music", GridFreeMethod]
#: The rule for the number of waves L per range bin (:mod:`radarcli.dsp.order`).
OrderRule = Literal["mdl", "aic"]
#: How the time average (eq. 23) starts after a (re)start: the first cycle's covariance
#: standing in for the past, or the steady-state window normalized by the weight present.
Warmup = Literal["first-cycle", "normalized"]
#: CFAR noise estimate: cell averaging or ordered statistic (:mod:`radarcli.dsp.detection`).
CfarKind = Literal["ca", "os"]
#: The kinds of ``radarcli process`` output.
OutputKind = Literal["h5", "mcap"]
#: Figure file formats (:mod:`radarcli.figures`).
FigureFormat = Literal["png", "svg", "pdf"]
