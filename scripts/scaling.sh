#!/usr/bin/env bash
# Cost per node-step and peak memory per node of the Taylor bar on its kernel-contact wall
# (scenarios/taylor_bar.ron, SNNI) at four resolutions, the wall refined with the bar:
# about 8 k, 30 k, 100 k and 250 k bar nodes. Each run takes STEPS steps (default 40) from
# the impact; the cost is that of the stepping (summary.json's stage times, setup left out),
# per bar node-step, since the wall's rigid nodes have no rows of their own.
#
#   bash scripts/scaling.sh [--bin PATH] [--steps N] [--threads N] [--out DIR]
#
# Prints one Markdown table row per resolution. Peak memory is the process's maximum
# resident set (GNU time), which includes the setup's.
set -euo pipefail
cd "$(dirname "$0")/.."

bin=target/release/slrkpm
steps=40
threads=2
out=out/scaling
while [[ $# -gt 0 ]]; do
    case $1 in
        --bin) bin=$2; shift 2 ;;
        --steps) steps=$2; shift 2 ;;
        --threads) threads=$2; shift 2 ;;
        --out) out=$2; shift 2 ;;
        *) echo "scaling.sh: unknown argument '$1'" >&2; exit 2 ;;
    esac
done
[[ -x $bin ]] || { echo "scaling.sh: no binary at $bin (cargo build --release)" >&2; exit 1; }
[[ -x /usr/bin/time ]] || { echo "scaling.sh: needs GNU time (Debian package 'time')" >&2; exit 1; }
mkdir -p "$out"

echo "| spacing (mm) | bar nodes | wall nodes | steps | us per bar node-step | peak memory (MB) | kB per node |"
echo "|---|---|---|---|---|---|---|"
for spacing in 0.0005 0.00033 0.00022 0.000163; do
    # The step is about CFL 0.5 times spacing over the bar's wave speed (6.2 km/s).
    end_time=$(python3 -c "print(f'{$steps * 0.5 * $spacing / 6200:.3e}')")
    dir=$out/s$spacing
    /usr/bin/time -f "%M" -o "$dir.rss" "$bin" run scenarios/taylor_bar.ron \
        --set "bodies[bar].spacing=$spacing" --set "bodies[wall].spacing=$spacing" \
        --set "end_time=$end_time" --no-mcap --quiet --threads "$threads" --out "$dir" \
        >/dev/null
    python3 - "$dir/summary.json" "$dir.rss" "$spacing" <<'EOF'
import json, sys
summary = json.load(open(sys.argv[1]))
rss_kb = int(open(sys.argv[2]).read().split()[-1])
bar, wall = summary["body_nodes"]["bar"], summary["body_nodes"]["wall"]
stepping = sum(summary["stage_seconds"].values())
per = stepping / (summary["steps"] * bar) * 1e6
nodes = bar + wall
print(f"| {float(sys.argv[3]) * 1e3:.3g} | {bar:,} | {wall:,} | {summary['steps']} | "
      f"{per:.2f} | {rss_kb / 1024:,.0f} | {rss_kb / nodes:.1f} |")
EOF
done
