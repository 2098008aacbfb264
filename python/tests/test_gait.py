"""The gait: patterns, constraints, the swing profile and the optimizer's cost breakdown."""

import numpy as np
import pytest

from hexapod import gait


def test_tripod_walk_alternates_its_tripods():
    w = gait.walk(0.05, 0.0, 0.0, duration=3.0)
    n = len(w["t"])
    assert w["feet"].shape == (n, 6, 3) and w["swinging"].shape == (n, 6)
    assert w["swinging"].dtype == np.bool_ and w["phase"].shape == (n,)
    # Legs L1, L3, R2 swing together, and never with L2, R1, R3.
    a, b = w["swinging"][:, [0, 2, 4]], w["swinging"][:, [1, 3, 5]]
    assert (a == a[:, :1]).all() and (b == b[:, :1]).all()
    assert not (a[:, 0] & b[:, 0]).any()
    assert a.any() and b.any()


def test_constraints_lower_a_long_stride_to_what_the_legs_reach():
    r = gait.resolve(0.5, 0.0, 0.0)
    assert r["limited"] and r["granted"][0] < 0.5
    np.testing.assert_allclose(r["aep"][:, 0] - r["pep"][:, 0], r["granted"][0], atol=1e-9)
    # Both solvers grant the same stride where the closed forms apply.
    n = gait.resolve(0.5, 0.0, 0.0, numeric=True)
    assert n["granted"][0] == pytest.approx(r["granted"][0], abs=1e-4)
    small = gait.resolve(0.02, 0.3, 0.0)
    assert not small["limited"] and small["granted"] == pytest.approx((0.02, 0.3, 0.0))


def test_swing_profile_starts_and_ends_on_the_ground():
    s, z = gait.profile()
    assert s[0] == 0.0 and s[-1] == 1.0 and len(z) == 101
    assert z[0] == pytest.approx(0.0, abs=1e-12) and z[-1] == pytest.approx(0.0, abs=1e-12)
    assert z.max() > 0.01
    # Zero vertical velocity at touch-down and lift-off (finite differences).
    dz = np.diff(z) / np.diff(s)
    assert abs(dz[0]) < 0.02 * z.max() * 100 and abs(dz[-1]) < 0.02 * z.max() * 100
    with pytest.raises(ValueError):
        gait.profile([0.02, -0.01])


def test_optimizer_reports_each_term_and_improves_on_the_square_wave():
    r = gait.optimize(max_evals=40, walk_s=2.0)
    assert set(r["weights"]) == set(gait.TERMS)
    for run in ("reference", "optimized", "seed"):
        # Weighted = weight × raw, term by term, and the total is their sum.
        for t in gait.TERMS:
            assert r["weighted"][run][t] == pytest.approx(r["weights"][t] * r["raw"][run][t])
        assert r["total"][run] == pytest.approx(sum(r["weighted"][run].values()))
    # The reference is the normalization: every weighted term but stability is 1 (or 0).
    for t in gait.TERMS[1:]:
        assert r["weighted"]["reference"][t] in (pytest.approx(1.0), 0.0)
    assert r["total"]["optimized"] <= r["total"]["reference"]
    assert r["evaluations"] >= 10 and len(r["heights"]) == len(r["seed_heights"])
    # The breakdown of one profile, on its own, matches the optimizer's.
    m = gait.measure(r["heights"], walk_s=2.0)
    for t in gait.TERMS:
        assert m["terms"][t] == pytest.approx(r["raw"]["optimized"][t], rel=1e-12)
    with pytest.raises(ValueError, match="walk_s"):
        gait.optimize(walk_s=-1.0)


def test_a_command_schedule_reverses_without_a_jump():
    # Forward for 2 s, then backward for 6 s: the joint targets stay continuous (no step
    # larger than a loaded servo follows in one tick).
    n = 400
    commands = np.zeros((n, 3))
    commands[:100, 0] = 0.05
    commands[100:, 0] = 0.05
    commands[100:, 1] = np.pi
    w = gait.follow(commands, dt=0.02)
    assert w["granted"].shape == (n, 3) and w["limited"].shape == (n,)
    # The reversal happened (the stride ramps by 0.03 m per step each second, through zero):
    # the last granted command walks backwards at full stride.
    assert w["granted"][-1, 0] > 0.04 and np.cos(w["granted"][-1, 1]) < -0.99
    # The loaded servo speed (0.3 N·m, SPEC §2) bounds every joint's step per tick, which is
    # below the no-load 7.1574 rad/s.
    dq = np.abs(np.diff(w["joints"], axis=0)).max()
    assert dq <= 4.6 * 0.02 + 1e-9, dq
    with pytest.raises(ValueError, match="N×3"):
        gait.follow(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="row 3 is not finite"):
        gait.follow([[0.05, 0, 0]] * 3 + [[np.nan, 0, 0]])
