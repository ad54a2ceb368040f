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
    names = {  # the paper's q_y, q_x and theta
        "sagittal": ("pitch", "sagittal (forward) step [cm]"),
        "lateral": ("roll", "lateral step [cm]"),
        "yaw": ("yaw", "step yaw [deg]"),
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
    ax.set_xlabel("lateral, in the support foot's frame [cm]")
    ax.set_ylabel("forward [cm]")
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
    ax.axhline(kinematic_cm, color="tab:red", ls="--", label=f"kinematic, {kinematic_cm:.2f} cm")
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


def plot_planning(
    rows: dict[str, list[dict[str, object]]],
    axes: Axes | np.ndarray,
    methods: tuple[str, ...] = (),
) -> list[Axes]:
    """Final position error of every planned walk, one panel per ``rows`` key (a robot and its
    mode), one curve per method (share of targets within a given error; falls never arrive);
    ``methods`` get one colour each in every panel, in their order."""
    palette = ("tab:blue", "tab:red", "tab:gray", "tab:green", "tab:purple")
    colours = dict(zip(methods, palette, strict=False))
    for ax, (title, mine) in zip(np.atleast_1d(axes), rows.items(), strict=False):
        for method in [m for m in colours if any(r["method"] == m for r in mine)] + sorted(
            {r["method"] for r in mine} - set(colours)
        ):
            err = np.sort([100 * r["position_error"] for r in mine if r["method"] == method])
            share = np.arange(1, len(err) + 1) / len(err)
            ok = np.isfinite(err)
            ax.step(err[ok], share[ok], where="post", label=method, color=colours.get(method))
        ax.axvline(
            100 * HIT_POSITION, color="grey", ls="--", lw=0.8,
            label=f"{100 * HIT_POSITION:g} cm: a hit (half a tennis ball)",
        )  # fmt: skip
        ax.set_xscale("log")
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("final foot position error [cm]")
        ax.set_ylabel("share of targets")
        ax.set_title(title)
        ax.legend(fontsize=7, loc="lower right")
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


def plot_drift(table: pd.DataFrame, ax: Axes, quantity: str = "position") -> Axes:
    """Dead-reckoning drift against horizon [s] of one robot, one line per model/target, with
    95 % intervals (rows of the results table's ``dead_reckoning`` section for one robot):
    ``position`` [cm] or ``heading`` [deg]."""
    metric, label = (
        ("position_mean_cm", "position drift [cm]")
        if quantity == "position"
        else ("yaw_mean_deg", "heading drift [deg]")
    )
    mine = table[(table["metric"] == metric) & ~table["detail"].str.contains(",")]
    mine = mine[mine["n"] > 0]
    for (model, target), by in mine.groupby(["model", "target"], sort=False):
        h = by["detail"].str.removesuffix(" s").astype(float).to_numpy()
        order = np.argsort(h)
        v, lo, hi = (by[c].to_numpy()[order] for c in ("value", "low", "high"))
        name = f"{model}/{target}" if target else model
        ax.errorbar(h[order], v, yerr=[v - lo, hi - v], marker="o", ms=3, capsize=2, label=name)
    ax.set_xlabel("horizon [s]")
    ax.set_ylabel(label)
    ax.set_xscale("log")
    ax.minorticks_off()
    ticks = sorted(set(mine["detail"].str.removesuffix(" s").astype(float)))
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return ax


def plot_feedback(table: pd.DataFrame, detail: str = "per step", ax: Axes | None = None) -> Axes:
    """Open loop beside feedback for one robot (its rows of the results table's ``modes``
    section): each model's per-step error (``detail`` "per step") or 5-s drift ("5 s") [cm],
    as bars with 95 % intervals."""
    ax = _axes(ax)
    mine = table[(table["metric"] == "position_mean_cm") & (table["detail"] == detail)]
    names = list(dict.fromkeys(mine["model"] + "/" + mine["target"]))
    x = np.arange(len(names))
    for offset, mode, colour in ((-0.2, "open loop", "tab:gray"), (0.2, "feedback", "tab:green")):
        by = mine[mine["mode"] == mode]
        by = by.set_index(by["model"] + "/" + by["target"]).reindex(names)
        v = by["value"].to_numpy()
        err = [v - by["low"].to_numpy(), by["high"].to_numpy() - v]
        ax.bar(x + offset, v, width=0.4, yerr=err, capsize=2, label=mode, color=colour)
    ax.set_xticks(x, names, rotation=30, ha="right")
    ax.set_ylabel("per-step error [cm]" if detail == "per step" else "5-s drift [cm]")
    ax.legend()
    return ax


def plot_prediction_comparison(table: pd.DataFrame, ax: Axes | None = None) -> Axes:
    """Paper Fig. 8, lower right: the kinematic and the learned model's mean error in every
    experiment of the paper's table (its rows of the results table's ``prediction`` section),
    with 95 % intervals."""
    ax = _axes(ax)
    mine = table[
        (table["metric"] == "position_mean_cm") & table["model"].isin(["kinematic", "learned"])
    ]
    keys = list(dict.fromkeys(zip(mine["robot"], mine["folds"], mine["group"], strict=True)))
    x = np.arange(len(keys))
    for offset, model, colour in ((-0.2, "kinematic", "tab:red"), (0.2, "learned", "tab:blue")):
        rows = [
            mine[(mine["robot"] == r) & (mine["folds"] == f) & (mine["group"] == g) & (mine["model"] == model)].iloc[0]
            for r, f, g in keys
        ]  # fmt: skip
        v = np.array([r["value"] for r in rows])
        err = [v - np.array([r["low"] for r in rows]), np.array([r["high"] for r in rows]) - v]
        ax.bar(x + offset, v, width=0.4, yerr=err, capsize=2, color=colour, label=model)
    pooled = {
        g: " + ".join(
            dict.fromkeys(mine.loc[(mine["group"] == g) & (mine["robot"] != "all"), "robot"])
        )
        for g in set(mine["group"])
    }
    labels = [f"{pooled[g] if r == 'all' else r}, {f}" for r, f, g in keys]
    ax.set_xticks(x, labels, fontsize=8, rotation=35, ha="right", rotation_mode="anchor")
    ax.set_ylabel("mean position error [cm]")
    ax.legend()
    return ax
