"""Step detection and footsteps: known signals, the simulator's ground truth, a real recording."""

from pathlib import Path

import numpy as np
import pandas as pd

from stepcast.cli import main
from stepcast.gait.cpg import LEFT, LEGS, RIGHT
from stepcast.mocap.c3d import Recording, open_c3d, read_c3d
from stepcast.mocap.groups import GroupMap
from stepcast.mocap.steps import StepDetector, extract_steps, scan, trajectories
from stepcast.sim.session import detection_report, session_steps

ROOT = Path(__file__).resolve().parents[1]
HUMAN_DETECTOR = StepDetector(threshold=0.05, velocity_weight=0.05, lookback=0.2)


def synthetic_walk(n_steps: int = 12, rate: float = 100.0, period: int = 30):
    """Markers of a robot stepping forward: feet alternate, each lands at a known frame."""
    layout = {
        name: np.asarray(pos)
        for name, (_, _, pos) in __import__(
            "stepcast.robot.markers", fromlist=["MARKER_GROUPS"]
        ).MARKER_GROUPS.items()
    }
    n = (n_steps + 2) * period
    feet = np.zeros((n, 2, 3))
    feet[:, 0, 1], feet[:, 1, 1] = 0.06, -0.06
    landings = []
    for k in range(n_steps):
        leg = LEFT if k % 2 == 0 else RIGHT
        start, land = period * (k + 1), period * (k + 2)
        s = np.linspace(0, 1, land - start, endpoint=False)
        x0 = feet[start - 1, leg, 0]
        feet[start:land, leg, 0] = x0 + 0.1 * (1 - np.cos(np.pi * s)) / 2
        feet[start:land, leg, 2] = 0.03 * np.sin(np.pi * s)
        feet[land:, leg, 0] = x0 + 0.1
        landings.append((land, leg))
    points = np.zeros((n, 13, 3))
    hip_x = feet[:, :, 0].mean(axis=1)
    points[:, 0:4] = np.stack([hip_x, 0 * hip_x, 0.5 + 0 * hip_x], -1)[:, None] + layout["head"]
    points[:, 4:7] = np.stack([hip_x, 0 * hip_x, 0.3 + 0 * hip_x], -1)[:, None] + layout["hip"]
    points[:, 7:10] = feet[:, 0][:, None] + layout["left_foot"]
    points[:, 10:13] = feet[:, 1][:, None] + layout["right_foot"]
    from stepcast.robot.markers import marker_labels

    rec = Recording(tuple(marker_labels()), rate, 2, points, "mm", source="synthetic")
    return rec, landings


def detected(rec: Recording, chunk: int = 10_000) -> tuple[np.ndarray, np.ndarray]:
    """Data index and leg (``cpg.LEFT`` / ``RIGHT``) of every step found in ``rec``."""
    steps = scan(rec, GroupMap.stepcast().resolve(rec), StepDetector(), chunk).steps
    return steps["frame"].to_numpy(), np.array([LEGS.index(leg) for leg in steps["leg"]])


def test_detects_every_known_landing_at_its_frame():
    rec, landings = synthetic_walk()
    frames, legs = detected(rec)
    assert list(legs) == [leg for _, leg in landings]
    # within half the 5-frame smoothing window: a landing followed by standing still ends up to
    # two frames late, since the window still holds the landing motion until then
    np.testing.assert_allclose(frames, [f for f, _ in landings], atol=2)


def test_footsteps_of_the_known_walk():
    """A step-to walk: the left foot leads by 0.1 m, the right joins it; hips 0.12 m apart."""
    from stepcast.robot.markers import MARKER_GROUPS

    rec, _ = synthetic_walk()
    steps = extract_steps(rec, GroupMap.stepcast().resolve(rec))
    left = (steps["leg"] == "left").to_numpy()
    # 1 mm: the smoothing window at the step frame already sees the next swing begin
    np.testing.assert_allclose(steps["q_sagittal"][left], 0.1, atol=1e-3)
    np.testing.assert_allclose(steps["q_sagittal"][~left], 0.0, atol=1e-3)
    # the reference point is each foot group's centroid, off the foot's centre line
    offset = np.mean(np.asarray(MARKER_GROUPS["left_foot"][2])[:, 1]) - np.mean(
        np.asarray(MARKER_GROUPS["right_foot"][2])[:, 1]
    )
    np.testing.assert_allclose(steps["q_lateral"][left], 0.12 + offset, atol=1e-6)
    np.testing.assert_allclose(steps["q_lateral"][~left], -(0.12 + offset), atol=1e-6)
    np.testing.assert_allclose(steps["q_yaw"], 0.0, atol=1e-9)
    np.testing.assert_allclose(steps["trunk_heading"], 0.0, atol=1e-9)


def test_no_step_across_invalid_frames():
    rec, landings = synthetic_walk()
    points = rec.points.copy()
    land, _ = landings[4]
    points[land - 20 : land + 5, 7] = np.nan  # 25 frames: longer than the 10 frames filled
    broken = Recording(rec.labels, rec.rate, rec.first_frame, points, rec.units, source="synthetic")
    frames, _ = detected(broken)
    assert not np.any(np.abs(frames - land) <= 3)
    assert len(frames) == len(landings) - 1


def test_detection_against_ground_truth(ariane_session):
    """Issue targets at default noise: precision and recall >= 98 %, median timing <= 1 frame,
    footstep position error median <= 3 mm, yaw error median <= 1 degree."""
    report = detection_report(ariane_session)
    assert report["precision"] >= 0.98
    assert report["recall_observable"] >= 0.98  # long occlusions hide the rest
    assert report["recall"] >= 0.98  # the default capture has short occlusions only
    assert report["timing_median_frames"] <= 1.0
    assert report["position_median"] <= 0.003
    assert np.degrees(report["yaw_median"]) <= 1.0
    steps = session_steps(ariane_session)
    assert {"sagittal", "phase", "swing_leg_pitch", "true_q_sagittal"} <= set(steps.columns)


def test_steps_cli_on_sessions(ariane_session, tmp_path):
    out = tmp_path / "steps.parquet"
    assert main(["steps", str(ariane_session), "--out", str(out)]) == 0
    steps = pd.read_parquet(out)
    assert set(steps["robot"]) == {"ariane"} and len(steps) > 150


def test_real_recording_heading_and_foot_strikes(human_c3d):
    rec = read_c3d(human_c3d)
    groups = GroupMap.from_toml(ROOT / "docs" / "examples" / "plugingait.toml").resolve(rec)
    traj = trajectories(rec, groups, HUMAN_DETECTOR)
    # walking along +X: the pelvis heads along x
    assert abs(np.degrees(np.nanmedian(traj.trunk_yaw))) < 5.0
    steps = extract_steps(rec, groups, HUMAN_DETECTOR)
    frames = steps["frame"].to_numpy() - rec.first_frame
    strikes = [
        (e.context.lower(), rec.frame_of(e.time)) for e in rec.events if e.label == "Foot Strike"
    ]
    hits = [
        any(
            abs(f - frame) <= 5 and leg == side for f, leg in zip(frames, steps["leg"], strict=True)
        )
        for side, frame in strikes
    ]
    assert np.mean(hits) >= 0.8
    assert (steps["q_sagittal"] > 0.3).all()  # a person's step is half a metre forward


def test_a_recording_read_in_pieces_gives_the_bits_it_gives_read_whole(ariane_session):
    """Issue 27: ``steps`` reads a capture in pieces, so that memory does not grow with its
    length; at any piece size the steps, scores and checks are those of the whole recording."""
    path = ariane_session / "session.c3d"
    whole = read_c3d(path)
    groups = GroupMap.stepcast().resolve(whole)
    reference = scan(whole, groups, StepDetector(), chunk=whole.n_frames)
    assert len(reference.steps) > 100 and reference.implausible_samples >= 0
    for chunk in (61, 997):
        pieces = scan(open_c3d(path), groups, StepDetector(), chunk)
        pd.testing.assert_frame_equal(pieces.steps, reference.steps, check_exact=True)
        np.testing.assert_array_equal(pieces.score, reference.score)
        assert (pieces.reach, pieces.implausible_samples) == (
            reference.reach, reference.implausible_samples
        )  # fmt: skip
