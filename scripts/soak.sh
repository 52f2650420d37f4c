#!/usr/bin/env bash
# RSS soak: renders many frames of a small scene and checks that the process's resident memory
# stays flat after a warm-up (issue 12: "a 10,000-frame soak keeps a flat RSS, within 5%").
# Prints the series (frame, RSS) and exits 1 when any sample after the warm-up exceeds the
# first post-warm-up sample by more than TOLERANCE percent. Documented in docs/soak.md.
#
#   scripts/soak.sh [TIDAL_BIN]
#   FRAMES=10000 WARMUP=1000 SCENE=tiny SIZE=32x32 FPS=240 INTERVAL=5 TOLERANCE=5 scripts/soak.sh
#
# Extra render flags go in EXTRA (e.g. EXTRA="--export ply --export-every 100").
set -euo pipefail

BIN=${1:-target/release/tidal}
FRAMES=${FRAMES:-10000}
WARMUP=${WARMUP:-1000}
SCENE=${SCENE:-tiny}
SIZE=${SIZE:-32x32}
FPS=${FPS:-240}
INTERVAL=${INTERVAL:-5}
TOLERANCE=${TOLERANCE:-5}
EXTRA=${EXTRA:-}
OUT=${OUT:-$(mktemp -d /tmp/tidal-soak.XXXXXX)}

mkdir -p "$OUT"
[ -x "$BIN" ] || { echo "soak: $BIN is not an executable (build with cargo build --release)" >&2; exit 2; }

# shellcheck disable=SC2086
"$BIN" render "$SCENE" --frames "$FRAMES" --size "$SIZE" --set "output.fps=$FPS" --progress none \
  --out "$OUT" $EXTRA > "$OUT/soak.log" 2>&1 &
PID=$!
trap 'kill $PID 2>/dev/null || true' INT TERM

# The frames written so far, from the PNG folder's manifest (rewritten whole as frames land).
frames_done() {
  local m
  m=$(ls "$OUT/$SCENE"/*/manifest.json 2>/dev/null | head -n1) || true
  [ -n "$m" ] && sed -n 's/.*"next_frame": \([0-9]*\).*/\1/p' "$m" | head -n1 || echo 0
}

echo "soak: $SCENE, $FRAMES frames at $SIZE, fps $FPS, pid $PID, out $OUT"
printf '%8s %8s %10s\n' seconds frame rss_mib
SERIES="$OUT/rss.tsv"
: > "$SERIES"
START=$(date +%s)
while kill -0 "$PID" 2>/dev/null; do
  RSS=$(awk '/^VmRSS:/ {print $2}' "/proc/$PID/status" 2>/dev/null || true)
  [ -n "$RSS" ] || break
  F=$(frames_done); F=${F:-0}
  T=$(( $(date +%s) - START ))
  printf '%s\t%s\t%s\n' "$T" "$F" "$RSS" >> "$SERIES"
  awk -v t="$T" -v f="$F" -v r="$RSS" 'BEGIN { printf "%8d %8d %10.1f\n", t, f, r / 1024 }'
  sleep "$INTERVAL"
done
set +e
wait "$PID"
RC=$?
set -e
if [ "$RC" -ne 0 ]; then
  echo "soak: tidal exited $RC:" >&2
  tail -n 5 "$OUT/soak.log" >&2
  exit 1
fi
awk -v warm="$WARMUP" -v tol="$TOLERANCE" '
  $2 >= warm { if (!base) { base = $3; bf = $2 } if ($3 > max) { max = $3; mf = $2 } n++ }
  END {
    if (!n) { print "soak: no sample after the warm-up; lower WARMUP or INTERVAL"; exit 1 }
    growth = 100 * (max - base) / base
    printf "soak: after frame %d RSS %.1f MiB; peak %.1f MiB at frame %d (%+.2f%%, limit %s%%), %d samples\n", bf, base / 1024, max / 1024, mf, growth, tol, n
    exit (growth > tol) ? 1 : 0
  }' "$SERIES"
