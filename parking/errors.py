"""Errors raised for bad parking configurations."""

from __future__ import annotations

from toolkit.errors import ToolkitError


class ParkingConfigError(ToolkitError, ValueError):
    """A bad layout name or config value.

    It is a ``ValueError`` (what callers and tests expect for bad arguments) and a ``ToolkitError`` so the
    CLI prints it on one line instead of a traceback.
    """
