#!/usr/bin/env bash
# The project's test command: builds the release binaries the system tests start, checks that
# the API docs build without a warning, then runs every test of the workspace in release mode
# (the closed-loop tests simulate thousands of ticks).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --workspace --bins
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --quiet
exec cargo test --release --workspace "$@"
