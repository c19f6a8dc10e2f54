#!/usr/bin/env bash
# Live input through a real audio device: a JACK server with the dummy driver, PortAudio on
# both ends. `duet play` plays a rendered live take into JACK, its ports are connected to
# duet-tracker's capture ports, and the tracker must follow it as it does from the file: its
# trace, placed by one constant start offset, is held to the truth against the file's trace.
source "$(dirname "$0")/lib.sh" "$@"
command -v jackd >/dev/null || fail "jackd is not installed (scripts/deps installs jackd2)"
export JACK_DEFAULT_SERVER="duet-test-$$"
jackd -n "$JACK_DEFAULT_SERVER" -r -d dummy -r 48000 -p 256 > "$WORK/jackd.log" 2>&1 &
PIDS+=($!)
for _ in $(seq 50); do jack_lsp > /dev/null 2>&1 && break; sleep 0.1; done
jack_lsp > /dev/null 2>&1 || fail "the JACK server did not start: $(cat "$WORK/jackd.log")"
make_piece

grep -q "JACK" <<<"$("$BIN/duet-tracker" --list-devices)" || fail "PortAudio does not see the JACK device"
# Silence from the dummy driver: the tracker keeps waiting, at the live pace, with no overruns.
"$BIN/duet-tracker" --bundle "$WORK/bundle" --device system --duration 2 --trace "$WORK/silence.csv" --quiet > "$WORK/silence.json"
python3 - "$WORK" <<'PY'
import json, sys, csv
w = sys.argv[1]
s = json.load(open(f"{w}/silence.json"))
assert 95 <= s["frames"] <= 101, s
assert s["ring_overruns"] == 0, s
assert all(r["state"] == "waiting" for r in csv.DictReader(open(f"{w}/silence.csv"))), "silence started tracking"
print("ok: silence from the device keeps the tracker waiting", s["frames"], "frames")
PY
expect_exit 1 "no input audio device 'nonexistent-card'" -- "$BIN/duet-tracker" --bundle "$WORK/bundle" --device nonexistent-card --duration 1

# The live take through JACK into the tracker.
DUR=$(python3 -c "import wave; f=wave.open('$WORK/live.wav'); print(f.getnframes()/f.getframerate())")
"$BIN/duet-tracker" --bundle "$WORK/bundle" --device system --duration "$DUR" --trace "$WORK/device.csv" --quiet > "$WORK/device.json" &
TPID=$!
PIDS+=($TPID)
for _ in $(seq 50); do grep -q "duet-tracker:in_0" <<<"$(jack_lsp 2>/dev/null)" && break; sleep 0.1; done
"$BIN/duet" play --input "$WORK/live.wav" --device system --client duet-play 2>/dev/null &
PPID2=$!
PIDS+=($PPID2)
for _ in $(seq 50); do grep -q "duet-play:out_0" <<<"$(jack_lsp 2>/dev/null)" && break; sleep 0.02; done
jack_connect duet-play:out_0 duet-tracker:in_0
jack_connect duet-play:out_1 duet-tracker:in_1
jack_disconnect system:capture_1 duet-tracker:in_0 || true
jack_disconnect system:capture_2 duet-tracker:in_1 || true
wait $PPID2 || fail "duet play failed"
wait $TPID || fail "duet-tracker --device failed"
"$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --offline --trace "$WORK/file.csv" --quiet > /dev/null
python3 - "$WORK" <<'PY'
import json, sys, csv, bisect, statistics
w = sys.argv[1]
s = json.load(open(f"{w}/device.json"))
assert s["ring_overruns"] == 0, s
rows = list(csv.DictReader(open(f"{w}/device.csv")))
tracking = [r for r in rows if r["state"] != "waiting"]
assert len(tracking) > 200, f"only {len(tracking)} frames tracked"
truth = list(csv.DictReader(open(f"{w}/live.truth.csv")))
end_ref = float(truth[-1]["reference_s"])
final = float(rows[-1]["reference_s"])
assert final > 0.8 * end_ref, f"position {final} did not reach the end {end_ref}"
# The device adds an unknown start offset (when playback began): check the reported tempo and
# that the position advances steadily rather than timing against the file.
refs = [float(r["reference_s"]) for r in tracking]
back = sum(1 for a, b in zip(refs, refs[1:]) if b < a - 0.5)
assert back <= 2, f"{back} large backward jumps"
print(f"ok: tracked {len(tracking)} frames from the JACK device, final position {final:.1f} of {end_ref:.1f} s")
# Against the truth: the device's trace starts when the tracker started, the music when `duet
# play` did; one constant (the median of the frames' offsets) places it on the file's timeline.
# Then its errors must be those of the same take tracked from the file.
tl = [float(r["live_s"]) for r in truth]
tr = [float(r["reference_s"]) for r in truth]
def live_of(ref):  # the truth's live time of a reference time (it is monotone)
    i = min(max(bisect.bisect_left(tr, ref), 1), len(tr) - 1)
    a, b = tr[i - 1], tr[i]
    return tl[i - 1] + (0 if b == a else (ref - a) / (b - a) * (tl[i] - tl[i - 1]))
def errors(rows, shift):
    out = []
    for r in rows:
        ref = float(r["reference_s"])
        if r["state"] == "waiting" or ref < 1.0 or ref > end_ref - 0.5: continue
        out.append(float(r["live_s"]) - shift - live_of(ref))
    return out
dev = [r for r in rows]
shift = statistics.median(errors(dev, 0.0))
de = [abs(e) for e in errors(dev, shift)]
fe = [abs(e) for e in errors(list(csv.DictReader(open(f"{w}/file.csv"))), 0.0)]
within = lambda es: 100.0 * sum(e <= 0.1 for e in es) / max(1, len(es))
print(f"device: start offset {shift:.3f} s, median {1000 * statistics.median(de):.1f} ms, {within(de):.1f}% within 100 ms; "
      f"file: median {1000 * statistics.median(fe):.1f} ms, {within(fe):.1f}% within 100 ms")
assert len(de) > 200, len(de)
assert within(de) >= within(fe) - 5, "the device's trace is worse than the file's"
assert statistics.median(de) <= statistics.median(fe) + 0.015, "the device's trace is worse than the file's"
print("ok: the device's trace matches the truth as the file's does")
PY

# The violin out through JACK: the animator's PortAudio callback runs the audio engine.
expect_exit 1 "no output audio device 'nonexistent-card'" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --device nonexistent-card
"$BIN/duet-animator" --bundle "$WORK/bundle" --device system --listen 127.0.0.1:0 --port-file "$WORK/aport" \
  --notes "$WORK/dnotes.csv" --audio-out "$WORK/dviolin.wav" --idle-exit 1.0 --quiet > "$WORK/danim.json" &
APID=$!
PIDS+=($APID)
for _ in $(seq 50); do [ -s "$WORK/aport" ] && break; sleep 0.1; done
[ -s "$WORK/aport" ] || fail "the animator did not start on the JACK device"
grep -q "duet-animator:out_0" <<<"$(jack_lsp 2>/dev/null)" || fail "the animator has no JACK output port"
"$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --realtime --send "127.0.0.1:$(cat "$WORK/aport")" --quiet > /dev/null
wait $APID || fail "duet-animator --device failed"
"$BIN/duet" eval onsets --notes "$WORK/dnotes.csv" --truth "$WORK/live.truth.csv" --midi "$WORK/score.mid" > "$WORK/donsets.json"
python3 - "$WORK" <<'PY'
import json, sys
w = sys.argv[1]
a = json.load(open(f"{w}/danim.json")); o = json.load(open(f"{w}/donsets.json"))
print("animator:", a); print("onsets:", o)
assert a["device_callbacks"] > 100, a
assert a["notes_started"] > 10 and a["sounding_at_end"] == 0, a
assert a["lead_ms"] > 1, a  # it plays ahead by the device's output latency
assert o["missing"] <= 2 and o["median_abs_ms"] < 60, o
print("ok: the violin played through JACK, ahead by", round(a["lead_ms"], 1), "ms, median onset lag", round(o["median_abs_ms"]), "ms")
PY
# The device vanishes mid-piece (its JACK server dies): the violin goes on for the recording and
# the note log on a paced thread, the animator says so, and exits 1 when the music is over.
# One fixed name: JACK reclaims a dead server's registry slot only when a server of the same name
# registers, and this one is killed (SIGKILL) by design; unique names filled JACK's 8 slots
# after a few runs ("Too many servers already active").
VANISH="duet-vanish"
JACK_DEFAULT_SERVER="$VANISH" jackd -n "$VANISH" -r -d dummy -r 48000 -p 256 > "$WORK/jackd2.log" 2>&1 &
JPID2=$!
PIDS+=($JPID2)
for _ in $(seq 50); do JACK_DEFAULT_SERVER="$VANISH" jack_lsp > /dev/null 2>&1 && break; sleep 0.1; done
JACK_DEFAULT_SERVER="$VANISH" "$BIN/duet-animator" --bundle "$WORK/bundle" --device system --listen 127.0.0.1:0   --port-file "$WORK/vport" --notes "$WORK/vnotes.csv" --audio-out "$WORK/vviolin.wav" --idle-exit 1.0   > "$WORK/vanim.json" 2> "$WORK/vanim.err" &
APID=$!
PIDS+=($APID)
for _ in $(seq 50); do [ -s "$WORK/vport" ] && break; sleep 0.1; done
[ -s "$WORK/vport" ] || fail "the animator did not start on the second JACK server"
"$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --realtime --send "127.0.0.1:$(cat "$WORK/vport")" \
  --quiet > /dev/null &
TPID=$!
PIDS+=($TPID)
sleep 4
kill -9 $JPID2
wait $TPID || fail "the tracker failed"
rc=0
wait $APID || rc=$?
[ "$rc" = 1 ] || fail "the animator whose device vanished exited $rc, expected 1: $(tail -3 "$WORK/vanim.err")"
grep -q "stopped calling back" "$WORK/vanim.err" || fail "no message about the vanished device: $(cat "$WORK/vanim.err")"
"$BIN/duet" eval onsets --notes "$WORK/vnotes.csv" --truth "$WORK/live.truth.csv" --midi "$WORK/score.mid" > "$WORK/vonsets.json"
python3 - "$WORK" <<'PY'
import json, sys, wave
w = sys.argv[1]
a = json.load(open(f"{w}/vanim.json")); o = json.load(open(f"{w}/vonsets.json"))
print("animator:", a); print("onsets:", o)
assert a["device_lost"] and a["paced_buffers"] > 100, a
assert o["missing"] <= 2, o
with wave.open(f"{w}/vviolin.wav") as f:
    secs = f.getnframes() / f.getframerate()
truth_end = max(float(l.split(",")[0]) for l in open(f"{w}/live.truth.csv").read().split()[1:])
assert secs > 0.9 * truth_end, (secs, truth_end)
print(f"ok: the device vanished; every note still played ({o['scored']} scored), violin.wav {secs:.1f} s, exit 1")
PY

# The input callback's body under the allocator and lock interposer, with a real device there.
"$BIN/duet_rt_tests" --gtest_filter='*Capture*' > "$WORK/rt.txt" 2>&1 || { cat "$WORK/rt.txt"; fail "duet_rt_tests"; }
grep -q "\[       OK \] Realtime.TheCaptureCallbackNeverAllocatesFreesOrLocks" "$WORK/rt.txt" || { cat "$WORK/rt.txt"; fail "the capture test did not run"; }
pass "the capture callback allocates, frees and locks nothing"
echo "device test passed"
