#!/usr/bin/env bash
# The loop's latency benchmark (issues 5, 11): the in-process computation floor, the
# four-process set over iceoryx2 (lockstep, realtime 1 kHz and 5 kHz, the plan's wait
# strategies and pinning layouts), each configuration repeated and interleaved with its
# loop-shaped floor (the same processes without the computation), and the critical path over
# iceoryx2 vs Unix domain sockets, alternating, in one run, one progress line per run.
#
#   scripts/bench.sh [--out DIR] [--quick] [--bin-dir DIR] [--no-build] [--docs] [ADRC-BENCH OPTIONS]
#   scripts/bench.sh --docs-from BENCH_MD
#
# Builds the release binaries if needed (unless --no-build or --bin-dir), then runs
# target/release/adrc-bench with the other options (see `target/release/adrc-bench --help`:
# --prefix, --keep-csv, --retries, --only, --best, --list). Writes DIR/bench.json, DIR/bench.md,
# DIR/latency_percentiles.png and one DIR/<configuration>.hgrm each (default DIR:
# runs/bench-<unix time>). The full run takes about 30 minutes on 2 CPUs, --quick about 3; run
# it on an otherwise idle machine. Exit status: adrc-bench's (0 ok, 2 error, 130 interrupted).
#
# --docs: after a successful run, rewrites docs/performance.md as the hand-written
# docs/performance.head.md followed by the run's bench.md (its headings one level down).
# --docs-from BENCH_MD does only that, from an existing bench.md, and runs nothing.
set -uo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin_dir="$here/target/release"
build=1
out=""
docs=0
docs_from=""
args=()
doc_head="$here/docs/performance.head.md"
doc="$here/docs/performance.md"

usage() { sed -n '2,20p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
die() { echo "bench: error: $*" >&2; exit 2; }

# docs/performance.md: the hand-written head, a line saying where the rest comes from, then
# bench.md with its headings moved one level down (its title becomes a section of the page).
# Written to a temporary file and renamed, so that a failure leaves the old page whole.
write_docs() { # bench.md, what it is
  local md=$1 what=$2 tmp
  [ -s "$md" ] || die "no bench.md at $md"
  [ -s "$doc_head" ] || die "the page's hand-written part $doc_head is missing"
  tmp="$doc.tmp.$$"
  {
    cat "$doc_head"
    printf '\n---\n\n*Everything below was generated on %s by %s. Edit docs/performance.head.md, not this part: the next `scripts/bench.sh --docs` replaces it.*\n\n' \
      "$(date -u +%Y-%m-%d)" "$what"
    sed 's/^#/##/' "$md"
  } >"$tmp" && mv "$tmp" "$doc" || { rm -f "$tmp"; die "cannot write $doc"; }
  echo "bench: wrote $doc from $md" >&2
}

while [ $# -gt 0 ]; do
  case "$1" in
    --out) [ $# -ge 2 ] || die "--out needs a directory"; out="$2"; shift 2 ;;
    --bin-dir) [ $# -ge 2 ] || die "--bin-dir needs a directory"; bin_dir="$2"; build=0; shift 2 ;;
    --no-build) build=0; shift ;;
    --docs) docs=1; shift ;;
    --docs-from) [ $# -ge 2 ] || die "--docs-from needs a bench.md"; docs_from="$2"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) args+=("$1"); shift ;;
  esac
done

if [ -n "$docs_from" ]; then
  [ "$docs" = 0 ] && [ ${#args[@]} -eq 0 ] && [ -z "$out" ] ||
    die "--docs-from runs nothing: it takes no other options"
  write_docs "$docs_from" '`scripts/bench.sh --docs-from`, from a given file, not from a run of its own'
  exit 0
fi

if [ "$build" = 1 ]; then
  echo "bench: building release binaries" >&2
  (cd "$here" && cargo build --release --workspace --bins --quiet) || die "build failed"
fi
[ -x "$bin_dir/adrc-bench" ] || die "binary $bin_dir/adrc-bench not found (build with: cargo build --release --workspace)"

[ -n "$out" ] || out="$here/runs/bench-$(date +%s)"
[ "$docs" = 1 ] || exec "$bin_dir/adrc-bench" --bin-dir "$bin_dir" --out "$out" "${args[@]}"

# --docs: only a bench.md this run wrote (not one an earlier run left in DIR, nor after --list,
# which writes none) goes into the page.
stamp=$(mktemp) || die "cannot create a temporary file"
"$bin_dir/adrc-bench" --bin-dir "$bin_dir" --out "$out" "${args[@]}"
rc=$?
if [ "$rc" -ne 0 ]; then
  rm -f "$stamp"
  echo "bench: the run failed (status $rc); docs/performance.md left as it was" >&2
  exit "$rc"
fi
if [ ! "$out/bench.md" -nt "$stamp" ]; then
  rm -f "$stamp"
  echo "bench: this run wrote no bench.md; docs/performance.md left as it was" >&2
  exit 0
fi
rm -f "$stamp"
what='`scripts/bench.sh --docs` from the `bench.md` of the run'
for a in "${args[@]+"${args[@]}"}"; do
  case "$a" in
    --quick|--only|--only=*) what='`scripts/bench.sh --docs` from the `bench.md` of a partial run (`'"$a"'`), not the full benchmark' ;;
  esac
done
write_docs "$out/bench.md" "$what"
