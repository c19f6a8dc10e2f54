#!/usr/bin/env bash
# One session file runs the loopback duet with no other flag; --dump-session writes what reads
# back the same; flags override the file; a bad key names its dotted path.
source "$(dirname "$0")/lib.sh" "$@"
make_piece

PORT=$(python3 -c 'import socket; s=socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
mkdir -p "$WORK/show"
cat > "$WORK/show/concert.json" <<JSON
{"session": 1,
 "bundle": "../bundle",
 "tracker": {"input": "../live.wav", "send": ["127.0.0.1:$PORT"], "trace": "trace.csv"},
 "animator": {"listen": "127.0.0.1:$PORT", "portFile": "port", "audioOut": "violin.wav", "notes": "notes.csv",
              "idleExit": 1.0, "soundfont": "fluid"}}
JSON
"$BIN/duet-animator" --session "$WORK/show/concert.json" --quiet > "$WORK/animator.json" &
APID=$!
PIDS+=($APID)
for _ in $(seq 100); do [ -s "$WORK/show/port" ] && break; sleep 0.1; done
[ "$(cat "$WORK/show/port" 2>/dev/null)" = "$PORT" ] || fail "the animator did not listen where the session file says"
"$BIN/duet-tracker" --session "$WORK/show/concert.json" --quiet > "$WORK/tracker.json"
wait $APID || fail "the animator exited with an error"
python3 - "$WORK" <<'PY'
import json, sys, os
w = sys.argv[1]
a = json.load(open(f"{w}/animator.json")); t = json.load(open(f"{w}/tracker.json"))
assert t["packets_sent"] == t["frames"] > 400, t
assert a["accepted"] == t["packets_sent"] - a["lost_by_seq_gap"] and a["accepted"] > 400, (a, t)
assert a["notes_started"] > 10 and a["notes_logged"] == a["notes_started"], a
assert os.path.getsize(f"{w}/show/violin.wav") > 44100 * 4 * 5, "violin.wav"
assert sum(1 for _ in open(f"{w}/show/trace.csv")) == t["frames"] + 1, "trace rows"
print("ok: the session file ran the loopback duet:", t["frames"], "frames,", a["notes_started"], "notes")
PY

# --dump-session: complete, and it reads back to itself; flags override the file.
for b in duet-tracker duet-animator; do
  "$BIN/$b" --session "$WORK/show/concert.json" --dump-session > "$WORK/$b.dump.json" || fail "$b --dump-session"
  "$BIN/$b" --session "$WORK/$b.dump.json" --dump-session | diff - "$WORK/$b.dump.json" || fail "$b: the dumped session does not read back to itself"
done
grep -q '"listen": "127.0.0.1:4321"' <<<"$("$BIN/duet-animator" --session "$WORK/show/concert.json" --listen 127.0.0.1:4321 --dump-session)" \
  || fail "a flag does not override the session file"
"$BIN/duet-tracker" --session "$WORK/show/concert.json" --send 127.0.0.1:4321 --dump-session | python3 -c '
import json, sys; j = json.load(sys.stdin); assert j["tracker"]["send"] == ["127.0.0.1:4321"], j["tracker"]["send"]' \
  || fail "--send does not replace the session's targets"
"$BIN/duet-tracker" --session "$WORK/show/concert.json" --device default --dump-session | python3 -c '
import json, sys; t = json.load(sys.stdin)["tracker"]; assert t["device"] == "default" and t["input"] == "", t' \
  || fail "--device does not replace the session's input file"
grep -q "\"audioOut\": \"$WORK/show/violin.wav\"" "$WORK/duet-animator.dump.json" || fail "relative paths are not taken from the session file's folder"
pass "--dump-session round trip, flags override, paths relative to the file"

# A bad key names its path, before anything runs.
echo '{"session": 1, "animator": {"vmcFps": "fast", "windw": true}}' > "$WORK/bad.json"
expect_exit 1 "animator.vmcFps: expected a number" -- "$BIN/duet-animator" --session "$WORK/bad.json"
expect_exit 1 "animator.windw: unknown key" -- "$BIN/duet-animator" --session "$WORK/bad.json"
echo '{"session": 1, "bundle": 3, "tracker": {"send": "127.0.0.1:9870", "config": {"tracker": {"odtw": {"searchSeconds": -1}}}}}' > "$WORK/bad2.json"
expect_exit 1 "bundle: expected a string" -- "$BIN/duet-tracker" --session "$WORK/bad2.json"
expect_exit 1 "tracker.send: expected an array of strings" -- "$BIN/duet-tracker" --session "$WORK/bad2.json"
expect_exit 1 "tracker.config: tracker.odtw.searchSeconds" -- "$BIN/duet-tracker" --session "$WORK/bad2.json"
expect_exit 2 "--session: File does not exist" -- "$BIN/duet-tracker" --session "$WORK/none.json"
echo "all session checks passed"
