#!/usr/bin/env bash
# Every test of the project, from a fresh clone: installs what the tests need, checks
# formatting and lints, and runs the whole test suite. Exits non-zero when anything fails.
set -euo pipefail
cd "$(dirname "$0")/.."

# The linters come with rustup's default profile; add them where a minimal profile left them out.
if ! cargo fmt --version >/dev/null 2>&1 || ! cargo clippy --version >/dev/null 2>&1; then
    rustup component add rustfmt clippy
fi

cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo test --workspace --locked
