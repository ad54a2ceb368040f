"""What RoboCup teams hand-tune: the command read as a step, with per-axis scale factors."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stepcast.gait.control import GaitConfig, validate_command
from stepcast.predict.base import (
    EITHER,
    PAPER,
    StepTransformMixin,
    leg_indices,
    mirror_command,
    unmirror,
)
from stepcast.predict.kinematic import KinematicPredictor
from stepcast.robot.dimensions import NOMINAL
from stepcast.robot.kinematics import BodyPlan


class ScaledCommandPredictor(StepTransformMixin):
    """The command read as a step with one scale factor per axis, fitted by least squares:
    q = (k_s g_sag, w + k_l g_lat, k_t g_turn), mirrored for right steps."""

    name = "scaled command"
    target = PAPER  # fitted to q

    def fit(self, g: ArrayLike, leg: ArrayLike, q: ArrayLike) -> ScaledCommandPredictor:
        g = validate_command(g).reshape(-1, 3)
        leg = leg_indices(leg).reshape(-1)
        m, y = mirror_command(g, leg), unmirror(np.asarray(q, dtype=float), leg)
        self.scale_ = np.array(
            [np.linalg.lstsq(m[:, [a]], y[:, a], rcond=None)[0][0] for a in (0, 2)]
        )
        A = np.column_stack([m[:, 1], np.ones(len(m))])
        (self.lateral_scale_, self.width_), *_ = np.linalg.lstsq(A, y[:, 1], rcond=None)
        return self

    def predict(self, g: ArrayLike, leg: ArrayLike) -> NDArray[np.float64]:
        g = validate_command(g).reshape(-1, 3)
        leg = leg_indices(leg).reshape(-1)
        m = mirror_command(g, leg)
        q = np.column_stack(
            [
                self.scale_[0] * m[:, 0],
                self.width_ + self.lateral_scale_ * m[:, 1],
                self.scale_[1] * m[:, 2],
            ]
        )
        return unmirror(q, leg)


class CommandedPredictor(ScaledCommandPredictor):
    """The command read as a step with the nominal design's scale factors: the kinematic model's
    step at |g| = 1 on each axis and its stance width, applied linearly and symmetrically."""

    name = "commanded"
    target = EITHER

    def __init__(self, gait: GaitConfig, dims: BodyPlan = NOMINAL) -> None:
        kin = KinematicPredictor(gait, dims)
        unit = kin.predict(
            np.array([[0.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]), np.zeros(4)
        )
        self.width_ = unit[0, 1]
        self.scale_ = np.array([unit[1, 0] - unit[0, 0], unit[3, 2] - unit[0, 2]])
        self.lateral_scale_ = unit[2, 1] - unit[0, 1]
