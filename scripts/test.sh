#!/usr/bin/env bash
# The project's test command: builds the release binaries the system tests start, then runs
# every test of the workspace in release mode (the closed-loop tests simulate thousands of ticks).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --workspace --bins
exec cargo test --release --workspace "$@"
