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
* :mod:`.link`       protocol-neutral requests and readings between the cores and the links;
  :mod:`.can_links`, :mod:`.eth_links` the two protocols, amplifier and host side.
* :mod:`.plants`     the PSM plant behind the emulated amplifier (Python or FMU).
* :mod:`.amplifier`  ``EmulatedAmplifier``: the QLA board (power, enables, watchdog, current
                     clamp and check, brakes) in front of the plant.
* :mod:`.adapter`    ``ControllerAdapter``: the host side driving a controller.
* :mod:`.timing`, :mod:`.loop`, :mod:`.session`, :mod:`.cli`: pacing and statistics, the
  lock-step and real-time drivers, set-up from options, the ``fgds`` subcommands.

Nothing is imported here so that ``import fgds_fmu.hil.crc`` stays cheap; the main entry
points are reachable as attributes (``from fgds_fmu.hil import EmulatedAmplifier``) and
load their module on first use.
"""
from importlib import import_module

#: Folder of the wire-contract files (DBC, Ethernet layout, IO configuration): the
#: repository's interfaces/ in a checkout, the package's copy in an installed wheel
#: (fgds_fmu.resources); every loader also takes an explicit path.
INTERFACES_DIR = import_module("..resources", __name__).interfaces_dir()

_LAZY = {"EmulatedAmplifier": ".amplifier", "ControllerAdapter": ".adapter",
         "open_session": ".session", "run_lockstep": ".loop", "run_realtime": ".loop"}


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(module, __name__), name)
