"""Campaigns from Python: the same rows as ``hexapodd campaign``, whatever the backend or the
number of workers; Ray on a local head bound to loopback."""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from hexapod import campaign

ROOT = Path(__file__).resolve().parents[2]
RUNS, SEED = 4, 7


def rows_of(out: Path) -> list:
    """The rows of a campaign directory, without what depends on the machine or the directory."""
    rows = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines() if line]
    rows.sort(key=lambda r: r["index"])
    for r in rows:
        r["wall_time_s"] = 0.0
        r.pop("profile", None)  # where the wall time went: the machine's, not the result
        r["command"] = r["command"].replace(str(out), "DIR")
    return rows


@pytest.fixture(scope="module")
def local_rows(tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "c"
    frame = campaign.run(RUNS, SEED, jobs=2, out=str(out))
    assert list(frame["index"]) == list(range(RUNS))
    return out, rows_of(out)


def test_local_rows_are_judged_and_the_files_are_hexapodds(local_rows):
    out, rows = local_rows
    for name in ("campaign.json", "runs.jsonl", "summary.json", "success.png"):
        assert (out / name).exists(), name
    for r in rows:
        assert r["goals_claimed"] == r["goals_reached"] + r["false_arrivals"]
        assert r["success"] == (r["failure"] == "none")
        course = r["command"].split()[3].replace("DIR", str(out))
        assert Path(course).exists()
    s = json.loads((out / "summary.json").read_text())
    assert s["runs"] == RUNS and s["by_model"]["thesis"]["runs"] == RUNS


def test_one_worker_gives_the_same_rows(local_rows, tmp_path):
    _, rows = local_rows
    campaign.run(RUNS, SEED, jobs=1, out=str(tmp_path / "c"))
    assert rows_of(tmp_path / "c") == rows


def test_hexapodd_campaign_gives_the_same_rows(local_rows, tmp_path):
    exe = ROOT / "target" / "debug" / "hexapodd"
    if not exe.exists():
        pytest.skip("hexapodd is not built (cargo build)")
    out = tmp_path / "c"
    subprocess.run([str(exe), "campaign", "--runs", str(RUNS), "--seed", str(SEED), "--jobs", "2",
                    "--out", str(out)], check=False, capture_output=True)
    assert rows_of(out) == local_rows[1]
    assert json.loads((out / "campaign.json").read_text()) == campaign.spec(RUNS, SEED)


def test_another_campaign_is_refused_and_this_one_resumed(local_rows):
    out, rows = local_rows
    with pytest.raises(ValueError, match="holds another campaign"):
        campaign.run(RUNS, SEED + 1, out=str(out))
    assert rows_of(out) == rows
    frame = campaign.run(RUNS, SEED, out=str(out))  # nothing left to run
    assert list(frame["index"]) == list(range(RUNS)) and rows_of(out) == rows


def test_bad_input_is_one_clear_error():
    with pytest.raises(ValueError, match="backend"):
        campaign.run(1, 1, backend="spark")
    with pytest.raises(ValueError, match="model"):
        campaign.run(1, 1, model="mujoco")


def test_ray_gives_the_same_rows(local_rows, tmp_path):
    ray = pytest.importorskip("ray")
    # A local head on loopback, started here and stopped at the end.
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             _node_ip_address="127.0.0.1")
    try:
        campaign.run(RUNS, SEED, backend="ray", out=str(tmp_path / "c"))
    finally:
        ray.shutdown()
    assert rows_of(tmp_path / "c") == local_rows[1]


def ray_head(**kwargs):
    """A local Ray head on loopback, for one test (stopped by the caller)."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             _node_ip_address="127.0.0.1", **kwargs)
    return ray


def running_runs():
    """{pid: run index} of the Ray workers running a campaign's run now, from their process
    titles ("ray::hexapod campaign run 3")."""
    found = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            title = (d / "cmdline").read_bytes().split(b"\0")[0].decode()
        except OSError:
            continue
        if title.startswith("ray::hexapod campaign run "):
            found[int(d.name)] = int(title.rsplit(" ", 1)[1])
    return found


def kill_workers(kills: int, killed: list, stop: threading.Event):
    """SIGKILL the worker of the first run seen running, then (kills=2) the worker of its
    retry too; append (pid, index) of each."""
    target = None
    while not stop.is_set() and len(killed) < kills:
        for pid, index in running_runs().items():
            if (target is None or index == target) and pid not in [p for p, _ in killed]:
                time.sleep(0.3)  # well into the run (a mission takes seconds)
                os.kill(pid, signal.SIGKILL)
                killed.append((pid, index))
                target = index
                break
        time.sleep(0.02)


def run_while_killing(kills: int, out: Path):
    ray_head()
    import ray
    killed, stop = [], threading.Event()
    t = threading.Thread(target=kill_workers, args=(kills, killed, stop))
    t.start()
    try:
        campaign.run(RUNS, SEED, backend="ray", out=str(out))
    finally:
        stop.set()
        t.join()
        ray.shutdown()
    return killed


def indices_in(out: Path) -> list:
    return sorted(json.loads(line)["index"]
                  for line in (out / "runs.jsonl").read_text().splitlines() if line)


def test_a_killed_worker_is_retried_and_its_run_counted_once(local_rows, tmp_path):
    out = tmp_path / "c"
    killed = run_while_killing(1, out)
    assert len(killed) == 1, "no worker was seen running a run"
    pid, index = killed[0]
    assert not Path(f"/proc/{pid}").exists() or b"zombie" in Path(f"/proc/{pid}/status").read_bytes()
    # Every run once, the killed one among them, and the same rows as on threads: the run
    # was done again on another worker, not recorded as a failure.
    assert indices_in(out) == list(range(RUNS))
    assert rows_of(out) == local_rows[1]
    s = json.loads((out / "summary.json").read_text())
    assert s["runs"] == RUNS


def test_a_run_whose_worker_dies_twice_is_that_runs_failure(local_rows, tmp_path):
    out = tmp_path / "c"
    killed = run_while_killing(2, out)
    assert len(killed) == 2 and killed[0][1] == killed[1][1], killed
    index = killed[0][1]
    assert indices_in(out) == list(range(RUNS))
    rows = {r["index"]: r for r in rows_of(out)}
    assert rows[index]["failure"] == "panicked" and not rows[index]["success"]
    assert "WorkerCrashedError" in rows[index]["outcome"], rows[index]["outcome"]
    expected = {r["index"]: r for r in local_rows[1]}
    for k in ("course_seed", "world_seed", "goals", "world", "command"):
        assert rows[index][k] == expected[index][k], k
    assert [rows[i] for i in rows if i != index] == [expected[i] for i in rows if i != index]
    s = json.loads((out / "summary.json").read_text())
    assert s["runs"] == RUNS


def free_port() -> int:
    """A loopback port nobody listens on (bound, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("scheme", ["", "ray://"])
def test_an_unreachable_address_is_one_clear_error(tmp_path, scheme):
    pytest.importorskip("ray")
    address = f"{scheme}127.0.0.1:{free_port()}"
    t0 = time.monotonic()
    with pytest.raises(ConnectionError) as e:
        campaign.run(2, 1, backend="ray", address=address, out=str(tmp_path / "c"))
    assert time.monotonic() - t0 < 30.0  # an upper bound, not a timing
    message = str(e.value)
    assert address in message and "\n" not in message, message
    with pytest.raises(ValueError, match="address"):
        campaign.run(2, 1, backend="ray", address="ray://127.0.0.1:port")


def test_the_command_line_says_an_unreachable_address_in_one_line(tmp_path):
    pytest.importorskip("ray")
    address = f"127.0.0.1:{free_port()}"
    r = subprocess.run([sys.executable, "-m", "hexapod.campaign", "--runs", "2", "--seed", "1",
                        "--backend", "ray", "--address", address, "--out", str(tmp_path / "c")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    lines = [line for line in r.stderr.splitlines() if line.startswith("hexapod.campaign:")]
    assert len(lines) == 1 and address in lines[0], r.stderr
    assert "Traceback" not in r.stderr


def test_workers_with_another_build_are_one_clear_error(tmp_path):
    import hexapod
    # Another build of the package: this one's Python files and its extension module with a
    # byte appended (it still loads; its sha256 differs), first on the workers' path.
    other = tmp_path / "other"
    shutil.copytree(Path(hexapod.__file__).parent, other / "hexapod")
    core = Path(campaign._core.__file__)
    with open(other / "hexapod" / core.name, "ab") as f:
        f.write(b"\0")
    ray = ray_head(runtime_env={"env_vars": {"PYTHONPATH": str(other)}})
    try:
        @ray.remote
        def where() -> str:
            import hexapod as h
            return h.__file__
        assert ray.get(where.remote()).startswith(str(other))  # the workers run the copy
        with pytest.raises(campaign.WorkerMismatchError) as e:
            campaign.run(RUNS, SEED, backend="ray", out=str(tmp_path / "c"))
    finally:
        ray.shutdown()
    message = str(e.value)
    assert "same wheel" in message and "\n" not in message, message
    mine = campaign.build_identity()["core_sha256"][:12]
    assert mine in message
    # No run was recorded as a failure: the campaign can be resumed once the wheels agree.
    assert (tmp_path / "c" / "runs.jsonl").read_text() == ""
