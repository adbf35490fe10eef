"""Device families and the virtual array order."""

from __future__ import annotations

import pytest

from radarcli.capture.devices import DEVICES, get_device, virtual_array
from radarcli.errors import CaptureError


def test_names_aliases_and_platform_spellings() -> None:
    assert get_device("xWR18xx").name == "xwr18xx"
    assert get_device("IWR1843").name == "xwr18xx"
    assert get_device("xWR68xx").name == "iwr6843"
    assert get_device("AWR2243").lanes == 4
    assert get_device("xwr16xx").lanes == 2
    with pytest.raises(CaptureError, match=r"--device: unknown device family 'xwr99xx'"):
        get_device("xwr99xx")


def test_three_tx_boards_keep_the_azimuth_row_and_drop_tx2() -> None:
    # SDK 3-D chirp order: TX1, TX3, TX2 (TX2 elevated by lambda/2)
    arr = virtual_array(DEVICES["xwr18xx"], (0, 2, 1), (0, 1, 2, 3), source="t")
    assert arr.num_channels == 8
    assert arr.channels == tuple((c, r) for c in (0, 1) for r in range(4))
    assert arr.dropped == ("TX2/RX1", "TX2/RX2", "TX2/RX3", "TX2/RX4")
    assert arr.element_spacing_wavelengths == 0.5


def test_chirp_order_does_not_change_the_array_order() -> None:
    # TX2 first in the loop: channels still go right (TX1) to left (TX2)
    arr = virtual_array(DEVICES["xwr16xx"], (1, 0), (0, 1, 2, 3), source="t")
    assert arr.labels == tuple(f"TX{t}/RX{r}" for t in (1, 2) for r in (1, 2, 3, 4))
    assert arr.channels[0] == (1, 0) and arr.channels[4] == (0, 0)


def test_receiver_subsets() -> None:
    arr = virtual_array(DEVICES["xwr16xx"], (0,), (0, 1), source="t")
    assert arr.labels == ("TX1/RX1", "TX1/RX2")
    with pytest.raises(CaptureError, match=r"not a uniform linear array"):
        virtual_array(DEVICES["xwr16xx"], (0,), (0, 1, 3), source="radar.cfg")
    with pytest.raises(CaptureError, match=r"gives 0 azimuth element"):
        virtual_array(DEVICES["xwr18xx"], (1,), (0, 1, 2, 3), source="radar.cfg")
    with pytest.raises(CaptureError, match=r"TX3, but xwr16xx has 2 transmitters"):
        virtual_array(DEVICES["xwr16xx"], (2,), (0, 1), source="radar.cfg")


def test_mirrored_reverses_channels_and_labels() -> None:
    arr = virtual_array(DEVICES["xwr18xx"], (0, 2), (0, 1, 2, 3), source="t")
    assert arr.labels[0] == "TX1/RX1"  # channel 0: the rightmost element (radar.py)
    mir = arr.mirrored()
    assert mir.labels == arr.labels[::-1] and mir.channels == arr.channels[::-1]
    assert mir.labels[0] == "TX3/RX4"
    assert mir.dropped == arr.dropped
    assert mir.spacing_half_wavelengths == arr.spacing_half_wavelengths


def test_every_ti_board_documents_a_60_degree_azimuth_field_of_view() -> None:
    # xWR1x43/1642/1843/2243 BOOST and IWR6843ISK antennas: about +-60 deg azimuth
    assert {name: d.azimuth_fov_deg for name, d in DEVICES.items()} == dict.fromkeys(DEVICES, 60.0)
