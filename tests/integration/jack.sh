#!/usr/bin/env bash
# Audio through native JACK clients (--jack on both programs), on a JACK server with the dummy
# driver: `duet play` plays a rendered take into duet-tracker:piano_in, the tracker's packets
# drive duet-animator, whose violin_out_L/R are connected to the system playback ports. Named
# ports, no connection unless asked, the latency from JACK's ranges, xruns counted; the server
# going away under the animator is reported while the violin goes on.
source "$(dirname "$0")/lib.sh" "$@"
command -v jackd >/dev/null || fail "jackd is not installed (scripts/deps installs jackd2)"
export JACK_DEFAULT_SERVER="duet-test-$$"
make_piece
T="$BIN/duet-tracker"
A="$BIN/duet-animator"
expect_exit 1 "no JACK server" -- "$T" --bundle "$WORK/bundle" --jack --duration 1
expect_exit 1 "no JACK server" -- "$A" --bundle "$WORK/bundle" --jack --listen 127.0.0.1:0 --idle-exit 1
expect_exit 2 "--connect is for --jack" -- "$T" --bundle "$WORK/bundle" --input "$WORK/live.wav" --connect system:capture_1
expect_exit 2 "exclude" -- "$T" --bundle "$WORK/bundle" --jack --input "$WORK/live.wav"
expect_exit 2 "--device and --jack exclude each other" -- "$A" --bundle "$WORK/bundle" --jack --device default --listen 127.0.0.1:0

jackd -n "$JACK_DEFAULT_SERVER" -r -d dummy -r 48000 -p 256 > "$WORK/jackd.log" 2>&1 &
JPID=$!
PIDS+=($JPID)
for _ in $(seq 50); do jack_lsp > /dev/null 2>&1 && break; sleep 0.1; done
jack_lsp > /dev/null 2>&1 || fail "the JACK server did not start: $(cat "$WORK/jackd.log")"
expect_exit 1 "cannot connect 'no-such:port'" -- "$T" --bundle "$WORK/bundle" --jack --connect no-such:port --duration 1

"$A" --bundle "$WORK/bundle" --jack --connect system:playback_1 --connect system:playback_2 --listen 127.0.0.1:0 \
  --port-file "$WORK/port" --notes "$WORK/notes.csv" --idle-exit 1.0 --quiet > "$WORK/animator.json" &
APID=$!
PIDS+=($APID)
for _ in $(seq 100); do [ -s "$WORK/port" ] && break; sleep 0.05; done
[ -s "$WORK/port" ] || fail "the animator did not start"
grep -q "system:playback_1" <<<"$(jack_lsp -c duet-animator:violin_out_L 2>/dev/null)" || fail "violin_out_L is not connected to system:playback_1"
grep -q "system:playback_2" <<<"$(jack_lsp -c duet-animator:violin_out_R 2>/dev/null)" || fail "violin_out_R is not connected to system:playback_2"
DUR=$(python3 -c "import wave; f=wave.open('$WORK/live.wav'); print(f.getnframes()/f.getframerate())")
"$T" --bundle "$WORK/bundle" --jack --duration "$DUR" --trace "$WORK/jack.csv" --send "127.0.0.1:$(cat "$WORK/port")" \
  --quiet > "$WORK/tracker.json" &
TPID=$!
PIDS+=($TPID)
for _ in $(seq 50); do grep -q "duet-tracker:piano_in" <<<"$(jack_lsp 2>/dev/null)" && break; sleep 0.1; done
grep -q "system:capture" <<<"$(jack_lsp -c duet-tracker:piano_in 2>/dev/null)" && fail "piano_in was connected without --connect"
"$BIN/duet" play --input "$WORK/live.wav" --device system --client duet-play 2>/dev/null &
PLAY=$!
PIDS+=($PLAY)
for _ in $(seq 50); do grep -q "duet-play:out_0" <<<"$(jack_lsp 2>/dev/null)" && break; sleep 0.02; done
jack_connect duet-play:out_0 duet-tracker:piano_in
wait $PLAY || fail "duet play failed"
wait $TPID || fail "duet-tracker --jack failed"
wait $APID || fail "duet-animator --jack failed: $(cat "$WORK/animator.json")"
python3 - "$WORK" <<'PY'
import csv, json, sys
w = sys.argv[1]
t, a = json.load(open(f"{w}/tracker.json")), json.load(open(f"{w}/animator.json"))
j = t["jack"]
assert j["port"] == "duet-tracker:piano_in" and j["rate"] == 48000 and not j["input_lost"], j
assert t["ring_overruns"] == 0, t
rows = list(csv.DictReader(open(f"{w}/jack.csv")))
tracking = [r for r in rows if r["state"] != "waiting"]
truth = list(csv.DictReader(open(f"{w}/live.truth.csv")))
end_ref = float(truth[-1]["reference_s"])
final = float(rows[-1]["reference_s"])
assert len(tracking) > 200, f"only {len(tracking)} frames tracked"
assert final > 0.8 * end_ref, f"position {final} did not reach the end {end_ref}"
refs = [float(r["reference_s"]) for r in tracking]
assert sum(1 for x, y in zip(refs, refs[1:]) if y < x - 0.5) <= 2, "large backward jumps"
print(f"ok: the tracker followed {len(tracking)} frames from JACK (final {final:.1f} of {end_ref:.1f} s), {j['xruns']} xruns, "
      f"input latency {j['input_latency_ms']:.1f} ms")
ja = a["jack"]
assert ja["ports"] == ["duet-animator:violin_out_L", "duet-animator:violin_out_R"], ja
assert ja["cycles"] > 100 and not ja["server_lost"], ja
assert a["notes_logged"] > 10 and a["sounding_at_end"] == 0, a
# The engine plays ahead by what JACK says the output takes (and the tracker's reported latency).
assert a["lead_ms"] >= ja["output_latency_ms"] - 1, (a["lead_ms"], ja)
print(f"ok: the animator played {a['notes_logged']} notes through JACK, output latency {ja['output_latency_ms']:.1f} ms, "
      f"lead {a['lead_ms']:.1f} ms, {ja['xruns']} xruns")
PY

# The server goes away under the animator: it says so, the violin goes on (paced), exit 1.
"$A" --bundle "$WORK/bundle" --jack --listen 127.0.0.1:0 --port-file "$WORK/port2" --quiet > "$WORK/lost.json" 2> "$WORK/lost.err" &
APID=$!
for _ in $(seq 100); do [ -s "$WORK/port2" ] && break; sleep 0.05; done
kill $JPID
sleep 1.5
kill -INT $APID
rc=0; wait $APID || rc=$?
[ "$rc" = 1 ] || fail "the animator exited $rc after its JACK server went away (expected 1): $(cat "$WORK/lost.err")"
grep -q "JACK server shut down" "$WORK/lost.err" || fail "no message about the lost output: $(cat "$WORK/lost.err")"
python3 -c "import json; s=json.load(open('$WORK/lost.json')); assert s['jack']['server_lost'] and s['paced_buffers'] > 0, s"
pass "the JACK server went away: the animator said so, went on paced, and exited 1"
