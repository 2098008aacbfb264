"""Kinematics against independent computations: FK/IK round trips, statics for the ZMP,
plane geometry for the stability margin."""

import numpy as np
import pytest

import hexapod
from hexapod import kinematics as kin


def test_ik_inverts_fk_and_marks_unreachable_rows():
    rng = np.random.default_rng(1)
    q = rng.uniform([-0.8, -0.6, -0.9], [0.8, 0.4, 0.2], size=(200, 3))
    feet = kin.fk(q, "L1")
    q2, ok = kin.ik(feet, "L1")
    assert q2.shape == (200, 3) and q2.dtype == np.float64 and ok.dtype == np.bool_
    assert ok.all()
    np.testing.assert_allclose(kin.fk(q2, "L1"), feet, atol=1e-9)
    q3, ok3 = kin.ik([[5.0, 0.0, 0.0], [0.0, 0.0, 0.0]], "L1")
    assert not ok3.any() and np.isnan(q3).all()


def test_bad_input_raises_with_the_reason():
    with pytest.raises(ValueError, match="X7"):
        kin.fk(np.zeros((1, 3)), "X7")
    with pytest.raises(ValueError, match="row 1 is not finite"):
        kin.ik([[0.2, 0.1, -0.1], [np.nan, 0, 0]], "L1")
    with pytest.raises(ValueError, match="N×3"):
        kin.ik(np.zeros((4, 2)), "L1")
    with pytest.raises(TypeError, match="dtype"):
        kin.fk(np.array([["a", "b", "c"]]), "L1")
    with pytest.raises(ValueError, match="row 0"):
        kin.ik([[5.0, 0.0, 0.0]], "R2", strict=True)
    with pytest.raises(ValueError, match="6×3"):
        kin.fk_all(np.zeros((2, 5, 3)))


def test_all_legs_agree_with_the_single_leg_calls():
    s = kin.standing()
    rng = np.random.default_rng(2)
    feet = s["feet"][np.newaxis] + rng.uniform(-0.02, 0.02, size=(50, 6, 3))
    q, ok = kin.ik_all(feet)
    assert q.shape == (50, 6, 3) and ok.shape == (50, 6) and ok.all()
    for i, leg in enumerate(kin.LEGS):
        q1, _ = kin.ik(feet[:, i], leg)
        np.testing.assert_allclose(q[:, i], q1, atol=1e-12)
    np.testing.assert_allclose(kin.fk_all(q), feet, atol=1e-9)


def test_standing_pose_puts_feet_on_the_floor():
    s = kin.standing()
    np.testing.assert_allclose(s["feet"][:, 2], -s["height"], atol=1e-9)
    assert abs(s["mass"] - 2.6099) < 1e-3
    assert s["legs"] == list(kin.LEGS)


def test_zmp_is_the_centre_of_mass_at_rest_and_shifts_against_acceleration():
    rng = np.random.default_rng(3)
    m = rng.uniform(0.1, 1.0, 7)
    p = rng.uniform(-0.2, 0.2, (7, 3))
    p[:, 2] += 0.3
    at_rest = kin.zmp(m, p, np.zeros((7, 3)))
    np.testing.assert_allclose(at_rest, np.average(p[:, :2], axis=0, weights=m), atol=1e-12)
    # One mass h above the floor accelerating by a along x: the ZMP moves by −h a / g.
    x, h, a, g = 0.05, 0.12, 1.5, 9.81
    z = kin.zmp([2.0], [[x, 0.0, h]], [[a, 0.0, 0.0]], gravity=g)
    np.testing.assert_allclose(z, (x - h * a / g, 0.0), atol=1e-12)
    assert kin.zmp([1.0], [[0, 0, 1]], [[0, 0, -9.81]]) is None


def test_stability_margin_is_the_distance_to_the_support_polygon():
    square = [[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]]
    assert kin.stability_margin(square, (0.0, 0.0)) == pytest.approx(0.1)
    assert kin.stability_margin(square, (0.07, 0.02)) == pytest.approx(0.03)
    assert kin.stability_margin(square, (0.2, 0.0)) == pytest.approx(-0.1)
    assert kin.stability_margin(np.zeros((0, 2)), (0.0, 0.0)) is None
    with pytest.raises(ValueError, match="at most 6"):
        kin.stability_margin(np.zeros((7, 2)), (0.0, 0.0))
