"""``stepcast odometry``: a recording dead-reckoned step by step with a footprint model, and its
drift against the capture where the recording has one."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from stepcast.atomic import atomic_directory, write_json, write_table
from stepcast.errors import InvalidConfigError
from stepcast.gait.control import GaitConfig
from stepcast.mocap.steps import PAIRED_COLUMNS, gait_log_steps, read_table, recording_steps
from stepcast.predict.base import FOOTPRINT, Predictor, require_target
from stepcast.predict.model_file import load_model
from stepcast.predict.models import TermPredictor
from stepcast.predict.odometry import HORIZONS, dead_reckon, drift
from stepcast.predict.validation import usable_steps
from stepcast.sim.robots import load_robot
from stepcast.sim.session import read_metadata, session_steps


def recording_of(
    source: Path,
    predictor: Predictor,
    gait_log: Path | None = None,
    gait_map: Path | None = None,
    clock_offset: float | str | None = None,
    groups: Path | None = None,
    robot: str | None = None,
) -> tuple[pd.DataFrame, GaitConfig]:
    """The steps of a session directory, a C3D file with its ``gait_log``, or a gait log alone,
    and the gait they were walked with (``robot``'s, else the model's)."""
    suffix = source.suffix.lower()
    gait = load_robot(robot).gait if robot else predictor.gait
    if source.is_dir():
        read_metadata(source)
        return session_steps(source), predictor.gait
    if suffix == ".c3d":
        if gait_log is None:
            raise InvalidConfigError("a C3D file needs its robot's --gait-log for the commands")
        steps = recording_steps(
            source, groups, gait_log, gait, gait_map=gait_map, clock_offset=clock_offset
        )
        return steps, gait
    if suffix in (".parquet", ".csv"):
        return gait_log_steps(
            read_table(source, "gait log", PAIRED_COLUMNS), gait, str(source)
        ), gait
    raise InvalidConfigError(
        f"{str(source)!r}: give a session directory, a .c3d file or a gait log (.parquet/.csv)"
    )


def odometry(
    source: Path,
    model: Path,
    out: Path,
    horizons: tuple[float, ...] | None = None,
    **recording: object,
) -> dict[str, object]:
    """Dead-reckon ``source`` (``recording_of``, with ``recording``'s options) with the footprint
    model file ``model``; writes the directory ``out``: ``odometry.parquet`` (a pose per step),
    ``odometry.json`` and, where the recording was captured, the drift at ``horizons`` [s] of
    the model and of the kinematic model (``drift.png``). Returns ``odometry.json``'s content."""
    import matplotlib.pyplot as plt

    from stepcast.report.figures import plot_drift, save_figure
    from stepcast.report.tables import drift_table

    predictor = load_model(model)
    require_target(predictor, FOOTPRINT, "dead reckoning (it chains footprints)", str(model))
    steps, gait = recording_of(source, predictor, **recording)  # type: ignore[arg-type]
    captured = "swing_foot_x" in steps.columns
    if captured:
        steps = usable_steps(steps)
    if len(steps) < 2:
        raise InvalidConfigError(
            f"{str(source)!r}: {len(steps)} usable steps; dead reckoning needs 2"
        )
    steps = steps.sort_values("time", kind="stable").reset_index(drop=True)
    duration = float(steps["time"].iloc[-1] - steps["time"].iloc[0])
    if horizons and max(horizons) > duration:
        raise InvalidConfigError(
            f"--horizons {max(horizons):g} s is longer than the recording's {duration:.1f} s of "
            "steps"
        )
    horizons = horizons or tuple(h for h in HORIZONS if h <= duration)
    first = None
    if captured:
        first = steps[["support_foot_x", "support_foot_y", "support_foot_yaw"]].to_numpy()[0]
    poses = dead_reckon(steps, predictor, first)
    result: dict[str, object] = {"model": str(model), "steps": len(poses)}
    with atomic_directory(out) as tmp:
        if captured:
            for axis in ("x", "y", "yaw"):
                poses[f"measured_{axis}"] = steps[f"swing_foot_{axis}"].to_numpy(dtype=float)
            g = steps[["sagittal", "lateral", "turn"]].to_numpy(dtype=float)
            leg = steps["leg"].to_numpy()
            kinematic = TermPredictor("kinematic", "paper", gait, predictor.dims)
            footsteps = {
                f"{predictor.name} (footprint)": (predictor.footsteps(g, leg), "footprint"),
                "kinematic": (kinematic.footsteps(g, leg), "paper"),
            }
            result["drift"] = drift(steps, footsteps, horizons)
            fig, axes = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
            for ax, quantity in zip(axes, ("position", "heading"), strict=True):
                plot_drift(drift_table(result["drift"], section="odometry"), ax, quantity)
            save_figure(fig, tmp / "drift.png")
        write_table(poses, tmp / "odometry.parquet")
        write_json(tmp / "odometry.json", _no_nan(result))
    return {**result, "summary": _summary(result, predictor.name)}


def _summary(result: dict, name: str) -> str:
    """One line: the steps dead-reckoned and, where measured, the drift at 5 s (or the longest
    horizon) of the model and of the kinematic model."""
    line = f"{result['steps']} steps dead-reckoned"
    if "drift" not in result:
        return line
    mine, base = result["drift"][f"{name} (footprint)"], result["drift"]["kinematic"]
    measured = [h for h in mine if mine[h]["windows"]]
    if not measured:
        return (
            f"{line}; no window of {', '.join(f'{h} s' for h in mine)} of uninterrupted walking: "
            "no drift measured"
        )
    h = "5" if "5" in measured else measured[-1]
    return (
        f"{line}; drift after {h} s {mine[h]['position_mean_cm']:.2f} cm, "
        f"{mine[h]['yaw_mean_deg']:.2f} deg (kinematic {base[h]['position_mean_cm']:.2f} cm, "
        f"{base[h]['yaw_mean_deg']:.2f} deg; {mine[h]['windows']} windows)"
    )


def _no_nan(value: object) -> object:
    """``value`` with NaN (a mean over no window) as null: JSON has no NaN."""
    if isinstance(value, dict):
        return {k: _no_nan(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_no_nan(v) for v in value]
    if isinstance(value, float) and value != value:
        return None
    return value
