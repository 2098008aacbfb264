"""The gait generator, its constraint solver, the swing profile, and the seed's trajectory
optimization (§19) with its cost breakdown.

A command is (v, φ, θ): v the stride in m per step, φ its direction (rad, 0 forward, positive
to the left) and θ the body's rotation per step (rad).
"""

import json
from typing import Optional, Sequence, Tuple, Union

import numpy as np

from . import _core

#: The performance function's terms, in the order of the seed's eqs. 19.21–19.27.
TERMS = ("stability", "tangential", "clearance", "torques", "displacement", "impact",
         "smoothness")


def walk(step_length: float, direction: float, rotation: float, duration: float,
         dt: float = 0.02, gait_toml: Optional[str] = None,
         robot_toml: Optional[str] = None) -> dict:
    """Run the generator under a constant command from standing for ``duration`` s.

    Returns what :func:`follow` returns.
    """
    if not (np.isfinite(duration) and duration >= 0):
        raise ValueError(f"duration: expected a time ≥ 0 s, found {duration}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: expected a value > 0, found {dt}")
    n = int(round(duration / dt))
    commands = np.tile([step_length, direction, rotation], (n, 1)).astype(np.float64)
    return follow(commands, dt, gait_toml, robot_toml)


def follow(commands, dt: float = 0.02, gait_toml: Optional[str] = None,
           robot_toml: Optional[str] = None) -> dict:
    """Run the generator from standing through one command per tick (N×3: v, φ, θ) at ``dt``.

    Returns ``t`` (N), ``feet`` (N×6×3 m, body frame), ``joints`` (N×6×3 rad), ``swinging``
    (N×6 bool), ``phase`` (N, in [0, 1)), ``granted`` (N×3, the commands after the
    constraints and the ramp) and ``limited`` (N bool).
    """
    c = np.asarray(commands)
    if c.dtype.kind not in "fiu":
        raise TypeError(f"commands: expected a numeric array, found dtype {c.dtype}")
    if c.size == 0:
        c = np.zeros((0, 3))
    if c.ndim != 2 or c.shape[1] != 3:
        raise ValueError(f"commands: expected an N×3 array (v, φ, θ), found shape {c.shape}")
    return _core.follow(np.ascontiguousarray(c, dtype=np.float64), dt, gait_toml, robot_toml)


def resolve(step_length: float, direction: float, rotation: float, numeric: bool = False,
            robot_toml: Optional[str] = None) -> dict:
    """Resolve a command against the reach, domain and joint constraints (seed ch. 18).

    Returns ``granted`` (v, φ, θ), ``limited``, the reasons, and ``aep`` / ``pep`` (6×2 m).
    ``numeric`` selects the numeric solver instead of App. C's closed forms.
    """
    return _core.resolve(step_length, direction, rotation, numeric, robot_toml)


def profile(heights: Optional[Sequence[float]] = None,
            n: int = 101) -> Tuple[np.ndarray, np.ndarray]:
    """The swing foot's height over the swing: ``(s, z)`` at ``n`` points of s ∈ [0, 1].

    ``heights`` are the profile's knots in m (default: the seed's optimized five).
    """
    return _core.profile(None if heights is None else [float(h) for h in heights], n)


def _terms(d: dict) -> dict:
    return {k: d[k] for k in TERMS}


def measure(heights: Sequence[float], step: float = 0.05, settle_s: float = 0.5,
            walk_s: float = 4.0, dt: float = 0.002, control_hz: float = 50.0,
            gait_toml: Optional[str] = None, robot_toml: Optional[str] = None) -> dict:
    """The performance terms of a simulated tripod walk with swing knots ``heights`` (m).

    Returns ``terms`` (the seven raw terms), ``zmp_margin_min_m``, ``commanded_m`` and
    ``moved_m``.
    """
    m = json.loads(_core.measure_profile([float(h) for h in heights], step, settle_s, walk_s,
                                         dt, control_hz, gait_toml, robot_toml))
    m["terms"] = _terms(m["terms"])
    return m


def optimize(max_evals: int = 300, step: float = 0.05, settle_s: float = 0.5,
             walk_s: float = 4.0, dt: float = 0.002, control_hz: float = 50.0,
             gait_toml: Optional[str] = None, robot_toml: Optional[str] = None) -> dict:
    """The seed's trajectory optimization: Nelder–Mead over the swing knots from the square wave.

    Returns ``heights`` (the optimized knots, m), ``reference_heights`` and ``seed_heights``,
    ``weights`` (the k of eqs. 19.12–19.18), ``weighted`` and ``raw``: the terms of the
    ``"reference"``, ``"optimized"`` and ``"seed"`` profiles, ``total``: their weighted sums,
    ``zmp_margin_min_m`` of each, ``evaluations``, ``iterations`` and ``wall_time_s``.
    """
    r = json.loads(_core.optimize(max_evals, step, settle_s, walk_s, dt, control_hz, gait_toml,
                                  robot_toml))
    runs = ("reference", "optimized", "seed")
    weighted = {k: _terms(r[f"{k}_weighted"]) for k in runs}
    return {
        "heights": np.asarray(r["heights_m"]),
        "reference_heights": np.asarray(r["reference_heights_m"]),
        "seed_heights": np.asarray(r["seed_heights_m"]),
        "weights": _terms(r["weights"]),
        "weighted": weighted,
        "raw": {k: _terms(r[k]["terms"]) for k in runs},
        "total": {k: sum(weighted[k].values()) for k in runs},
        "zmp_margin_min_m": {k: r[k]["zmp_margin_min_m"] for k in runs},
        "walk": r["walk"],
        "evaluations": r["evaluations"],
        "iterations": r["iterations"],
        "threads": r["threads"],
        "wall_time_s": r["wall_time_s"],
    }


# The gait search: the swing knots, the stride and the period, on several floors at once.

#: The search space: each swing knot's height (m above the ground), the stride (m per step)
#: and the cycle period (s), as (low, high) bounds sampled uniformly.
SPACE = {"knot_m": (0.005, 0.05), "step_m": (0.03, 0.10), "period_s": (0.6, 1.6)}

#: The loss of a candidate whose ZMP margin is not positive on every floor: above any stable
#: candidate's (a stable walk's cost is about 1, today's gait's exactly 1), more the deeper
#: the margin went.
UNSTABLE_LOSS = 1e3


def floors(model: str = "thesis") -> list:
    """The floors a search measures on by default: on the thesis model both friction laws,
    μ 0.45, 0.6 and 0.9 (stick–slip) and the viscous friction ×0.8, 1 and 1.2; on rapier μ
    0.45, 0.6 and 0.9. Each a dict ``{model, friction, friction_coefficient,
    viscous_friction_scale}``."""
    return json.loads(_core.search_floors(model))


def _walk_args(walk: dict) -> tuple:
    return (walk["settle_s"], walk["walk_s"], walk["dt"], walk["control_hz"],
            walk["gait_toml"], walk["robot_toml"])


def _walk(settle_s, walk_s, dt, control_hz, gait_toml, robot_toml) -> dict:
    return {"settle_s": settle_s, "walk_s": walk_s, "dt": dt, "control_hz": control_hz,
            "gait_toml": gait_toml, "robot_toml": robot_toml}


def reference(floor_list: Optional[Sequence[dict]] = None, settle_s: float = 0.5,
              walk_s: float = 4.0, dt: float = 0.0005, control_hz: float = 50.0,
              gait_toml: Optional[str] = None, robot_toml: Optional[str] = None) -> dict:
    """Today's gait (the gait file's swing profile and period at the seed's 0.05 m stride) on
    the nominal floor of each model the floors use: the weights of the performance terms and
    its weighted total per metre, which a search's cost is relative to."""
    fl = floors() if floor_list is None else list(floor_list)
    return json.loads(_core.search_reference(json.dumps(fl), settle_s, walk_s, dt, control_hz,
                                             gait_toml, robot_toml))


def _finite(v, missing: float) -> float:
    return missing if v is None else float(v)


def evaluate(candidate: dict, floor_list: Optional[Sequence[dict]] = None,
             ref: Optional[dict] = None, settle_s: float = 0.5, walk_s: float = 4.0,
             dt: float = 0.0005, control_hz: float = 50.0, gait_toml: Optional[str] = None,
             robot_toml: Optional[str] = None) -> dict:
    """Walk one candidate gait ``{"heights_m": [...], "step_m": v, "period_s": T}`` on every
    floor: stand ``settle_s``, ramp the stride up (not measured), then measure ``walk_s`` of
    steady walking.

    Returns ``cost`` (the seed's performance function per metre walked, averaged over the
    floors, relative to today's gait: 1 is as good, lower is better; infinite when a walk
    failed), ``zmp_margin_min_m`` (the smallest ZMP margin on any floor), ``speed_m_s`` and
    ``speed_min_m_s`` (mean and slowest over the floors, the ground truth's), ``stable`` (the
    margin positive throughout on every floor), ``error`` (why a walk failed, or None) and
    ``floors``: per floor its ``floor``, ``walk`` (terms, margin, distances) and speed.
    """
    fl = floors() if floor_list is None else list(floor_list)
    if ref is None:
        ref = reference(fl, settle_s, walk_s, dt, control_hz, gait_toml, robot_toml)
    c = _candidate(candidate)
    e = json.loads(_core.search_evaluate(json.dumps(c), json.dumps(fl), json.dumps(ref),
                                         settle_s, walk_s, dt, control_hz, gait_toml,
                                         robot_toml))
    e["cost"] = _finite(e["cost"], float("inf"))
    e["zmp_margin_min_m"] = _finite(e["zmp_margin_min_m"], float("-inf"))
    return e


def _candidate(c: dict) -> dict:
    try:
        return {"heights_m": [float(h) for h in c["heights_m"]], "step_m": float(c["step_m"]),
                "period_s": float(c["period_s"])}
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"candidate: expected {{'heights_m': [...], 'step_m': v, "
                         f"'period_s': T}}, found {c!r} ({e})") from None


def loss(e: dict) -> float:
    """What the search minimizes: the cost of a stable candidate, else :data:`UNSTABLE_LOSS`
    plus 10⁴ per metre of negative ZMP margin (capped at 10⁶)."""
    if e["stable"] and np.isfinite(e["cost"]):
        return float(e["cost"])
    return float(min(UNSTABLE_LOSS + 1e4 * max(0.0, -e["zmp_margin_min_m"]), 1e6))


def gait_toml_of(candidate: dict, gait_toml: Optional[str] = None) -> str:
    """The gait file's text (the built-in one by default) with the candidate's swing knots and
    period, for ``hexapodd --gait`` or :func:`hexapod.sim.mission`."""
    import re

    c = _candidate(candidate)
    text = _core.default_gait_toml() if gait_toml is None else gait_toml
    heights = ", ".join(f"{h:.6f}" for h in c["heights_m"])
    for key, value in (("period_s", f"{c['period_s']:.6f}"), ("heights", f"[{heights}]")):
        text, n = re.subn(rf"(?m)^{key}\s*=.*$", f"{key} = {value}", text)
        if n != 1:
            raise ValueError(f"gait_toml: expected one `{key} = ...` line, found {n}")
    return text


def mission_check(candidate: dict, model: str = "thesis", stick_slip: bool = False,
                  goals: Optional[Sequence[Union[int, str]]] = None,
                  gait_toml: Optional[str] = None) -> dict:
    """The candidate gait on the whole autonomous mission (:func:`hexapod.sim.mission`, the
    seed's course and goals by default): ``finished``, ``zmp_margin_min_m`` over the mission
    (sampled once per control period), ``zmp_negative_longest_s`` (the longest stretch with the
    margin below zero), ``distance_m``, ``sim_time_s`` and the mission's average
    ``speed_m_s``."""
    from . import sim

    c = _candidate(candidate)
    m = sim.mission(goals=goals, gait_toml=gait_toml_of(c, gait_toml), model=model,
                    stick_slip=stick_slip, step_length=c["step_m"], image_hz=0.0)
    s = m["summary"]
    return {"model": model, "stick_slip": stick_slip, "finished": s["finished"],
            "outcome": s["outcome"], "zmp_margin_min_m": s["zmp_margin_min_m"],
            "zmp_negative_longest_s": s["zmp_negative_longest_s"],
            "distance_m": s["distance_m"], "sim_time_s": s["sim_time_s"],
            "speed_m_s": s["distance_m"] / s["sim_time_s"] if s["sim_time_s"] > 0 else 0.0}


def _sample(space: dict, knots: int, rng) -> dict:
    lo, hi = space["knot_m"]
    return {"heights_m": [float(v) for v in rng.uniform(lo, hi, knots)],
            "step_m": float(rng.uniform(*space["step_m"])),
            "period_s": float(rng.uniform(*space["period_s"]))}


def _check_space(space: Optional[dict]) -> dict:
    s = dict(SPACE)
    s.update(space or {})
    for k, v in s.items():
        if k not in SPACE:
            raise ValueError(f"space: unknown key {k!r} (expected {', '.join(SPACE)})")
        try:
            lo, hi = (float(x) for x in v)
        except (TypeError, ValueError):
            raise ValueError(f"space[{k!r}]: expected (low, high), found {v!r}") from None
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo <= hi):
            raise ValueError(f"space[{k!r}]: expected 0 < low ≤ high, found {v!r}")
        s[k] = (lo, hi)
    return s


def _row(trial: int, e: dict, stage: str) -> dict:
    c = e["candidate"]
    return {"trial": trial, "stage": stage, "heights_m": c["heights_m"], "step_m": c["step_m"],
            "period_s": c["period_s"], "loss": loss(e), "cost": e["cost"],
            "zmp_margin_min_m": e["zmp_margin_min_m"], "speed_m_s": e["speed_m_s"],
            "speed_min_m_s": e["speed_min_m_s"], "stable": e["stable"], "error": e["error"]}


def search(trials: int = 64, backend: str = "local", address: Optional[str] = None,
           jobs: Optional[int] = None, seed: int = 0, floor_list: Optional[Sequence[dict]] = None,
           space: Optional[dict] = None, validate_on: Optional[Sequence[dict]] = None,
           validate_top: int = 3, settle_s: float = 0.5, walk_s: float = 4.0, dt: float = 0.0005,
           control_hz: float = 50.0, gait_toml: Optional[str] = None,
           robot_toml: Optional[str] = None, search_alg=None, refine: int = 0) -> dict:
    """Search the swing knots, the stride and the period for the gait that minimizes the seed's
    performance function per metre (:func:`evaluate`'s ``cost``) with the ZMP margin positive
    on every floor (:func:`loss`), over ``trials`` candidates; today's gait is the first.

    ``backend="local"`` samples the space at random (``seed``) and walks the candidates on
    ``jobs`` threads (default: the machine's cores), without Ray. ``backend="ray"`` runs one Ray
    Tune trial per candidate, on a local Ray instance or the cluster at ``address``, with Tune's
    random search (``seed``) or the ``search_alg`` given (any Tune searcher). ``floor_list``
    defaults to :func:`floors` (the thesis model); ``space`` narrows :data:`SPACE`.

    With ``refine=N``, up to N more candidates (a few more: the first simplex is whole) follow
    on this machine's threads: Nelder–Mead inside the space from the fastest stable candidate
    (or, with none, the one whose margin went least below zero) toward the fastest walk that
    stays stable on every floor.

    The ``validate_top`` fastest stable candidates are walked again on ``validate_on`` (default
    :func:`floors` of rapier); ``fastest`` is the fastest of them stable there too
    (``validated``), or with none the fastest stable one (``validated`` False), with its
    ``validation``. Rapier's ZMP is the feet's centre of pressure, which cannot leave the
    support polygon: its margin's minimum is 0 whenever the load rests on two feet, so on rapier
    compare the time spent at zero margin (the ``stability`` term, 10 per second) instead.

    Returns ``trials`` (a pandas DataFrame, or a list of dicts without pandas: its stage,
    "random" or "refine", the candidate, loss, cost, margin, speeds, stable, error), ``best``
    (the lowest loss), ``today`` (today's
    gait's evaluation), ``fastest`` (with its ``validation``, or None), ``reference`` and
    ``floors``.
    """
    if backend not in ("local", "ray"):
        raise ValueError(f"backend: expected 'local' or 'ray', found {backend!r}")
    if not (isinstance(trials, int) and trials >= 1):
        raise ValueError(f"trials: expected a whole number ≥ 1, found {trials!r}")
    sp = _check_space(space)
    fl = floors() if floor_list is None else list(floor_list)
    if not fl:
        raise ValueError("floor_list: expected at least one floor")
    walk = _walk(settle_s, walk_s, dt, control_hz, gait_toml, robot_toml)
    ref = reference(fl, *_walk_args(walk))
    today = dict(ref["candidate"])
    knots = len(today["heights_m"])
    if backend == "local":
        rng = np.random.default_rng(seed)
        cands = [today] + [_sample(sp, knots, rng) for _ in range(trials - 1)]
        evals = _on_threads(cands, fl, ref, walk, jobs)
    else:
        evals = _on_tune(trials, sp, knots, today, fl, ref, walk, jobs, address, seed,
                         search_alg)
    stages = ["random"] * len(evals)
    if refine > 0:
        ok = [e for e in evals if e["stable"]]
        start = (max(ok, key=lambda e: e["speed_m_s"]) if ok
                 else max(evals, key=lambda e: e["zmp_margin_min_m"]))["candidate"]
        bounds = {"knot_m": list(sp["knot_m"]), "step_m": list(sp["step_m"]),
                  "period_s": list(sp["period_s"])}
        more = json.loads(_core.search_refine(json.dumps(start), json.dumps(fl), json.dumps(ref),
                                              json.dumps(bounds), int(refine),
                                              *_walk_args(walk)))
        for e in more:
            e["cost"] = _finite(e["cost"], float("inf"))
            e["zmp_margin_min_m"] = _finite(e["zmp_margin_min_m"], float("-inf"))
        evals += more
        stages += ["refine"] * len(more)
    rows = [_row(i, e, st) for i, (e, st) in enumerate(zip(evals, stages))]
    stable = [i for i, e in enumerate(evals) if e["stable"] and np.isfinite(e["cost"])]
    best = min(range(len(evals)), key=lambda i: rows[i]["loss"])
    fastest = None
    if stable:
        top = sorted(stable, key=lambda i: -evals[i]["speed_m_s"])[:max(validate_top, 1)]
        pick, check = top[0], None
        if validate_top > 0:
            vf = floors("rapier") if validate_on is None else list(validate_on)
            vref = reference(vf, *_walk_args(walk))
            checks = _on_threads([evals[i]["candidate"] for i in top], vf, vref, walk, jobs)
            k = next((k for k, v in enumerate(checks) if v["stable"]), 0)
            pick, check = top[k], checks[k]
        fastest = dict(evals[pick], trial=pick, validation=check,
                       validated=bool(check is not None and check["stable"]))
    return {"trials": _frame(rows), "best": dict(evals[best], trial=best), "today": evals[0],
            "fastest": fastest, "reference": ref, "floors": fl}


def _frame(rows):
    try:
        import pandas as pd
        return pd.DataFrame(rows)
    except ImportError:
        return rows


def _on_threads(cands, fl, ref, walk, jobs):
    import os
    from concurrent.futures import ThreadPoolExecutor

    # The walks release the GIL: threads run them in parallel.
    with ThreadPoolExecutor(max_workers=jobs or os.cpu_count() or 1) as pool:
        return list(pool.map(lambda c: evaluate(c, fl, ref, *_walk_args(walk)), cands))


def _on_tune(trials, sp, knots, today, fl, ref, walk, jobs, address, seed, search_alg):
    import os
    import tempfile

    import ray
    from ray import tune
    from ray.tune.search.basic_variant import BasicVariantGenerator

    from . import campaign

    started = False
    if not ray.is_initialized():
        if address is None:
            ray.init(num_cpus=jobs or os.cpu_count() or 1, include_dashboard=False,
                     log_to_driver=False)
        else:
            campaign._connect(ray, address)
        started = True
    identity = campaign.build_identity()
    fl_json, ref_json = json.dumps(fl), json.dumps(ref)
    args = _walk_args(walk)

    def trial(config: dict) -> None:
        # Nested, so Tune sends it by value: a worker without hexapod can say so.
        import json as json_

        from ray import tune as tune_
        try:
            from hexapod import campaign as mine, gait as g
        except ImportError as e:
            tune_.report({"loss": 1e9, "worker_error": f"hexapod is not installed on a Ray "
                                                       f"worker: {e}"})
            return
        theirs = mine.build_identity()
        if theirs != identity:
            tune_.report({"loss": 1e9, "worker_error": (
                f"a Ray worker runs hexapod {theirs['version']} (_core sha256 "
                f"{theirs['core_sha256'][:12]}), this driver {identity['version']} (_core "
                f"sha256 {identity['core_sha256'][:12]}); install the same wheel on every "
                f"node")})
            return
        c = {"heights_m": [config[f"knot_{k}_m"] for k in range(knots)],
             "step_m": config["step_m"], "period_s": config["period_s"]}
        e = g.evaluate(c, json_.loads(fl_json), json_.loads(ref_json), *args)
        tune_.report({"loss": g.loss(e), "evaluation": json_.dumps(e)})

    lo, hi = sp["knot_m"]
    param_space = {f"knot_{k}_m": tune.uniform(lo, hi) for k in range(knots)}
    param_space["step_m"] = tune.uniform(*sp["step_m"])
    param_space["period_s"] = tune.uniform(*sp["period_s"])
    first = {f"knot_{k}_m": h for k, h in enumerate(today["heights_m"])}
    first.update(step_m=today["step_m"], period_s=today["period_s"])
    alg = search_alg or BasicVariantGenerator(points_to_evaluate=[first], random_state=seed)
    try:
        with tempfile.TemporaryDirectory(prefix="hexapod-tune-") as storage:
            tuner = tune.Tuner(
                tune.with_resources(trial, {"cpu": 1}),
                param_space=param_space,
                tune_config=tune.TuneConfig(metric="loss", mode="min", num_samples=trials,
                                            search_alg=alg, reuse_actors=True),
                run_config=tune.RunConfig(storage_path=storage, name="gait-search",
                                          verbose=0),
            )
            grid = tuner.fit()
            results = [grid[i] for i in range(len(grid))]
    finally:
        if started:
            ray.shutdown()
    evals = []
    for r in results:
        if r.error is not None:
            raise RuntimeError(f"gait search: a Tune trial failed: {str(r.error).splitlines()[0]}")
        if "worker_error" in r.metrics:
            raise campaign.WorkerMismatchError(r.metrics["worker_error"])
        e = json.loads(r.metrics["evaluation"])
        e["cost"] = _finite(e["cost"], float("inf"))
        e["zmp_margin_min_m"] = _finite(e["zmp_margin_min_m"], float("-inf"))
        evals.append(e)
    # Today's gait first (Tune's first point; a searcher given may not have tried it), the rest
    # in Tune's order.
    evals.sort(key=lambda e: e["candidate"] != today)
    if not evals or evals[0]["candidate"] != today:
        evals.insert(0, evaluate(today, fl, ref, *args))
    return evals
