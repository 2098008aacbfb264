#!/usr/bin/env bash
# Every test of the project, from a fresh clone: installs what the tests need, checks
# formatting and lints, runs the whole test suite, and runs the documentation's examples.
# Exits non-zero when anything fails.
set -euo pipefail
cd "$(dirname "$0")/.."

# The linters come with rustup's default profile; add them where a minimal profile left them out.
if ! cargo fmt --version >/dev/null 2>&1 || ! cargo clippy --version >/dev/null 2>&1; then
    rustup component add rustfmt clippy
fi

cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
# The API documentation builds without warnings (broken or private intra-doc links).
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked
cargo test --workspace --locked
# The soak: an hour of simulated walking round a loop of tape (about 30 s). `--workspace`
# keeps the features of the build above, so nothing is rebuilt.
cargo test --workspace --locked --test cli -- --ignored soak_

# The MCAP log of a simulated mission reads back with the Python `mcap` package (CRCs
# validated) and every JSON message is valid against its channel's JSON Schema.
venv=target/test-venv
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
    mcap jsonschema numpy pytest "maturin>=1.16,<2" nbclient nbformat ipykernel matplotlib protobuf \
    pandas "ray[tune]==2.60.0"
log=target/test-mission.mcap
target/debug/hexapodd --sim --course config/test_course.toml --goals 1 --dt 0.002 \
    --quiet --log "$log" --summary target/test-mission.json
"$venv/bin/python" scripts/check_mcap.py "$log" --expect-topic /tf --expect-topic /sim/truth \
    --expect-topic /gait/command --expect-topic /vision/goals --expect-topic /mission/status \
    --expect-topic /tf/legs --expect-topic /scene/course --expect-topic /scene/robot \
    --expect-topic /camera/image --expect-topic /camera/annotations --expect-topic /log

# The Python package: built with maturin for the test interpreter, installed, tested.
rm -rf target/wheels
(cd python && "../$venv/bin/maturin" build --quiet -i "../$venv/bin/python" -o ../target/wheels)
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check --force-reinstall \
    --no-deps target/wheels/hexapod-*.whl
HEXAPOD_TEST_LOG="$PWD/$log" HEXAPOD_TEST_SUMMARY="$PWD/target/test-mission.json" \
    "$venv/bin/python" -m pytest -q python/tests

# The documentation: README.md, CHANGELOG.md and docs/*.md. Their examples run against the
# debug build (the ones that need hardware or a long run are parsed by hexapodd), their output
# blocks match, and every relative link resolves (about 10 s).
"$venv/bin/python" scripts/check_docs.py --hexapodd target/debug/hexapodd
