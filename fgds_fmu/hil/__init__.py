"""Hardware-in-the-loop plumbing for a dVRK-like QLA amplifier protocol over CAN and UDP.

Layers, lowest first; each imports only from those below it (tests/hil/test_hil_layers.py):

* :mod:`.wire`       pure codecs: CRCs, the CAN frames of ``interfaces/qla_can.dbc``, the
                     QLA real-time blocks of ``interfaces/qla_ethernet.json``, FireWire-over-
                     UDP framing, sequence counters. Nothing else from this package.
* :mod:`.io_config`  ``interfaces/psm_io.json`` or a real sawRobotIO1394 file
                     (:mod:`.sawrobotio_config`): effort <-> current <-> DAC bits, encoder,
                     pot and current-ADC conversions.
* :mod:`.transport`  the ``Transport`` contract with one receive template, CAN over
                     python-can, UDP, the emulated boards' UDP side, and the wrappers:
                     packet capture, CAN frame logs, fault injection.
* :mod:`.links`      protocol-neutral requests and readings, and each protocol's two sides
                     (CAN, Ethernet host, emulated FPGA boards).
* devices, flat: :mod:`.plants` (the PSM plant behind the boards, Python or FMU),
  :mod:`.amplifier` (``EmulatedAmplifier``: the QLA boards in front of the plant),
  :mod:`.adapter` (``ControllerAdapter``: the host side driving a controller).
* runners, flat: :mod:`.timing`, :mod:`.loop`, :mod:`.session`, :mod:`.cli` -- pacing and
  statistics, the lock-step and real-time drivers, set-up from options, the subcommands.

Nothing is imported here so that ``import fgds_fmu.hil.wire.crc`` stays cheap; the main entry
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
