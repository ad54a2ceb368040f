"""Dead reckoning: chained predicted footsteps as odometry, and its drift against measured feet.

A window starts at a step whose previous step (the other foot) landed at most ``FOOTPRINT_BREAK``
before, and runs for ``horizon`` seconds of uninterrupted walking. Its start pose is measured; from
there each step's predicted footstep is chained: for a ``paper`` model p = T(q) from the support
foot's pose at the step (where the support foot is then), for a ``footprint`` model f from where
the other foot landed. Drift is the distance [cm] and heading difference [deg] between the chained
pose of the window's last landing and the measured one.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from stepcast.gait.control import COMMAND_FIELDS, GaitConfig
from stepcast.geometry import wrap_angle
from stepcast.intervals import BLOCK_SECONDS, mean_interval, ratio_interval
from stepcast.predict.base import FOOTPRINT, leg_indices, require_target
from stepcast.predict.models import FOOTPRINT_BREAK, TermPredictor, footprint_targets, target_values
from stepcast.predict.validation import folds, step_arrays
from stepcast.robot.dimensions import NOMINAL
from stepcast.robot.kinematics import BodyPlan

HORIZONS = (1.0, 2.0, 5.0, 10.0, 30.0)  # [s]
#: drift is compared with the kinematic model's, window by window, as a ratio of means
KINEMATIC = "kinematic/paper"
START_EVERY = 5  # a window starts at every fifth step


def chain(start: NDArray[np.float64], footsteps: NDArray[np.float64]) -> NDArray[np.float64]:
    """Poses (m + 1, 3) from ``start`` (x, y, yaw) after each footstep (m, 3) in turn, each in the
    frame of the pose before it. Headings are left unwrapped."""
    heading = start[2] + np.concatenate([[0.0], np.cumsum(footsteps[:, 2])])
    c, s = np.cos(heading[:-1]), np.sin(heading[:-1])
    moves = np.column_stack(
        [c * footsteps[:, 0] - s * footsteps[:, 1], s * footsteps[:, 0] + c * footsteps[:, 1]]
    )
    xy = start[:2] + np.concatenate([[[0.0, 0.0]], np.cumsum(moves, axis=0)])
    return np.column_stack([xy, heading])


def _windows(
    t: NDArray[np.float64], startable: NDArray[np.bool_], horizon: float
) -> list[tuple[int, int]]:
    gap = np.concatenate([[0], np.cumsum(np.diff(t) > FOOTPRINT_BREAK)])
    out = []
    for start in range(0, len(t), START_EVERY):
        if not startable[start]:
            continue
        end = int(np.searchsorted(t, t[start] + horizon))
        if end < len(t) and gap[end] == gap[start]:
            out.append((start, end))
    return out


#: A window's command region: the component of its mean |g| that is more than twice each other
#: (sagittal: straight), else mixed.
REGIONS = ("straight", "lateral", "turning", "mixed")


def command_region(g: NDArray[np.float64]) -> str:
    """The region of a window's commands (n, 3): ``REGIONS``."""
    mean = np.abs(g).mean(axis=0)
    first = int(np.argmax(mean))
    others = np.delete(mean, first)
    return REGIONS[first] if mean[first] > 2 * others.max() else "mixed"


def drift(
    steps: pd.DataFrame,
    footsteps: dict[str, tuple[NDArray[np.float64], str]],
    horizons: Sequence[float] = HORIZONS,
    allowed: NDArray[np.int64] | None = None,
) -> dict[str, dict[str, dict[str, object]]]:
    """Drift of each predictor's chained footsteps, per horizon.

    Args:
        steps: a steps table (measured foot poses), any order.
        footsteps: per name, ``(footsteps (n, 3) in the table's row order, target)``.
        allowed: per row, a group label (a cross-validation fold); a window must stay within one.

    Long on purpose: the one loop over sessions, horizons and windows, then the paired ratios.

    Returns:
        ``{name: {horizon: {"windows", "position_mean_cm", "yaw_mean_deg", "regions": {region:
        {"windows", "position_mean_cm", "yaw_mean_deg"}}}}}`` (horizon as text; ``REGIONS``);
        per horizon also ``position_mean_ci_cm`` and ``yaw_mean_ci_deg`` (95 % intervals, windows
        resampled by the 20-s span they start in, ``intervals``), and, where ``KINEMATIC`` is
        among ``footsteps``, ``position_ratio_to_kinematic`` and ``yaw_ratio_to_kinematic``:
        ``[ratio of means, low, high]`` on the same windows.
    """
    errors: dict[str, dict[float, list[tuple[float, float, str, str]]]] = {
        name: {h: [] for h in horizons} for name in footsteps
    }
    has_previous = np.isfinite(footprint_targets(steps)).all(axis=1)
    group = np.zeros(len(steps), dtype=np.int64) if allowed is None else np.asarray(allowed)
    for key, rows in steps.groupby(["robot", "session"], sort=True).indices.items():
        rows = rows[np.argsort(steps["time"].to_numpy()[rows], kind="stable")]
        s = steps.iloc[rows]
        t = s["time"].to_numpy(dtype=float)
        landing = s[["swing_foot_x", "swing_foot_y", "swing_foot_yaw"]].to_numpy(dtype=float)
        support = s[["support_foot_x", "support_foot_y", "support_foot_yaw"]].to_numpy(dtype=float)
        g = s[list(COMMAND_FIELDS)].to_numpy(dtype=float)
        for horizon in horizons:
            for start, end in _windows(t, has_previous[rows], horizon):
                if len(set(group[rows[start : end + 1]])) != 1:
                    continue
                region = command_region(g[start : end + 1])
                block = f"{key}/{int((t[start] - t[0]) // BLOCK_SECONDS)}"  # intervals
                for name, (p, target) in footsteps.items():
                    first = support[start] if target == "paper" else landing[start - 1]
                    pose = chain(first, p[rows[start : end + 1]])[-1]
                    errors[name][horizon].append(
                        (
                            float(np.hypot(*(pose[:2] - landing[end, :2]))),
                            float(abs(wrap_angle(pose[2] - landing[end, 2]))),
                            region,
                            block,
                        )
                    )
    out = {
        name: {
            f"{h:g}": {
                **_mean(v, interval=True),
                "regions": {r: _mean([e for e in v if e[2] == r]) for r in REGIONS},
            }
            for h, v in by_horizon.items()
        }
        for name, by_horizon in errors.items()
    }
    for h in horizons if KINEMATIC in errors else ():  # every model saw the same windows: paired
        base = np.array([e[:2] for e in errors[KINEMATIC][h]]).reshape(-1, 2)
        blocks = pd.factorize(np.array([e[3] for e in errors[KINEMATIC][h]], dtype=object))[0]
        for name, by_horizon in errors.items():
            if name == KINEMATIC or not by_horizon[h]:
                continue
            mine = np.array([e[:2] for e in by_horizon[h]])
            for i, quantity in ((0, "position"), (1, "yaw")):
                out[name][f"{h:g}"][f"{quantity}_ratio_to_kinematic"] = list(
                    ratio_interval(mine[:, i], base[:, i], blocks)
                )
    return out


def _mean(v: list[tuple[float, float, str, str]], interval: bool = False) -> dict[str, object]:
    """Windows and mean drift; with ``interval`` the means' 95 % block-bootstrap intervals."""
    out: dict[str, object] = {
        "windows": len(v),
        "position_mean_cm": float(100 * np.mean([e[0] for e in v])) if v else np.nan,
        "yaw_mean_deg": float(np.degrees(np.mean([e[1] for e in v]))) if v else np.nan,
    }
    if interval:
        blocks = pd.factorize(np.array([e[3] for e in v], dtype=object))[0]
        position = mean_interval(np.array([e[0] for e in v]), blocks)
        yaw = mean_interval(np.array([e[1] for e in v]), blocks)
        out["position_mean_ci_cm"] = [100 * x for x in position[1:]]
        out["yaw_mean_ci_deg"] = [float(np.degrees(x)) for x in yaw[1:]]
    return out


def cross_validated_footsteps(
    steps: pd.DataFrame,
    gait: GaitConfig,
    models: Sequence[tuple[str, str]],
    k: int = 4,
    dims: BodyPlan = NOMINAL,
) -> tuple[dict[str, tuple[NDArray[np.float64], str]], NDArray[np.int64]]:
    """Each ``(model, target)``'s footsteps of every step (n, 3, table row order), predicted by
    the model fitted on the other k - 1 contiguous time blocks, and each row's block.

    Returns:
        ``({"model/target": (footsteps, target)}, block per row)``.
    """
    fold = np.full(len(steps), -1, dtype=np.int64)
    predicted = {f"{m}/{t}": (np.full((len(steps), 3), np.nan), t) for m, t in models}
    rng = np.random.default_rng(0)  # time blocks draw nothing
    for i, test in enumerate(folds(steps, k, "blocks", rng)):
        fold[test] = i
        train = np.setdiff1d(np.arange(len(steps)), test)
        g, leg, _, _ = step_arrays(steps.iloc[train])
        g_test, leg_test, _, _ = step_arrays(steps.iloc[test])
        for model, target in models:
            y = target_values(steps.iloc[train], target)
            predictor = TermPredictor(model, target, gait, dims)
            if model != "kinematic":
                predictor.fit(g, leg, y)
            predicted[f"{model}/{target}"][0][test] = predictor.footsteps(g_test, leg_test)
    return predicted, fold


def cross_validated_drift(
    steps: pd.DataFrame,
    gait: GaitConfig,
    models: Sequence[tuple[str, str]],
    horizons: Sequence[float] = HORIZONS,
    k: int = 4,
    dims: BodyPlan = NOMINAL,
) -> dict[str, dict[str, dict[str, float]]]:
    """Drift of each ``(model, target)`` fitted on k - 1 contiguous time blocks and chained on the
    held-out block, every window inside one held-out block. Names are ``"model/target"``."""
    steps = steps.reset_index(drop=True)
    predicted, fold = cross_validated_footsteps(steps, gait, models, k, dims)
    return drift(steps, predicted, horizons, allowed=fold)


def dead_reckon(
    steps: pd.DataFrame, predictor: TermPredictor, start: NDArray[np.float64] | None = None
) -> pd.DataFrame:
    """The dead-reckoned landing pose of every step: the predictor's footprints chained in time
    order from ``start`` (the pose where the foot before the first step landed; the origin when
    None).

    Returns:
        Columns ``time``, ``leg``, ``x``, ``y`` [m], ``yaw`` [rad, unwrapped], in time order.
    """
    require_target(predictor, FOOTPRINT, "dead reckoning (it chains footprints)")
    s = steps.sort_values("time", kind="stable").reset_index(drop=True)
    g = s[list(COMMAND_FIELDS)].to_numpy(dtype=float)
    leg = leg_indices(s["leg"].to_numpy())
    poses = chain(
        np.zeros(3) if start is None else np.asarray(start, float), predictor.footsteps(g, leg)
    )
    return pd.DataFrame(
        {
            "time": s["time"].to_numpy(dtype=float),
            "leg": s["leg"].to_numpy(),
            "x": poses[1:, 0],
            "y": poses[1:, 1],
            "yaw": poses[1:, 2],
        }
    )
