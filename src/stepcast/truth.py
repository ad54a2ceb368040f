"""Ground truth from the simulator: every foot touch-down, and the trunk pose (DESIGN 4).

Pure array code over a ``SessionRecord``'s contact forces and poses, so that it can be tested on
synthetic signals.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from stepcast.cpg import LEGS


def quat_yaw(quat: NDArray[np.float64]) -> NDArray[np.float64]:
    """Heading (yaw of the x axis) of (w, x, y, z) quaternions, shape (..., 4) -> (...) [rad]."""
    w, x, y, z = np.moveaxis(np.asarray(quat, dtype=np.float64), -1, 0)
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def touchdown_ticks(
    in_contact: NDArray[np.bool_], valid: NDArray[np.bool_], min_airborne: int = 3
) -> NDArray[np.int64]:
    """Ticks at which a foot lands: in contact after at least ``min_airborne`` ticks in the air.

    Args:
        in_contact: shape (n,), the foot's contact state per tick.
        valid: shape (n,), False where the record must not be used (falls, resets, settling).
        min_airborne: ticks off the ground before a contact counts as a touch-down, so that a foot
            that chatters on landing is one touch-down.

    Returns:
        Tick indices, ascending.
    """
    contact = np.asarray(in_contact, dtype=bool)
    tick = np.arange(len(contact))
    # the last tick in contact strictly before each tick (-1: none yet)
    last = np.maximum.accumulate(np.where(contact, tick, -1))
    previous = np.concatenate(([-1], last[:-1]))
    airborne_before = tick - 1 - previous
    ticks = np.flatnonzero(
        contact & (airborne_before >= min_airborne) & np.asarray(valid, dtype=bool)
    )
    return ticks[ticks > 0]


def touchdowns(
    time: NDArray[np.float64],
    contact_force: NDArray[np.float64],
    sole_position: NDArray[np.float64],
    sole_quaternion: NDArray[np.float64],
    valid: NDArray[np.bool_],
    threshold: float,
    min_airborne: int = 3,
) -> pd.DataFrame:
    """Table of every foot touch-down, sorted by time.

    Args:
        time: shape (n,) [s].
        contact_force: shape (n, 2) normal force per foot [N], ``cpg.LEGS`` order.
        sole_position: shape (n, 2, 3) world sole centres [m].
        sole_quaternion: shape (n, 2, 4) world sole orientations (w, x, y, z).
        valid: shape (n,).
        threshold: contact force above which a foot is on the ground [N].

    Returns:
        Columns ``time`` [s], ``tick``, ``leg`` ("left"/"right"), ``x``, ``y``, ``z`` [m],
        ``yaw`` [rad], ``qw``, ``qx``, ``qy``, ``qz``: the sole's world pose at touch-down.
    """
    rows = []
    for leg in range(2):
        ticks = touchdown_ticks(contact_force[:, leg] > threshold, valid, min_airborne)
        p = sole_position[ticks, leg]
        q = sole_quaternion[ticks, leg]
        rows.append(
            pd.DataFrame(
                {
                    "time": time[ticks],
                    "tick": ticks.astype(np.int64),
                    "leg": LEGS[leg],
                    "x": p[:, 0],
                    "y": p[:, 1],
                    "z": p[:, 2],
                    "yaw": quat_yaw(q),
                    "qw": q[:, 0],
                    "qx": q[:, 1],
                    "qy": q[:, 2],
                    "qz": q[:, 3],
                }
            )
        )
    table = pd.concat(rows, ignore_index=True)
    return table.sort_values(["tick", "leg"], kind="stable").reset_index(drop=True)
