#!/usr/bin/env bash
# A flood of 100,000 hostile datagrams a second on the animator's port while it plays a duet
# with the stage window open: random bytes, foreign JSON, another version, oversized, truncated,
# non-finite and out-of-range packets, replays of the tracker's own packets, and well-formed
# packets of a stranger's session (elsewhere in the piece) while the real stream plays. The violin
# must keep time, the audio thread and the window must not stall, memory must stay flat, and
# every rejection must be counted under its reason.
source "$(dirname "$0")/lib.sh" "$@"
make_piece

xvfb-run -a -s "-screen 0 640x480x24 -noreset" "$BIN/duet-animator" --bundle "$WORK/bundle" \
  --listen 127.0.0.1:0 --port-file "$WORK/port" --window --window-size 320x180 --soundfont fluid \
  --notes "$WORK/notes.csv" --idle-exit 1.5 --quiet > "$WORK/animator.json" &
XPID=$!
PIDS+=($XPID)
for _ in $(seq 100); do [ -s "$WORK/port" ] && break; sleep 0.1; done
[ -s "$WORK/port" ] || fail "animator did not start listening"
PORT=$(cat "$WORK/port")
APID=$(pgrep -n -f "duet-animator --bundle $WORK/bundle") || fail "no animator process"

"$BIN/duet_flood" --to 127.0.0.1:$PORT --rate 100000 --seconds 22 --capture-port-file "$WORK/capture" \
  --ready-file "$WORK/flooding" > "$WORK/flood.json" &
FPID=$!
PIDS+=($FPID)
# The flood is on (its first 100 000 datagrams are out) before the music starts.
for _ in $(seq 100); do [ -s "$WORK/capture" ] && [ -s "$WORK/flooding" ] && break; sleep 0.1; done
[ -s "$WORK/flooding" ] || fail "the flooder did not start"
# The animator's anonymous resident memory (heap, stacks: what a leak grows; file-backed pages
# such as Mesa's libLLVM are the kernel's to evict and fault back, so VmRSS is not a leak
# measure), twice a second while the music plays.
( while kill -0 "$APID" 2>/dev/null && [ ! -e "$WORK/music-done" ]; do
    awk '/RssAnon/ {print $2}' "/proc/$APID/status" 2>/dev/null || true
    sleep 0.5
  done ) > "$WORK/rss.txt" &
RSSPID=$!
PIDS+=($RSSPID)
"$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --realtime \
  --send 127.0.0.1:$PORT --send 127.0.0.1:"$(cat "$WORK/capture")" --quiet > "$WORK/tracker.json"
touch "$WORK/music-done"
wait $RSSPID || true
wait $XPID || fail "animator exited with an error under the flood"
wait $FPID || fail "flooder failed"
"$BIN/duet" eval onsets --notes "$WORK/notes.csv" --truth "$WORK/live.truth.csv" --midi "$WORK/score.mid" > "$WORK/onsets.json"

python3 - "$WORK" <<'PY'
import json, sys
w = sys.argv[1]
a = json.load(open(f"{w}/animator.json")); f = json.load(open(f"{w}/flood.json"))
t = json.load(open(f"{w}/tracker.json")); o = json.load(open(f"{w}/onsets.json"))
rss = [int(x) / 1024 for x in open(f"{w}/rss.txt").read().split()]
print("flood:", f); print("animator:", a); print("onsets:", o)
def check(cond, what):
    if not cond: sys.exit(f"FAIL: {what}")
    print("ok:", what)
# How hard it flooded is a figure (datagrams a second) of this machine, not a pass mark; the
# checks below are counts and ratios within this run.
print(f"the flood ran at {f['rate']:.0f} datagrams/s")
check(f["sent"] > 500000, f"{f['sent']} hostile datagrams sent")
r = a["rejected_by_reason"]
for reason in ("not_json", "foreign", "bad_version", "oversized", "out_of_range"):
    check(r[reason] > 1000, f"{reason}: {r[reason]} counted")
check(a["stale"] > 100 and f["replay"] > 100, f"replayed packets refused as stale ({a['stale']} of {f['replay']})")
check(f["stranger"] > 20, f"{f['stranger']} well-formed packets of a stranger's session sent while the real stream was live")
check(a["session_changes"] == 0, "no stranger's packet took over")
check(a["received"] > 0.5 * f["sent"], f"the animator read {a['received']} of {f['sent']} datagrams")
check(a["accepted"] > 0.9 * t["packets_sent"], f"{a['accepted']} of {t['packets_sent']} real packets followed")
check(o["missing"] <= 2 and o["median_abs_ms"] < 60, f"the violin kept time (median {o['median_abs_ms']:.0f} ms, {o['missing']} missing)")
late = a["paced_late"] / max(1, a["paced_buffers"])
print(f"audio buffers late: {a['paced_late']} of {a['paced_buffers']} ({100 * late:.1f}%)")
# The paced thread stands in for a device on this 2-core machine, beside software OpenGL, Xvfb and
# the flooder: measured 0.0-7.7% of its buffers late over six runs (2026-12-21), by the machine's
# load more than by the flood. The bound catches a thread that stalls, not the machine's noise;
# the callbacks' real-time safety is tests/rt's.
check(late < 0.10, f"the audio thread kept pace ({a['paced_late']} of {a['paced_buffers']} buffers late)")
seconds = a["paced_buffers"] * 0.005
print(f"the stage window drew {a['stage_frames'] / seconds:.0f} frames a second")
check(a["stage_longest_gap_ms"] < 500, f"the stage window never stalled (longest gap between frames {a['stage_longest_gap_ms']:.0f} ms)")
# After a warm-up of a quarter of the music (first notes, first frames), the heap must not grow:
# the last third's peak against the median of the samples before it.
steady = rss[len(rss) // 4:]
head, tail = steady[:len(steady) * 2 // 3], steady[len(steady) * 2 // 3:]
growth = max(tail) - sorted(head)[len(head) // 2] if head and tail else float("inf")
check(len(steady) > 12 and growth < 8,
      f"memory flat under the flood (anonymous {min(steady):.1f}-{max(steady):.1f} MiB, growth {growth:+.1f} MiB)")
PY
echo "flood passed"
