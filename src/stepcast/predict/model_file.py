"""The model file: a fitted learned predictor as a small JSON file a robot's controller can read."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from stepcast.atomic import write_json
from stepcast.errors import FitError, ModelFileError, NotFittedError, StepcastError
from stepcast.gait.control import GaitConfig
from stepcast.predict.base import ANGLE_NAMES, AXES, AXIS_ANGLE, Predictor
from stepcast.predict.linear import LearnedPredictor, LinearFootstepModel
from stepcast.predict.models import MODELS, TARGETS, TermPredictor
from stepcast.robot.dimensions import NOMINAL
from stepcast.robot.kinematics import body_plan_from_dict

MODEL_FORMAT = "stepcast-footstep-model/1"  # the paper's lines on the paper's target
#: Any model of ``models.MODELS`` for either target: named terms per axis.
TERM_MODEL_FORMAT = "stepcast-footstep-model/2"
TERM_FIELDS = (
    "format", "model", "description", "target", "axes", "configuration", "provenance", "signature"
)  # fmt: skip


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
FIELDS = ("format", "model", "feature", "axes", "configuration", "provenance", "signature")
#: Largest magnitude of each line's slope [m/rad, rad/rad] and intercept [m, rad]: a KidSize
#: robot's are about 0.3 and 0.1; anything near these bounds is no robot's walk.
MAX_COEF, MAX_INTERCEPT, MAX_RESIDUAL = 10.0, 1.0, 1.0


def _number(value: object, where: str, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not low <= value <= high:
        raise ModelFileError(f"{where} = {value!r}; valid: a number from {low:g} to {high:g}")
    return float(value)


def _configured_gait(doc: dict, name: str) -> GaitConfig:
    """The model file's gait configuration, and its c consistent with the gait's gains."""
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
    return gait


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
    gait = _configured_gait(doc, name)
    provenance = doc.get("provenance", {})
    if not isinstance(provenance, dict):
        raise ModelFileError(f"{name}: 'provenance' must be a table")
    steps = provenance.get("steps", 0)
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
        raise ModelFileError(f"{name}: provenance.steps = {steps!r}; valid: a whole number >= 0")
    return gait, model, steps


def save_term_model(path: Path, predictor: TermPredictor, provenance: dict[str, object]) -> None:
    """Write a fitted model of the family (``models.TermPredictor``), atomically."""
    write_term_model_document(path, term_model_document(predictor, provenance))


def write_term_model_document(path: Path, doc: dict[str, object]) -> None:
    """Write a model document (``term_model_document``) after checking it, atomically."""
    _validate_term_model(doc, Path(path))
    write_json(path, doc)


def term_model_document(predictor: TermPredictor, provenance: dict[str, object]) -> dict:
    """The model file's content for a fitted model of the family, as JSON-ready data (a worker on
    another machine makes it; the machine that holds the output writes it)."""
    return {
        "format": TERM_MODEL_FORMAT,
        "model": predictor.name,
        "description": predictor.spec.description
        + "; per axis y = kinematic (if true) + sum(coef * term) + intercept on the step mirrored "
        "to a left step; "
        + (
            "p = T(y)"
            if predictor.target == "paper"
            else "y is the landing foot in the frame of the other foot's landing"
        ),
        "target": predictor.target,
        "axes": predictor.to_dict(),
        "configuration": {
            "c": predictor.gait.gains.tolist(),
            "gait": predictor.gait.to_dict(),
            "dimensions": predictor.dims.to_dict(),
        },
        "provenance": provenance,
    }


def _validate_term_model(doc: dict, path: Path) -> TermPredictor:
    name = f"model file {str(path)!r}"
    unknown = sorted(set(doc) - set(TERM_FIELDS))
    if unknown:
        raise ModelFileError(
            f"{name}: unknown field(s) {', '.join(unknown)}; valid: {', '.join(TERM_FIELDS)}"
        )
    if doc.get("model") not in MODELS or doc.get("target") not in TARGETS:
        raise ModelFileError(
            f"{name}: model must be one of {', '.join(MODELS)} and target one of "
            f"{', '.join(TARGETS)}"
        )
    gait = _configured_gait(doc, name)
    try:
        dims = doc["configuration"].get("dimensions")
        dimensions = body_plan_from_dict(dims) if isinstance(dims, dict) else NOMINAL
    except (TypeError, StepcastError) as exc:
        raise ModelFileError(f"{name}: configuration.dimensions: {exc}") from None
    predictor = TermPredictor(doc["model"], doc["target"], gait, dimensions)
    axes = doc.get("axes")
    if not isinstance(axes, dict) or sorted(axes) != sorted(AXES):
        raise ModelFileError(f"{name}: 'axes' must hold exactly {', '.join(AXES)}")
    for axis in AXES:
        entry = axes[axis]
        if not isinstance(entry, dict) or not isinstance(entry.get("terms"), dict):
            raise ModelFileError(f"{name}: axes.{axis} must be a table with 'terms'")
        for term, value in entry["terms"].items():
            _number(value, f"{name}: axes.{axis}.terms.{term}", -MAX_COEF, MAX_COEF)
        _number(
            entry.get("intercept"), f"{name}: axes.{axis}.intercept", -MAX_INTERCEPT, MAX_INTERCEPT
        )
        _number(entry.get("residual_std"), f"{name}: axes.{axis}.residual_std", 0.0, MAX_RESIDUAL)
    try:
        predictor.set_coefficients(axes)
    except (KeyError, TypeError, FitError) as exc:
        raise ModelFileError(f"{name}: {exc}") from None
    return predictor


def _check_configuration(path: Path, model_gait: GaitConfig, gait: GaitConfig | None) -> None:
    if gait is not None and not np.allclose(model_gait.gains, gait.gains, rtol=0, atol=1e-12):
        raise ModelFileError(
            f"model {str(path)!r} was fitted for configuration c = {model_gait.gains.tolist()}, "
            f"but the robot's is c = {gait.gains.tolist()}: refit it on this robot's steps"
        )


def load_model(path: Path, gait: GaitConfig | None = None) -> LearnedPredictor:
    """Read and validate a model file: the paper's lines (format 1, a ``LearnedPredictor``) or any
    model of the family (format 2, a ``models.TermPredictor``); with ``gait``, refuse a model made
    for another configuration c."""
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
    if isinstance(doc, dict) and doc.get("format") == TERM_MODEL_FORMAT:
        try:
            predictor = _validate_term_model(doc, path)
        except (TypeError, ValueError) as exc:
            if isinstance(exc, StepcastError):
                raise
            raise ModelFileError(f"model file {str(path)!r} is malformed: {exc}") from None
        _check_configuration(path, predictor.gait, gait)
        return predictor  # type: ignore[return-value]
    try:
        model_gait, model, steps = _validate(doc, path)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, StepcastError):
            raise
        raise ModelFileError(f"model file {str(path)!r} is malformed: {exc}") from None
    _check_configuration(path, model_gait, gait)
    model.n_samples_ = steps
    return LearnedPredictor(gait or model_gait, model)


def describe_footstep(predictor: Predictor, command: tuple[float, float, float], leg: str) -> str:
    """One line: where ``leg`` lands for ``command``, in the frame of ``predictor``'s target."""
    p = predictor.footsteps(np.array([command]), np.array([leg]))[0]
    where = (
        f"{leg} foot lands at x = {100 * p[0]:+.2f} cm, y = {100 * p[1]:+.2f} cm, "
        f"yaw = {np.degrees(p[2]):+.2f} deg"
    )
    if getattr(predictor, "target", "paper") == "footprint":
        return f"{where} from where the other foot landed"
    q = predictor.predict(np.array([command]), np.array([leg]))[0]
    return (
        f"{where} in the support foot's frame (trunk frame: sagittal {100 * q[0]:+.2f} cm, "
        f"lateral {100 * q[1]:+.2f} cm, yaw {np.degrees(q[2]):+.2f} deg)"
    )
