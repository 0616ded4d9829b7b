"""A capture of UDP traffic as JSON lines, for test data and for looking at a live link.

:class:`PacketCapture` wraps any transport and writes one line per datagram::

    {"t": 0.001234, "dir": "rx", "via": 6, "hex": "0100ffc6..."}

``t`` in s since the capture opened, ``dir`` "rx" (received by the wrapped side) or "tx",
``via`` how a datagram reached the emulated boards (a board ID, "broadcast",
"multicast"; absent when not known). Lines are flushed as written, so a capture survives
the process being killed. :func:`read_capture` reads one back.
"""
from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Iterator, NamedTuple

from .base import Transport


class CapturedPacket(NamedTuple):
    t: float
    direction: str                 #: "rx" or "tx"
    payload: bytes
    via: object = None


class PacketCapture(Transport[bytes]):
    """``inner`` with every datagram written to ``path`` (refuses to overwrite a file)."""

    def __init__(self, inner: Transport, path: str | Path, *, overwrite: bool = False) -> None:
        super().__init__()
        self.inner = inner
        self.protocol = getattr(inner, "protocol", "eth")
        path = Path(path)
        if path.exists() and not overwrite:
            raise ValueError(f"capture file {path} exists; remove it or choose another name")
        try:
            self._file = path.open("w", encoding="utf-8")
        except OSError as exc:
            raise ValueError(f"cannot write capture file {path}: {exc.strerror}") from None
        self._t0 = time.monotonic()
        self.packets = 0

    def _write(self, direction: str, payload: bytes, via=None) -> None:
        line = {"t": round(time.monotonic() - self._t0, 6), "dir": direction,
                "hex": bytes(payload).hex()}
        if via is not None:
            line["via"] = via
        self._file.write(json.dumps(line) + "\n")
        self._file.flush()
        self.packets += 1

    def send(self, frame: bytes) -> None:
        self.inner.send(frame)
        self._write("tx", frame)

    def _recv_internal(self, timeout: float | None) -> tuple[bytes | None, bool]:
        frame = self.inner.recv(timeout)
        if frame is not None:
            self._write("rx", frame, getattr(frame, "via", None))
        return frame, True

    def reply_to(self, frame) -> None:
        self.inner.reply_to(frame)

    def _close(self) -> None:
        self._file.close()
        self.inner.close()

    def __getattr__(self, name: str):
        # addresses, multicast_error, ... of the wrapped transport
        return getattr(self.inner, name)


def read_capture(path: str | Path) -> Iterator[CapturedPacket]:
    """The packets of a capture file, in order; ValueError naming the line if malformed."""
    path = Path(path)
    with path.open(encoding="utf-8") as stream:
        for number, line in enumerate(stream, start=1):
            if not line.strip():
                continue
            try:
                obj = json.loads(line)
                yield CapturedPacket(float(obj["t"]), obj["dir"], bytes.fromhex(obj["hex"]),
                                     obj.get("via"))
            except (ValueError, KeyError, TypeError) as exc:
                raise ValueError(f"{path.name}:{number}: not a capture line ({exc})") from None
