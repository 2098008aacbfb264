"""The gait search: candidates walked on several floors, searched on threads or with Ray Tune
on a loopback head; the same candidate measures the same whatever runs it."""

import numpy as np
import pytest

from hexapod import gait

TODAY = {"heights_m": [0.0098, 0.0388, 0.0339, 0.0242, 0.0199], "step_m": 0.05,
         "period_s": 1.0}


def test_the_default_floors_span_both_friction_laws_and_the_campaigns_mu():
    fl = gait.floors()
    assert {f["friction"] for f in fl} == {"viscous", "stick_slip"}
    mu = sorted({f["friction_coefficient"] for f in fl if f["friction"] == "stick_slip"})
    assert mu == [0.45, 0.6, 0.9]
    assert sorted({f["viscous_friction_scale"] for f in fl}) == [0.8, 1.0, 1.2]
    assert {f["model"] for f in gait.floors("rapier")} == {"rapier"}
    with pytest.raises(ValueError, match="model"):
        gait.floors("mujoco")


def test_todays_gait_walks_two_strides_per_period_everywhere():
    e = gait.evaluate(TODAY)
    assert e["error"] is None and len(e["floors"]) == len(gait.floors())
    # A tripod moves the body one stride per half cycle: 0.10 m/s, less what the feet slip.
    for f in e["floors"]:
        assert 0.08 < f["speed_m_s"] <= 0.105, f
    assert e["zmp_margin_min_m"] == min(f["walk"]["zmp_margin_min_m"] for f in e["floors"])
    assert e["stable"] == (e["zmp_margin_min_m"] > 0)
    # On its own nominal floor today's gait is the reference: its cost per metre is 1.
    nominal = [gait.floors()[0]]
    assert gait.evaluate(TODAY, nominal)["cost"] == pytest.approx(1.0, rel=1e-12)


def test_a_walk_that_cannot_be_simulated_is_an_infeasible_candidate():
    e = gait.evaluate({"heights_m": [0.02, -0.01], "step_m": 0.05, "period_s": 1.0})
    assert not e["stable"] and e["cost"] == float("inf") and "swing" in e["error"]
    assert gait.loss(e) >= gait.UNSTABLE_LOSS
    with pytest.raises(ValueError, match="candidate"):
        gait.evaluate({"heights_m": [0.02], "step_m": 0.05})


def test_the_candidates_gait_file_has_its_period_and_knots():
    c = {"heights_m": [0.01, 0.03, 0.02], "step_m": 0.04, "period_s": 0.8}
    text = gait.gait_toml_of(c)
    s, z = gait.profile(c["heights_m"])
    w = gait.walk(0.04, 0.0, 0.0, duration=2.0, gait_toml=text)
    # The phase runs through one cycle per period (0.02 s ticks).
    assert w["phase"][39] == pytest.approx((40 * 0.02 / 0.8) % 1.0, abs=1e-9)
    assert len(z) == 101


def test_the_local_search_is_reproducible_and_keeps_todays_gait_first():
    kw = dict(trials=4, seed=3, floor_list=gait.floors()[:2], validate_top=1,
              validate_on=[gait.floors("rapier")[1]])
    a = gait.search(jobs=2, **kw)
    b = gait.search(jobs=1, **kw)
    assert a["trials"].drop(columns="heights_m").equals(b["trials"].drop(columns="heights_m"))
    t = a["trials"]
    assert len(t) == 4 and list(t["heights_m"][0]) == TODAY["heights_m"]
    assert t["step_m"][0] == 0.05 and t["period_s"][0] == 1.0
    lo, hi = gait.SPACE["step_m"]
    assert ((t["step_m"][1:] >= lo) & (t["step_m"][1:] <= hi)).all()
    assert a["best"]["trial"] == int(t["loss"].idxmin())
    assert (t["stable"] == (t["zmp_margin_min_m"] > 0)).all()
    # With one candidate validated, the fastest is the fastest stable trial, walked on rapier.
    f = a["fastest"]
    assert (f is None) == (not t["stable"].any())
    if f is not None:
        assert f["stable"] and f["validated"] == f["validation"]["stable"]
        assert f["speed_m_s"] == t[t["stable"]]["speed_m_s"].max()
        assert f["validation"]["floors"][0]["floor"]["model"] == "rapier"


def test_a_refinement_follows_the_random_stage_inside_the_space():
    space = {"step_m": (0.04, 0.06), "period_s": (0.9, 1.3)}
    r = gait.search(trials=3, seed=2, floor_list=gait.floors()[:1], space=space, refine=10,
                    validate_top=0)
    t = r["trials"]
    refined = t[t["stage"] == "refine"]
    assert len(t[t["stage"] == "random"]) == 3 and 10 <= len(refined) <= 10 + 8
    assert refined["step_m"].between(0.04, 0.06).all()
    assert refined["period_s"].between(0.9, 1.3).all()
    # The refinement starts from the fastest stable trial (or, with none, the least unstable).
    first = t[t["stage"] == "random"]
    ok = first[first["stable"]]
    start = (ok.loc[ok["speed_m_s"].idxmax()] if len(ok)
             else first.loc[first["zmp_margin_min_m"].idxmax()])
    assert refined.iloc[0]["step_m"] == pytest.approx(start["step_m"], abs=1e-12)
    assert refined.iloc[0]["period_s"] == pytest.approx(start["period_s"], abs=1e-12)


def test_ray_tune_trials_measure_what_the_local_evaluation_does():
    ray = pytest.importorskip("ray")
    pytest.importorskip("ray.tune")
    fl = gait.floors()[:2]
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             _node_ip_address="127.0.0.1")
    try:
        r = gait.search(trials=3, backend="ray", seed=5, floor_list=fl, validate_top=0)
    finally:
        ray.shutdown()
    t = r["trials"]
    assert len(t) == 3 and list(t["heights_m"][0]) == TODAY["heights_m"]
    ref = gait.reference(fl)
    for _, row in t.iterrows():
        c = {"heights_m": list(row["heights_m"]), "step_m": row["step_m"],
             "period_s": row["period_s"]}
        e = gait.evaluate(c, fl, ref)
        assert e["cost"] == row["cost"] and e["speed_m_s"] == row["speed_m_s"]
        assert e["zmp_margin_min_m"] == row["zmp_margin_min_m"]
    assert len({row["step_m"] for _, row in t.iterrows()}) == 3  # Tune sampled new points


def test_bad_search_input_is_one_clear_error():
    with pytest.raises(ValueError, match="backend"):
        gait.search(trials=1, backend="spark")
    with pytest.raises(ValueError, match="trials"):
        gait.search(trials=0)
    with pytest.raises(ValueError, match="space"):
        gait.search(trials=1, space={"stride": (0.1, 0.2)})
    with pytest.raises(ValueError, match="space"):
        gait.search(trials=1, space={"step_m": (0.2, 0.1)})


def test_todays_gait_on_the_mission_averages_about_0_08_m_s():
    m = gait.mission_check(TODAY)
    assert m["finished"], m["outcome"]
    assert 0.06 < m["speed_m_s"] < 0.10
    assert np.isfinite(m["zmp_margin_min_m"])


def test_tune_trials_on_workers_with_another_build_are_one_clear_error(tmp_path):
    ray = pytest.importorskip("ray")
    pytest.importorskip("ray.tune")
    import shutil
    from pathlib import Path

    import hexapod
    from hexapod import campaign

    # The package copied with a byte appended to its extension module (it still loads; its
    # sha256 differs), first on the workers' path.
    other = tmp_path / "other"
    shutil.copytree(Path(hexapod.__file__).parent, other / "hexapod")
    core = Path(campaign._core.__file__)
    with open(other / "hexapod" / core.name, "ab") as f:
        f.write(b"\0")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             _node_ip_address="127.0.0.1",
             runtime_env={"env_vars": {"PYTHONPATH": str(other)}})
    try:
        with pytest.raises(campaign.WorkerMismatchError, match="same wheel"):
            gait.search(trials=2, backend="ray", floor_list=gait.floors()[:1], validate_top=0)
    finally:
        ray.shutdown()
