#!/usr/bin/env bash
# Launches the adrc-loop process set (monitor, observer, controller, plant) for one run.
#
#   scripts/launch.sh [--config FILE] [--mode realtime|lockstep] [--out DIR] [--prefix P]
#                     [--law adrc|quaternion-pd] [--bin-dir DIR] [--no-build] [--no-figures]
#                     [--mcap] [--processes FILE] [--restart never|on-failure] [--restart-delay S]
#                     [--max-restarts N] [--standby controller,observer]
#                     [--fault kill:NAME@WHEN | freeze:NAME@WHEN+D | restart:NAME@WHEN
#                              | corrupt:NAME@WHEN]...
#
# Builds the release binaries (unless --no-build or --bin-dir), then runs adrc-launch, which
# does the rest: `scripts/launch.sh --help` for every option and the exit statuses. With no
# arguments: the paper scenario (config/paper.toml) in realtime at 1 kHz into runs/<date>-<mode>.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin_dir="$here/target/release"
build=1
args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --no-build) build=0; shift ;;
    --bin-dir) bin_dir="${2:?--bin-dir needs a directory}"; build=0; args+=("$1" "$2"); shift 2 ;;
    --bin-dir=*) bin_dir="${1#--bin-dir=}"; build=0; args+=("$1"); shift ;;
    *) args+=("$1"); shift ;;
  esac
done

if [ "$build" = 1 ]; then
  echo "launch: building release binaries" >&2
  (cd "$here" && cargo build --release --workspace --bins --quiet) ||
    { echo "launch: error: build failed" >&2; exit 2; }
fi
launcher="$bin_dir/adrc-launch"
[ -x "$launcher" ] || launcher="$here/target/release/adrc-launch"
[ -x "$launcher" ] ||
  { echo "launch: error: $launcher not found (build with: cargo build --release --workspace)" >&2; exit 2; }
# Defaults first: a later option of the user's overrides them.
exec "$launcher" --config "$here/config/paper.toml" --runs-dir "$here/runs" --bin-dir "$bin_dir" \
  ${args[@]+"${args[@]}"}
