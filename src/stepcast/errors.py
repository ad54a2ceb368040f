"""One exception tree for every error a user can cause."""

from __future__ import annotations


class StepcastError(Exception):
    """Base of every error stepcast raises on purpose; the CLI prints it as one line."""


class InvalidCommandError(StepcastError, ValueError):
    """A gait command outside [-1, 1] or not finite."""


class InvalidConfigError(StepcastError, ValueError):
    """A configuration value out of its valid range."""


class UnknownRobotError(StepcastError, LookupError):
    """A robot name that is neither built in nor a robot file."""


class RobotFileError(StepcastError, ValueError):
    """A robot TOML file that cannot be read or has invalid content."""


class RecordingError(StepcastError, ValueError):
    """A motion-capture recording that cannot be read or used."""
