"""Shared fixtures of the HIL tests: loaded contract files, channels, reference CRCs.

The reference CRCs are bit-by-bit long divisions written from the definitions, so that
the table-driven implementations under test are checked against something independent.
They are handed out as a fixture (``ref``) rather than imported, because other test
folders may have a ``conftest`` module of their own.
"""
from __future__ import annotations

import itertools
from types import SimpleNamespace

import cantools
import pytest

from fgds_fmu.hil import INTERFACES_DIR
from fgds_fmu.hil.wire.can_codec import QlaCanCodec
from fgds_fmu.hil.wire.eth_codec import EthLayout, QlaEthCodec
from fgds_fmu.hil.io_config import load_io_config

PSM1_BOARD = 6     # sawRobotIO1394-PSM1-28007.json: PSM1 board IDs 6 and 7; joints 1-3 are on board 6


def crc8_bitwise(data: bytes) -> int:
    """CRC-8/SAE-J1850: poly 0x1D, init 0xFF, MSB first, final XOR 0xFF."""
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def crc32_msb_first(data: bytes) -> int:
    """CRC-32 poly 0x04C11DB7, MSB first, init and final XOR 0xFFFFFFFF (IEEE 1394)."""
    crc = 0xFFFFFFFF
    for byte in data:
        crc ^= byte << 24
        for _ in range(8):
            crc = ((crc << 1) ^ 0x04C11DB7) if crc & 0x80000000 else (crc << 1)
            crc &= 0xFFFFFFFF
    return crc ^ 0xFFFFFFFF


def frame_crc(arbitration_id: int, payload7: bytes) -> int:
    """The protocol's CRC of a CAN frame: 11-bit ID as 2 bytes big-endian, then bytes 0-6."""
    return crc8_bitwise(arbitration_id.to_bytes(2, "big") + payload7)


_channel_numbers = itertools.count()


@pytest.fixture(scope="session")
def ref():
    """Independent reference implementations for the tests."""
    return SimpleNamespace(crc8=crc8_bitwise, crc32=crc32_msb_first, frame_crc=frame_crc)


@pytest.fixture
def virtual_channel(request) -> str:
    """A python-can virtual channel name no other test uses."""
    return f"hil-{request.node.name}-{next(_channel_numbers)}"


@pytest.fixture(scope="session")
def dbc():
    return cantools.database.load_file(INTERFACES_DIR / "qla_can.dbc", strict=True)


@pytest.fixture(scope="session")
def io_config():
    return load_io_config()


@pytest.fixture(scope="session")
def eth_layout():
    return EthLayout.load()


@pytest.fixture
def can_codec():
    return QlaCanCodec(PSM1_BOARD)


@pytest.fixture
def eth_codec(eth_layout):
    return QlaEthCodec(PSM1_BOARD, layout=eth_layout)


@pytest.fixture
def rig(virtual_channel):
    """``rig(**amplifier_options)``: a :class:`can_rig.CanRig` on its own virtual channel,
    closed after the test."""
    from can_rig import CanRig

    made = []

    def make(**kwargs):
        r = CanRig(f"{virtual_channel}-{len(made)}", **kwargs)
        made.append(r)
        return r

    yield make
    for r in made:
        r.close()
