"""The simulator from Python: statics at rest, walking on both models, the full mission and
its log read back message for message."""

import os
from pathlib import Path

import numpy as np
import pytest

import hexapod
from hexapod import sim

ROOT = Path(__file__).resolve().parents[2]


def test_simulated_walk_moves_forward_and_carries_its_weight():
    standing = sim.walk(0.0, 0.0, 0.0, duration=1.0, sim_dt=0.002)
    # At rest the feet carry the weight (statics: the sum of vertical contact forces is m g).
    fz = standing["foot_forces"][-10:, :, 2].sum(axis=1)
    np.testing.assert_allclose(fz, standing["mass"] * 9.81, rtol=0.02)
    w = sim.walk(0.05, 0.0, 0.0, duration=6.0, sim_dt=0.002, stick_slip=True)
    assert w["position"].shape == (300, 3) and w["joints"].shape == (300, 6, 3)
    assert w["in_contact"].dtype == np.bool_
    # Forward at most the commanded 0.10 m/s, and at least half of it after the ramp.
    dx = w["position"][-1, 0] - w["position"][0, 0]
    assert 0.25 < dx < 0.6, dx
    assert np.nanmin(w["zmp_margin"][50:]) > -0.05


def test_the_rigid_body_model_walks_too():
    w = sim.walk(0.05, 0.0, 0.0, duration=4.0, model="rapier")
    dx = w["position"][-1, 0] - w["position"][0, 0]
    assert 0.1 < dx < 0.45, dx
    # Statics: standing, the feet carry the weight.
    rest = sim.walk(0.0, 0.0, 0.0, duration=2.5, model="rapier")
    fz = rest["foot_forces"][-10:, :, 2].sum(axis=1)
    assert fz.mean() == pytest.approx(rest["mass"] * 9.81, rel=0.01)
    with pytest.raises(ValueError, match="model"):
        sim.walk(0.05, 0.0, 0.0, duration=1.0, model="bullet")
    with pytest.raises(ValueError, match="whole number"):
        sim.walk(0.05, 0.0, 0.0, duration=1.0, control_dt=0.0205, sim_dt=0.002)


def test_the_mission_reaches_its_goal_and_its_log_reads_back(tmp_path):
    course = (ROOT / "config" / "test_course.toml").read_text()
    log = tmp_path / "mission.mcap"
    r = sim.mission(goals=[1], course_toml=course, sim_dt=0.002, duration=120.0,
                    log_path=str(log))
    s = r["summary"]
    assert s["finished"] and s["goals_reached"] == 1 == s["goals_total"]
    # Judged by the simulator's ground truth, as `hexapodd --sim` is: the claim is a true
    # arrival, the body within the capture radius of the tee 1 (0.15 m).
    assert s["goals_claimed"] == 1 and s["false_arrivals"] == 0
    (goal,) = s["goals"]
    assert goal["reached"] and goal["claimed_distance_m"] <= goal["capture_radius_m"] == 0.15
    # The log's ground truth agrees with the judge: the body's true position at the claim is
    # that far from the tee 1, at (0.4, 1.5) m in config/test_course.toml.
    truth = r["log"]["/sim/truth"]
    k = int(np.argmin(np.abs(truth["time_s"] - goal["claimed_s"])))
    d = np.hypot(truth["position"][k, 0] - 0.4, truth["position"][k, 1] - 1.5)
    assert abs(d - goal["claimed_distance_m"]) < 1e-9
    assert s["tape_distance_max_m"] < 0.1 and s["log_dropped"] == 0
    # Every message the Rust writer counted is read back by the Python reader.
    topics = r["log"]
    assert sum(len(t["log_time"]) for t in topics.values()) == s["log_messages"]
    # Per topic: one record per control tick (50 Hz), one per camera frame, one configuration.
    truth = topics["/sim/truth"]
    ticks = len(truth["log_time"])
    assert abs(ticks - s["sim_time_s"] * 50) <= 1
    for topic in ("/gait/command", "/controller/input", "/tf", "/tf/legs"):
        assert len(topics[topic]["log_time"]) == ticks, topic
    assert len(topics["/vision/goals"]["log_time"]) == s["frames"]
    assert len(topics["/run/config"]["log_time"]) == 1
    # Foxglove's messages (protobuf): the scenes once, annotations per frame, images at 2 Hz.
    assert len(topics["/scene/course"]["data"]) == 1 == len(topics["/scene/robot"]["data"])
    assert topics["/scene/course"]["schema"] == "foxglove.SceneUpdate"
    assert len(topics["/camera/annotations"]["data"]) == s["frames"]
    assert abs(len(topics["/camera/image"]["data"]) - s["sim_time_s"] * 2) <= 2
    # Each image message carries a JPEG (its start-of-image marker) of a frame's size.
    assert all(b"\xff\xd8\xff" in d and len(d) > 1000 for d in topics["/camera/image"]["data"])
    assert truth["position"].shape == (ticks, 3)
    assert truth["joints"].shape == (ticks, 6, 3) and truth["torques"].shape == (ticks, 6, 3)
    assert truth["foot_forces"].shape == (ticks, 6, 3)
    # The mission's events decode as foxglove.Log lines, the last one the finish.
    lines = hexapod.log.decode(str(log), "/log")
    assert len(lines) == len(topics["/log"]["data"])
    assert "finished" in lines[-1][1].message
    # A foot in the air carries no force; a foot down carries some.
    loaded = np.linalg.norm(truth["foot_forces"], axis=2) > 0
    assert (loaded == truth["in_contact"].astype(bool)).all()
    assert np.all(np.diff(truth["time_s"]) > 0)
    # The body ends near node 1 of the test course.
    end = truth["position"][-1, :2]
    xy = dict(zip(hexapod.nav.course(course)["nodes"]["id"],
                  hexapod.nav.course(course)["nodes"]["xy"]))
    assert np.linalg.norm(end - xy[1]) < 0.3
    with pytest.raises(ValueError, match="start node"):
        sim.mission(goals=[1], start=42, course_toml=course, duration=1.0)


@pytest.mark.skipif("HEXAPOD_TEST_LOG" not in os.environ, reason="no log given")
def test_a_log_of_hexapodd_reads_into_arrays():
    topics = hexapod.log.read(os.environ["HEXAPOD_TEST_LOG"])
    truth = topics["/sim/truth"]
    assert truth["position"].shape[1] == 3
    assert np.all(np.diff(truth["time_s"]) > 0)
    assert "/tf" in topics and "/gait/command" in topics
    summary = os.environ.get("HEXAPOD_TEST_SUMMARY")
    if summary:
        import json
        s = json.loads(Path(summary).read_text())
        assert sum(len(t["log_time"]) for t in topics.values()) == s["log_messages"]
