"""The model file: a fitted learned predictor as a small JSON file a robot's controller can read."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from stepcast.atomic import write_json
from stepcast.errors import FitError, ModelFileError, NotFittedError, StepcastError
from stepcast.gait.control import GaitConfig
from stepcast.predict.base import ANGLE_NAMES, AXES, AXIS_ANGLE
from stepcast.predict.linear import LearnedPredictor, LinearFootstepModel

MODEL_FORMAT = "stepcast-footstep-model/1"


def save_model(path: Path, predictor: LearnedPredictor, provenance: dict[str, object]) -> None:
    """Write a fitted predictor, atomically."""
    m = predictor.model
    if not m.__sklearn_is_fitted__():
        raise NotFittedError("the predictor is not fitted; fit it before saving")
    for name in ("coef_", "intercept_", "residual_std_"):
        if not np.all(np.isfinite(getattr(m, name))):
            raise FitError(f"the fitted lines' {name} are not finite: {getattr(m, name).tolist()}")
    doc = {
        "format": MODEL_FORMAT,
        "model": "three 1-D lines (paper eqs. 12-14) on the leg angles at the support exchange, "
        "mirrored to a left step; q = coef * angle + intercept; p = T(q)",
        "feature": "swing",
        "axes": {
            axis: {
                "angle": f"stepping leg {ANGLE_NAMES[AXIS_ANGLE[axis]]} [rad]",
                "coef": float(m.coef_[i]),
                "intercept": float(m.intercept_[i]),
                "residual_std": float(m.residual_std_[i]),
                "unit": "m" if axis != "yaw" else "rad",
            }
            for i, axis in enumerate(AXES)
        },
        "configuration": {"c": predictor.gait.gains.tolist(), "gait": predictor.gait.to_dict()},
        "provenance": provenance,
    }
    _validate(doc, Path(path))  # what is written must read back: refuse implausible lines now
    write_json(path, doc)


#: Top-level fields of a model file.
FIELDS = ("format", "model", "feature", "axes", "configuration", "provenance")
#: Largest magnitude of each line's slope [m/rad, rad/rad] and intercept [m, rad]: a KidSize
#: robot's are about 0.3 and 0.1; anything near these bounds is no robot's walk.
MAX_COEF, MAX_INTERCEPT, MAX_RESIDUAL = 10.0, 1.0, 1.0


def _number(value: object, where: str, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not low <= value <= high:
        raise ModelFileError(f"{where} = {value!r}; valid: a number from {low:g} to {high:g}")
    return float(value)


def _validate(doc: object, path: Path) -> tuple[GaitConfig, LinearFootstepModel, int]:
    """The model file's content checked against its schema (``docs/files.md``)."""
    name = f"model file {str(path)!r}"
    if not isinstance(doc, dict) or doc.get("format") != MODEL_FORMAT:
        raise ModelFileError(f"{str(path)!r} is not a stepcast model file (format {MODEL_FORMAT})")
    unknown = sorted(set(doc) - set(FIELDS))
    if unknown:
        raise ModelFileError(
            f"{name}: unknown field(s) {', '.join(unknown)}; valid: {', '.join(FIELDS)}"
        )
    if doc.get("feature", "swing") != "swing":
        raise ModelFileError(f"{name}: feature {doc['feature']!r} is not supported; valid: 'swing'")
    axes = doc.get("axes")
    if not isinstance(axes, dict) or sorted(axes) != sorted(AXES):
        raise ModelFileError(f"{name}: 'axes' must hold exactly {', '.join(AXES)}")
    model = LinearFootstepModel()
    columns = {"coef": [], "intercept": [], "residual_std": []}
    bounds = {"coef": MAX_COEF, "intercept": MAX_INTERCEPT, "residual_std": MAX_RESIDUAL}
    for axis in AXES:
        entry = axes[axis]
        if not isinstance(entry, dict):
            raise ModelFileError(f"{name}: axes.{axis} must be a table")
        for key, values in columns.items():
            low = 0.0 if key == "residual_std" else -bounds[key]
            values.append(_number(entry.get(key), f"{name}: axes.{axis}.{key}", low, bounds[key]))
    model.coef_ = np.array(columns["coef"])
    model.intercept_ = np.array(columns["intercept"])
    model.residual_std_ = np.array(columns["residual_std"])
    configuration = doc.get("configuration")
    if not isinstance(configuration, dict) or not isinstance(configuration.get("gait"), dict):
        raise ModelFileError(f"{name}: 'configuration' must hold the gait configuration 'gait'")
    try:
        gait = GaitConfig.from_dict(configuration["gait"])
    except (TypeError, StepcastError) as exc:
        raise ModelFileError(f"{name}: configuration.gait: {exc}") from None
    c = configuration.get("c")
    if c is not None and (
        not isinstance(c, list)
        or len(c) != 3
        or not np.allclose(
            np.asarray(c, dtype=object).astype(float), gait.gains, rtol=0, atol=1e-12
        )
    ):
        raise ModelFileError(
            f"{name}: configuration.c = {c!r} disagrees with its gait's gains {gait.gains.tolist()}"
        )
    provenance = doc.get("provenance", {})
    if not isinstance(provenance, dict):
        raise ModelFileError(f"{name}: 'provenance' must be a table")
    steps = provenance.get("steps", 0)
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
        raise ModelFileError(f"{name}: provenance.steps = {steps!r}; valid: a whole number >= 0")
    return gait, model, steps


def load_model(path: Path, gait: GaitConfig | None = None) -> LearnedPredictor:
    """Read and validate a model file; with ``gait``, refuse a model made for another
    configuration c."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ModelFileError(f"model file {str(path)!r} does not exist") from None
    except IsADirectoryError:
        raise ModelFileError(f"model file {str(path)!r} is a directory") from None
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:
        raise ModelFileError(f"model file {str(path)!r} is not JSON: {exc}") from None
    except OSError as exc:
        raise ModelFileError(f"model file {str(path)!r} cannot be read: {exc.strerror}") from None
    try:
        model_gait, model, steps = _validate(doc, path)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, StepcastError):
            raise
        raise ModelFileError(f"model file {str(path)!r} is malformed: {exc}") from None
    if gait is not None and not np.allclose(model_gait.gains, gait.gains, rtol=0, atol=1e-12):
        raise ModelFileError(
            f"model {str(path)!r} was fitted for configuration c = {model_gait.gains.tolist()}, "
            f"but the robot's is c = {gait.gains.tolist()}: refit it on this robot's steps"
        )
    model.n_samples_ = steps
    return LearnedPredictor(gait or model_gait, model)
