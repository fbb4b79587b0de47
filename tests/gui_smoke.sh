#!/usr/bin/env bash
# Smoke test of the real explorer window under Xvfb: start it, wait, screenshot the root window,
# close it cleanly (SIGTERM to the app, then Xvfb goes with xvfb-run).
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
  "$BIN" gui > /tmp/fivefold_gui_smoke.log 2>&1 &
  pid=$!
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
