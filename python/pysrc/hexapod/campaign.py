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
import hashlib
import json
import os
import socket
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from typing import Dict, List, Optional

from . import _core

__all__ = ["run", "spec", "build_identity", "WorkerMismatchError", "main"]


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


#: How long to wait for a cluster's address to answer, s.
CONNECT_TIMEOUT_S = 10.0

_identity: Optional[dict] = None


def build_identity() -> dict:
    """This process's hexapod core: its version and the sha256 of its extension module's file.

    The Ray backend sends the driver's identity with every task; a worker whose own differs
    refuses the run, so a cluster with another wheel on some node is one clear error.
    """
    global _identity
    if _identity is None:
        h = hashlib.sha256()
        with open(_core.__file__, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        _identity = {"version": _core.__version__, "core_sha256": h.hexdigest()}
    return dict(_identity)


class WorkerMismatchError(RuntimeError):
    """The Ray workers run another build of hexapod than the driver (or none)."""


def _parse_address(address: str):
    """``(host, port)`` of a Ray address (``"host:port"``, ``"ray://host:port"``); None for
    ``"auto"``."""
    if address == "auto":
        return None
    client = address.startswith("ray://")
    rest = address[len("ray://"):] if client else address
    host, sep, port = rest.rpartition(":")
    if not sep:
        host, port = rest, str(10001 if client else 6379)
    host = host.strip("[]")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"address: expected 'auto', 'host:port' or 'ray://host:port', "
                         f"found {address!r}")
    return host, int(port)


def _connect(ray, address: str) -> None:
    """``ray.init`` on a cluster; an unreachable one is one ConnectionError naming it."""
    hp = _parse_address(address)
    if hp is not None:
        try:
            socket.create_connection(hp, timeout=CONNECT_TIMEOUT_S).close()
        except OSError as e:
            why = e.strerror or type(e).__name__
            raise ConnectionError(f"ray address {address}: cannot connect to "
                                  f"{hp[0]}:{hp[1]} ({why})") from None
    try:
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    except (ConnectionError, TimeoutError, RuntimeError) as e:
        first = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise ConnectionError(f"ray address {address}: {first}") from None


def _ray(spec_json: str, todo: List[int], out: str, jobs: Optional[int], address: Optional[str],
         emit) -> None:
    import ray

    started = False
    if not ray.is_initialized():
        if address is None:
            ray.init(num_cpus=jobs or os.cpu_count() or 1, include_dashboard=False,
                     log_to_driver=False)
        else:
            _connect(ray, address)
        started = True
    try:
        def one_run(spec_json: str, index: int, out: str, identity: dict) -> dict:
            # Nested, so Ray sends it by value: a worker without hexapod can say so.
            import json as json_
            import os as os_
            import socket as socket_
            try:
                from hexapod import campaign as mine
            except ImportError as e:
                return {"worker_error": f"hexapod is not installed on the Ray worker on "
                                        f"{socket_.gethostname()} (pid {os_.getpid()}): {e}"}
            theirs = mine.build_identity()
            if theirs != identity:
                return {"worker_error": (
                    f"the Ray worker on {socket_.gethostname()} (pid {os_.getpid()}) runs "
                    f"hexapod {theirs['version']} (_core sha256 {theirs['core_sha256'][:12]}), "
                    f"this driver {identity['version']} (_core sha256 "
                    f"{identity['core_sha256'][:12]}); install the same wheel on every node")}
            return json_.loads(mine._core.campaign_row(spec_json, index, out))

        # A worker that dies (killed, out of memory, its node lost) is retried once by Ray; an
        # error of the run itself is not (a run is deterministic: it would fail again).
        one = ray.remote(max_retries=1, retry_exceptions=False)(one_run)
        identity = build_identity()
        index_of = {}
        for i in todo:
            # The task's name is its worker's process title while it runs ("ray::hexapod
            # campaign run 7" in ps and top).
            ref = one.options(name=f"hexapod campaign run {i}").remote(spec_json, i, out, identity)
            index_of[ref] = i
        pending = list(index_of)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                try:
                    row = ray.get(ref)
                except ray.exceptions.RayError as e:
                    # The worker died twice (or the task failed): that run's failure, recorded.
                    first = (str(e).strip().splitlines() or [""])[0]
                    row = json.loads(_core.campaign_failed_row(
                        spec_json, index_of[ref], out, f"ray: {type(e).__name__}: {first}"))
                if "worker_error" in row:
                    for r in pending:
                        ray.cancel(r)
                    raise WorkerMismatchError(row["worker_error"])
                emit(row)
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
    if backend == "ray" and address is not None:
        _parse_address(address)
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
    except (ValueError, ConnectionError, WorkerMismatchError) as e:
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
