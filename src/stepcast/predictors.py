"""Footstep predictors F(g, leg) -> p, the next footstep in the support foot's frame (DESIGN 6).

All predictors take the gait command g (n, 3) and the landing leg (n,) and return footsteps q in
the trunk frame, shape (n, 3): (sagittal [m], lateral [m], yaw [rad]); ``footsteps`` adds
p = T(q) (``step_transform``). Right-leg steps are mirrored into left-leg steps (lateral and turn
negated, legs swapped), which the gait's mirror symmetry makes exact, so that one function per axis
serves both legs.

- ``KinematicPredictor``: the gait chain at the support exchange, applied to the nominal CAD
  skeleton (paper Sec. 5).
- ``LinearFootstepModel``: three 1-D linear functions of the leg angles (paper eqs. 12-14), a
  scikit-learn-style estimator; ``LearnedPredictor`` composes it with the chain and T.
- ``CommandedPredictor``, ``ScaledCommandPredictor``: what RoboCup teams hand-tune: the command
  read as a step, with nominal or fitted per-axis scale factors.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stepcast.cpg import LEFT, RIGHT
from stepcast.errors import StepcastError
from stepcast.gait import GaitConfig, exchange_leg_poses, validate_command
from stepcast.kinematics import feet_forward_kinematics, rot_y, yaw_of
from stepcast.leg_interface import PITCH, ROLL, YAW, leg_to_joints
from stepcast.robot import NOMINAL, RobotDimensions
from stepcast.step_transform import step_transform, wrap_angle
from stepcast.truth import foot_centroid_offset

MIRROR_Q = np.array([1.0, -1.0, -1.0])  # sagittal stays, lateral and yaw flip
AXES = ("sagittal", "lateral", "yaw")
#: The leg angle each axis is learned from (paper eqs. 12-14).
AXIS_ANGLE = {"sagittal": PITCH, "lateral": ROLL, "yaw": YAW}
ANGLE_NAMES = ("roll", "pitch", "yaw")


class NotFittedError(StepcastError, AttributeError):
    """The estimator was used before ``fit``."""


class ModelFileError(StepcastError, ValueError):
    """A model file that cannot be read, or that does not fit the robot."""


def _legs(leg: ArrayLike) -> NDArray[np.int64]:
    arr = np.asarray(leg)
    if arr.dtype.kind in "OUS":
        arr = np.where(arr == "left", LEFT, np.where(arr == "right", RIGHT, -1))
    arr = arr.astype(np.int64)
    if np.any((arr != LEFT) & (arr != RIGHT)):
        raise StepcastError("leg must be 'left' / 'right' (or cpg.LEFT / cpg.RIGHT)")
    return arr


def mirror_command(g: NDArray[np.float64], leg: NDArray[np.int64]) -> NDArray[np.float64]:
    """The command as the left leg would see it: lateral and turn negated for right steps."""
    return np.where((leg == RIGHT)[:, None], g * np.array([1.0, -1.0, -1.0]), g)


def unmirror(q: NDArray[np.float64], leg: NDArray[np.int64]) -> NDArray[np.float64]:
    return np.where((leg == RIGHT)[:, None], q * MIRROR_Q, q)


def leg_angle_features(g: ArrayLike, leg: ArrayLike, gait: GaitConfig) -> NDArray[np.float64]:
    """Leg angles at the support exchange, mirrored to a left step, shape (n, 6):
    stepping leg's roll, pitch, yaw, then the support leg's [rad]."""
    g = validate_command(g).reshape(-1, 3)
    leg = _legs(leg).reshape(-1)
    poses = exchange_leg_poses(mirror_command(g, leg), np.full(len(g), LEFT), gait)
    return np.concatenate([poses[:, LEFT, :3], poses[:, RIGHT, :3]], axis=1)


class KinematicPredictor:
    """The nominal skeleton's forward kinematics at the moment of the step (paper Sec. 5).

    Footsteps are measured between the feet's marker centroids, so the kinematics place the same
    points; the trunk is assumed at its designed lean with level soles.
    """

    name = "kinematic"

    def __init__(self, gait: GaitConfig, dims: RobotDimensions = NOMINAL) -> None:
        self.gait = gait
        self.dims = dims
        self._offsets = np.stack(
            [foot_centroid_offset(LEFT, dims), foot_centroid_offset(RIGHT, dims)]
        )

    def predict(self, g: ArrayLike, leg: ArrayLike) -> NDArray[np.float64]:
        g = validate_command(g).reshape(-1, 3)
        leg = _legs(leg).reshape(-1)
        m = mirror_command(g, leg)
        poses = exchange_leg_poses(m, np.full(len(g), LEFT), self.gait)
        p_sole, R_sole = feet_forward_kinematics(leg_to_joints(poses), self.dims)
        level = rot_y(self.gait.trunk_lean)  # trunk frame -> level frame with the trunk's heading
        points = p_sole + np.einsum("nkij,kj->nki", R_sole, self._offsets)
        points = np.einsum("ij,nkj->nki", level, points)
        q = np.empty((len(g), 3))
        q[:, :2] = points[:, LEFT, :2] - points[:, RIGHT, :2]
        q[:, 2] = yaw_of(level @ R_sole[:, LEFT])
        return unmirror(q, leg)

    def footsteps(self, g: ArrayLike, leg: ArrayLike) -> NDArray[np.float64]:
        return step_transform(self.predict(g, leg))


class LinearFootstepModel:
    """Three independent 1-D linear functions, one per footstep axis (paper eqs. 12-14).

    X: leg-angle features (n, 6) from ``leg_angle_features`` (mirrored to left steps); y: the
    mirrored footsteps q (n, 3). Axis ``sagittal`` is a line in the stepping leg's pitch, ``lateral``
    in its roll, ``yaw`` in its yaw; with ``feature="difference"`` the stepping leg's angle minus the
    support leg's.
    """

    def __init__(self, feature: str = "swing") -> None:
        self.feature = feature

    def _scalar(self, X: NDArray[np.float64], axis: int) -> NDArray[np.float64]:
        angle = AXIS_ANGLE[AXES[axis]]
        if self.feature == "swing":
            return X[:, angle]
        if self.feature == "difference":
            return X[:, angle] - X[:, 3 + angle]
        raise ValueError(f"feature={self.feature!r}; valid: 'swing', 'difference'")

    def fit(self, X: ArrayLike, y: ArrayLike) -> LinearFootstepModel:
        from sklearn.linear_model import LinearRegression

        X, y = np.asarray(X, dtype=np.float64), np.asarray(y, dtype=np.float64)
        if len(X) < 3:
            raise StepcastError(f"{len(X)} steps are too few to fit three lines; need at least 3")
        self.coef_ = np.empty(3)
        self.intercept_ = np.empty(3)
        self.residual_std_ = np.empty(3)
        for axis in range(3):
            x = self._scalar(X, axis)
            if np.ptp(x) < 1e-9:
                raise StepcastError(
                    f"every step has the same {ANGLE_NAMES[AXIS_ANGLE[AXES[axis]]]} angle: the "
                    f"{AXES[axis]} line cannot be fitted; the data need varied commands"
                )
            reg = LinearRegression().fit(x[:, None], y[:, axis])
            self.coef_[axis], self.intercept_[axis] = reg.coef_[0], reg.intercept_
            self.residual_std_[axis] = float(np.std(y[:, axis] - reg.predict(x[:, None]), ddof=2))
        self.n_samples_ = len(X)
        return self

    def _check(self) -> None:
        if not hasattr(self, "coef_"):
            raise NotFittedError("LinearFootstepModel is not fitted yet; call fit(X, y) first")

    def predict(self, X: ArrayLike) -> NDArray[np.float64]:
        self._check()
        X = np.asarray(X, dtype=np.float64)
        return np.stack(
            [self.coef_[a] * self._scalar(X, a) + self.intercept_[a] for a in range(3)], 1
        )

    def score(self, X: ArrayLike, y: ArrayLike) -> float:
        """Mean R^2 over the three axes (scikit-learn's convention for regressors)."""
        from sklearn.metrics import r2_score

        return float(r2_score(np.asarray(y), self.predict(X)))


class LearnedPredictor:
    """F = T o S o chain: the learned linear model on the chain's leg angles (paper Sec. 6)."""

    name = "learned"

    def __init__(self, gait: GaitConfig, model: LinearFootstepModel | None = None) -> None:
        self.gait = gait
        self.model = model or LinearFootstepModel()

    def fit(self, g: ArrayLike, leg: ArrayLike, q: ArrayLike) -> LearnedPredictor:
        leg = _legs(leg).reshape(-1)
        self.model.fit(
            leg_angle_features(g, leg, self.gait), unmirror(np.asarray(q, dtype=float), leg)
        )
        return self

    def predict(self, g: ArrayLike, leg: ArrayLike) -> NDArray[np.float64]:
        leg = _legs(leg).reshape(-1)
        return unmirror(self.model.predict(leg_angle_features(g, leg, self.gait)), leg)

    def footsteps(self, g: ArrayLike, leg: ArrayLike) -> NDArray[np.float64]:
        return step_transform(self.predict(g, leg))


class ScaledCommandPredictor:
    """The command read as a step with one scale factor per axis, fitted by least squares:
    q = (k_s g_sag, w + k_l g_lat, k_t g_turn), mirrored for right steps (what teams hand-tune)."""

    name = "scaled command"

    def fit(self, g: ArrayLike, leg: ArrayLike, q: ArrayLike) -> ScaledCommandPredictor:
        g = validate_command(g).reshape(-1, 3)
        leg = _legs(leg).reshape(-1)
        m, y = mirror_command(g, leg), unmirror(np.asarray(q, dtype=float), leg)
        self.scale_ = np.array(
            [np.linalg.lstsq(m[:, [a]], y[:, a], rcond=None)[0][0] for a in (0, 2)]
        )
        A = np.column_stack([m[:, 1], np.ones(len(m))])
        (self.lateral_scale_, self.width_), *_ = np.linalg.lstsq(A, y[:, 1], rcond=None)
        return self

    def predict(self, g: ArrayLike, leg: ArrayLike) -> NDArray[np.float64]:
        g = validate_command(g).reshape(-1, 3)
        leg = _legs(leg).reshape(-1)
        m = mirror_command(g, leg)
        q = np.column_stack(
            [
                self.scale_[0] * m[:, 0],
                self.width_ + self.lateral_scale_ * m[:, 1],
                self.scale_[1] * m[:, 2],
            ]
        )
        return unmirror(q, leg)

    def footsteps(self, g: ArrayLike, leg: ArrayLike) -> NDArray[np.float64]:
        return step_transform(self.predict(g, leg))


class CommandedPredictor(ScaledCommandPredictor):
    """The command read as a step with the nominal design's scale factors: the kinematic model's
    step at |g| = 1 on each axis and its stance width, applied linearly and symmetrically."""

    name = "commanded"

    def __init__(self, gait: GaitConfig, dims: RobotDimensions = NOMINAL) -> None:
        kin = KinematicPredictor(gait, dims)
        unit = kin.predict(
            np.array([[0.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]), np.zeros(4)
        )
        self.width_ = unit[0, 1]
        self.scale_ = np.array([unit[1, 0] - unit[0, 0], unit[3, 2] - unit[0, 2]])
        self.lateral_scale_ = unit[2, 1] - unit[0, 1]


def errors(
    predicted_p: NDArray[np.float64], measured_p: NDArray[np.float64]
) -> tuple[NDArray, NDArray]:
    """Per-step position error [m] (Euclidean, support foot frame) and absolute yaw error [rad]."""
    position = np.hypot(*(predicted_p[:, :2] - measured_p[:, :2]).T)
    return position, np.abs(wrap_angle(predicted_p[:, 2] - measured_p[:, 2]))


MODEL_FORMAT = "stepcast-footstep-model/1"


def save_model(path: Path, predictor: LearnedPredictor, provenance: dict[str, object]) -> None:
    """Write a fitted predictor as a small JSON file a robot's controller can read."""
    from stepcast.atomic import atomic_file

    m = predictor.model
    m._check()
    doc = {
        "format": MODEL_FORMAT,
        "model": "three 1-D lines (paper eqs. 12-14) on the leg angles at the support exchange, "
        "mirrored to a left step; q = coef * angle + intercept; p = T(q)",
        "feature": m.feature,
        "axes": {
            axis: {
                "angle": f"{'stepping' if m.feature == 'swing' else 'stepping minus support'} leg "
                f"{ANGLE_NAMES[AXIS_ANGLE[axis]]} [rad]",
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
    with atomic_file(Path(path)) as tmp:
        tmp.write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n", encoding="utf-8")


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
    try:
        model_gait = GaitConfig.from_dict(doc["configuration"]["gait"])
        model = LinearFootstepModel(feature=doc["feature"])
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


__all__ = [
    "CommandedPredictor",
    "KinematicPredictor",
    "LearnedPredictor",
    "LinearFootstepModel",
    "ModelFileError",
    "NotFittedError",
    "ScaledCommandPredictor",
    "errors",
    "leg_angle_features",
    "load_model",
    "save_model",
]
