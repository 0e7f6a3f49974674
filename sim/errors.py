"""The emulator's own errors (it stands alone: the planner maps them onto its error tree at its edge)."""

from __future__ import annotations


class EmulatorError(Exception):
    """Base of every error the emulator raises on purpose."""


class EmulatorConfigError(EmulatorError, ValueError):
    """A vehicle, wind, fault or scenario setting is invalid; the message names the field."""


class EmulatorStateError(EmulatorError, RuntimeError):
    """The emulator was used out of order (e.g. endpoints before start, an unknown vehicle id)."""
