#!/usr/bin/env bash
# Launches the adrc-loop process set (monitor, observer, controller, plant) for one run.
#
#   scripts/launch.sh [--config FILE] [--mode realtime|lockstep] [--out DIR] [--prefix P]
#                     [--law adrc|quaternion-pd] [--bin-dir DIR] [--no-build] [--no-figures]
#                     [--restart never|on-failure] [--restart-delay S] [--max-restarts N]
#                     [--fault kill:NAME@WHEN | freeze:NAME@WHEN+D | restart:NAME@WHEN]...
#
# WHEN is T (wall-clock seconds after the plant's tick 0) or kN (N periods of it: tick N while the
# plant keeps its schedule).
#
# With no arguments: the paper scenario (config/paper.toml) in realtime at 1 kHz into a fresh
# run directory runs/<date>-<mode>. Waits for the plant to finish the horizon and the monitor to
# write its outputs, stops the rest, removes the run's iceoryx2 files, prints the monitor's
# summary. Exit status: 0 on success; 1 when a process failed, no summary was written or a torque
# bound was violated; 2 on bad usage; 130 on Ctrl-C or SIGINT, 143 on SIGTERM, 129 on SIGHUP
# (everything is stopped and cleaned up first). Killed outright (SIGKILL), it leaves a guardian
# that stops the process set and removes the run's shared memory.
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
restart=never
# systemd's RestartSec default: at 1 kHz every 0.1 s without a controller is 100 ticks without torque.
restart_delay=0.1
max_restarts=5
faults=()

usage() { sed -n '2,18p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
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
    --restart) restart="${2:?--restart needs never or on-failure}"; shift 2 ;;
    --restart-delay) restart_delay="${2:?--restart-delay needs seconds}"; shift 2 ;;
    --max-restarts) max_restarts="${2:?--max-restarts needs a count}"; shift 2 ;;
    --fault) faults+=("${2:?--fault needs ACTION:NAME@T}"); shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) usage >&2; die "unknown argument: $1" ;;
  esac
done

case "$mode" in realtime|lockstep) ;; *) die "--mode must be realtime or lockstep (got $mode)" ;; esac
case "$law" in ""|adrc|quaternion-pd) ;; *) die "--law must be adrc or quaternion-pd (got $law)" ;; esac
case "$restart" in never|on-failure) ;; *) die "--restart must be never or on-failure (got $restart)" ;; esac
[[ "$max_restarts" =~ ^[0-9]+$ ]] || die "--max-restarts must be a whole number (got $max_restarts)"
[[ "$restart_delay" =~ ^[0-9]+(\.[0-9]+)?$ ]] || die "--restart-delay must be seconds (got $restart_delay)"
when_re='([0-9]+(\.[0-9]+)?|k[0-9]+)'
for f in "${faults[@]+"${faults[@]}"}"; do
  [[ "$f" =~ ^(kill|restart):(plant|controller|observer|monitor)@${when_re}$ ||
     "$f" =~ ^freeze:(plant|controller|observer|monitor)@${when_re}\+[0-9]+(\.[0-9]+)?$ ]] ||
    die "bad --fault '$f': use kill:NAME@WHEN, freeze:NAME@WHEN+D or restart:NAME@WHEN (NAME: plant, controller, observer, monitor; WHEN: T seconds or kN for tick N; D in s)"
done
if [ -z "$out" ]; then
  out="$here/runs/$(date +%Y%m%d-%H%M%S)-$mode"
  n=2; base=$out
  while [ -e "$out" ]; do out="$base-$n"; n=$((n + 1)); done
elif [ -e "$out/ticks.csv" ]; then
  # A monitor continues the ticks.csv it finds (that is how a restarted monitor resumes a
  # run); a new run must not be appended to an old one.
  die "$out already holds a run (ticks.csv); choose another --out or remove it"
fi

if [ "$build" = 1 ]; then
  echo "launch: building release binaries" >&2
  (cd "$here" && cargo build --release --workspace --bins --quiet) || die "build failed"
fi
for b in plant controller observer monitor adrc-shm; do
  [ -x "$bin_dir/$b" ] || die "binary $bin_dir/$b not found (build with: cargo build --release --workspace)"
done
# Validated once, before anything is created: one message naming the field, exit 2, no run
# directory and no shared memory (otherwise all four processes would report it).
"$bin_dir/plant" --config "$config" --prefix "$prefix" --mode "$mode" --check-config >/dev/null ||
  { echo "launch: error: invalid configuration, nothing was started" >&2; exit 2; }

mkdir -p "$out/pids" "$out/logs" || die "cannot create $out"
common=(--config "$config" --prefix "$prefix" --mode "$mode")
declare -A sup=()   # supervisor subshell of each role; the role's current pid is in pids/<name>.pid
rm -f "$out/.stopping" "$out"/.restart-* "$out/faults.log" "$out"/pids/*.pid

# Runs one role under the restart policy: a crash (non-zero exit, a signal such as SIGKILL) is
# restarted after --restart-delay, at most --max-restarts times, with --restart on-failure; a
# fault-injected restart (restart:NAME@T) always is. pids/<name>.pid follows the live process.
supervise() { # name args...
  local name=$1; shift
  local n=0 p rc
  # Ctrl-C (or a SIGTERM or SIGHUP) may reach the whole process group: the role stops on it by
  # itself, and its supervisor must live on to reap it and report its status (a dead
  # supervisor orphans its role). A caught signal, unlike an ignored one, is not inherited by
  # the role; it cuts `wait` short, hence the loop.
  trap : INT TERM HUP
  while :; do
    "$bin_dir/$name" "$@" >>"$out/logs/$name.log" 2>&1 &
    p=$!
    echo "$p" >"$out/pids/$name.pid"
    # (stderr: bash would report "Killed" itself; the status line below says it)
    while :; do
      wait "$p" 2>/dev/null; rc=$?
      alive "$p" || break
    done
    [ -f "$out/.stopping" ] && exit "$rc"
    if [ -f "$out/.restart-$name" ]; then
      rm -f "$out/.restart-$name"
      echo "launch: restarting $name (fault injection)" >&2
      continue
    fi
    [ "$rc" -eq 0 ] && exit 0
    if [ "$restart" != on-failure ] || [ "$n" -ge "$max_restarts" ]; then exit "$rc"; fi
    n=$((n + 1))
    echo "launch: $name exited with status $rc; restart $n of $max_restarts in ${restart_delay}s" >&2
    echo "$(date +%s.%N) restart $name status=$rc" >>"$out/faults.log"
    sleep "$restart_delay"
    [ -f "$out/.stopping" ] && exit "$rc"
  done
}

start() { # name args...
  local name=$1
  supervise "$@" &
  sup[$name]=$!
  while [ ! -s "$out/pids/$name.pid" ]; do sleep 0.01; done
}

role_pid() { cat "$out/pids/$1.pid" 2>/dev/null; }
alive() { kill -0 "$1" 2>/dev/null; }
# Exists and is not a zombie: an orphaned role's zombie may never be reaped on a machine whose
# init does not reap, and an exited supervisor is one until this shell reaps it.
running() { # pid
  local s
  { read -r s <"/proc/$1/stat"; } 2>/dev/null || return 1
  s=${s##*) }
  [ "${s%% *}" != Z ]
}

# SIGTERM every role, then SIGKILL whatever is left after 3 s, roles and their supervisors
# (which end by themselves once their role has, .stopping being there). No `wait`: a bare one
# would also wait for the guardian, which ends only when this shell does, and bash 5.2 inside
# a trap handler can wait forever for a supervisor it has already reaped; the exit reaps them.
stop_all() {
  touch "$out/.stopping"
  local name p any
  for name in "${!sup[@]}"; do p=$(role_pid "$name"); [ -n "$p" ] && running "$p" && kill -TERM "$p" 2>/dev/null; done
  for _ in $(seq 30); do
    any=0
    for name in "${!sup[@]}"; do p=$(role_pid "$name"); [ -n "$p" ] && running "$p" && any=1; done
    for p in "${sup[@]}"; do running "$p" && any=1; done
    [ $any = 0 ] && break
    sleep 0.1
  done
  for name in "${!sup[@]}"; do p=$(role_pid "$name"); [ -n "$p" ] && running "$p" && kill -KILL "$p" 2>/dev/null; done
  for p in "${sup[@]}"; do running "$p" && kill -KILL "$p" 2>/dev/null; done
}

cleanup() { "$bin_dir/adrc-shm" clean --prefix "$prefix" >/dev/null 2>&1 || true; }

# Waits until the plant announces tick 0 (a line "plant: epoch …" in its log, one more than
# `before`) or exits; the fault timers count from there.
wait_tick0() { # lines-before
  local before=$1 n
  while :; do
    n=$(grep -c '^plant: epoch ' "$out/logs/plant.log" 2>/dev/null)
    [ "${n:-0}" -gt "$before" ] && return 0
    [ -f "$out/.stopping" ] && return 1
    alive "${sup[plant]}" || return 1
    sleep 0.005
  done
}

# One fault, T seconds (or N ticks: kN) after the plant's tick 0 (realtime: T is the simulated
# time, within a few ticks; lockstep: wall-clock seconds).
inject() { # spec
  local spec=$1 action=${1%%:*} rest=${1#*:}
  local name=${rest%%@*} when=${rest#*@} dur=""
  if [ "$action" = freeze ]; then dur=${when#*+}; when=${when%%+*}; fi
  # The first plant run's announcement: its period and the wall-clock time of its tick 0.
  local line period t0
  line=$(grep -m1 '^plant: epoch ' "$out/logs/plant.log")
  period=$(grep -o 'period [0-9.e+-]* s' <<<"$line" | awk '{print $2}')
  t0=$(grep -o 'realtime [0-9]* ns' <<<"$line" | awk '{print $2}')
  # WHEN in µs (kN: N periods).
  local when_us
  if [[ "$when" == k* ]]; then
    when_us=$(awk -v n="${when#k}" -v h="${period:-0.001}" 'BEGIN{printf "%.0f", n*h*1e6}')
  else
    when_us=$(awk -v w="$when" 'BEGIN{printf "%.0f", w*1e6}')
  fi
  # Sleep to tick 0 + WHEN on the wall clock, not for WHEN from now (the polling for the
  # announcement and the forks above took ms); the clock and the pid are read with builtins
  # so that nothing forks between the wake-up and the signal.
  local now_us=${EPOCHREALTIME/./} target_us rem_us
  if [ -n "$t0" ]; then target_us=$((t0 / 1000 + when_us)); else target_us=$((now_us + when_us)); fi
  rem_us=$((target_us - now_us))
  [ "$rem_us" -gt 0 ] || rem_us=0
  local frac; printf -v frac '%06d' $((rem_us % 1000000))
  sleep "$((rem_us / 1000000)).$frac"
  [ -f "$out/.stopping" ] && return
  local p="" stamp
  read -r p <"$out/pids/$name.pid"
  stamp=$EPOCHREALTIME
  case "$action" in
    kill) kill -KILL "$p" ;;
    freeze) kill -STOP "$p" ;;
    restart) : >"$out/.restart-$name"; kill -TERM "$p" ;;
  esac
  echo "$stamp $action $name pid=$p" >>"$out/faults.log"
  echo "launch: fault $spec (pid $p)" >&2
  if [ "$action" = freeze ]; then sleep "$dur"; kill -CONT "$p"; fi
}

# The log tailer and the fault injectors (started below; empty until then).
tailer=""
injectors=()
stop_helpers() { # (no `wait`, as in stop_all)
  local p
  for p in "${injectors[@]+"${injectors[@]}"}" $tailer; do
    pkill -P "$p" 2>/dev/null; kill "$p" 2>/dev/null
  done
  tailer=""; injectors=()
}

interrupted() { # exit status
  trap '' INT TERM HUP
  echo "launch: interrupted, stopping the process set" >&2
  stop_helpers; stop_all; cleanup; rm -f "$out/.stopping"; exit "$1"
}
trap 'interrupted 130' INT
trap 'interrupted 143' TERM
trap 'interrupted 129' HUP

# The guardian: a coprocess reading a pipe whose only writer is this shell (bash keeps a
# coprocess's descriptors out of every other child). Whenever this shell ends, SIGKILL
# included, its read returns: after a normal end or a handled signal it reads "done" (the EXIT
# trap) and leaves; at end-of-file the shell died without cleaning up, and it stops the process
# set as stop_all does and removes the run's shared memory.
guardian() {
  trap '' INT TERM HUP
  local line="" name p any
  read -r line
  [ "$line" = done ] && exit 0
  echo "launch: the launcher died; stopping its process set" >&2
  touch "$out/.stopping"
  for name in monitor observer controller plant; do p=$(role_pid "$name"); [ -n "$p" ] && running "$p" && kill -TERM "$p" 2>/dev/null; done
  for _ in $(seq 30); do
    any=0
    for name in monitor observer controller plant; do p=$(role_pid "$name"); [ -n "$p" ] && running "$p" && any=1; done
    [ $any = 0 ] && break
    sleep 0.1
  done
  for name in monitor observer controller plant; do p=$(role_pid "$name"); [ -n "$p" ] && running "$p" && kill -KILL "$p" 2>/dev/null; done
  sleep 0.1
  cleanup
  rm -f "$out/.stopping"
}
coproc GUARD { guardian >&2; }
# Written by this shell itself (a subshell has no coprocess descriptors), on its way out: a
# guardian that is gone already must not turn the exit status into SIGPIPE's.
release_guardian() { trap '' PIPE; { echo done >&"${GUARD[1]}"; } 2>/dev/null; }
trap release_guardian EXIT

monitor_args=(--out "$out")
[ "$figures" = 0 ] && monitor_args+=(--no-figures)
controller_args=()
[ -n "$law" ] && controller_args+=(--law "$law")

echo "launch: run $prefix ($mode) -> $out" >&2
start monitor "${common[@]}" "${monitor_args[@]}"
start observer "${common[@]}"
start controller "${common[@]}" "${controller_args[@]}"
sleep 0.2   # let the subscribers connect; the plant also waits for them (startup_timeout_s)
started_before=$(grep -c '^plant: epoch ' "$out/logs/plant.log" 2>/dev/null)
start plant "${common[@]}"

if [ ${#faults[@]} -gt 0 ] && wait_tick0 "${started_before:-0}"; then
  for f in "${faults[@]}"; do inject "$f" & injectors+=($!); done
fi

# The monitor's status lines, live (its log survives restarts: each run appends); tail ends by
# itself once this shell is gone.
(tail -n +1 -F --pid=$$ "$out/logs/monitor.log" 2>/dev/null | grep --line-buffered '^monitor: ' >&2) &
tailer=$!

failed=0
wait "${sup[plant]}"; rc=$?
if [ $rc -ne 0 ]; then echo "launch: plant exited with $rc (see $out/logs/plant.log)" >&2; failed=1; fi
for p in "${injectors[@]+"${injectors[@]}"}"; do kill "$p" 2>/dev/null; done

# The monitor ends by itself after the last tick; give it time to write the figures. A plant
# that failed (and was not restarted) sends no last tick: then the monitor is stopped after 2 s
# (it writes its outputs on SIGTERM too) instead of being waited for a minute.
grace=600
[ "$failed" = 1 ] && grace=20
for _ in $(seq "$grace"); do alive "${sup[monitor]}" || break; sleep 0.1; done
if alive "${sup[monitor]}"; then touch "$out/.stopping"; kill -TERM "$(role_pid monitor)"; fi
wait "${sup[monitor]}"; rc=$?
if [ $rc -ne 0 ]; then echo "launch: monitor exited with $rc (see $out/logs/monitor.log)" >&2; failed=1; fi

touch "$out/.stopping"
for name in controller observer; do
  p=$(role_pid "$name")
  if alive "$p"; then
    kill -TERM "$p"
    wait "${sup[$name]}"; rc=$?
  else
    wait "${sup[$name]}"; rc=$?
    echo "launch: $name had exited early (status $rc)" >&2
    failed=1
  fi
  if [ $rc -ne 0 ]; then echo "launch: $name exited with $rc (see $out/logs/$name.log)" >&2; failed=1; fi
done
sleep 0.2
stop_helpers
stop_all
# The monitor's run summary (the last one, should it have been restarted).
awk '/^law /{buf=""} {buf=buf $0 "\n"} END{printf "%s", buf}' "$out/logs/monitor.log" | grep -v '^monitor: '
cleanup
rm -f "$out/.stopping"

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
