"""The two checksums of the HIL protocol.

* CRC-8/SAE-J1850 protects every CAN frame: polynomial 0x1D, init 0xFF, no reflection,
  final XOR 0xFF; check value ``crc8_sae_j1850(b"123456789") == 0x4B``. It is the CRC of
  AUTOSAR E2E profile 1 (AUTOSAR_PRS_E2EProtocol; ``docs/design.md``).
* The IEEE-1394 CRC-32 protects the FireWire packets carried in UDP. The dVRK library
  computes it as a standard reflected CRC-32 over *bit-reversed* bytes, bit-reverses the
  32-bit result and stores it byte-swapped, i.e. big-endian on the wire like every other
  quadlet (jhu-cisst/mechatronics-software ``EthBasePort.cpp``, ``make_qread_packet``). That equals the
  MSB-first CRC-32 with polynomial 0x04C11DB7, init and final XOR 0xFFFFFFFF
  (catalogued as CRC-32/BZIP2, check value 0xFC891918) -- derived, and tested.
"""
from __future__ import annotations

import zlib

CRC8_POLY = 0x1D
CRC8_INIT = 0xFF
CRC8_XOROUT = 0xFF


def _crc8_table(poly: int) -> bytes:
    table = bytearray(256)
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ poly) if crc & 0x80 else (crc << 1)
            crc &= 0xFF
        table[byte] = crc
    return bytes(table)


# bytes indexing returns an int and is the fastest table lookup available in pure Python.
_CRC8_TABLE = _crc8_table(CRC8_POLY)


def crc8_update(state: int, data: bytes | bytearray | memoryview) -> int:
    """Feed ``data`` into a running CRC-8/SAE-J1850 register (no final XOR).

    Lets the CAN codec precompute the register after the two ID bytes once per ID.
    """
    table = _CRC8_TABLE
    for byte in data:
        state = table[state ^ byte]
    return state


def crc8_update7(state: int, data: bytes | bytearray, table: bytes = _CRC8_TABLE) -> int:
    """:func:`crc8_update` over the first 7 bytes of ``data`` (the covered bytes of a CAN
    frame), unrolled: no loop, one expression (IndexError if ``data`` is shorter)."""
    return table[table[table[table[table[table[table[
        state ^ data[0]] ^ data[1]] ^ data[2]] ^ data[3]] ^ data[4]] ^ data[5]] ^ data[6]]


def crc8_sae_j1850(data: bytes | bytearray | memoryview) -> int:
    """CRC-8/SAE-J1850 of ``data``."""
    return crc8_update(CRC8_INIT, data) ^ CRC8_XOROUT


# Table that reverses the bit order inside each byte, for bytes.translate().
_BIT_REVERSE = bytes(int(f"{b:08b}"[::-1], 2) for b in range(256))


def _bit_reverse32(value: int) -> int:
    # Reversing the bits of a 32-bit word = reversing its byte order and the bits of each byte.
    return int.from_bytes(value.to_bytes(4, "little").translate(_BIT_REVERSE), "big")


def crc32_1394(data: bytes | bytearray | memoryview) -> int:
    """IEEE-1394 CRC-32 of ``data`` as the quadlet value to store big-endian in the packet."""
    reflected = zlib.crc32(bytes(data).translate(_BIT_REVERSE))
    return _bit_reverse32(reflected)
