#!/usr/bin/env bash
# Launches the adrc-loop process set (monitor, observer, controller, plant) for one run.
#
#   scripts/launch.sh [--config FILE] [--mode realtime|lockstep] [--out DIR] [--prefix P]
#                     [--law adrc|quaternion-pd] [--bin-dir DIR] [--no-build] [--no-figures]
#
# With no arguments: the paper scenario (config/paper.toml) in realtime at 1 kHz into a fresh
# run directory runs/<date>-<mode>. Waits for the plant to finish the horizon and the monitor to
# write its outputs, stops the rest, removes the run's iceoryx2 files, prints the monitor's
# summary. Exit status: 0 on success; 1 when a process failed or a torque bound was violated;
# 2 on bad usage; 130 on Ctrl-C (everything is stopped and cleaned up first).
set -uo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
config="$here/config/paper.toml"
mode=realtime
out=""
prefix="adrc-$$"
law=""
bin_dir="$here/target/release"
build=1
figures=1

usage() { sed -n '2,11p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
die() { echo "launch: error: $*" >&2; exit 2; }

while [ $# -gt 0 ]; do
  case "$1" in
    --config) config="${2:?--config needs a file}"; shift 2 ;;
    --mode) mode="${2:?--mode needs realtime or lockstep}"; shift 2 ;;
    --out) out="${2:?--out needs a directory}"; shift 2 ;;
    --prefix) prefix="${2:?--prefix needs a value}"; shift 2 ;;
    --law) law="${2:?--law needs adrc or quaternion-pd}"; shift 2 ;;
    --bin-dir) bin_dir="${2:?--bin-dir needs a directory}"; build=0; shift 2 ;;
    --no-build) build=0; shift ;;
    --no-figures) figures=0; shift ;;
    -h|--help) usage; exit 0 ;;
    *) usage >&2; die "unknown argument: $1" ;;
  esac
done

case "$mode" in realtime|lockstep) ;; *) die "--mode must be realtime or lockstep (got $mode)" ;; esac
case "$law" in ""|adrc|quaternion-pd) ;; *) die "--law must be adrc or quaternion-pd (got $law)" ;; esac
[ -f "$config" ] || die "config file not found: $config"
[ -n "$out" ] || out="$here/runs/$(date +%Y%m%d-%H%M%S)-$mode"

if [ "$build" = 1 ]; then
  echo "launch: building release binaries" >&2
  (cd "$here" && cargo build --release --workspace --bins --quiet) || die "build failed"
fi
for b in plant controller observer monitor adrc-shm; do
  [ -x "$bin_dir/$b" ] || die "binary $bin_dir/$b not found (build with: cargo build --release --workspace)"
done

mkdir -p "$out/pids" "$out/logs" || die "cannot create $out"
common=(--config "$config" --prefix "$prefix" --mode "$mode")
declare -A pid=()

start() { # name args...
  local name=$1; shift
  "$bin_dir/$name" "$@" >"$out/logs/$name.log" 2>&1 &
  pid[$name]=$!
  echo "${pid[$name]}" >"$out/pids/$name.pid"
}

alive() { kill -0 "$1" 2>/dev/null; }

stop_all() { # SIGTERM, then SIGKILL whatever is left after 3 s
  local p
  for p in "${pid[@]}"; do alive "$p" && kill -TERM "$p" 2>/dev/null; done
  for _ in $(seq 30); do
    local any=0
    for p in "${pid[@]}"; do alive "$p" && any=1; done
    [ $any = 0 ] && break
    sleep 0.1
  done
  for p in "${pid[@]}"; do alive "$p" && kill -KILL "$p" 2>/dev/null; done
  wait 2>/dev/null
}

cleanup() { "$bin_dir/adrc-shm" clean --prefix "$prefix" >/dev/null 2>&1 || true; }

interrupted() {
  echo "launch: interrupted, stopping the process set" >&2
  stop_all; cleanup; exit 130
}
trap interrupted INT TERM

monitor_args=(--out "$out")
[ "$figures" = 0 ] && monitor_args+=(--no-figures)
controller_args=()
[ -n "$law" ] && controller_args+=(--law "$law")

echo "launch: run $prefix ($mode) -> $out" >&2
start monitor "${common[@]}" "${monitor_args[@]}"
start observer "${common[@]}"
start controller "${common[@]}" "${controller_args[@]}"
sleep 0.2   # let the subscribers connect; the plant also waits for them (startup_timeout_s)
start plant "${common[@]}"

# The monitor's status lines, live.
tail -n +1 -f "$out/logs/monitor.log" --pid "${pid[monitor]}" >&2 &
tailer=$!

failed=0
wait "${pid[plant]}"; rc=$?
if [ $rc -ne 0 ]; then echo "launch: plant exited with $rc (see $out/logs/plant.log)" >&2; failed=1; fi

# The monitor ends by itself after the last tick; give it time to write the figures.
for _ in $(seq 600); do alive "${pid[monitor]}" || break; sleep 0.1; done
if alive "${pid[monitor]}"; then kill -TERM "${pid[monitor]}"; fi
wait "${pid[monitor]}"; rc=$?
if [ $rc -ne 0 ]; then echo "launch: monitor exited with $rc (see $out/logs/monitor.log)" >&2; failed=1; fi

for name in controller observer; do
  if alive "${pid[$name]}"; then
    kill -TERM "${pid[$name]}"
    wait "${pid[$name]}"; rc=$?
  else
    wait "${pid[$name]}"; rc=$?
    echo "launch: $name had exited early (status $rc)" >&2
    failed=1
  fi
  if [ $rc -ne 0 ]; then echo "launch: $name exited with $rc (see $out/logs/$name.log)" >&2; failed=1; fi
done
kill "$tailer" 2>/dev/null; wait "$tailer" 2>/dev/null
stop_all
cleanup

summary="$out/summary.json"
if [ ! -f "$summary" ]; then
  echo "launch: no summary.json was written" >&2
  exit 1
fi
field() { grep -o "\"$1\": *[^,}]*" "$summary" | head -n1 | sed 's/.*: *//; s/"//g'; }
law_run=$(field law)
commanded=$(field torque_bound_violations)
applied=$(field applied_torque_violations)
if [ "${applied:-0}" != 0 ]; then
  echo "launch: the plant applied a torque beyond the actuator limit on $applied ticks" >&2; failed=1
fi
# Law (17) is unbounded by design (the plant clips it); a bounded law must never exceed Γ̄.
if [ "$law_run" = adrc ] && [ "${commanded:-0}" != 0 ]; then
  echo "launch: law (16) commanded a torque beyond Γ̄ on $commanded ticks" >&2; failed=1
fi
echo "launch: outputs in $out" >&2
exit $failed
