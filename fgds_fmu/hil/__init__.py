"""Hardware-in-the-loop plumbing for a dVRK-like QLA amplifier protocol over CAN and UDP.

Modules (one concern each; SI units inside, counts and bits only at the wire):

* :mod:`.crc`        CRC-8/SAE-J1850 (CAN frames) and the IEEE-1394 CRC-32 (UDP packets).
* :mod:`.io_config`  ``interfaces/psm_io.json``: effort <-> current <-> DAC bits, encoder,
                     pot and current-ADC conversions, 24-bit encoder unwrapping.
* :mod:`.can_codec`  fast codec of the frames described by ``interfaces/qla_can.dbc``.
* :mod:`.eth_codec`  codec of the FireWire-over-UDP packets described by
                     ``interfaces/qla_ethernet.json`` / ``.md``.
* :mod:`.sequence`   rolling sequence counters: new / duplicate / stale / lost.
* :mod:`.transport`  ``Transport`` interface, ``CanTransport`` (python-can) and ``UdpTransport``.
* :mod:`.faults`     ``FaultInjector``: seeded drop / delay / duplicate / reorder / corrupt /
                     blackout around any transport.
* :mod:`.frame_log`  CAN frame logging to candump ``.log`` (default), ``.asc`` or ``.blf``.

Nothing is imported here so that ``import fgds_fmu.hil.crc`` stays cheap.
"""
from pathlib import Path

#: Folder of the wire-contract files (DBC, Ethernet layout, IO configuration). It sits at the
#: repository root, next to the package, so this path holds for a source checkout or an
#: editable install; every loader also takes an explicit path.
INTERFACES_DIR = Path(__file__).resolve().parents[2] / "interfaces"
