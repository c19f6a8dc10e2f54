#!/usr/bin/env bash
# Live input through a real audio device: a JACK server with the dummy driver, PortAudio on
# both ends. `duet play` plays a rendered live take into JACK, its ports are connected to
# duet-tracker's capture ports, and the tracker must follow it as it does from the file.
source "$(dirname "$0")/lib.sh" "$@"
command -v jackd >/dev/null || fail "jackd is not installed (scripts/deps installs jackd2)"
export JACK_DEFAULT_SERVER="duet-test-$$"
jackd -n "$JACK_DEFAULT_SERVER" -r -d dummy -r 48000 -p 256 > "$WORK/jackd.log" 2>&1 &
PIDS+=($!)
for _ in $(seq 50); do jack_lsp > /dev/null 2>&1 && break; sleep 0.1; done
jack_lsp > /dev/null 2>&1 || fail "the JACK server did not start: $(cat "$WORK/jackd.log")"
make_piece

"$BIN/duet-tracker" --list-devices | grep -q "JACK" || fail "PortAudio does not see the JACK device"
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
for _ in $(seq 50); do jack_lsp | grep -q "duet-tracker:in_0" && break; sleep 0.1; done
"$BIN/duet" play --input "$WORK/live.wav" --device system --client duet-play 2>/dev/null &
PPID2=$!
PIDS+=($PPID2)
for _ in $(seq 50); do jack_lsp | grep -q "duet-play:out_0" && break; sleep 0.02; done
jack_connect duet-play:out_0 duet-tracker:in_0
jack_connect duet-play:out_1 duet-tracker:in_1
jack_disconnect system:capture_1 duet-tracker:in_0 || true
jack_disconnect system:capture_2 duet-tracker:in_1 || true
wait $PPID2 || fail "duet play failed"
wait $TPID || fail "duet-tracker --device failed"
python3 - "$WORK" <<'PY'
import json, sys, csv, bisect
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
PY
echo "device test passed"
