"""Exception types of pnlk: every error a user can cause is one of these, with a plain message."""

from __future__ import annotations


class PnlkError(Exception):
    """Base class: the CLI prints these as one line, without a traceback."""


class InputError(PnlkError, ValueError):
    """Bad user input: a cloud, a file, an option or a parameter out of range."""


class WeightsError(InputError):
    """A weights file or checkpoint that is malformed, or that does not fit."""


class DeviceError(PnlkError, RuntimeError):
    """The core (simulated or on a board) reported an error or did not answer in time."""


class DeviceTimeout(DeviceError, TimeoutError):
    """A wait on the core ran past its timeout."""
