"""Campaign throughput: runs per minute on this machine, on threads and on Ray, and Ray's cost
per task.

A small fixed campaign (thesis model) runs on 1 and 2 threads (`backend="local"`) and as Ray
tasks on a local head with 1 and 2 workers (`backend="ray"`, the head started with that many
CPUs and its workers warmed up first, so the figure is the steady state; the head's start is
printed apart). Every backend must give the same rows. Ray's overhead per task is measured on a
no-op task: its round trip one at a time, and its cost in a batch of many; and per run, as the
difference between Ray and threads with as many workers. With `--rapier-runs N`, N runs of the
rapier model on one thread give that model's cost of one run too. Run it with a release wheel:

    python python/bench/campaign_throughput.py [--runs 8] [--seed 1] [--repeat 3] [--rapier-runs 2]

Each campaign runs `--repeat` times and the fastest counts, as with any benchmark on a machine
with other load.
"""

import argparse
import json
import os
import tempfile
import time

from hexapod import campaign


def rows_without_wall_time(out):
    rows = [json.loads(line) for line in open(os.path.join(out, "runs.jsonl")) if line.strip()]
    rows.sort(key=lambda r: r["index"])
    for r in rows:
        r["wall_time_s"] = 0.0
        r.pop("profile", None)  # where the wall time went: the machine's, not the result
        r["command"] = r["command"].replace(out, "DIR")
    return rows


def timed_campaign(runs, seed, model="thesis", **kwargs):
    """(wall time s, rows, mean of the rows' own wall_time_s)."""
    with tempfile.TemporaryDirectory(prefix="hexapod-bench-") as tmp:
        out = os.path.join(tmp, "c")
        t0 = time.perf_counter()
        campaign.run(runs, seed, model=model, out=out, **kwargs)
        wall = time.perf_counter() - t0
        raw = [json.loads(line) for line in open(os.path.join(out, "runs.jsonl"))]
        per_run = sum(r["wall_time_s"] for r in raw) / len(raw)
        return wall, rows_without_wall_time(out), per_run


def best_campaign(repeat, runs, seed, **kwargs):
    """The fastest of `repeat` campaigns, and its rows."""
    results = [timed_campaign(runs, seed, **kwargs) for _ in range(repeat)]
    rows = results[0][1]
    assert all(r[1] == rows for r in results), "a campaign gave other rows"
    return min(results, key=lambda r: r[0])


def ray_figures(ray, workers, runs, seed, repeat):
    t0 = time.perf_counter()
    ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False,
             _node_ip_address="127.0.0.1")
    start_s = time.perf_counter() - t0
    try:
        @ray.remote
        def noop(x=None):
            return x

        @ray.remote
        def warm():
            import hexapod.campaign as c
            c.build_identity()
            time.sleep(0.5)  # hold the worker, so the next task starts another one
            return os.getpid()

        pids = set(ray.get([warm.remote() for _ in range(workers)]))
        ray.get([noop.remote() for _ in range(50)])
        n = 200
        t0 = time.perf_counter()
        for _ in range(n):
            ray.get(noop.remote())
        round_trip = (time.perf_counter() - t0) / n
        n = 2000
        t0 = time.perf_counter()
        ray.get([noop.remote() for _ in range(n)])
        batched = (time.perf_counter() - t0) / n
        wall, rows, _ = best_campaign(repeat, runs, seed, backend="ray")
    finally:
        ray.shutdown()
    return {"start_s": start_s, "workers_seen": len(pids), "round_trip_s": round_trip,
            "batched_s": batched, "wall_s": wall, "rows": rows}


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=8)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--rapier-runs", type=int, default=0)
    a = p.parse_args()
    import ray

    print(f"campaign: {a.runs} runs, seed {a.seed}, thesis model, best of {a.repeat}; "
          f"{os.cpu_count()} cores")
    results = []
    reference = None
    local = {}
    for jobs in (1, 2):
        wall, rows, per_run = best_campaign(a.repeat, a.runs, a.seed, backend="local", jobs=jobs)
        reference = reference or rows
        assert rows == reference, "threads gave other rows"
        local[jobs] = wall
        if jobs == 1:
            thesis_run_s = per_run
        results.append((f"local, {jobs} thread{'s' * (jobs > 1)}", wall, ""))
    overhead = {}
    for workers in (1, 2):
        f = ray_figures(ray, workers, a.runs, a.seed, a.repeat)
        assert f["rows"] == reference, "Ray gave other rows"
        overhead[workers] = f
        results.append((f"ray, {workers} worker{'s' * (workers > 1)}", f["wall_s"],
                        f"head started in {f['start_s']:.1f} s"))
    print(f"{'backend':<18}{'wall s':>8}{'runs/min':>10}  note")
    for name, wall, note in results:
        print(f"{name:<18}{wall:>8.1f}{a.runs / wall * 60:>10.1f}  {note}")
    print("Ray's overhead per task:")
    for workers, f in overhead.items():
        extra = (f["wall_s"] - local[workers]) / a.runs * workers
        print(f"  {workers} worker{'s' * (workers > 1)}: no-op round trip "
              f"{f['round_trip_s'] * 1e3:.2f} ms, in a batch of 2000 "
              f"{f['batched_s'] * 1e3:.2f} ms; per run against {workers} "
              f"thread{'s' * (workers > 1)} {extra * 1e3:+.0f} ms of a worker")
    print(f"one run, one thread: thesis {thesis_run_s:.2f} s (mean of {a.runs}, fastest campaign)")
    if a.rapier_runs:
        wall, _, per_run = timed_campaign(a.rapier_runs, a.seed, model="rapier",
                                          backend="local", jobs=1)
        print(f"one run, one thread: rapier {per_run:.1f} s (mean of {a.rapier_runs})")


if __name__ == "__main__":
    main()
