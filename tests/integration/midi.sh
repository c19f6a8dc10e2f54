#!/usr/bin/env bash
# MIDI input: the symbolic tracker followed through duet-tracker, from a performance MIDI file
# (offline) and live from a JACK MIDI port (a JACK server with the dummy driver; `duet play
# --midi` plays the performance into duet-tracker:midi_in). The bundle is the score alone (no
# rehearsal). The performance is the render's: its exact timing is the truth.
source "$(dirname "$0")/lib.sh" "$@"
command -v jackd >/dev/null || fail "jackd is not installed (scripts/deps installs jackd2)"
"$BIN/duet" excerpt --midi "$SRC/pieces/kreutzer-presto/score.mid" --out "$WORK/score.mid" --from-bar 1 --to-bar 25 2>/dev/null
printf 'beat,ratio\n0,0.85\n48,1.05\n96,0.9\n' > "$WORK/live.tempo.csv"
"$BIN/duet" render --midi "$WORK/score.mid" --tracks piano --soundfont timgm --tempo-curve "$WORK/live.tempo.csv" \
  --lead-in 1 --out "$WORK/live.wav" --truth "$WORK/live.truth.csv" --midi-out "$WORK/live.mid" 2>/dev/null
"$BIN/duet" prepare --midi "$WORK/score.mid" --out "$WORK/bundle" >/dev/null 2>&1
T="$BIN/duet-tracker"

# Bad input, each with a clear message (no JACK server yet).
export JACK_DEFAULT_SERVER="duet-test-$$"
expect_exit 1 "no JACK server" -- "$T" --bundle "$WORK/bundle" --midi-in system:midi_capture_1 --duration 1
expect_exit 1 "no JACK server" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --listen 127.0.0.1:0 --midi-out - --idle-exit 1
expect_exit 1 "missing.mid" -- "$T" --bundle "$WORK/bundle" --midi-file "$WORK/missing.mid" --offline
expect_exit 2 "--midi-channel" -- "$T" --bundle "$WORK/bundle" --midi-file "$WORK/live.mid" --midi-channel 17
expect_exit 2 "exclude" -- "$T" --bundle "$WORK/bundle" --midi-file "$WORK/live.mid" --input "$WORK/live.wav"
expect_exit 2 "--midi-channel is for" -- "$T" --bundle "$WORK/bundle" --input "$WORK/live.wav" --midi-channel 2 --offline
expect_exit 1 "no notes to follow on channel 16" -- "$T" --bundle "$WORK/bundle" --midi-file "$WORK/live.mid" --midi-channel 16 --offline
expect_exit 2 "--offline is for" -- "$T" --bundle "$WORK/bundle" --midi-in - --offline
printf 'MThd\0\0\0\6\0\1\0\1\1\340MTrk\0\0\0\50junk' > "$WORK/corrupt.mid"
expect_exit 1 "corrupt.mid" -- "$T" --bundle "$WORK/bundle" --midi-file "$WORK/corrupt.mid" --offline

# Offline from the file: held to the truth at every frame from the first note on.
"$T" --bundle "$WORK/bundle" --midi-file "$WORK/live.mid" --offline --trace "$WORK/offline.csv" --quiet > "$WORK/offline.json"
check() {  # check TRACE SUMMARY LABEL SHIFT(auto|0)
  python3 - "$WORK" "$@" <<'PY'
import csv, json, sys, bisect, statistics
w, trace, summary, label, shift = sys.argv[1:6]
s = json.load(open(summary))
truth = list(csv.DictReader(open(f"{w}/live.truth.csv")))
tl = [float(r["live_s"]) for r in truth]; tr = [float(r["reference_s"]) for r in truth]
rows = [r for r in csv.DictReader(open(trace))]
def live_of(ref):
    i = min(max(bisect.bisect_left(tr, ref), 1), len(tr) - 1)
    a, b = tr[i - 1], tr[i]
    return tl[i - 1] + (0 if b == a else (ref - a) / (b - a) * (tl[i] - tl[i - 1]))
def ref_of(live):
    i = min(max(bisect.bisect_left(tl, live), 1), len(tl) - 1)
    a, b = tl[i - 1], tl[i]
    return tr[i - 1] + (0 if b == a else (live - a) / (b - a) * (tr[i] - tr[i - 1]))
end_ref = tr[-1] - 2.5
tracked = [r for r in rows if r["state"] == "tracking" and 0.5 < float(r["reference_s"]) < end_ref]
assert len(tracked) > 500, f"{label}: only {len(tracked)} frames tracked"
# The live run's clock starts when the tracker did, the music when `duet play` did: one constant
# (the median of the frames' offsets) places the trace on the file's timeline.
off = statistics.median(float(r["live_s"]) - live_of(float(r["reference_s"])) for r in tracked) if shift == "auto" else 0.0
err = [abs(float(r["reference_s"]) - ref_of(float(r["live_s"]) - off)) for r in tracked]
err.sort()
med, w100 = err[len(err) // 2], sum(e <= 0.1 for e in err) / len(err)
print(f"ok: {label}: {len(err)} frames, median {1e3*med:.1f} ms, {100*w100:.1f}% within 100 ms"
      f" (offset {off:.3f} s, {s['realtime_factor']:.0f}x real time)")
assert med < 0.02, f"{label}: median error {med:.3f} s"
assert w100 >= 0.95, f"{label}: only {100*w100:.1f}% within 100 ms"
assert s["final_state"] == "tracking", s
PY
}
check "$WORK/offline.csv" "$WORK/offline.json" "offline from the file" 0
python3 - "$WORK" <<'PY'
import json, sys
s = json.load(open(f"{sys.argv[1]}/offline.json"))
assert s["midi"]["notes"] > 200 and s["midi"]["events"] > 100, s
print("ok: the summary counts", s["midi"]["notes"], "notes against", s["midi"]["events"], "events")
PY

# Live through JACK: the same performance played into the tracker's port.
jackd -n "$JACK_DEFAULT_SERVER" -r -d dummy -r 48000 -p 256 > "$WORK/jackd.log" 2>&1 &
JPID=$!
PIDS+=($JPID)
for _ in $(seq 50); do jack_lsp > /dev/null 2>&1 && break; sleep 0.1; done
jack_lsp > /dev/null 2>&1 || fail "the JACK server did not start: $(cat "$WORK/jackd.log")"
expect_exit 1 "cannot connect 'no-such:port'" -- "$T" --bundle "$WORK/bundle" --midi-in no-such:port --duration 1
DUR=$(python3 -c "import csv; r=list(csv.DictReader(open('$WORK/live.truth.csv'))); print(float(r[-1]['live_s']) + 3)")
"$T" --bundle "$WORK/bundle" --midi-in - --duration "$DUR" --trace "$WORK/jack.csv" --quiet > "$WORK/jack.json" &
TPID=$!
PIDS+=($TPID)
for _ in $(seq 50); do grep -q "duet-tracker:midi_in" <<<"$(jack_lsp 2>/dev/null)" && break; sleep 0.1; done
grep -q "duet-tracker:midi_in" <<<"$(jack_lsp 2>/dev/null)" || fail "duet-tracker made no MIDI port"
"$BIN/duet" play --midi "$WORK/live.mid" --connect duet-tracker:midi_in 2> "$WORK/play.log" || fail "duet play --midi failed: $(cat "$WORK/play.log")"
wait $TPID || fail "duet-tracker --midi-in failed"
# A loaded machine (the tests run side by side) can make the JACK dummy driver skip cycles: a
# few events then leave late. More than 1% is a fault of ours.
late=$(sed -n 's/.*(\([0-9]*\) late).*/\1/p' "$WORK/play.log")
[ -n "$late" ] && [ "$late" -le 5 ] || fail "the player sent events late: $(cat "$WORK/play.log")"
check "$WORK/jack.csv" "$WORK/jack.json" "live from JACK" auto
python3 - "$WORK" <<'PY'
import json, sys
w = sys.argv[1]
s, o = json.load(open(f"{w}/jack.json")), json.load(open(f"{w}/offline.json"))
m = s["midi"]
assert m["dropped"] == 0 and not m["input_lost"], m
assert m["notes"] == o["midi"]["notes"], f"{m['notes']} notes arrived, the file has {o['midi']['notes']}"
assert m["received"] >= 2 * m["notes"], m  # note-ons, note-offs and the rest
print("ok: every note arrived through JACK:", m)
PY

# MIDI out: the animator plays the violin part followed from the MIDI tracker's packets as
# JACK MIDI too (frame-accurate, output.midiLatencyMs ahead), recorded by jack_midi_dump. Every
# violin note the audio path sounded is sent once, its note-on at the audio path's time less the
# declared latency (one constant for the clocks' origins), each note-on paired with a note-off.
printf '{"animator": {"output": {"midiLatencyMs": 15}}}' > "$WORK/animator-config.json"
jack_midi_dump -a > "$WORK/dump.txt" 2>/dev/null &
DPID=$!
PIDS+=($DPID)
for _ in $(seq 50); do grep -q "midi-monitor:input" <<<"$(jack_lsp 2>/dev/null)" && break; sleep 0.1; done
"$BIN/duet-animator" --bundle "$WORK/bundle" --listen 127.0.0.1:0 --port-file "$WORK/port" --config "$WORK/animator-config.json" \
  --midi-out midi-monitor:input --notes "$WORK/notes.csv" --idle-exit 1.0 --quiet > "$WORK/animator.json" &
APID=$!
PIDS+=($APID)
for _ in $(seq 100); do [ -s "$WORK/port" ] && break; sleep 0.05; done
[ -s "$WORK/port" ] || fail "the animator did not start"
"$T" --bundle "$WORK/bundle" --midi-file "$WORK/live.mid" --realtime --send "127.0.0.1:$(cat "$WORK/port")" --quiet > /dev/null
wait $APID || fail "duet-animator --midi-out failed"
sleep 0.3
kill $DPID 2>/dev/null || true
python3 - "$WORK" <<'PY'
import csv, json, sys, statistics
w = sys.argv[1]
a = json.load(open(f"{w}/animator.json"))
m = a["midi_out"]
assert m["dropped"] == 0 and m["tap_dropped"] == 0 and not m["server_lost"], m
assert m["sounding_at_end"] == 0 or m["released"] >= m["sounding_at_end"], m
audio = [r for r in csv.DictReader(open(f"{w}/notes.csv"))]
assert len(audio) > 20, f"only {len(audio)} violin notes sounded"
ons, offs = [], {}
sounding = {}
for line in open(f"{w}/dump.txt"):
    parts = line.split(":", 1)
    if len(parts) < 2: continue
    frame = int(parts[0]); b = [int(x, 16) for x in parts[1].split()[:3] if len(x) == 2]
    if len(b) < 3: continue
    kind, key = b[0] & 0xF0, (b[0] & 0x0F, b[1])
    if kind == 0x90 and b[2] > 0:
        ons.append((frame / 48000.0, b[1])); sounding[key] = sounding.get(key, 0) + 1
    elif kind in (0x80, 0x90):
        assert sounding.get(key, 0) > 0, f"a note-off without its note-on: {line.strip()}"
        sounding[key] -= 1
assert all(v == 0 for v in sounding.values()), f"notes left sounding: {sounding}"
assert len(ons) == len(audio), f"{len(ons)} MIDI note-ons for {len(audio)} notes the audio path sounded"
# The notes of a chord leave at one frame in any order: compare chord by chord (1 ms apart).
def chords(seq):
    out, group, last = [], [], None
    for t, k in seq:
        if last is not None and t - last > 0.001: out.append(sorted(group)); group = []
        group.append(k); last = t
    return out + [sorted(group)]
assert chords(ons) == chords([(float(r["live_s"]), int(r["key"])) for r in audio]), "the MIDI notes are not the audio path's"
ons = sorted(ons)
audio = sorted(audio, key=lambda r: (float(r["live_s"]), int(r["key"])))
d = [t - (float(r["live_s"]) - 0.015) for (t, _), r in zip(ons, audio)]
c = statistics.median(d)
res = sorted(abs(x - c) for x in d)
off = [x for x in res if x > 0.002]
disturbed = m["late"] + m["xruns"]
if disturbed == 0:
    # An undisturbed server: every note within 2 ms of the audio path's.
    assert not off, f"{len(off)} MIDI notes off the audio path's by up to {1e3*res[-1]:.2f} ms, with no xrun or late cycle"
else:
    # A cycle the loaded machine skipped (an xrun) steps the JACK frame clock against the wall
    # clock, and JACK's clock filter then settles back over seconds: the notes after it move
    # together. What is checked then is the spacing: each interval between two notes within 2 ms
    # of the audio path's, except one per xrun or late cycle counted.
    gaps = [abs(y - x) for x, y in zip(d, d[1:])]
    bad = [g for g in gaps if g > 0.002]
    assert len(bad) <= disturbed, \
        f"{len(bad)} intervals between MIDI notes off the audio path's by up to {1e3*max(bad):.2f} ms, " \
        f"more than the {m['late']} late cycles and {m['xruns']} xruns explain"
how = (f"each within 2 ms of the audio path's (median {1e3*res[len(res)//2]:.3f} ms, worst {1e3*res[-1]:.2f} ms)"
       if disturbed == 0 else
       f"{len(gaps) - len(bad)} of {len(gaps)} intervals within 2 ms of the audio path's; the clock stepped "
       f"by up to {1e3*res[-1]:.2f} ms over {m['xruns']} xruns, {m['late']} late")
print(f"ok: {len(ons)} violin notes as MIDI, each once, paired, none hanging; {how}")
PY

# The server goes away under a running tracker: it says so and ends, nothing hangs.
"$T" --bundle "$WORK/bundle" --midi-in - --quiet > "$WORK/lost.json" 2> "$WORK/lost.err" &
TPID=$!
for _ in $(seq 50); do grep -q "duet-tracker:midi_in" <<<"$(jack_lsp 2>/dev/null)" && break; sleep 0.1; done
kill $JPID
for _ in $(seq 50); do kill -0 $TPID 2>/dev/null || break; sleep 0.1; done
kill -0 $TPID 2>/dev/null && { kill $TPID; fail "the tracker did not end when the JACK server went away"; }
rc=0; wait $TPID || rc=$?
[ "$rc" = 1 ] || fail "the tracker exited $rc when its input went away (expected 1): $(cat "$WORK/lost.err")"
grep -q "JACK server shut down" "$WORK/lost.err" || fail "no message about the lost input: $(cat "$WORK/lost.err")"
python3 -c "import json; s=json.load(open('$WORK/lost.json')); assert s['midi']['input_lost'], s"
pass "the JACK server went away: the tracker said so, printed its summary and exited 1"
