"""Campaigns: many simulated missions on generated courses and randomized robots, each judged by
the simulator's ground truth — the rows of ``hexapodd campaign``, from Python, on this machine
or as Ray tasks on a cluster.

Each run is a pure function of (the campaign's seed, the run's index): its course, goal list,
randomized robot and model are drawn from them in Rust. So the rows are the same, bit for bit,
whatever the backend or the number of workers; only ``wall_time_s`` depends on the machine.

    >>> from hexapod import campaign
    >>> rows = campaign.run(runs=8, seed=1)                 # doctest: +SKIP
    >>> rows = campaign.run(runs=8, seed=1, backend="ray")  # doctest: +SKIP

``python -m hexapod.campaign --runs N --seed S [--backend ray] --out DIR`` writes the same files
as ``hexapodd campaign``: ``campaign.json``, ``runs.jsonl``, ``summary.json``, ``success.png``
and ``courses/``. A directory holding this campaign's partial rows is resumed; one holding
another campaign is refused.
"""

import argparse
import json
import os
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from typing import Dict, List, Optional

from . import _core

__all__ = ["run", "spec", "main"]


def spec(runs: int, seed: int, model: str = "thesis", goals_per_run: int = 3) -> dict:
    """The campaign's parameters, as ``hexapodd campaign`` writes them to ``campaign.json``."""
    return json.loads(_core.campaign_spec(runs, seed, model, goals_per_run))


def _row(spec_json: str, index: int, out_dir: str) -> dict:
    return json.loads(_core.campaign_row(spec_json, index, out_dir))


def _prepare(out: str, the_spec: dict) -> Dict[int, dict]:
    """The output directory: created, or resumed (its rows so far), or refused."""
    spec_path = os.path.join(out, "campaign.json")
    rows_path = os.path.join(out, "runs.jsonl")
    done: Dict[int, dict] = {}
    if os.path.exists(spec_path):
        with open(spec_path) as f:
            old = json.load(f)
        if old != the_spec:
            raise ValueError(
                f"{out}: holds another campaign (seed {old.get('seed')}, {old.get('runs')} runs, "
                f"model {old.get('model')}); give another out or remove it")
        if os.path.exists(rows_path):
            with open(rows_path) as f:
                for line in f:
                    try:
                        r = json.loads(line)
                    except json.JSONDecodeError:
                        continue  # a row cut short by an interrupted campaign is run again
                    done[r["index"]] = r
    elif os.path.isdir(out) and os.listdir(out):
        raise ValueError(f"{out}: exists and is not a campaign directory; give an empty or new out")
    os.makedirs(out, exist_ok=True)
    with open(spec_path, "w") as f:
        json.dump(the_spec, f, indent=2)
        f.write("\n")
    with open(rows_path, "w") as f:
        for i in sorted(done):
            f.write(json.dumps(done[i]) + "\n")
    return done


def _progress(total: int, done: int):
    try:
        from tqdm import tqdm  # noqa: F401  (optional)
        return tqdm(total=total, initial=done, unit="run", file=sys.stderr)
    except ImportError:
        return None


def _local(spec_json: str, todo: List[int], out: str, jobs: int, emit) -> None:
    # The Rust core releases the GIL for the whole mission: threads run in parallel.
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(_row, spec_json, i, out): i for i in todo}
        for f in as_completed(futures):
            emit(f.result())


def _ray(spec_json: str, todo: List[int], out: str, jobs: Optional[int], address: Optional[str],
         emit) -> None:
    import ray

    started = False
    if not ray.is_initialized():
        kwargs = {"include_dashboard": False, "log_to_driver": False}
        if address is None:
            kwargs["num_cpus"] = jobs or os.cpu_count() or 1
        else:
            kwargs["address"] = address
        ray.init(**kwargs)
        started = True
    try:
        @ray.remote(max_retries=1, retry_exceptions=False)
        def one(spec_json: str, index: int, out: str) -> dict:
            from hexapod import _core as core
            return json.loads(core.campaign_row(spec_json, index, out))

        pending = [one.remote(spec_json, i, out) for i in todo]
        index_of = {ref: i for ref, i in zip(pending, todo)}
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                try:
                    emit(ray.get(ref))
                except ray.exceptions.RayError as e:
                    # The worker died twice (or the task failed): that run's failure, recorded.
                    emit({"index": index_of[ref], "success": False, "failure": "panicked",
                          "outcome": f"ray: {type(e).__name__}: {e}"})
    finally:
        if started:
            ray.shutdown()


def run(runs: int, seed: int, model: str = "thesis", backend: str = "local",
        address: Optional[str] = None, jobs: Optional[int] = None, out: Optional[str] = None,
        goals_per_run: int = 3, progress: bool = False):
    """Run a campaign; returns its rows, ordered by run index, as a pandas DataFrame (a dict of
    numpy arrays where pandas is not installed).

    ``backend="local"`` runs ``jobs`` threads on this machine (default: its cores) and needs no
    Ray; ``backend="ray"`` runs one Ray task per mission, on a local Ray instance by default or
    on the cluster at ``address`` (``"ray://host:10001"`` or ``"auto"``), a task whose worker
    dies retried once. ``out`` is the output directory (default: a temporary one, removed).
    """
    if backend not in ("local", "ray"):
        raise ValueError(f"backend: expected 'local' or 'ray', found {backend!r}")
    the_spec = spec(runs, seed, model, goals_per_run)
    spec_json = json.dumps(the_spec)
    tmp = None
    if out is None:
        tmp = tempfile.TemporaryDirectory(prefix="hexapod-campaign-")
        out = tmp.name
    try:
        done = _prepare(out, the_spec)
        todo = [i for i in range(runs) if i not in done]
        bar = _progress(runs, len(done)) if progress else None
        rows_path = os.path.join(out, "runs.jsonl")
        wall = time.monotonic()
        with open(rows_path, "a") as rows_file:
            def emit(row: dict) -> None:
                if row["index"] in done:
                    return  # a retried task's second answer: counted once
                done[row["index"]] = row
                rows_file.write(json.dumps(row) + "\n")
                rows_file.flush()
                if bar is not None:
                    bar.update(1)

            if backend == "local":
                _local(spec_json, todo, out, jobs or os.cpu_count() or 1, emit)
            else:
                _ray(spec_json, todo, out, jobs, address, emit)
        if bar is not None:
            bar.close()
        _core.campaign_finish(spec_json, out, time.monotonic() - wall)
        rows = [done[i] for i in sorted(done)]
    finally:
        if tmp is not None:
            tmp.cleanup()
    return _frame(rows)


def _frame(rows: List[dict]):
    scalar = [k for k, v in rows[0].items() if not isinstance(v, (list, dict))] if rows else []
    try:
        import pandas as pd
        return pd.DataFrame(rows)
    except ImportError:
        import numpy as np
        return {k: np.array([r.get(k) for r in rows]) for k in scalar}


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m hexapod.campaign", description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, required=True)
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--model", default="thesis", choices=["thesis", "rapier", "both"])
    p.add_argument("--backend", default="local", choices=["local", "ray"])
    p.add_argument("--address", default=None)
    p.add_argument("--jobs", type=int, default=None)
    p.add_argument("--goals-per-run", type=int, default=3)
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    try:
        rows = run(a.runs, a.seed, a.model, a.backend, a.address, a.jobs, a.out,
                   a.goals_per_run, progress=sys.stderr.isatty())
    except ValueError as e:
        print(f"hexapod.campaign: {e}", file=sys.stderr)
        return 2
    with open(os.path.join(a.out, "summary.json")) as f:
        s = json.load(f)
    for model, m in s["by_model"].items():
        print(f"{model}: {m['successes']}/{m['runs']} truly reached every goal")
    print(f"false arrivals {s['false_arrivals']}; rows: {os.path.join(a.out, 'runs.jsonl')}")
    n = len(rows["index"]) if isinstance(rows, dict) else len(rows)
    return 0 if n == a.runs and s["false_arrivals"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
