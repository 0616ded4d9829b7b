"""Errors every layer may raise and the CLI maps to exit codes (bottom of the package: it
imports nothing, so any module can use it without importing upward)."""
from __future__ import annotations


class UsageError(ValueError):
    """A bad argument found after parsing (a value out of range for this command, a
    combination, an output that cannot be written): exit 2, like argparse's own errors."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that it unwinds like Ctrl-C (exit 143)."""


def raise_terminated(signum, frame) -> None:
    """A SIGTERM handler: unwind like Ctrl-C, so commands write what they gathered."""
    raise Terminated()
