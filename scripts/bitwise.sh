#!/usr/bin/env bash
# Check that two builds of slrkpm compute the same thing: run the coarse cases with each and
# compare their history.csv byte for byte (every energy and metric of each recorded step, to
# ten significant digits) and their VTK frames byte for byte (positions, velocities,
# stresses, plastic strain and the rest of the material state of every node, as raw
# float64: bit for bit).
#
#   scripts/bitwise.sh BEFORE AFTER [--end-time T]
#
# BEFORE and AFTER are slrkpm binaries (e.g. a copy of target/release/slrkpm built at the
# commit before a change, and the one after). The cases: the coarse Taylor bar under SNNI,
# VC-NSNI and VC-MSNNI, the coarse kernel-contact wall under SNNI and VC-NSNI, and the coarse
# penetration, each to T (default 5e-6 s; `--end-time 80e-6` for the whole runs), recorded
# every 0.5 µs, on two threads. Exit 0 if every case is the same, 1 otherwise.
set -euo pipefail
cd "$(dirname "$0")/.."

[[ $# -ge 2 ]] || { echo "usage: scripts/bitwise.sh BEFORE AFTER [--end-time T]" >&2; exit 2; }
before=$1 after=$2
shift 2
end_time=5e-6
while [[ $# -gt 0 ]]; do
    case $1 in
        --end-time) end_time=$2; shift ;;
        *) echo "usage: scripts/bitwise.sh BEFORE AFTER [--end-time T]" >&2; exit 2 ;;
    esac
    shift
done
for bin in "$before" "$after"; do
    [[ -x $bin ]] || { echo "no slrkpm binary at $bin" >&2; exit 2; }
done

work=$(mktemp -d "${TMPDIR:-/tmp}/slrkpm-bitwise.XXXXXX")
trap 'rm -rf "$work"' EXIT

cases=(
    "bar_Snni scenarios/taylor_bar_coarse.ron discretisation.integration=Snni"
    "bar_VcNsni scenarios/taylor_bar_coarse.ron discretisation.integration=VcNsni"
    "bar_VcMsnni scenarios/taylor_bar_coarse.ron discretisation.integration=VcMsnni"
    "wall_Snni scenarios/taylor_bar_coarse_wall.ron discretisation.integration=Snni"
    "wall_VcNsni scenarios/taylor_bar_coarse_wall.ron discretisation.integration=VcNsni"
    "penetration scenarios/penetration_coarse.ron discretisation.integration=Snni"
)
status=0
for case in "${cases[@]}"; do
    read -r id scenario set <<<"$case"
    for side in before after; do
        bin=$before
        [[ $side == after ]] && bin=$after
        "$bin" run "$scenario" --set "$set" --set "end_time=$end_time" \
            --set output_interval=0.5e-6 --threads 2 --quiet --no-mcap \
            --vtk "$work/$side/$id/vtk" --out "$work/$side/$id" >/dev/null
    done
    if cmp -s "$work/before/$id/history.csv" "$work/after/$id/history.csv" &&
        diff -rq "$work/before/$id/vtk" "$work/after/$id/vtk" >/dev/null; then
        echo "$id: same ($(($(wc -l <"$work/after/$id/history.csv") - 1)) rows, $(ls "$work/after/$id/vtk" | grep -c vtu) VTK frames)"
    else
        echo "$id: DIFFERENT"
        diff <(head -5 "$work/before/$id/history.csv") <(head -5 "$work/after/$id/history.csv") || true
        status=1
    fi
done
exit "$status"
