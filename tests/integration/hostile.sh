#!/usr/bin/env bash
# Attacks on the accepted path (issue 13): packets that decode and are in range but lie.
#  1. The hostile-relay duet: the real tracker's packets through loss, duplicates and jitter
#     that reorders, with a forged packet (every attack of duet_hostile --list, one every
#     0.2 s: huge and contradicting live times, positions, tempi, states, sequence numbers, a
#     stranger's session, replays) and, as the very last packet, live_s = 1e12. The violin must
#     keep time, every rejection must be counted by reason, the files must be as long as the
#     music played, and the animator must exit 0.
#  2. Beside it, from the same tracker, an animator whose disk "fills" (a file size limit, as
#     a quota would): the recording stops with one error naming the file, the violin plays on
#     (its note log is complete), exit 1.
#  3. SIGINT while flooded and playing, and while waiting: a clean stop within a second.
source "$(dirname "$0")/lib.sh" "$@"
make_piece

wait_port() { for _ in $(seq 100); do [ -s "$1" ] && return 0; sleep 0.1; done; fail "no port in $1"; }
# interrupt PID WHAT COUNTERS_JSON [MIN_ACCEPTED]: SIGINT, then a clean stop within a second,
# exit 0, the counters (with at least MIN_ACCEPTED packets followed: it was playing).
interrupt() {
  local t0 t1 rc=0
  t0=$(date +%s.%N)
  kill -INT "$1"
  wait "$1" || rc=$?
  t1=$(date +%s.%N)
  [ "$rc" = 0 ] || fail "SIGINT $2: exit $rc"
  python3 -c "
import json
c = json.load(open('$3')); dt = $t1 - $t0
assert c['stopped_by'] == 'signal' and c['accepted'] >= ${4:-0}, c
assert dt < 1.0, f'stopped in {dt:.2f} s'
print(f'ok: SIGINT $2: stopped in {dt:.2f} s, exit 0, {c[\"accepted\"]} packets followed')"
}

"$BIN/duet-animator" --bundle "$WORK/bundle" --listen 127.0.0.1:0 --port-file "$WORK/port" --soundfont fluid \
  --audio-out "$WORK/violin.wav" --record "$WORK/duet.wav" --record-piano "$WORK/live.wav" --notes "$WORK/notes.csv" \
  --idle-exit 1.5 > "$WORK/animator.json" 2> "$WORK/animator.err" &
APID=$!
PIDS+=($APID)
# The full disk: at most 256 KiB per file (1.5 s of the violin), SIGXFSZ as the shell left it.
( ulimit -f 256; exec "$BIN/duet-animator" --bundle "$WORK/bundle" --listen 127.0.0.1:0 --port-file "$WORK/port2" \
    --soundfont fluid --audio-out "$WORK/full.wav" --notes "$WORK/full-notes.csv" --idle-exit 1.5 \
    > "$WORK/full.json" 2> "$WORK/full.err" ) &
FULLPID=$!
PIDS+=($FULLPID)
wait_port "$WORK/port"
wait_port "$WORK/port2"
"$BIN/duet_hostile" --forward 127.0.0.1:"$(cat "$WORK/port")" --port-file "$WORK/hport" --attack all --every 0.2 \
  --start 1.5 --loss 0.05 --duplicate 0.05 --jitter 0.03 --seed 5 --last live_1e12 --idle-exit 2.5 > "$WORK/hostile.json" &
HPID=$!
PIDS+=($HPID)
wait_port "$WORK/hport"
START=$(date +%s.%N)
"$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --realtime --send 127.0.0.1:"$(cat "$WORK/hport")" \
  --send 127.0.0.1:"$(cat "$WORK/port2")" --quiet > "$WORK/tracker.json"
wait $HPID || fail "hostile relay failed"
wait $APID || fail "animator behind the hostile relay exited with an error: $(tail -3 "$WORK/animator.err")"
END=$(date +%s.%N)
rc=0
wait $FULLPID || rc=$?
[ "$rc" = 1 ] || fail "the animator whose disk filled exited $rc, expected 1: $(cat "$WORK/full.err")"
pass "disk full: exit 1"
"$BIN/duet" eval onsets --notes "$WORK/notes.csv" --truth "$WORK/live.truth.csv" --midi "$WORK/score.mid" > "$WORK/onsets.json"
"$BIN/duet" eval onsets --notes "$WORK/full-notes.csv" --truth "$WORK/live.truth.csv" --midi "$WORK/score.mid" > "$WORK/full-onsets.json"

python3 - "$WORK" "$START" "$END" <<'PY'
import json, sys, wave
w, start, end = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
a = json.load(open(f"{w}/animator.json")); h = json.load(open(f"{w}/hostile.json"))
t = json.load(open(f"{w}/tracker.json")); o = json.load(open(f"{w}/onsets.json"))
full = json.load(open(f"{w}/full.json")); fo = json.load(open(f"{w}/full-onsets.json"))
print("hostile:", h); print("animator:", a); print("onsets:", o); print("direct onsets:", fo)
def check(cond, what):
    if not cond: sys.exit(f"FAIL: {what}")
    print("ok:", what)
rules = a["implausible_by_rule"]
real = h["forwarded"] - h["duplicated"]
check(h["forged_total"] >= 40, f"{h['forged_total']} forged packets sent")
# Reordered real packets are stale (the network's doing, not the attack's).
check(a["accepted"] + a["stale"] >= 0.9 * real,
      f"{a['accepted']} of {real} real packets followed, {a['stale']} stale (reordered or replayed)")
check(a["session_changes"] == 0, "no stranger's session taken over")
check(a["resyncs"] <= 2, f"no forged packet made the violin jump ({a['resyncs']} resyncs)")
for rule in ("live_absurd", "live_ahead", "live_behind", "seq_jump", "position_jump", "tempo_jump", "state_order", "session_unconfirmed"):
    check(rules[rule] >= 1, f"implausible by {rule}: {rules[rule]}")
check(a["rejected"] == sum(a["rejected_by_reason"].values()), "every rejection counted under a reason")
check(a["rejected_by_reason"]["implausible"] == sum(rules.values()), "every implausible packet counted under a rule")
check(a["handler_errors"] == 0 and a["faults"] == [] and not a["recording_failed"], "no error, no fault")
check(o["missing"] <= 2, f"every violin note played ({o['missing']} missing)")
# Against the animator that heard the same tracker directly (no relay, no attack): the attacks
# cost no timing. (The absolute figures are the tracker's on this short piece; loose bounds here,
# the benchmark has the figures.)
check(o["median_abs_ms"] < 60 and o["within_50ms_pct"] > 50,
      f"the violin kept time: median {o['median_abs_ms']:.0f} ms, {o['within_50ms_pct']:.0f}% within 50 ms")
check(o["median_abs_ms"] <= fo["median_abs_ms"] + 10,
      f"as well as without the attacks: median {o['median_abs_ms']:.0f} ms against {fo['median_abs_ms']:.0f} ms")
wall = end - start
for name in ("violin.wav", "duet.wav"):
    with wave.open(f"{w}/{name}") as f:
        secs = f.getnframes() / f.getframerate()
    check(secs <= wall + 2.0, f"{name} is as long as the music played ({secs:.1f} s of {wall:.1f} s wall), not runaway")
check(a["audio_out_s"] <= wall + 2.0, f"audio_out_s {a['audio_out_s']:.1f} bounded")
# The animator whose disk filled.
print("full:", full, "full onsets:", fo)
check(full["recording_failed"] and len(full["recording_errors"]) == 1 and "full.wav" in full["recording_errors"][0]
      and "too large" in full["recording_errors"][0], f"the failed recording named with its reason: {full['recording_errors']}")
check(fo["missing"] <= 2 and fo["scored"] >= o["scored"] - 2, f"the violin played on after the disk filled ({fo['scored']} notes)")
PY
[ "$(grep -c 'full.wav' "$WORK/full.err")" = 1 ] || fail "one error line for the failed recording: $(cat "$WORK/full.err")"
pass "one error line names the file"

# SIGINT while flooded and playing: stopped within a second, exit 0, the counters printed.
"$BIN/duet-animator" --bundle "$WORK/bundle" --listen 127.0.0.1:0 --port-file "$WORK/port3" --soundfont fluid \
  --audio-out "$WORK/violin3.wav" --quiet > "$WORK/animator3.json" &
APID=$!
PIDS+=($APID)
wait_port "$WORK/port3"
"$BIN/duet_flood" --to 127.0.0.1:"$(cat "$WORK/port3")" --rate 100000 --seconds 12 > /dev/null &
PIDS+=($!)
"$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --realtime --send 127.0.0.1:"$(cat "$WORK/port3")" \
  --quiet > /dev/null &
TPID=$!
PIDS+=($TPID)
sleep 4
interrupt $APID "while flooded and playing" "$WORK/animator3.json" 50
kill $TPID 2>/dev/null || true

# SIGINT while waiting for a tracker.
"$BIN/duet-animator" --bundle "$WORK/bundle" --listen 127.0.0.1:0 --port-file "$WORK/port4" --soundfont fluid \
  --notes "$WORK/notes4.csv" --quiet > "$WORK/animator4.json" &
APID=$!
PIDS+=($APID)
wait_port "$WORK/port4"
interrupt $APID "while waiting" "$WORK/animator4.json"
echo "hostile passed"
