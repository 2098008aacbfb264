# A Ray cluster for hexapod campaigns and gait searches, for Ray's cluster launcher:
#
#   ray up python/cluster/ray-cluster.yaml
#
# Machines you have (on premises, or VMs already running): the launcher reaches them over SSH,
# installs Python, Ray and the hexapod wheel on every node, and starts Ray (the head on the
# first address). Put your own addresses and SSH user below, and build the wheel first
# (docs/cluster.md). For a cloud provider, replace `provider` with its block (type: aws, gcp,
# azure) from Ray's examples; the rest stays.
cluster_name: hexapod

provider:
  type: local
  head_ip: 10.0.0.10
  worker_ips: [10.0.0.11, 10.0.0.12, 10.0.0.13]

auth:
  ssh_user: ubuntu
  # ssh_private_key: ~/.ssh/id_ed25519

# The workers are the machines above, always up (`ray up` counts them; no autoscaling).
idle_timeout_minutes: 5

# The wheel built on the machine running `ray up` (python/dist), copied to every node.
file_mounts:
  /tmp/hexapod-dist: ./python/dist

# On every node, head and workers: one virtual environment with the same Ray as the driver's and
# the same wheel (a worker with another build refuses its runs: WorkerMismatchError).
setup_commands:
  - python3 -m venv ~/hexapod-venv
  - ~/hexapod-venv/bin/pip install --quiet --upgrade pip
  - ~/hexapod-venv/bin/pip install --quiet "ray[default,tune]==2.60.0" pandas numpy mcap
  - ~/hexapod-venv/bin/pip install --quiet --force-reinstall --no-deps /tmp/hexapod-dist/hexapod-*.whl
  # `ray exec` runs its command in a login shell: this environment first on its PATH.
  - grep -q hexapod-venv ~/.bashrc || echo 'export PATH=$HOME/hexapod-venv/bin:$PATH' >> ~/.bashrc

head_start_ray_commands:
  - ~/hexapod-venv/bin/ray stop
  - ulimit -n 65536; ~/hexapod-venv/bin/ray start --head --port=6379 --ray-client-server-port=10001 --autoscaling-config=~/ray_bootstrap_config.yaml

worker_start_ray_commands:
  - ~/hexapod-venv/bin/ray stop
  - ulimit -n 65536; ~/hexapod-venv/bin/ray start --address=$RAY_HEAD_IP:6379
