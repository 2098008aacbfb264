"""The cluster recipe: its config is one Ray's cluster launcher accepts, and it installs on every
node the Ray the tests run and the wheel."""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "python" / "cluster" / "ray-cluster.yaml"


def test_the_cluster_config_is_one_ray_up_accepts():
    yaml = pytest.importorskip("yaml")
    ray = pytest.importorskip("ray")
    from ray.autoscaler._private.util import prepare_config, validate_config

    config = yaml.safe_load(CONFIG.read_text())
    # What `ray up` does with it before it reaches a machine: fill in the provider's defaults
    # and check the result against Ray's schema.
    validate_config(prepare_config(config))
    setup = " ".join(config["setup_commands"])  # run on the head and on every worker
    assert f"ray[default,tune]=={ray.__version__}" in setup
    assert "hexapod-*.whl" in setup and "--force-reinstall" in setup
    wheel_dir = next(iter(config["file_mounts"]))
    assert wheel_dir in setup
    for cmds in (config["head_start_ray_commands"], config["worker_start_ray_commands"]):
        assert any("~/hexapod-venv/bin/ray start" in c for c in cmds)
    # The campaign's command in the guide runs on the head, in that environment.
    assert "export PATH=$HOME/hexapod-venv/bin:$PATH" in setup
    guide = (ROOT / "docs" / "cluster.md").read_text()
    assert ('ray exec python/cluster/ray-cluster.yaml "python -m hexapod.campaign --runs 10000'
            in guide)
