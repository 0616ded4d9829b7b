"""CRC: the table generator checked as a function, against bit-by-bit long division.

The CRC-8 table is built once at import (``fgds_fmu.hil.wire.crc._crc8_table``), so no test
of ``crc8_sae_j1850`` executes the generator; here it is called directly, for the
protocol's polynomial and for two others, so that a generator right only for 0x1D (or
only for the bytes the other tests happen to send) cannot pass.
"""
import pytest

from fgds_fmu.hil.wire import crc


def _register_after_one_byte(poly: int, byte: int) -> int:
    """MSB-first CRC-8 register after shifting ``byte`` through it from zero."""
    reg = byte
    for _ in range(8):
        reg = ((reg << 1) ^ poly) & 0xFF if reg & 0x80 else (reg << 1) & 0xFF
    return reg


@pytest.mark.parametrize("poly", [crc.CRC8_POLY, 0x07, 0x9B])
def test_crc8_table_is_the_long_division_of_every_byte(poly):
    table = crc._crc8_table(poly)
    assert isinstance(table, bytes) and len(table) == 256
    assert list(table) == [_register_after_one_byte(poly, b) for b in range(256)]


def test_crc8_table_in_use_is_the_protocol_polynomial():
    assert crc._CRC8_TABLE == crc._crc8_table(0x1D)


def test_a_table_for_another_polynomial_gives_its_catalogued_check_value():
    """CRC-8/SMBUS (poly 0x07, init 0, no reflection, no final XOR): check value 0xF4."""
    table = crc._crc8_table(0x07)
    reg = 0
    for byte in b"123456789":
        reg = table[reg ^ byte]
    assert reg == 0xF4
