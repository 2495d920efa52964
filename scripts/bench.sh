#!/usr/bin/env bash
# The loop's latency benchmark (issue 5): the in-process floor, the four-process set over
# iceoryx2 (lockstep, realtime 1 kHz and 5 kHz, every wait strategy and pinning layout), and the
# critical path over iceoryx2 vs Unix domain sockets, in one run, one progress line per
# configuration.
#
#   scripts/bench.sh [--out DIR] [--quick] [--bin-dir DIR] [--no-build] [ADRC-BENCH OPTIONS]
#
# Builds the release binaries if needed (unless --no-build or --bin-dir), then runs
# target/release/adrc-bench with the other options (see `target/release/adrc-bench --help`:
# --prefix, --keep-csv, --retries, --only, --best, --list). Writes DIR/bench.json, DIR/bench.md,
# DIR/latency_percentiles.png and one DIR/<configuration>.hgrm each (default DIR:
# runs/bench-<unix time>). The full run takes about ten minutes, --quick under one; run it on
# an otherwise idle machine. Exit status: adrc-bench's (0 ok, 2 error, 130 interrupted).
set -uo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin_dir="$here/target/release"
build=1
out=""
args=()

usage() { sed -n '2,14p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
die() { echo "bench: error: $*" >&2; exit 2; }

while [ $# -gt 0 ]; do
  case "$1" in
    --out) [ $# -ge 2 ] || die "--out needs a directory"; out="$2"; shift 2 ;;
    --bin-dir) [ $# -ge 2 ] || die "--bin-dir needs a directory"; bin_dir="$2"; build=0; shift 2 ;;
    --no-build) build=0; shift ;;
    -h|--help) usage; exit 0 ;;
    *) args+=("$1"); shift ;;
  esac
done

if [ "$build" = 1 ]; then
  echo "bench: building release binaries" >&2
  (cd "$here" && cargo build --release --workspace --bins --quiet) || die "build failed"
fi
[ -x "$bin_dir/adrc-bench" ] || die "binary $bin_dir/adrc-bench not found (build with: cargo build --release --workspace)"

[ -n "$out" ] || out="$here/runs/bench-$(date +%s)"
exec "$bin_dir/adrc-bench" --bin-dir "$bin_dir" --out "$out" "${args[@]}"
