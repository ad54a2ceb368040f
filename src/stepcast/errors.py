"""One exception tree for every error a user can cause; the CLI prints any of them as one line."""

from __future__ import annotations


class StepcastError(Exception):
    """Base of every error stepcast raises on purpose."""


class InvalidCommandError(StepcastError, ValueError):
    """A gait command outside [-1, 1] or not finite."""


class InvalidConfigError(StepcastError, ValueError):
    """A configuration value out of its valid range."""


class UnknownRobotError(StepcastError, LookupError):
    """A robot name that is neither built in nor a robot file."""


class RobotFileError(StepcastError, ValueError):
    """A robot TOML file that cannot be read or has invalid content."""


class ModelNameError(StepcastError, LookupError):
    """A name (joint, body, site, sensor, actuator) that the MuJoCo model does not have."""


class RecordingError(StepcastError, ValueError):
    """A motion-capture recording, gait log or steps table that cannot be read or used."""


class NotFittedError(StepcastError, AttributeError):
    """An estimator was used before ``fit`` (like scikit-learn's ``NotFittedError``)."""


class FitError(StepcastError, ValueError):
    """Data that cannot determine a model: too few steps, or no variation in an input."""


class ModelFileError(StepcastError, ValueError):
    """A model file that cannot be read, or that does not fit the robot."""


class TargetError(StepcastError, ValueError):
    """A model for another footstep target than the one its use needs (``predict.base``)."""


class PlanningError(StepcastError, ValueError):
    """A target the planner cannot or must not walk to."""


class FellError(StepcastError, RuntimeError):
    """The robot fell (or stopped stepping) while walking a plan."""


class PhysicsError(StepcastError, RuntimeError):
    """MuJoCo found the simulation unstable (NaN, infinite or huge accelerations or velocities)."""


class RenderError(StepcastError):
    """Offscreen rendering is not available or failed."""


class OutputError(StepcastError, OSError):
    """An output path stepcast must not or cannot write: it holds what stepcast did not write, or
    it is not writable."""


def check_keys(
    table: dict, allowed: set[str], where: str, error: type[StepcastError] = InvalidConfigError
) -> None:
    """Raise ``error`` naming the keys of ``table`` outside ``allowed``, and the valid ones."""
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise error(
            f"{where}: unknown key(s) {', '.join(unknown)}; valid: {', '.join(sorted(allowed))}"
        )
