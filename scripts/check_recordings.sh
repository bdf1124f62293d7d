#!/usr/bin/env bash
# Check slrkpm's recordings with real clients, as a user would read them:
#   - the MCAP file with the PyPI `mcap` reader (+ `mcap-ros2-support`) and `rerun mcap check`;
#   - the MCAP file and history.csv of a run killed with SIGKILL, read up to the cut;
#   - the MCAP, .rrd and VTK files of a run stopped by SIGINT, each read by its client;
#   - the README's Python example, run as written;
#   - an `.rrd` file with `rerun rrd verify`, and every metric and energy in it by name;
#   - the VTK files (`--vtk`) of a two-body run with VTK's own XML reader (PyPI `vtk`), equal
#     to the full-precision MCAP frames of the same run;
#   - a live stream received by `rerun --bind 127.0.0.1 --port PORT --save F`: its content
#     verified and compared equal to the `.rrd` file the same run saved.
# The Python clients are installed into a venv outside the clone (SLRKPM_CI_VENV, default
# ~/.cache/slrkpm-ci-venv). Usage: scripts/check_recordings.sh [path/to/slrkpm]
set -euo pipefail
cd "$(dirname "$0")/.."

bin=${1:-${CARGO_TARGET_DIR:-target}/release/slrkpm}
[[ -x $bin ]] || { echo "no slrkpm binary at $bin: run cargo build --release first" >&2; exit 1; }
venv=${SLRKPM_CI_VENV:-$HOME/.cache/slrkpm-ci-venv}
if [[ ! -x $venv/bin/python ]]; then
    python3 -m venv "$venv"
fi
"$venv/bin/pip" install -q --disable-pip-version-check \
    "mcap==1.6.0" "mcap-ros2-support==0.6.0" numpy "rerun-sdk==0.36.3" "vtk==9.7.2"
py=$venv/bin/python
rerun=$venv/bin/rerun
"$rerun" analytics disable >/dev/null 2>&1 || true

work=$(mktemp -d "${TMPDIR:-/tmp}/slrkpm-recordings.XXXXXX")
receiver=
cleanup() {
    if [[ -n $receiver ]] && kill -0 "$receiver" 2>/dev/null; then
        kill -- -"$receiver" 2>/dev/null || true
        wait "$receiver" 2>/dev/null || true
    fi
    rm -rf "$work"
}
trap cleanup EXIT

# Wait (at most two minutes) until run PID has written four rows of DIR/history.csv; fail if
# it ends first.
wait_for_rows() {
    local dir=$1 pid=$2
    for _ in $(seq 1200); do
        [[ -f $dir/history.csv ]] && (($(wc -l <"$dir/history.csv") > 4)) && return
        kill -0 "$pid" 2>/dev/null || { echo "the run in $dir ended before it was signalled" >&2; exit 1; }
        sleep 0.1
    done
    echo "the run in $dir wrote no four rows in two minutes" >&2
    exit 1
}

short=(scenarios/taylor_bar_coarse.ron --set end_time=3e-6 --quiet)

echo "== MCAP and .rrd of a short run"
"$bin" run "${short[@]}" --out "$work/run" --rrd "$work/run/run.rrd" >/dev/null
"$py" scripts/check_mcap.py "$work/run/particles.mcap"
"$rerun" mcap check --full "$work/run/particles.mcap"
"$rerun" rrd verify "$work/run/run.rrd"
# Every metric of summary.json and every energy of the MCAP /energies messages is a scalar
# series of the same name in the .rrd.
"$rerun" rrd print "$work/run/run.rrd" >"$work/rrd.txt" 2>&1
"$py" - "$work/run/summary.json" "$work/rrd.txt" <<'PY'
import json, sys
summary = json.load(open(sys.argv[1]))
printed = open(sys.argv[2]).read()
wanted = [f"metrics/{body}/{name}" for body, m in summary["metrics"].items() for name in m]
wanted += [f"energies/{name}" for name in summary["energy"]["last"]] + ["energies/internal"]
missing = [w for w in wanted if w not in printed]
if missing:
    sys.exit(f"not in the .rrd: {', '.join(missing)}")
print(f"rrd: all {len(wanted)} metric and energy series present")
PY

echo "== a run killed with SIGKILL: the rows and frames already written read"
"$bin" run scenarios/taylor_bar_coarse.ron --set end_time=3e-6 --set output_interval=0.25e-6 \
    --threads 1 --quiet --out "$work/killed" >/dev/null 2>&1 &
victim=$!
wait_for_rows "$work/killed" "$victim"
kill -KILL "$victim"
wait "$victim" 2>/dev/null || true
# The PyPI reader, reading the file front to back as a stream, in file order (sorting by log
# time would read to the end first): every message of every whole chunk, then the error at
# the chunk the kill cut short (or at the missing summary section).
"$py" - "$work/killed/particles.mcap" "$work/killed/history.csv" <<'PY'
import json, sys
from mcap.reader import NonSeekingReader
rows = [float(line.split(",")[0]) for line in open(sys.argv[2]).read().splitlines()[1:]]
times, error = [], None
with open(sys.argv[1], "rb") as f:
    try:
        for _, channel, message in NonSeekingReader(f).iter_messages(log_time_order=False):
            if channel.topic == "/energies":
                times.append(json.loads(message.data)["time"])
    except Exception as e:  # the cut: the reader's own error for a partial record
        error = type(e).__name__
if not (len(rows) - 1 <= len(times) <= len(rows)):
    sys.exit(f"{len(times)} frames read for {len(rows)} history rows")
if any(abs(t - r) > 1e-9 * max(abs(r), 1e-12) for t, r in zip(times, rows)):
    sys.exit("the frames read are not the steps of the history rows")
print(f"killed run: {len(rows)} whole history rows, {len(times)} MCAP frames read ({error or 'no error'} at the cut)")
PY

echo "== a run stopped by SIGINT: every recording closed and read by its own client"
"$bin" run scenarios/taylor_bar_coarse.ron --set end_time=3e-6 --set output_interval=0.25e-6 \
    --threads 1 --quiet --out "$work/stopped" --rrd "$work/stopped/run.rrd" \
    --vtk "$work/stopped/vtk" >/dev/null 2>&1 &
stopped=$!
wait_for_rows "$work/stopped" "$stopped"
kill -INT "$stopped"
code=0
wait "$stopped" || code=$?
[[ $code -eq 130 ]] || { echo "the stopped run exited with $code, not 130" >&2; exit 1; }
grep -q '"status": "interrupted"' "$work/stopped/summary.json"
"$py" scripts/check_mcap.py "$work/stopped/particles.mcap" interrupted
"$rerun" rrd verify "$work/stopped/run.rrd"
"$py" scripts/check_vtk.py "$work/stopped/vtk/taylor_bar_coarse.pvd" "$work/stopped/particles.mcap"

echo "== VTK files of a two-body run, read by VTK"
"$bin" run scenarios/penetration_coarse.ron --set end_time=2e-6 --quiet \
    --out "$work/vtk_run" --vtk "$work/vtk" >/dev/null
"$py" scripts/check_vtk.py "$work/vtk/penetration_coarse.pvd" "$work/vtk_run/particles.mcap"

echo "== the README's Python example"
awk '/^```python$/ { on = 1; next } /^```$/ { on = 0 } on' README.md >"$work/readme_example.py"
[[ -s $work/readme_example.py ]] || { echo "no python example in README.md" >&2; exit 1; }
"$py" "$work/readme_example.py" "$work/run/particles.mcap"

echo "== a live stream to a receiver on 127.0.0.1"
port=$("$py" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
# Job control, so that the receiver can be stopped with SIGINT (otherwise ignored in the
# background of a script).
set -m
"$rerun" --bind 127.0.0.1 --port "$port" --save "$work/live.rrd" >"$work/receiver.log" 2>&1 &
receiver=$!
set +m
for _ in $(seq 120); do
    (echo >"/dev/tcp/127.0.0.1/$port") 2>/dev/null && break
    kill -0 "$receiver" 2>/dev/null || { cat "$work/receiver.log" >&2; exit 1; }
    sleep 0.5
done
"$bin" run "${short[@]}" --out "$work/live" --no-mcap \
    --rerun-url "rerun+http://127.0.0.1:$port/proxy" --rrd "$work/live/same_run.rrd" \
    >/dev/null 2>"$work/live.err"
if grep -q "no Rerun viewer" "$work/live.err"; then
    cat "$work/live.err" >&2
    exit 1
fi
# SIGINT first (a clean save), then SIGTERM to the receiver's process group: a shell started
# in the background of a non-interactive one inherits SIGINT ignored, and no process can undo
# that (the receiver then never stops and `wait` would block for ever); the receiver saves as
# it goes, so either signal leaves the same content. SIGKILL if even that is ignored.
for signal in INT TERM KILL; do
    kill -"$signal" -- -"$receiver" 2>/dev/null || true
    for _ in $(seq 20); do
        kill -0 "$receiver" 2>/dev/null || break 2
        sleep 0.5
    done
done
wait "$receiver" 2>/dev/null || true
receiver=
# The receiver is stopped by a signal, so its file has no RRD footer: verify the content
# without it, and compare it with what the same run saved to disk.
"$rerun" rrd verify --check-footers=false "$work/live.rrd"
"$rerun" rrd compare "$work/live.rrd" "$work/live/same_run.rrd"
echo "recordings: all checks passed"
