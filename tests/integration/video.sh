#!/usr/bin/env bash
# The concert as a video, offline from a trace, under Xvfb with Mesa's software OpenGL: the MP4
# has the trace's duration, H.264 video and AAC audio, the figure moves, and bad input is named.
source "$(dirname "$0")/lib.sh" "$@"
command -v xvfb-run >/dev/null || fail "xvfb-run is not installed (scripts/deps test installs xvfb)"
make_piece
"$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --offline --trace "$WORK/trace.csv" --quiet >/dev/null
# A fixed camera here, so that what moves between frames is the player (the directed camera's
# contact sheet is below).
echo '{"animator": {"stage": {"camera": "fixed"}}}' > "$WORK/fixed.json"
xvfb-run -a -s "-screen 0 640x480x24 -noreset" "$BIN/duet-animator" --bundle "$WORK/bundle" --from-trace "$WORK/trace.csv" --record-piano "$WORK/live.wav" \
  --config "$WORK/fixed.json" \
  --video-out "$WORK/concert.mp4" --video-size 320x180 --soundfont fluid --motion-out "$WORK/shown.csv" \
  --notes "$WORK/vnotes.csv" \
  2>/dev/null > "$WORK/video.json" \
  || fail "duet-animator --from-trace failed"
python3 - "$WORK" <<'PY'
import json, subprocess, sys, csv
w = sys.argv[1]
r = json.load(open(f"{w}/video.json"))
print("video:", r)
assert r["muxed"] and r["frames"] > 100 and r["violin_notes"] > 10, r
probe = subprocess.run(["ffprobe", "-v", "error", "-show_entries", "stream=codec_name,width,height:format=duration",
                        "-of", "json", f"{w}/concert.mp4"], capture_output=True, text=True, check=True)
info = json.loads(probe.stdout)
codecs = sorted(s["codec_name"] for s in info["streams"])
assert codecs == ["aac", "h264"], codecs
video = [s for s in info["streams"] if s["codec_name"] == "h264"][0]
assert (video["width"], video["height"]) == (320, 180), video
trace_end = float(list(csv.DictReader(open(f"{w}/trace.csv")))[-1]["live_s"])
duration = float(info["format"]["duration"])
assert abs(duration - (trace_end + 1.5)) < 0.3, (duration, trace_end)
# The figure moves: frames a second apart differ (raw RGB through ffmpeg).
def frame(t):
    out = subprocess.run(["ffmpeg", "-v", "error", "-ss", str(t), "-i", f"{w}/concert.mp4", "-frames:v", "1",
                          "-f", "rawvideo", "-pix_fmt", "rgb24", "-"], capture_output=True, check=True).stdout
    assert len(out) == 320 * 180 * 3, len(out)
    return out
a, b = frame(4.0), frame(5.0)
changed = sum(1 for i in range(0, len(a), 3) if abs(a[i] - b[i]) + abs(a[i+1] - b[i+1]) + abs(a[i+2] - b[i+2]) > 30)
assert changed > 100, changed
print(f"ok: {duration:.1f} s of H.264 + AAC at 320x180, {changed} pixels move between 4 s and 5 s")
# The bow hand follows the violin notes: the stroke turns (the right wrist's x changes direction)
# within 3 frames (100 ms) of most violin notes as they sound in the video's own audio.
shown = list(csv.DictReader(open(f"{w}/shown.csv")))
ts = [float(r["time_s"]) for r in shown]; xs = [float(r["r_wrist_x"]) for r in shown]
turns, last = [], 0  # a turn: the wrist moves again, the other way (a held bow in between is no move)
for i in range(1, len(xs)):
    d = xs[i] - xs[i-1]
    if abs(d) < 1e-4: continue
    s = 1 if d > 0 else -1
    if last and s != last: turns.append(ts[i-1])
    last = s
onsets = []  # one per stroke: a chord's notes sound together
for r in csv.DictReader(open(f"{w}/vnotes.csv")):
    if not onsets or float(r["live_s"]) - onsets[-1] > 0.01: onsets.append(float(r["live_s"]))
onsets = onsets[1:]  # the first stroke starts from rest: no turn
assert len(onsets) >= 10 and len(turns) >= 10, (len(onsets), len(turns))
hit = sum(1 for o in onsets if any(abs(o - t) <= 0.1 for t in turns))
print(f"ok: the bow turns with {hit} of {len(onsets)} violin notes (±100 ms), {len(turns)} turns in all")
assert hit >= 0.8 * len(onsets), (hit, len(onsets))
PY
# The directed camera (the default): a contact sheet of the concert, a frame every 2 s, kept as
# a test artefact (build/test-artefacts/concert-contact-sheet.png); the framings change.
xvfb-run -a -s "-screen 0 640x480x24 -noreset" "$BIN/duet-animator" --bundle "$WORK/bundle" --from-trace "$WORK/trace.csv" \
  --video-out "$WORK/directed.mp4" --video-size 320x180 --soundfont fluid > /dev/null 2>&1 || fail "the directed concert video failed"
ART="$BIN/../test-artefacts"
mkdir -p "$ART"
ffmpeg -v error -y -i "$WORK/directed.mp4" -vf "fps=1/2,tile=4x2" -frames:v 1 "$ART/concert-contact-sheet.png" \
  || fail "no contact sheet"
python3 - "$WORK" <<'PY'
import subprocess, sys
w = sys.argv[1]
def frame(path, t):
    return subprocess.run(["ffmpeg", "-v", "error", "-ss", str(t), "-i", path, "-frames:v", "1", "-f", "rawvideo",
                           "-pix_fmt", "rgb24", "-"], capture_output=True, check=True).stdout
def differ(a, b):
    return sum(1 for i in range(0, len(a), 3) if abs(a[i] - b[i]) + abs(a[i+1] - b[i+1]) + abs(a[i+2] - b[i+2]) > 30) / (len(a) / 3)
# The fixed and the directed camera frame the same instant differently once the director has
# cut away from the opening shot; a framing is not the fixed one at every instant.
shares = [differ(frame(f"{w}/concert.mp4", t), frame(f"{w}/directed.mp4", t)) for t in (1.0, 6.0, 12.0)]
print("directed vs fixed, share of pixels differing at 1, 6, 12 s:", [round(s, 3) for s in shares])
assert max(shares) > 0.3, shares
PY
pass "the directed camera: a contact sheet in test-artefacts, framings that change"
expect_exit 2 "--video-out requires --from-trace" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --video-out "$WORK/x.mp4"
expect_exit 2 "--video-size '321x180' must be WxH with even sides" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --from-trace "$WORK/trace.csv" --video-out "$WORK/x.mp4" --video-size 321x180
expect_exit 1 "live.truth.csv: no column 'tempo' (make it with duet-tracker --trace)" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --from-trace "$WORK/live.truth.csv" --video-out "$WORK/x.mp4"
env -u DISPLAY "$BIN/duet" avatar --png "$WORK/x.png" > /dev/null 2> "$WORK/nodisplay.err" && fail "rendering without a display succeeded"
grep -q "no display for OpenGL" "$WORK/nodisplay.err" || fail "no clear message without a display: $(cat "$WORK/nodisplay.err")"
pass "without a display: a clear message"
DISPLAY= expect_exit 1 "no display for OpenGL" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --listen 127.0.0.1:0 --window
# The stage window, live: the animator follows the tracker and draws every frame.
xvfb-run -a -s "-screen 0 1280x720x24 -noreset" bash -c '
  "$0/duet-animator" --bundle "$1/bundle" --listen 127.0.0.1:0 --port-file "$1/wport" --window --window-size 640x360 \
    --idle-exit 1.0 --quiet > "$1/window.json" &
  APID=$!
  for _ in $(seq 100); do [ -s "$1/wport" ] && break; sleep 0.1; done
  "$0/duet-tracker" --bundle "$1/bundle" --input "$1/live.wav" --realtime --send "127.0.0.1:$(cat "$1/wport")" --quiet > /dev/null
  wait $APID' "$BIN" "$WORK" || fail "duet-animator --window failed"
python3 - "$WORK" <<'PY'
import json, sys, wave
w = sys.argv[1]
a = json.load(open(f"{w}/window.json"))
f = wave.open(f"{w}/live.wav"); dur = f.getnframes() / f.getframerate()
print("window:", a.get("stage_frames"), "frames over", round(dur, 1), "s")
# How fast software OpenGL draws is this machine's figure; that the window never stalled is the
# program's (the longest gap between two frames once the music began).
print(f"window: {a['stage_frames'] / dur:.0f} frames a second, longest gap {a['stage_longest_gap_ms']:.0f} ms")
assert a["stage_frames"] > 0 and a["stage_longest_gap_ms"] < 500, a
assert a["notes_started"] > 10 and a["sounding_at_end"] == 0, a
print("ok: the stage window followed the duet")
PY
echo "video test passed"
