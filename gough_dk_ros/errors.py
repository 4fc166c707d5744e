"""Exceptions of the numeric core. Every error names what was wrong."""

__all__ = ["GoughDKError", "ModelError", "InputError"]


class GoughDKError(Exception):
    """Base class of every error raised by gough_dk_ros."""


class ModelError(GoughDKError, ValueError):
    """A robot description is malformed; ``field`` names the offending key."""

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}")


class InputError(GoughDKError, ValueError):
    """A run-time input (lengths, pose, radius, budget) is malformed."""
