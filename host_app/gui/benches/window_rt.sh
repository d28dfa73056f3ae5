#!/usr/bin/env bash
# The GUI's frame costs with ten minutes of history, and the control loop's
# SYNC timing beside the window under software rendering, in one go.
#
#   host_app/gui/benches/window_rt.sh [SECONDS]
#
# 1. `frame_bench frames --render`: building, tessellating and rendering
#    (wgpu; lavapipe where there is no GPU) a 1480×920 frame of the app with
#    ten minutes of history, plot windows of 20 s, 60 s and 10 min.
# 2. `frame_bench window` for SECONDS (default 60) each: the real window on
#    an X server (Xvfb when DISPLAY is not set), the built-in rig in real
#    time running the paper's sine, the history filled with ten minutes and
#    the plot window 10 min wide; without real-time scheduling, with
#    --rt-priority 80, and with --rt-priority 80 --cpu 1. Each prints the
#    longest SYNC gap, the overruns and the window's frame costs.
#
# Needs Xvfb and a software Vulkan or GL driver (Debian: apt-get install
# xvfb mesa-vulkan-drivers) and, for SCHED_FIFO, root or CAP_SYS_NICE and
# CAP_IPC_LOCK. Not a test: the numbers belong to the machine and its load.
set -euo pipefail
cd "$(dirname "$0")/../../.."
secs=${1:-60}
cargo build --release -p pamrig-gui --example frame_bench
bin=${CARGO_TARGET_DIR:-target}/release/examples/frame_bench
# The window's persisted settings go to a directory of their own.
XDG_DATA_HOME=$(mktemp -d)
export XDG_DATA_HOME
cleanup() { rm -rf "$XDG_DATA_HOME"; }
if [ -z "${DISPLAY:-}" ]; then
    command -v Xvfb >/dev/null || {
        echo "$0: needs Xvfb (apt-get install xvfb)" >&2
        exit 2
    }
    Xvfb :77 -screen 0 1600x1000x24 >/dev/null 2>&1 &
    xvfb=$!
    export DISPLAY=:77
    cleanup() {
        kill "$xvfb" 2>/dev/null || true
        rm -rf "$XDG_DATA_HOME"
    }
    sleep 2
fi
trap cleanup EXIT
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) CPUs"
"$bin" frames --render
for rt in "" "--rt-priority 80" "--rt-priority 80 --cpu 1"; do
    echo
    echo "== window, ${rt:-normal scheduling}, ${secs} s; load average $(cut -d' ' -f1-3 /proc/loadavg)"
    # shellcheck disable=SC2086
    "$bin" window --seconds "$secs" $rt
done
