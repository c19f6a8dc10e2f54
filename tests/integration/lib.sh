# Helpers for the process-level tests. Usage: source lib.sh BIN_DIR SOURCE_DIR
set -euo pipefail
BIN=$1
SRC=$2
WORK=$(mktemp -d /tmp/duet-it.XXXXXX)
PIDS=()
cleanup() {
  # Newest first: clients before the servers they use.
  for ((i=${#PIDS[@]}-1; i>=0; i--)); do kill "${PIDS[$i]}" 2>/dev/null || true; done
  sleep 0.2
  [ -n "${DUET_KEEP_WORK:-}" ] && echo "work kept in $WORK" >&2 || rm -rf "$WORK"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
pass() { echo "ok: $*"; }
# expect_exit CODE PATTERN -- command...: runs the command, checks its exit code and that stderr
# contains PATTERN (one clear message, no crash).
expect_exit() {
  local code=$1 pattern=$2; shift 3
  local err rc=0
  err=$("$@" 2>&1 >/dev/null) || rc=$?
  [ "$rc" = "$code" ] || fail "'$*' exited $rc, expected $code; stderr: $err"
  grep -qF -- "$pattern" <<<"$err" || fail "'$*': stderr lacks '$pattern': $err"
  pass "$* -> exit $code, '$pattern'"
}
# A short test piece: the first bars of the demo piece, a rehearsal and a live take.
make_piece() {
  "$BIN/duet" excerpt --midi "$SRC/pieces/kreutzer-presto/score.mid" --out "$WORK/score.mid" --from-bar 1 --to-bar 13 2>/dev/null
  "$BIN/duet" render --midi "$WORK/score.mid" --tracks piano --soundfont fluid --out "$WORK/rehearsal.wav" 2>/dev/null
  printf 'beat,ratio\n0,0.85\n48,1.0\n' > "$WORK/live.tempo.csv"
  "$BIN/duet" render --midi "$WORK/score.mid" --tracks piano --soundfont timgm --tempo-curve "$WORK/live.tempo.csv" \
    --lead-in 1 --room 0.5 --noise-db -60 --out "$WORK/live.wav" --truth "$WORK/live.truth.csv" 2>/dev/null
  "$BIN/duet" prepare --midi "$WORK/score.mid" --rehearsal "$WORK/rehearsal.wav" --out "$WORK/bundle" >/dev/null 2>&1
}
