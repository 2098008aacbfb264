"""Campaigns from Python: the same rows as ``hexapodd campaign``, whatever the backend or the
number of workers; Ray on a local head bound to loopback."""

import json
import os
import subprocess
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
