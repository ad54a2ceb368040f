"""Ground truth from the simulator: every foot touch-down, and the trunk pose (DESIGN 4).

Pure array code over a ``SessionRecord``'s contact forces and poses, so that it can be tested on
synthetic signals.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from stepcast.gait.control import GaitConfig
from stepcast.gait.cpg import LEGS
from stepcast.geometry import quat_rotate, quat_yaw, relative_pose, rotate, wrap_angle
from stepcast.robot.dimensions import NOMINAL
from stepcast.robot.kinematics import BodyPlan
from stepcast.robot.markers import foot_centroid_offset
from stepcast.sim.mjcf import matrix_quaternions

#: Ticks a foot must be off the ground before a contact counts as a touch-down, so that a foot
#: that chatters on landing is one touch-down: at least this many, and at least ``SWING_SHARE``
#: of a step (``min_airborne_ticks``).
MIN_AIRBORNE = 3
#: A touch-down ends a swing: the foot was in the air for at least this share of a step. A support
#: foot that scuffs off and back as the other lands (the OP3's, for 3-7 ticks, ~90 times in 5
#: minutes) is not a step; real swings last 60-90 % of a step.
SWING_SHARE = 0.25


def min_airborne_ticks(gait: GaitConfig, gait_dt: float) -> int:
    """Ticks in the air before a contact is a touch-down, for a gait of ``gait.step_frequency``."""
    return max(MIN_AIRBORNE, round(SWING_SHARE / (gait.step_frequency * gait_dt)))


def touchdown_ticks(
    in_contact: NDArray[np.bool_],
    valid: NDArray[np.bool_],
    min_airborne: int = MIN_AIRBORNE,
    start: int = 0,
    last_contact: int = -1,
) -> NDArray[np.int64]:
    """Ticks at which a foot lands: in contact after at least ``min_airborne`` ticks in the air.

    Args:
        in_contact: shape (n,), the foot's contact state per tick.
        valid: shape (n,), False where the record must not be used (falls, resets, settling).
        min_airborne: ticks off the ground before a contact counts as a touch-down, so that a foot
            that chatters on landing is one touch-down.
        start: the tick number of ``in_contact[0]``, for a record that arrives in pieces.
        last_contact: the last tick in contact before ``start`` (-1: none).

    Returns:
        Tick numbers (``start`` + index), ascending.
    """
    contact = np.asarray(in_contact, dtype=bool)
    tick = start + np.arange(len(contact))
    # the last tick in contact strictly before each tick (-1: none yet)
    last = np.maximum.accumulate(np.where(contact, tick, last_contact))
    previous = np.concatenate(([last_contact], last[:-1]))
    airborne_before = tick - 1 - previous
    ticks = tick[contact & (airborne_before >= min_airborne) & np.asarray(valid, dtype=bool)]
    return ticks[ticks > 0]


class TouchdownDetector:
    """``touchdown_ticks`` one tick at a time, for a controller that reacts to each landing.

    Fed the same contact states and validity, it reports the same ticks (a test pins this).
    """

    def __init__(self, min_airborne: int = MIN_AIRBORNE) -> None:
        self.min_airborne = min_airborne
        self.tick = -1
        self.last_contact = [-1, -1]  # per leg, ``cpg.LEGS`` order; -1: not yet

    def update(self, in_contact: NDArray[np.bool_], valid: bool) -> list[int]:
        """Advance one tick; returns the legs that touch down on it."""
        self.tick += 1
        landed = []
        for leg in range(2):
            if in_contact[leg]:
                airborne = self.tick - 1 - self.last_contact[leg]
                if valid and self.tick > 0 and airborne >= self.min_airborne:
                    landed.append(leg)
                self.last_contact[leg] = self.tick
        return landed


def touchdowns(
    time: NDArray[np.float64],
    contact_force: NDArray[np.float64],
    sole_position: NDArray[np.float64],
    sole_matrix: NDArray[np.float64],
    valid: NDArray[np.bool_],
    threshold: float,
    min_airborne: int = MIN_AIRBORNE,
    trunk_position: NDArray[np.float64] | None = None,
    trunk_quaternion: NDArray[np.float64] | None = None,
    start: int = 0,
    last_contact: list[int] | None = None,
) -> pd.DataFrame:
    """Table of every foot touch-down, sorted by time.

    Args:
        time: shape (n,) [s].
        contact_force: shape (n, 2) normal force per foot [N], ``cpg.LEGS`` order.
        sole_position: shape (n, 2, 3) world sole centres [m].
        sole_matrix: shape (n, 2, 9) world sole orientations (row-major rotation matrices).
        valid: shape (n,).
        threshold: contact force above which a foot is on the ground [N].
        start: the tick number of the first row, for a record that arrives in pieces.
        last_contact: per foot, the last tick in contact before ``start`` (-1: none); updated in
            place to the last tick in contact of this piece, ready for the next.

    Returns:
        Columns ``time`` [s], ``tick``, ``leg`` ("left"/"right"), ``x``, ``y``, ``z`` [m],
        ``yaw`` [rad], ``qw``, ``qx``, ``qy``, ``qz``: the landing sole's world pose at
        touch-down; the same with prefix ``other_`` for the other sole at that tick; and, where the
        trunk pose is given, ``trunk_x``, ``trunk_y``, ``trunk_yaw``.

    Long on purpose: one vectorised pass per rule of a touch-down (contact, airborne time,
    scuffs), in order.
    """
    last_contact = [-1, -1] if last_contact is None else last_contact
    rows = []
    for leg in range(2):
        contact = contact_force[:, leg] > threshold
        ticks = touchdown_ticks(contact, valid, min_airborne, start, last_contact[leg])
        if contact.any():
            last_contact[leg] = start + int(np.flatnonzero(contact)[-1])
        at = ticks - start
        columns: dict[str, object] = {
            "time": time[at],
            "tick": ticks.astype(np.int64),
            "leg": LEGS[leg],
        }
        for prefix, foot in (("", leg), ("other_", 1 - leg)):
            p = sole_position[at, foot]
            q = matrix_quaternions(sole_matrix[at, foot])
            columns.update(
                {
                    f"{prefix}x": p[:, 0],
                    f"{prefix}y": p[:, 1],
                    f"{prefix}z": p[:, 2],
                    f"{prefix}yaw": quat_yaw(q),
                    f"{prefix}qw": q[:, 0],
                    f"{prefix}qx": q[:, 1],
                    f"{prefix}qy": q[:, 2],
                    f"{prefix}qz": q[:, 3],
                }
            )
        if trunk_position is not None and trunk_quaternion is not None:
            columns["trunk_x"] = trunk_position[at, 0]
            columns["trunk_y"] = trunk_position[at, 1]
            columns["trunk_yaw"] = quat_yaw(trunk_quaternion[at])
        rows.append(pd.DataFrame(columns))
    table = pd.concat(rows, ignore_index=True)
    return table.sort_values(["tick", "leg"], kind="stable").reset_index(drop=True)


def true_footsteps(truth: pd.DataFrame, dims: BodyPlan = NOMINAL) -> pd.DataFrame:
    """The true footstep of every touch-down, measured like ``steps.footsteps`` measures it.

    The reference point of each foot is its marker group's centroid, placed from the simulator's
    true sole pose; headings are the true foot and trunk yaws.

    Returns:
        Columns ``time``, ``tick``, ``leg``, ``q_sagittal``, ``q_lateral``, ``q_yaw`` (trunk
        frame) and ``p_x``, ``p_y``, ``p_yaw`` (the swing foot in the support foot's frame, exact).
    """
    legs = np.where(truth["leg"].to_numpy() == "left", 0, 1)
    centroids = []
    for prefix, leg in (("", legs), ("other_", 1 - legs)):
        sole = truth[[f"{prefix}x", f"{prefix}y", f"{prefix}z"]].to_numpy()
        quat = truth[[f"{prefix}qw", f"{prefix}qx", f"{prefix}qy", f"{prefix}qz"]].to_numpy()
        offsets = np.stack([foot_centroid_offset(0, dims), foot_centroid_offset(1, dims)])[leg]
        centroids.append(sole + quat_rotate(quat, offsets))
    swing, support = centroids
    trunk_yaw = truth["trunk_yaw"].to_numpy()
    q_xy = rotate(swing[:, :2] - support[:, :2], -trunk_yaw)
    p = relative_pose(
        support[:, :2], truth["other_yaw"].to_numpy(), swing[:, :2], truth["yaw"].to_numpy()
    )
    return pd.DataFrame(
        {
            "time": truth["time"].to_numpy(),
            "tick": truth["tick"].to_numpy(),
            "leg": truth["leg"].to_numpy(),
            "q_sagittal": q_xy[:, 0],
            "q_lateral": q_xy[:, 1],
            "q_yaw": wrap_angle(truth["yaw"].to_numpy() - trunk_yaw),
            "p_x": p[:, 0],
            "p_y": p[:, 1],
            "p_yaw": p[:, 2],
        }
    )


def match_steps(
    detected_time: NDArray[np.float64],
    detected_leg: NDArray[np.object_],
    true_time: NDArray[np.float64],
    true_leg: NDArray[np.object_],
    tolerance: float,
) -> NDArray[np.int64]:
    """Pair each detected step with a true touch-down of the same leg within ``tolerance`` [s].

    Greedy by time difference, one-to-one. Returns, per detected step, the index of its true
    touch-down or -1.
    """
    detected_time = np.asarray(detected_time, dtype=np.float64)
    true_time = np.asarray(true_time, dtype=np.float64)
    match = np.full(len(detected_time), -1, dtype=np.int64)
    if not len(detected_time) or not len(true_time):
        return match
    order = np.argsort(true_time)
    candidates = []
    for i, (t, leg) in enumerate(zip(detected_time, detected_leg, strict=True)):
        lo = np.searchsorted(true_time[order], t - tolerance)
        hi = np.searchsorted(true_time[order], t + tolerance, side="right")
        for j in order[lo:hi]:
            if true_leg[j] == leg:
                candidates.append((abs(true_time[j] - t), i, j))
    taken: set[int] = set()
    for _, i, j in sorted(candidates):
        if match[i] < 0 and j not in taken:
            match[i] = j
            taken.add(j)
    return match
