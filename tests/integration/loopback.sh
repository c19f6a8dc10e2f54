#!/usr/bin/env bash
# Two processes over 127.0.0.1: the tracker in real time from a rendered live take, the animator
# playing the violin part. Asserts packets, sequence, positions and the violin recording.
source "$(dirname "$0")/lib.sh" "$@"
make_piece

# Offline trace: the contract of DESIGN.md.
"$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --offline --threads 2 --trace "$WORK/offline.csv" --quiet >/dev/null
[ -s "$WORK/bundle/alignment.png" ] || fail "prepare drew no alignment.png"
"$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --offline --threads 1 --trace "$WORK/offline1.csv" --quiet >/dev/null
cmp -s "$WORK/offline.csv" "$WORK/offline1.csv" || fail "one thread and two threads give different traces"
head -1 "$WORK/offline.csv" | grep -q '^live_s,rehearsal_s,reference_s,tempo,state' || fail "trace header"

"$BIN/duet-animator" --bundle "$WORK/bundle" --listen 127.0.0.1:0 --port-file "$WORK/port" \
  --audio-out "$WORK/violin.wav" --record "$WORK/duet.wav" --record-piano "$WORK/live.wav" --notes "$WORK/notes.csv" \
  --soundfont fluid --idle-exit 1.0 --quiet > "$WORK/animator.json" &
APID=$!
PIDS+=($APID)
for _ in $(seq 50); do [ -s "$WORK/port" ] && break; sleep 0.1; done
[ -s "$WORK/port" ] || fail "animator did not start listening"
PORT=$(cat "$WORK/port")
# Garbage and foreign packets first: counted, named, and nothing stops.
printf 'hello' > /dev/udp/127.0.0.1/$PORT
printf '{"v":"duet/9","type":"position"}' > /dev/udp/127.0.0.1/$PORT
printf '{"v":"osc/1"}' > /dev/udp/127.0.0.1/$PORT
"$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --realtime \
  --send 127.0.0.1:$PORT --trace "$WORK/realtime.csv" --quiet > "$WORK/tracker.json"
wait $APID || fail "animator exited with an error"

python3 - "$WORK" <<'PY'
import csv, json, sys, bisect, wave, struct, math
w = sys.argv[1]
anim = json.load(open(f"{w}/animator.json"))
trk = json.load(open(f"{w}/tracker.json"))
def check(cond, what):
    if not cond:
        sys.exit(f"FAIL: {what}: animator {anim} tracker {trk}")
    print("ok:", what)
check(trk["packets_sent"] == trk["frames"] > 0, "one packet per 20 ms frame")
check(anim["accepted"] == trk["packets_sent"] - anim["lost_by_seq_gap"], "every packet accepted or counted lost")
check(anim["lost_by_seq_gap"] <= 5, "loopback loses (almost) nothing")
r = anim["rejected_by_reason"]
check(r["not_json"] == 1 and r["bad_version"] == 1 and r["foreign"] == 1, "garbage counted by reason")
check(anim["notes_started"] > 10, "violin notes played")
check(0.8 < trk["realtime_factor"] < 1.2, "tracker ran at the live pace")
# Real time and offline run the same causal code: the same estimates.
a = [row[:5] for row in csv.reader(open(f"{w}/offline.csv"))]
b = [row[:5] for row in csv.reader(open(f"{w}/realtime.csv"))]
check(a == b, "realtime trace equals offline trace")
# Positions advance and follow the truth.
truth = list(csv.DictReader(open(f"{w}/live.truth.csv")))
tl = [float(x["live_s"]) for x in truth]; tr = [float(x["reference_s"]) for x in truth]
def interp(xs, ys, v):
    i = min(max(bisect.bisect_right(xs, v), 1), len(xs) - 1)
    t = (v - xs[i-1]) / (xs[i] - xs[i-1]) if xs[i] > xs[i-1] else 0
    return ys[i-1] + t * (ys[i] - ys[i-1])
rows = [x for x in csv.DictReader(open(f"{w}/realtime.csv")) if x["state"] != "waiting"]
errs = sorted(abs(interp(tr, tl, float(x["reference_s"])) - float(x["live_s"])) for x in rows
              if 0.2 < interp(tl, tr, float(x["live_s"])) < tr[-1] - 0.5)
# Measured 6 ms (2026-12-21, this 2-core machine); the bound leaves 4x for a loaded machine.
check(len(errs) > 100 and errs[len(errs)//2] < 0.025, f"median tracking error {1000*errs[len(errs)//2]:.0f} ms < 25 ms")
refs = [float(x["reference_s"]) for x in rows]
check(refs[-1] > 0.8 * tr[-1], "position reaches the end of the piece")
# The violin recording: on the live timeline, not silent, silent before the music starts.
with wave.open(f"{w}/violin.wav") as f:
    rate, n, ch = f.getframerate(), f.getnframes(), f.getnchannels()
    data = struct.unpack(f"<{n*ch}h", f.readframes(n))
def rms(a, b):
    seg = data[int(a*rate)*ch:int(b*rate)*ch]
    return math.sqrt(sum(s*s for s in seg) / max(1, len(seg))) / 32768
check(ch == 2 and n / rate > tl[-1] * 0.9, f"violin.wav covers the performance ({n/rate:.1f} s)")
check(rms(0, 0.9) < 1e-4, "silence during the lead-in")
check(rms(2, tl[-1] - 1) > 1e-3, "the violin sounds during the piece")
check(anim["sounding_at_end"] == 0, "no note hangs at the end")
# The duet recording: the live piano on the left, sample-aligned with the file the tracker
# played; the violin on the right, the same as violin.wav.
with wave.open(f"{w}/duet.wav") as f:
    dn, dch = f.getnframes(), f.getnchannels()
    duet = struct.unpack(f"<{dn*dch}h", f.readframes(dn))
with wave.open(f"{w}/live.wav") as f:
    ln, lch, lrate = f.getnframes(), f.getnchannels(), f.getframerate()
    live = struct.unpack(f"<{ln*lch}h", f.readframes(ln))
check(dch == 2 and abs(dn - n) <= 1, "duet.wav: two channels, as long as violin.wav")
if lrate == rate:
    seg = range(int(2.0 * rate), int(2.0 * rate) + 4000)
    diff = max(abs(duet[2*i] - sum(live[i*lch:(i+1)*lch]) / lch) for i in seg)
    check(diff < 600, f"the piano channel is the live file, sample for sample (max diff {diff:.0f})")
check(all(duet[2*i+1] == (data[2*i] + data[2*i+1]) // 2 or abs(duet[2*i+1] - (data[2*i] + data[2*i+1]) / 2) <= 1
          for i in range(int(2.5*rate), int(2.5*rate) + 2000)), "the violin channel is the violin")
PY
# When the violin's notes sounded, against the live take's known timing. Measured (2026-12-21,
# the follower's 0.25 s correction): median 7 ms, 100% within 50 ms (16 ms and 92% with 0.5 s). The bounds leave about 2x
# for a loaded machine (the figures themselves: scripts/bench loopback).
"$BIN/duet" eval onsets --notes "$WORK/notes.csv" --truth "$WORK/live.truth.csv" --midi "$WORK/score.mid" \
  --plot "$WORK/onsets.png" > "$WORK/onsets.json"
"$BIN/duet" eval tracking --record "$WORK/duet.wav" --bundle "$WORK/bundle" --soundfont fluid \
  --plot "$WORK/latency.png" --csv "$WORK/latency.csv" > "$WORK/paper.json" 2>/dev/null
[ -s "$WORK/onsets.png" ] && [ -s "$WORK/latency.png" ] || fail "eval drew no PNG"
python3 - "$WORK" <<'PY'
import json, sys
w = sys.argv[1]
o = json.load(open(f"{w}/onsets.json")); p = json.load(open(f"{w}/paper.json"))
print("onsets:", o); print("paper:", p)
assert o["scored"] >= 20 and o["missing"] <= 2, o
assert o["median_abs_ms"] < 35 and o["within_50ms_pct"] > 75, o
# No constant lag: a tempo that lags the positions used to leave every note ~29 ms late (issue
# 14); 13 ms with the learnt rate bias, 7 ms with the faster correction (the first notes, while
# the tracker locks on and its tempo still lags this steep accelerando).
assert abs(o["signed_median_ms"]) < 25, o
assert p["violin_onsets"] >= 20 and p["median_abs_latency_ms"] < 35, p
print("ok: violin onsets on time (note log and the paper's assessment of the recording)")
PY
# 20% packet loss through the relay: the violin still plays every note, on time.
"$BIN/duet-animator" --bundle "$WORK/bundle" --listen 127.0.0.1:0 --port-file "$WORK/port3" \
  --notes "$WORK/notes3.csv" --idle-exit 1.5 --quiet > "$WORK/animator3.json" &
APID=$!
PIDS+=($APID)
for _ in $(seq 50); do [ -s "$WORK/port3" ] && break; sleep 0.1; done
"$BIN/duet" relay --forward "127.0.0.1:$(cat "$WORK/port3")" --port-file "$WORK/relay.port" --loss 0.2 --seed 9 \
  --idle-exit 1.0 > "$WORK/relay.json" &
RPID=$!
PIDS+=($RPID)
for _ in $(seq 50); do [ -s "$WORK/relay.port" ] && break; sleep 0.1; done
"$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --realtime \
  --send 127.0.0.1:$(cat "$WORK/relay.port") --quiet > /dev/null
wait $RPID || fail "relay failed"
wait $APID || fail "animator behind the relay failed"
"$BIN/duet" eval onsets --notes "$WORK/notes3.csv" --truth "$WORK/live.truth.csv" --midi "$WORK/score.mid" > "$WORK/onsets3.json"
python3 - "$WORK" <<'PY'
import json, sys
w = sys.argv[1]
r = json.load(open(f"{w}/relay.json")); o = json.load(open(f"{w}/onsets3.json")); a = json.load(open(f"{w}/animator3.json"))
print("relay:", r, "onsets:", o)
assert 0.1 < r["dropped"] / r["received"] < 0.3, r
assert a["lost_by_seq_gap"] > 0.1 * r["received"], a
assert o["missing"] <= 2 and o["median_abs_ms"] < 60, o
print("ok: 20% loss: every note plays, on time")
PY
# SIGTERM stops the animator cleanly: exit 0, the file closed, one JSON line of counters.
"$BIN/duet-animator" --bundle "$WORK/bundle" --listen 127.0.0.1:0 --port-file "$WORK/port2" \
  --audio-out "$WORK/violin2.wav" --quiet > "$WORK/animator2.json" &
APID=$!
PIDS+=($APID)
for _ in $(seq 50); do [ -s "$WORK/port2" ] && break; sleep 0.1; done
"$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --realtime --lead-in 0 \
  --send 127.0.0.1:$(cat "$WORK/port2") --trace "$WORK/trace2.csv" --quiet > /dev/null &
TPID=$!
PIDS+=($TPID)
# Stopped in the middle of the music: once the tracker has sent 4 s of packets (its trace rows).
for _ in $(seq 200); do [ "$(wc -l < "$WORK/trace2.csv" 2>/dev/null || echo 0)" -gt 200 ] && break; sleep 0.1; done
kill -TERM $TPID $APID
wait $APID || fail "animator did not exit 0 on SIGTERM"
python3 -c "import json,sys; c=json.load(open('$WORK/animator2.json')); assert c['accepted']>100, c; print('ok: SIGTERM counters', c['accepted'])"
python3 -c "import wave; f=wave.open('$WORK/violin2.wav'); assert f.getnframes()>44100*3; print('ok: violin2.wav closed and readable')"
echo "loopback passed"
