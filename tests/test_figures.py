"""Figures draw the data they are given, on the Axes they are given."""

import math

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from stepcast.gait.control import GaitConfig
from stepcast.plan.closed_loop import HIT_POSITION, Walk
from stepcast.predict import KinematicPredictor, LearnedPredictor
from stepcast.predict.validation import step_arrays
from stepcast.report.figures import plot_fitted_line, plot_planning, plot_walk, save_figure

GAIT = GaitConfig()


@pytest.fixture
def steps(rng):
    n = 300
    g = rng.uniform(-1, 1, (n, 3))
    leg = np.where(rng.integers(0, 2, n) == 0, "left", "right")
    q = KinematicPredictor(GAIT).predict(g, leg) + rng.normal(0, 0.002, (n, 3))
    return pd.DataFrame(
        {"robot": "ariane", "session": "s", "time": np.arange(n), "leg": leg}
        | dict(zip(("sagittal", "lateral", "turn"), g.T, strict=True))
        | dict(zip(("q_sagittal", "q_lateral", "q_yaw"), q.T, strict=True))
    )


def test_fitted_line_is_the_learned_line(steps):
    fig, ax = plt.subplots()
    assert plot_fitted_line(steps, GAIT, "sagittal", ax) is ax
    g, leg, q, _ = step_arrays(steps)
    model = LearnedPredictor(GAIT).fit(g, leg, q).model
    (line,) = [artist for artist in ax.lines if artist.get_label() == "fitted line"]
    x, y = line.get_data()
    np.testing.assert_allclose(y, 100 * (model.coef_[0] * np.radians(x) + model.intercept_[0]))
    assert len(ax.collections[0].get_offsets()) == len(steps)  # every step is a point
    plt.close(fig)


def test_walk_and_planning_figures(tmp_path):
    walk = Walk((1.0, 0.5, 0.3), 0, walked=[(0, 0.9, 0.5, 0.3), (1, 1.0, 0.4, 0.3)])
    ax = plot_walk(walk)
    (circle,) = ax.patches[:1]
    assert circle.get_radius() == HIT_POSITION and circle.center == (1.0, 0.5)
    save_figure(ax.figure, tmp_path / "walk.png")
    assert (tmp_path / "walk.png").read_bytes()[:4] == b"\x89PNG"
    rows = {
        f"{r}, open loop": [
            {"robot": r, "method": m, "position_error": e}
            for m in ("a", "b")
            for e in (0.01, 0.02, math.inf)
        ]
        for r in ("ariane", "conny")
    }
    fig, axes = plt.subplots(1, 2)
    drawn = plot_planning(rows, axes)
    assert [a.get_title() for a in drawn] == ["ariane, open loop", "conny, open loop"]
    assert "a hit" in drawn[0].lines[-1].get_label()  # the threshold line says what it is
    assert all(len(a.lines) == 3 for a in drawn)  # two methods and the hit radius
    plt.close(fig)


def test_drift_figure_from_table_rows():
    """The drift panel of the report and of `stepcast odometry`: one line per model, with its
    intervals, the axes named by the quantity."""
    from stepcast.report.figures import plot_drift
    from stepcast.report.tables import drift_table

    by = {
        f"{h:g}": {"windows": 4, "position_mean_cm": h, "yaw_mean_deg": 2 * h,
                   "position_mean_ci_cm": [0.5 * h, 1.5 * h], "yaw_mean_ci_deg": [h, 3 * h]}
        for h in (1.0, 5.0)
    }  # fmt: skip
    table = drift_table({"hybrid/footprint": by, "kinematic/paper": by}, section="odometry")
    fig, axes = plt.subplots(1, 2)
    plot_drift(table, axes[0], "position")
    plot_drift(table, axes[1], "heading")
    assert axes[0].get_ylabel() == "position drift [cm]"
    assert axes[1].get_ylabel() == "heading drift [deg]"
    assert [t.get_text() for t in axes[0].get_legend().get_texts()] == [
        "hybrid/footprint", "kinematic/paper"
    ]  # fmt: skip
    plt.close(fig)
