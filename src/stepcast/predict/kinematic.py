"""The kinematic predictor: the nominal skeleton's forward kinematics at the step (paper Sec. 5)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stepcast.gait.control import GaitConfig, exchange_leg_poses, validate_command
from stepcast.gait.cpg import LEFT, RIGHT
from stepcast.geometry import rot_y, yaw_of
from stepcast.predict.base import (
    EITHER,
    StepTransformMixin,
    leg_indices,
    mirror_command,
    unmirror,
)
from stepcast.robot.dimensions import NOMINAL
from stepcast.robot.kinematics import BodyPlan, feet_forward_kinematics, joint_angles
from stepcast.robot.markers import foot_centroid_offset


class KinematicPredictor(StepTransformMixin):
    """The gait chain at the support exchange, applied to the nominal CAD skeleton.

    Footsteps are measured between the feet's marker centroids, so the kinematics place the same
    points; the trunk is assumed at its designed lean with level soles.
    """

    name = "kinematic"
    target = EITHER  # the design's footstep: what the gait commands

    def __init__(self, gait: GaitConfig, dims: BodyPlan = NOMINAL) -> None:
        self.gait = gait
        self.dims = dims
        self._offsets = np.stack(
            [foot_centroid_offset(LEFT, dims), foot_centroid_offset(RIGHT, dims)]
        )

    def predict(self, g: ArrayLike, leg: ArrayLike) -> NDArray[np.float64]:
        g = validate_command(g).reshape(-1, 3)
        leg = leg_indices(leg).reshape(-1)
        m = mirror_command(g, leg)
        poses = exchange_leg_poses(m, np.full(len(g), LEFT), self.gait)
        joints, _ = joint_angles(poses, self.gait.thigh_shank_ratio, self.dims)
        p_sole, R_sole = feet_forward_kinematics(joints, self.dims)
        level = rot_y(self.gait.trunk_lean)  # trunk frame -> level frame with the trunk's heading
        points = p_sole + np.einsum("nkij,kj->nki", R_sole, self._offsets)
        points = np.einsum("ij,nkj->nki", level, points)
        q = np.empty((len(g), 3))
        q[:, :2] = points[:, LEFT, :2] - points[:, RIGHT, :2]
        q[:, 2] = yaw_of(level @ R_sole[:, LEFT])
        return unmirror(q, leg)
