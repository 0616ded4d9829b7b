"""An emulated amplifier on a virtual CAN channel with a raw host beside it, on a simulation
clock: the rig of the amplifier tests (the ``rig`` fixture in conftest.py makes them)."""
import collections

from fgds_fmu.hil.amplifier import EmulatedAmplifier
from fgds_fmu.hil.loop import SimClock
from fgds_fmu.hil.transport import CanTransport
from fgds_fmu.hil.wire.can_codec import QlaCanCodec

T = 1e-3
BOARD = 6


class CanRig:
    """An amplifier on a virtual channel and a raw host (codec + bus) on a sim clock."""

    def __init__(self, channel, **amp_kwargs):
        self.clock = SimClock()
        self.amp_bus = CanTransport("virtual", channel)
        self.host = CanTransport("virtual", channel)
        self.codec = QlaCanCodec(BOARD, role="host")
        self.amp = EmulatedAmplifier(self.amp_bus, clock=self.clock, **amp_kwargs)
        self.io = self.amp.io
        self.seq = collections.Counter()
        self.k = 0
        self.amp.start()

    def _send(self, frame):
        self.host.send(frame)
        self.amp.poll()

    def _next(self, key):
        value = self.seq[key] % 256
        self.seq[key] += 1
        return value

    def board(self, **fields):
        self._send(self.codec.encode_board_control(seq=self._next("board"), **fields))

    def command(self, channel, dac, **fields):
        self._send(self.codec.encode_command(channel, dac, seq=self._next(channel), **fields))

    def dac_for(self, joint, current):
        return round(self.io.actuators[joint].current_to_bits.apply(current))

    def power_and_enable(self, dacs=None):
        self.board(power_enable_mask=True, power_enable=True)
        for j, act in enumerate(self.io.actuators):
            dac = dacs[j] if dacs else self.dac_for(j, 0.0)
            self.command(act.channel, dac, enable_mask=True, enable=True)

    def run(self, seconds, every_ms=None):
        """Advance ``seconds`` in 1 ms ticks; ``every_ms(t)`` runs before each tick."""
        for _ in range(round(seconds / T)):
            if every_ms is not None:
                every_ms(self.clock.t)
            self.k += 1
            self.clock.t = self.k * T
            self.amp.tick()

    def keep_alive(self, t):
        """A DAC-only command per ms (refreshes the watchdog, requests no enable)."""
        for act in self.io.actuators:
            self.command(act.channel, self.amp.state.dac[act.channel - 1])

    def burst(self):
        """The newest decoded feedback message of every stream."""
        latest = {}
        while (frame := self.host.recv(0.0)) is not None:
            msg = self.codec.decode(*frame)
            latest[(type(msg), getattr(msg, "channel", 0))] = msg
        return latest

    def close(self):
        self.amp.close()
        self.host.close()
        self.amp_bus.close()
