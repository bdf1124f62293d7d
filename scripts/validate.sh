#!/usr/bin/env bash
# Run slrkpm's validation set and regenerate the tables of docs/validation.md from the runs'
# summary.json files (scripts/validation_cases.py defines the cases and the tables).
#
#   scripts/validate.sh [--full] [--check] [--bin PATH]
#
# Default: the coarse set (the coarse Taylor bars on both walls with every scheme, the
# coarse penetration and perforation, the 0.5 mm copper bars, the 2 mm Johnson-Cook plates
# and the coarse Mie-Gruneisen bar; about 35 minutes on 2 cores). --full: the paper-size
# set (every scheme on the full Taylor bar and its kernel-contact wall, the resolution rows,
# the full penetration and perforation, the 0.33 mm copper bars, the 1 mm Johnson-Cook
# plates and the full Mie-Gruneisen bar; many hours). Each summary is kept as
# docs/validation/runs/<case>.json and the tables of docs/validation.md and README.md are
# rewritten from all of them (scripts/validation_cases.py tables docs/validation/runs FILE
# rewrites them from the kept summaries without running anything).
# --check: run the coarse set for 2 µs only, into a scratch directory, render the tables
# from those summaries without writing docs/, and fail unless every case has its row; this
# is what CI runs.
set -euo pipefail
cd "$(dirname "$0")/.."

set_name=coarse check=false bin=
while [[ $# -gt 0 ]]; do
    case $1 in
        --full) set_name=full ;;
        --check) check=true ;;
        --bin) bin=$2; shift ;;
        *) echo "usage: scripts/validate.sh [--full] [--check] [--bin PATH]" >&2; exit 2 ;;
    esac
    shift
done
bin=${bin:-${CARGO_TARGET_DIR:-target}/release/slrkpm}
[[ -x $bin ]] || { echo "no slrkpm binary at $bin: run cargo build --release first" >&2; exit 1; }

doc=docs/validation.md
# The scenarios some cases derive from a shipped one (validation_cases.py DERIVED) go here.
scratch=$(mktemp -d "${TMPDIR:-/tmp}/slrkpm-validate.XXXXXX")
trap 'rm -rf "$scratch"' EXIT
if $check; then
    set_name=coarse
    runs=$scratch
    extra=(--set end_time=2e-6 --set output_interval=1e-6)
else
    runs=docs/validation/runs
    mkdir -p "$runs"
    extra=()
fi

python3 scripts/validation_cases.py list "$set_name" "$scratch" > "$scratch/cases"
while read -r id scenario args; do
    # shellcheck disable=SC2086
    out=$runs/out/$id
    echo "== $id: slrkpm run $scenario $args"
    status=0
    "$bin" run "$scenario" $args "${extra[@]}" --quiet --no-mcap --out "$out" </dev/null >/dev/null || status=$?
    if [[ ! -f $out/summary.json ]]; then
        echo "$id: no summary.json (exit $status)" >&2
        exit 1
    fi
    cp "$out/summary.json" "$runs/$id.json"
    $check || rm -rf "$out"
done < "$scratch/cases"

if $check; then
    python3 scripts/validation_cases.py check "$runs" "$doc" "$set_name"
else
    rmdir "$runs/out" 2>/dev/null || true
    for d in "$doc" README.md; do
        python3 scripts/validation_cases.py tables "$runs" "$d"
    done
fi
