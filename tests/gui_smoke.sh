#!/usr/bin/env bash
# Smoke test of the real explorer window under Xvfb: start it, see the panel report a shear
# (strain > 0) within 5 s of starting, wait, screenshot the root window, close it cleanly
# (SIGTERM to the app, then Xvfb goes with xvfb-run).
# Usage: tests/gui_smoke.sh [BINARY] [OUT.png] [SECONDS]
set -euo pipefail
BIN=${1:-target/release/fivefold}
OUT=${2:-screenshots/explorer.png}
WAIT=${3:-25}
command -v xvfb-run >/dev/null || { echo "xvfb-run missing (apt-get install -y xvfb)"; exit 2; }
mkdir -p "$(dirname "$OUT")"
export BIN OUT WAIT
xvfb-run -a -s "-screen 0 1280x800x24" bash -c '
  set -u
  log=/tmp/fivefold_gui_smoke.log
  "$BIN" gui --status-every 0.25 > "$log" 2>&1 &
  pid=$!
  # The window opens on the compacted default scene: within 5 s the panel reads a shear, γ > 0.
  t0=$(date +%s%N)
  sheared=""
  while [ -z "$sheared" ]; do
    sheared=$(awk '"'"'/^status: .*: shear/ { for (i = 1; i < NF; i++) if ($i == "γ" && $(i + 1) + 0 > 0) { print $(i + 1); exit } }'"'"' "$log")
    ms=$(( ($(date +%s%N) - t0) / 1000000 ))
    if [ -z "$sheared" ] && [ "$ms" -gt 5000 ]; then
      echo "no shear within 5 s of starting:"; cat "$log"; kill -KILL "$pid"; exit 1
    fi
    [ -z "$sheared" ] && sleep 0.1
  done
  echo "shearing $ms ms after starting: γ $sheared"
  sleep "$WAIT"
  if ! kill -0 "$pid" 2>/dev/null; then
    echo "the explorer exited early:"; cat /tmp/fivefold_gui_smoke.log; exit 1
  fi
  if command -v import >/dev/null; then
    import -window root "$OUT"
  else
    xwd -root -silent | convert xwd:- "$OUT"
  fi
  kill -TERM "$pid"
  for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  kill -0 "$pid" 2>/dev/null && { echo "did not exit on SIGTERM"; kill -KILL "$pid"; }
  wait "$pid" 2>/dev/null || true
  echo "screenshot: $OUT"
'
