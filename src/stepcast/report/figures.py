"""Figures of the paper's experiments. Each ``plot_<thing>(data, ax=None)`` draws on an Axes and
returns it; the library never calls ``plt.show()``."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # files only; stepcast never opens windows
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.axes import Axes

from stepcast.atomic import atomic_file
from stepcast.gait.control import GaitConfig
from stepcast.gait.cpg import LEGS
from stepcast.plan.closed_loop import HIT_POSITION, Walk
from stepcast.predict.base import AXES, AXIS_ANGLE, footstep_errors, leg_angle_features, unmirror
from stepcast.predict.linear import LearnedPredictor
from stepcast.predict.validation import step_arrays

ROBOT_COLOURS = {"ariane": "tab:blue", "conny": "tab:orange"}


def _axes(ax: Axes | None) -> Axes:
    return ax if ax is not None else plt.figure().add_subplot()


def plot_fitted_line(
    steps: pd.DataFrame, gait: GaitConfig, axis: str, ax: Axes | None = None
) -> Axes:
    """Paper Fig. 8: one footstep axis against its leg angle, the fitted line and +-1 sigma."""
    ax = _axes(ax)
    g, leg, q, _ = step_arrays(steps)
    learned = LearnedPredictor(gait).fit(g, leg, q)
    a = AXES.index(axis)
    angle = AXIS_ANGLE[axis]
    x = leg_angle_features(g, leg, gait)[:, angle]
    y = unmirror(q, leg)[:, a]
    scale = 100.0 if axis != "yaw" else np.degrees(1.0)
    for robot, colour in ROBOT_COLOURS.items():
        m = (steps["robot"] == robot).to_numpy()
        if m.any():
            ax.scatter(np.degrees(x[m]), scale * y[m], s=3, alpha=0.35, color=colour, label=robot)
    line = np.linspace(x.min(), x.max(), 50)
    model = learned.model
    fit = model.coef_[a] * line + model.intercept_[a]
    sigma = model.residual_std_[a]
    ax.plot(np.degrees(line), scale * fit, color="black", lw=1.5, label="fitted line")
    ax.fill_between(
        np.degrees(line),
        scale * (fit - sigma),
        scale * (fit + sigma),
        color="grey",
        alpha=0.3,
        label="+-1 sigma",
    )
    names = {
        "sagittal": ("pitch", "sagittal step q_y [cm]"),
        "lateral": ("roll", "lateral step q_x [cm]"),
        "yaw": ("yaw", "step rotation theta [deg]"),
    }
    ax.set_xlabel(f"stepping leg {names[axis][0]} at the exchange [deg]")
    ax.set_ylabel(names[axis][1])
    ax.legend(loc="best", fontsize=7, markerscale=3)
    return ax


def plot_working_space(
    steps: pd.DataFrame, predicted_p: np.ndarray, ax: Axes | None = None
) -> Axes:
    """Paper Fig. 9: where the feet land in the support foot's frame, coloured by prediction error."""
    ax = _axes(ax)
    _, _, _, p = step_arrays(steps)
    position, _ = footstep_errors(predicted_p, p)
    order = np.argsort(position)
    art = ax.scatter(
        100 * p[order, 1],
        100 * p[order, 0],
        c=100 * position[order],
        s=5,
        cmap="viridis",
        vmin=0,
        vmax=max(1e-6, float(np.percentile(100 * position, 98))),
    )
    ax.figure.colorbar(art, ax=ax, label="learned prediction error [cm]")
    ax.set_xlabel("p_y: lateral in the support foot's frame [cm]")
    ax.set_ylabel("p_x: forward [cm]")
    ax.set_aspect("equal")
    ax.axvline(0, color="grey", lw=0.5)
    return ax


def plot_learning_curve(
    curve: dict[int, dict[str, float]], kinematic_cm: float, ax: Axes | None = None
) -> Axes:
    """Learned error against training-set size, with the kinematic error as a line."""
    ax = _axes(ax)
    sizes = sorted(curve)
    mean = [curve[s]["position_mean_cm"] for s in sizes]
    std = [curve[s]["position_std_cm"] for s in sizes]
    ax.errorbar(sizes, mean, yerr=std, marker="o", capsize=3, label="learned")
    ax.axhline(kinematic_cm, color="tab:red", ls="--", label="kinematic")
    ax.set_xscale("log")
    ax.set_xlabel("training steps")
    ax.set_ylabel("mean position error [cm]")
    ax.legend()
    return ax


def plot_error_vs_step_size(
    size: np.ndarray, error_by_model: dict[str, np.ndarray], ax: Axes | None = None
) -> Axes:
    """Mean error in bins of step size (how far the foot lands from its halt-pose position)."""
    ax = _axes(ax)
    edges = np.quantile(size, np.linspace(0, 1, 9))
    centres = 0.5 * (edges[1:] + edges[:-1])
    index = np.clip(np.searchsorted(edges, size, side="right") - 1, 0, len(centres) - 1)
    for name, err in error_by_model.items():
        mean = [
            err[index == i].mean() if np.any(index == i) else np.nan for i in range(len(centres))
        ]
        ax.plot(100 * centres, 100 * np.asarray(mean), marker="o", label=name)
    ax.set_xlabel("step size |p - p_halt| [cm]")
    ax.set_ylabel("mean position error [cm]")
    ax.legend(fontsize=8)
    return ax


def save_figure(fig: plt.Figure, path) -> None:
    """Write ``fig`` as a PNG, atomically, and close it."""
    with atomic_file(path) as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png", metadata={"Software": None})
    plt.close(fig)


def plot_planning(rows: list[dict[str, object]], axes: Axes | np.ndarray) -> list[Axes]:
    """Final position error of every planned walk, one panel per robot, one curve per method
    (share of targets within a given error; falls never arrive)."""
    robots = sorted({r["robot"] for r in rows})
    for ax, robot in zip(np.atleast_1d(axes), robots, strict=False):
        for method in sorted({r["method"] for r in rows}):
            err = np.sort(
                [
                    100 * r["position_error"]
                    for r in rows
                    if r["robot"] == robot and r["method"] == method
                ]
            )
            share = np.arange(1, len(err) + 1) / len(err)
            ok = np.isfinite(err)
            ax.step(err[ok], share[ok], where="post", label=method)
        ax.axvline(100 * HIT_POSITION, color="grey", ls="--", lw=0.8)
        ax.set_xscale("log")
        ax.set_xlabel("final foot position error [cm]")
        ax.set_ylabel("share of targets")
        ax.set_title(robot)
        ax.legend(fontsize=7)
    return list(np.atleast_1d(axes))


def plot_walk(walk: Walk, ax: Axes | None = None) -> Axes:
    """One closed-loop walk from above: the first plan, the footsteps walked, and the target."""
    ax = _axes(ax)
    colours = ("tab:blue", "tab:orange")
    for points, marker, label in (
        (walk.first_plan, "x", "first plan"),
        (walk.walked, "o", "walked"),
    ):
        for leg in (0, 1):
            mine = [p for p in points if p[0] == leg]
            if mine:
                xy = np.array([p[1:3] for p in mine])
                ax.plot(
                    xy[:, 0],
                    xy[:, 1],
                    marker,
                    ms=4,
                    color=colours[leg],
                    alpha=0.8,
                    label=f"{label}, {LEGS[leg]}",
                    mfc="none" if marker == "o" else None,
                )
    tx, ty, tyaw = walk.target
    ax.add_patch(
        plt.Circle((tx, ty), HIT_POSITION, color="green", alpha=0.3, label="target (tennis ball)")
    )
    ax.arrow(tx, ty, 0.08 * np.cos(tyaw), 0.08 * np.sin(tyaw), width=0.005, color="green")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=7)
    return ax


def plot_drift(
    drift: dict[str, dict[str, dict[str, float]]], ax, quantity: str = "position"
) -> None:
    """Dead-reckoning drift against horizon [s], one line per predictor
    (``predict.odometry.drift``'s result): ``position`` [cm] or ``heading`` [deg]."""
    key, label = (
        ("position_mean_cm", "position drift [cm]")
        if quantity == "position"
        else ("yaw_mean_deg", "heading drift [deg]")
    )
    for name, by_horizon in drift.items():
        horizons = [float(h) for h in by_horizon if by_horizon[h]["windows"]]
        values = [by_horizon[f"{h:g}"][key] for h in horizons]
        ax.plot(horizons, values, marker="o", label=name)
    ax.set_xlabel("horizon [s]")
    ax.set_ylabel(label)
    ax.set_xscale("log")
    ax.minorticks_off()
    ticks = sorted({float(h) for by in drift.values() for h in by if by[h]["windows"]})
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"dead reckoning: {quantity} drift against horizon")


def plot_feedback(
    robot_metrics: dict[str, object], quantity: str = "per_step", ax: Axes | None = None
) -> Axes:
    """Open loop beside feedback for one robot (``metrics["feedback"]["robots"][robot]``): each
    model's per-step error (``quantity`` "per_step") or 5-s drift ("drift_5s") [cm], as bars."""
    ax = _axes(ax)
    predictors = robot_metrics["predictors"]  # type: ignore[index]
    names = list(predictors["open_loop"])
    x = np.arange(len(names))
    for offset, (mode, label, colour) in zip(
        (-0.2, 0.2),
        (("open_loop", "open loop", "tab:gray"), ("feedback", "feedback", "tab:green")),
        strict=True,
    ):
        values = [predictors[mode][n][quantity]["position_mean_cm"] for n in names]
        ax.bar(x + offset, values, width=0.4, label=label, color=colour)
    ax.set_xticks(x, names, rotation=30, ha="right")
    ax.set_ylabel("per-step error (cm)" if quantity == "per_step" else "5-s drift (cm)")
    ax.legend()
    return ax
