"""The model file: a fitted learned predictor as a small JSON file a robot's controller can read."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from stepcast.atomic import write_json
from stepcast.errors import ModelFileError, StepcastError
from stepcast.gait.control import GaitConfig
from stepcast.predict.base import ANGLE_NAMES, AXES, AXIS_ANGLE
from stepcast.predict.linear import LearnedPredictor, LinearFootstepModel

MODEL_FORMAT = "stepcast-footstep-model/1"


def save_model(path: Path, predictor: LearnedPredictor, provenance: dict[str, object]) -> None:
    """Write a fitted predictor, atomically."""
    m = predictor.model
    m.predict(np.zeros((1, 6)))  # raises NotFittedError before anything is written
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
    write_json(path, doc)


def load_model(path: Path, gait: GaitConfig | None = None) -> LearnedPredictor:
    """Read a model file; with ``gait``, refuse a model made for another configuration c."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ModelFileError(f"model file {str(path)!r} does not exist") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise ModelFileError(f"model file {str(path)!r} is not JSON: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != MODEL_FORMAT:
        raise ModelFileError(f"{str(path)!r} is not a stepcast model file (format {MODEL_FORMAT})")
    if doc.get("feature", "swing") != "swing":
        raise ModelFileError(
            f"model file {str(path)!r}: feature {doc['feature']!r} is not supported; valid: 'swing'"
        )
    try:
        model_gait = GaitConfig.from_dict(doc["configuration"]["gait"])
        model = LinearFootstepModel()
        model.coef_ = np.array([doc["axes"][a]["coef"] for a in AXES], dtype=float)
        model.intercept_ = np.array([doc["axes"][a]["intercept"] for a in AXES], dtype=float)
        model.residual_std_ = np.array([doc["axes"][a]["residual_std"] for a in AXES], dtype=float)
    except (KeyError, TypeError, ValueError, StepcastError) as exc:
        raise ModelFileError(
            f"model file {str(path)!r} is incomplete or malformed: {exc}"
        ) from None
    if gait is not None and not np.allclose(model_gait.gains, gait.gains, rtol=0, atol=1e-12):
        raise ModelFileError(
            f"model {str(path)!r} was fitted for configuration c = {model_gait.gains.tolist()}, "
            f"but the robot's is c = {gait.gains.tolist()}: refit it on this robot's steps"
        )
    model.n_samples_ = int(doc.get("provenance", {}).get("steps", 0))
    return LearnedPredictor(gait or model_gait, model)
