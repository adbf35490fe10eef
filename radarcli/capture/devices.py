"""TI mmWave device families: LVDS lane layout, antenna positions and the virtual array.

Positions are in half wavelengths (at the design frequency of the evaluation
board) on TI's "virtual antenna index" axis; elevation indices increase upward.
TI's own processing (mmWave SDK demo: azimuth FFT over the virtual antennas in
this order, ``x = range * Wx`` with x to the right) fixes the direction of that
axis: it increases to the LEFT as seen from behind the radar looking along
boresight (to the right when looking at the antenna face), so TX1/RX1 is the
rightmost element. That is radarcli's order (radar.py: channel 0 rightmost,
index growing to the left, +y), so the azimuth channels are stored in
increasing TI index: for the standard boards TI's own virtual order
TX1 RX1..RX4, TX3 RX1..RX4. The evidence is in docs/record.md; ``--mirror``
(:meth:`VirtualArray.mirrored`) reverses the order for a board mounted upside
down or a layout that differs.

A virtual element of transmitter ``t`` and receiver ``r`` sits at
``tx_position[t] + rx_position[r]``. Elements off the azimuth row (elevation
index != 0, for example TX2 of the xWR14xx/xWR18xx/IWR6843 boards, which sits
half a wavelength higher) are not part of the uniform linear array that
:class:`radarcli.radar.RadarConfig` describes and are dropped; which ones is
reported in :class:`VirtualArray`.
"""

from __future__ import annotations

import dataclasses
import itertools
import re
from dataclasses import dataclass
from typing import Literal, get_args

from radarcli.checks import invalid
from radarcli.errors import CaptureError

Lanes = Literal[2, 4]


@dataclass(frozen=True)
class DeviceFamily:
    """One TI device family and its evaluation-board antenna layout.

    Attributes
    ----------
    name : str
        Lower-case family name used on the command line (``xwr18xx``, ...).
    lanes : {2, 4}
        LVDS lanes, which set the raw data layout (see :mod:`radarcli.capture.dca1000`).
    tx_positions, rx_positions : tuple of (int, int)
        ``(azimuth_index, elevation_index)`` of TX1..TXn and RX1..RX4, in half wavelengths.
    board : str
        The evaluation board whose layout this is.
    azimuth_fov_deg : float
        Half-angle (deg) of the board antenna's documented azimuth field of
        view: TI documents about +-60 deg for its xWR BOOST and IWR6843ISK
        antennas; written into ``RadarConfig.field_of_view_deg``.
    array_model_error_db : float
        Model-error leak of the raw virtual array (dB), written into
        ``RadarConfig.array_model_error_db``: the default floor of the
        pipeline's order rule. A raw ADC capture comes before the per-board
        gain and phase compensation of every virtual channel that TI's mmWave
        SDK applies on the device (the ``compRangeBiasAndRxChanPhase`` command
        of its .cfg files, measured per board against a reflector at boresight),
        so its array is uncalibrated. Measured on the public OpenRadar frame
        (2 TX x 4 RX, ``../shared/data/openradar-frames``): the one strong
        reflector at range bin 107 puts its second unitary-domain eigenvalue
        15.5 dB below the first; -10 dB leaves 5 dB of margin for the leaks of
        a few waves adding up (10 log10(3) = 4.8 dB) and for the spread of the
        sample eigenvalues. One frame of one board: an estimate, not TI's figure.
    """

    name: str
    lanes: Lanes
    tx_positions: tuple[tuple[int, int], ...]
    rx_positions: tuple[tuple[int, int], ...]
    board: str
    azimuth_fov_deg: float = 60.0
    array_model_error_db: float = -10.0

    def __post_init__(self) -> None:
        if self.lanes not in get_args(Lanes):
            raise invalid(
                CaptureError, f"device {self.name}", "lanes", self.lanes, "must be 2 or 4"
            )
        if not self.tx_positions or not self.rx_positions:
            raise CaptureError(f"device {self.name}: needs at least one TX and one RX position")


_RX4 = ((0, 0), (1, 0), (2, 0), (3, 0))
_TX3_ELEVATED = ((0, 0), (2, 1), (4, 0))  # TX1, TX2 (lambda/2 up), TX3
_TX2 = ((0, 0), (4, 0))

DEVICES: dict[str, DeviceFamily] = {
    d.name: d
    for d in (
        DeviceFamily("xwr12xx", 4, _TX3_ELEVATED, _RX4, "AWR1243BOOST"),
        DeviceFamily("xwr14xx", 4, _TX3_ELEVATED, _RX4, "IWR1443BOOST / AWR1443BOOST"),
        DeviceFamily("awr2243", 4, _TX3_ELEVATED, _RX4, "AWR2243BOOST"),
        DeviceFamily("xwr16xx", 2, _TX2, _RX4, "IWR1642BOOST / AWR1642BOOST"),
        DeviceFamily("xwr18xx", 2, _TX3_ELEVATED, _RX4, "IWR1843BOOST / AWR1843BOOST"),
        DeviceFamily("iwr6843", 2, _TX3_ELEVATED, _RX4, "IWR6843ISK (not the AOP variant)"),
    )
}

_ALIASES = {
    "awr1243": "xwr12xx",
    "iwr1443": "xwr14xx",
    "awr1443": "xwr14xx",
    "iwr1642": "xwr16xx",
    "awr1642": "xwr16xx",
    "iwr1843": "xwr18xx",
    "awr1843": "xwr18xx",
    "xwr68xx": "iwr6843",
    "iwr6843isk": "iwr6843",
    "awr6843": "iwr6843",
}


def get_device(name: str, *, source: str = "--device") -> DeviceFamily:
    """Look up a device family by name, case-insensitively (``xWR18xx``, ``IWR1843``, ...).

    Raises
    ------
    CaptureError
        Unknown name; the message lists the known families.
    """
    key = re.sub(r"[\s_-]", "", name.strip().lower())
    key = _ALIASES.get(key, key)
    if key not in DEVICES:
        raise CaptureError(
            f"{source}: unknown device family {name!r} (known: {', '.join(sorted(DEVICES))})"
        )
    return DEVICES[key]


@dataclass(frozen=True)
class VirtualArray:
    """Which raw (chirp-in-loop, RX) pair feeds each stored channel.

    Attributes
    ----------
    channels : tuple of (int, int)
        For stored channel ``k`` (0 = rightmost): ``(chirp_in_loop, rx_slot)``, where
        ``rx_slot`` counts the enabled receivers in data order.
    labels : tuple of str
        ``"TX1/RX1"`` style label of each stored channel.
    dropped : tuple of str
        Labels of virtual elements not on the azimuth row (elevation) or duplicated.
    spacing_half_wavelengths : int
        Spacing of the stored uniform linear array, in half wavelengths.
    """

    channels: tuple[tuple[int, int], ...]
    labels: tuple[str, ...]
    dropped: tuple[str, ...]
    spacing_half_wavelengths: int

    def mirrored(self) -> VirtualArray:
        """The same array with the stored channel order reversed (``--mirror``)."""
        return dataclasses.replace(self, channels=self.channels[::-1], labels=self.labels[::-1])

    @property
    def num_channels(self) -> int:
        return len(self.channels)

    @property
    def element_spacing_wavelengths(self) -> float:
        return 0.5 * self.spacing_half_wavelengths


def virtual_array(
    device: DeviceFamily, chirp_tx: tuple[int, ...], rx_indices: tuple[int, ...], *, source: str
) -> VirtualArray:
    """Build the azimuth uniform linear array from the TDM-MIMO chirp order.

    Parameters
    ----------
    device : DeviceFamily
    chirp_tx : tuple of int
        0-based transmitter of each chirp in one loop (``chirpStart..chirpEnd``).
    rx_indices : tuple of int
        0-based enabled receivers, ascending (the order they appear in the data).
    source : str
        File name used in error messages.

    Raises
    ------
    CaptureError
        A transmitter or receiver the device does not have, or an azimuth row
        that is not a uniform linear array of at least two elements.
    """
    for tx in chirp_tx:
        if not 0 <= tx < len(device.tx_positions):
            raise CaptureError(
                f"{source}: chirp uses TX{tx + 1}, but {device.name} has "
                f"{len(device.tx_positions)} transmitters"
            )
    for rx in rx_indices:
        if not 0 <= rx < len(device.rx_positions):
            raise CaptureError(
                f"{source}: RX{rx + 1} enabled, but {device.name} has "
                f"{len(device.rx_positions)} receivers"
            )
    row: dict[int, tuple[int, int, str]] = {}
    dropped: list[str] = []
    for c, tx in enumerate(chirp_tx):
        for slot, rx in enumerate(rx_indices):
            label = f"TX{tx + 1}/RX{rx + 1}"
            az = device.tx_positions[tx][0] + device.rx_positions[rx][0]
            el = device.tx_positions[tx][1] + device.rx_positions[rx][1]
            if el != 0 or az in row:
                dropped.append(label)
                continue
            row[az] = (c, slot, label)
    positions = sorted(row)
    if len(positions) < 2:
        raise CaptureError(
            f"{source}: {device.name} with TX {[t + 1 for t in chirp_tx]} and RX "
            f"{[r + 1 for r in rx_indices]} gives {len(positions)} azimuth element(s); need >= 2"
        )
    steps = {b - a for a, b in itertools.pairwise(positions)}
    if len(steps) != 1:
        raise CaptureError(
            f"{source}: virtual azimuth positions {positions} (half wavelengths) of {device.name} "
            "are not a uniform linear array; enable contiguous receivers"
        )
    return VirtualArray(
        channels=tuple((row[p][0], row[p][1]) for p in positions),
        labels=tuple(row[p][2] for p in positions),
        dropped=tuple(dropped),
        spacing_half_wavelengths=steps.pop(),
    )
