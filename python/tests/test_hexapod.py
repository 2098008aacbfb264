"""The Python package against the seed's numbers and independent computations."""

import os

import numpy as np
import pytest

import hexapod


def test_ik_inverts_fk_and_marks_unreachable_rows():
    rng = np.random.default_rng(1)
    q = rng.uniform([-0.8, -0.6, -0.9], [0.8, 0.4, 0.2], size=(200, 3))
    feet = hexapod.kinematics.fk(q, "L1")
    q2, ok = hexapod.kinematics.ik(feet, "L1")
    assert ok.all()
    np.testing.assert_allclose(hexapod.kinematics.fk(q2, "L1"), feet, atol=1e-9)
    q3, ok3 = hexapod.kinematics.ik([[5.0, 0.0, 0.0], [np.nan, 0, 0]], "L1")
    assert not ok3.any() and np.isnan(q3).all()
    with pytest.raises(ValueError, match="X7"):
        hexapod.kinematics.fk(q, "X7")


def test_standing_pose_puts_feet_on_the_floor():
    s = hexapod.kinematics.standing()
    np.testing.assert_allclose(s["feet"][:, 2], -s["height"], atol=1e-9)
    assert abs(s["mass"] - 2.6099) < 1e-3


def tape_image(width=176, height=143, column=86, half=6):
    img = np.full((height, width, 3), 225, dtype=np.uint8)
    img[:, column - half:column + half] = 28
    return img


def test_detect_finds_a_vertical_tape_and_exposes_the_stages():
    d = hexapod.vision.detect(tape_image())
    assert d["goals"].shape == (2, 2)
    # The tape's centre column is 85.5 px in the input image.
    np.testing.assert_allclose(d["goals_input"][:, 0], 85.5, atol=1.5)
    assert not d["crossroad"] and not d["no_line"]
    assert d["smoothed"].shape == (72, 88) and d["edges"].shape == (72, 88)
    assert d["edges"].sum() > 100 and len(d["segments"]) >= 2
    blank = hexapod.vision.detect(np.zeros((143, 176, 3), np.uint8))
    assert blank["no_line"] and blank["goals"].shape == (0, 2)
    with pytest.raises(ValueError, match="shape"):
        hexapod.vision.detect(np.zeros((4, 4, 2), np.uint8))


def test_tripod_walk_alternates_its_tripods():
    w = hexapod.gait.walk(0.05, 0.0, 0.0, duration=3.0)
    n = len(w["t"])
    assert w["feet"].shape == (n, 6, 3) and w["swinging"].shape == (n, 6)
    # Legs L1, L3, R2 swing together, and never with L2, R1, R3.
    a, b = w["swinging"][:, [0, 2, 4]], w["swinging"][:, [1, 3, 5]]
    assert (a == a[:, :1]).all() and (b == b[:, :1]).all()
    assert not (a[:, 0] & b[:, 0]).any()
    r = hexapod.gait.resolve(0.5, 0.0, 0.0)
    assert r["limited"] and r["granted"][0] < 0.5
    np.testing.assert_allclose(r["aep"][:, 0] - r["pep"][:, 0], r["granted"][0], atol=1e-9)


def test_astar_reproduces_the_seeds_worked_example():
    r = hexapod.nav.astar(0, 8, trace=True)
    assert r["nodes"] == [0, 1, 2, 4, 13, 8]
    assert abs(r["length"] - 20.4) < 1e-9
    assert "trace" in r
    with pytest.raises(ValueError):
        hexapod.nav.astar(0, 99)


@pytest.mark.skipif("HEXAPOD_TEST_LOG" not in os.environ, reason="no log given")
def test_a_mission_log_reads_into_arrays():
    topics = hexapod.log.read(os.environ["HEXAPOD_TEST_LOG"])
    truth = topics["/sim/truth"]
    assert truth["position"].shape[1] == 3
    assert np.all(np.diff(truth["time_s"]) > 0)
    assert "/tf" in topics and "/gait/command" in topics


def test_simulated_walk_moves_forward_and_carries_its_weight():
    standing = hexapod.sim.walk(0.0, 0.0, 0.0, duration=1.0)
    # At rest the feet carry the weight (statics: the sum of vertical contact forces is m g).
    fz = standing["foot_forces"][-10:, :, 2].sum(axis=1)
    np.testing.assert_allclose(fz, standing["mass"] * 9.81, rtol=0.02)
    w = hexapod.sim.walk(0.05, 0.0, 0.0, duration=6.0, stick_slip=True)
    assert w["position"].shape == (300, 3) and w["joints"].shape == (300, 6, 3)
    # Forward at most the commanded 0.10 m/s, and at least half of it after the ramp.
    dx = w["position"][-1, 0] - w["position"][0, 0]
    assert 0.25 < dx < 0.6, dx
    assert np.nanmin(w["zmp_margin"][50:]) > -0.05
