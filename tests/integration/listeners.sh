#!/usr/bin/env bash
# More listeners: one tracker, two animators on a multicast group (a violin and, say, a cello
# player) and a third by unicast; every animator follows every packet. On loopback: the group is
# joined and sent on 127.0.0.1, so nothing leaves the machine.
source "$(dirname "$0")/lib.sh" "$@"
make_piece
GROUP=239.255.70.$(( $$ % 200 + 20 ))
PORT=$(( 20000 + $$ % 20000 ))
for n in 1 2; do
  "$BIN/duet-animator" --bundle "$WORK/bundle" --listen "$GROUP:$PORT" --port-file "$WORK/gport$n" --idle-exit 1.0 --quiet > "$WORK/group$n.json" &
  PIDS+=($!)
done
"$BIN/duet-animator" --bundle "$WORK/bundle" --listen 127.0.0.1:0 --port-file "$WORK/uport" --idle-exit 1.0 --quiet > "$WORK/uni.json" &
UPID=$!
PIDS+=($UPID)
# Ready when every port file is written: an animator writes it once bound (and joined to the group).
for f in uport gport1 gport2; do
  for _ in $(seq 100); do [ -s "$WORK/$f" ] && break; sleep 0.1; done
  [ -s "$WORK/$f" ] || fail "an animator did not start listening ($f)"
done
"$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --realtime --send "$GROUP:$PORT" \
  --send "127.0.0.1:$(cat "$WORK/uport")" --quiet > "$WORK/tracker.json"
for pid in "${PIDS[@]}"; do wait "$pid" || fail "an animator failed"; done
PIDS=()
python3 - "$WORK" <<'PY'
import json, sys
w = sys.argv[1]
t = json.load(open(f"{w}/tracker.json"))
for name in ("group1", "group2", "uni"):
    a = json.load(open(f"{w}/{name}.json"))
    assert a["accepted"] >= t["frames"] - 5 and a["notes_started"] > 10, (name, a, t["frames"])
    print(f"ok: {name}: {a['accepted']} of {t['frames']} packets, {a['notes_started']} notes")
PY
# OSC for Max / Pure Data / SuperCollider: a listener parses what the tracker sends.
python3 - "$WORK" "$BIN" <<'PY'
import socket, struct, subprocess, sys
w, b = sys.argv[1], sys.argv[2]
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1", 0)); s.settimeout(3)
port = s.getsockname()[1]
tracker = subprocess.Popen([f"{b}/duet-tracker", "--bundle", f"{w}/bundle", "--input", f"{w}/live.wav", "--realtime",
                            "--osc", f"127.0.0.1:{port}", "--quiet"], stdout=subprocess.DEVNULL)
def parse(d):
    def string(i):
        j = d.index(b"\0", i); return d[i:j].decode(), (j + 4) & ~3
    addr, i = string(0); tags, i = string(i); args = []
    for t in tags[1:]:
        if t == "f": args.append(struct.unpack(">f", d[i:i+4])[0]); i += 4
        elif t == "s": v, i = string(i); args.append(v)
    return addr, args
seen, last = {}, None
try:
    while True:
        addr, args = parse(s.recv(2048)); seen[addr] = seen.get(addr, 0) + 1
        if addr == "/duet/position": last = args
except socket.timeout:
    pass
assert tracker.wait() == 0
print("osc:", seen, "last position", last)
assert set(seen) == {"/duet/position", "/duet/tempo", "/duet/confidence", "/duet/state", "/duet/live"}, seen
assert min(seen.values()) > 100 and last[0] > 10 and last[1] > 5, (seen, last)
print("ok: OSC position, tempo, confidence, state and live time every frame")
PY
# VMC for VTuber software: a listener parses the animator's bone stream while the duet plays.
python3 - "$WORK" "$BIN" <<'PY'
import json, socket, struct, subprocess, sys, time
w, b = sys.argv[1], sys.argv[2]
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1", 0)); s.settimeout(4)
port = s.getsockname()[1]
anim = subprocess.Popen([f"{b}/duet-animator", "--bundle", f"{w}/bundle", "--listen", "127.0.0.1:0", "--port-file",
                         f"{w}/vport", "--vmc", f"127.0.0.1:{port}", "--idle-exit", "1.0", "--quiet"], stdout=open(f"{w}/vmc-anim.json", "w"))
for _ in range(100):
    try:
        vport = int(open(f"{w}/vport").read()); break
    except (OSError, ValueError):
        time.sleep(0.1)
tracker = subprocess.Popen([f"{b}/duet-tracker", "--bundle", f"{w}/bundle", "--input", f"{w}/live.wav", "--realtime",
                            "--send", f"127.0.0.1:{vport}", "--quiet"], stdout=subprocess.DEVNULL)
def string(d, i):
    j = d.index(b"\0", i); return d[i:j].decode(), (j + 4) & ~3
def message(d):
    addr, i = string(d, 0); tags, i = string(d, i); args = []
    for t in tags[1:]:
        if t == "f": args.append(struct.unpack(">f", d[i:i+4])[0]); i += 4
        elif t == "i": args.append(struct.unpack(">i", d[i:i+4])[0]); i += 4
        elif t == "s": v, i = string(d, i); args.append(v)
    return addr, args
frames, bones, forearm, t0 = 0, set(), [], time.time()
try:
    while True:
        d = s.recv(4096)
        assert d.startswith(b"#bundle\0"), d[:16]
        i = 16
        while i < len(d):
            n = struct.unpack(">I", d[i:i+4])[0]; addr, args = message(d[i+4:i+4+n]); i += 4 + n
            if addr == "/VMC/Ext/OK": frames += 1; assert args == [1, 3, 0, 1], args
            if addr == "/VMC/Ext/Bone/Pos":
                bones.add(args[0])
                assert abs(sum(x * x for x in args[4:8]) - 1) < 1e-4, args
                if args[0] in ("RightUpperArm", "RightLowerArm", "LeftIndexIntermediate", "LeftLittleIntermediate"):
                    forearm.append((args[0], args[4:8]))
except socket.timeout:
    pass
elapsed = time.time() - t0 - 4
assert tracker.wait() == 0 and anim.wait() == 0
a = json.load(open(f"{w}/vmc-anim.json"))
print("vmc:", frames, "frames in", round(elapsed, 1), "s;", len(bones), "bones; animator", a.get("vmc_frames"), a.get("vmc_failures"))
want = {"Hips", "Spine", "Chest", "Neck", "Head", "LeftShoulder", "LeftUpperArm", "LeftLowerArm", "LeftHand",
        "RightShoulder", "RightUpperArm", "RightLowerArm", "RightHand", "LeftUpperLeg", "LeftLowerLeg", "LeftFoot",
        "RightUpperLeg", "RightLowerLeg", "RightFoot"}
# And the fingers, under Unity's HumanBodyBones names (the thumb's three: Proximal, Intermediate, Distal).
want |= {f"{side}{finger}{joint}" for side in ("Left", "Right") for finger in ("Thumb", "Index", "Middle", "Ring", "Little")
         for joint in ("Proximal", "Intermediate", "Distal")}
assert bones == want, bones ^ want
# Every frame the animator sent arrived (loopback: none lost); the rate itself is printed.
assert frames >= 0.95 * a["vmc_frames"] and a["vmc_failures"] == 0 and frames > 100, (frames, a)
# The bow arm moves: the right arm's bones turn through a real range over the piece (degrees
# between the most different frames of each bone).
import math
def angle(p, q): return math.degrees(2 * math.acos(min(1.0, abs(sum(x * y for x, y in zip(p, q))))))
turn = {}
for name in ("RightUpperArm", "RightLowerArm"):
    qs = [q for n, q in forearm if n == name][::10]
    turn[name] = max(angle(qs[0], q) for q in qs)
assert max(turn["RightUpperArm"], turn["RightLowerArm"]) > 15, turn
# The left fingers play: their middle joints bend and straighten as the notes change fingers
# (local rotations: relative to the joint before).
for name in ("LeftIndexIntermediate", "LeftLittleIntermediate"):
    qs = [q for n, q in forearm if n == name][::5]
    turn[name] = max(angle(qs[0], q) for q in qs)
assert max(turn["LeftIndexIntermediate"], turn["LeftLittleIntermediate"]) > 10, turn
print(f"ok: VMC bones at {frames / elapsed:.0f} fps, every humanoid bone and finger, the bow arm and the left fingers moving ({turn})")
PY
# A shared key: unsigned or wrongly signed packets never move the animator; signed ones do.
head -c 32 /dev/urandom | base64 > "$WORK/duet.key"
head -c 32 /dev/urandom | base64 > "$WORK/other.key"
for who in none other same; do
  rm -f "$WORK/kport"
  "$BIN/duet-animator" --bundle "$WORK/bundle" --listen 127.0.0.1:0 --port-file "$WORK/kport" --key "$WORK/duet.key" \
    --quiet > "$WORK/key-$who.json" 2>/dev/null &
  KPID=$!
  for _ in $(seq 50); do [ -s "$WORK/kport" ] && break; sleep 0.1; done
  KEYARG=()
  [ "$who" = other ] && KEYARG=(--key "$WORK/other.key")
  [ "$who" = same ] && KEYARG=(--key "$WORK/duet.key")
  "$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --realtime --lead-in 0 --send "127.0.0.1:$(cat "$WORK/kport")" \
    "${KEYARG[@]}" --quiet > /dev/null &
  TPID=$!
  wait $TPID || true  # the whole test piece (its violin notes included)
  kill -TERM $KPID  # (no accepted packet: the idle exit never starts)
  wait $KPID || fail "the keyed animator failed"
done
python3 - "$WORK" <<'PY'
import json, sys
w = sys.argv[1]
for who in ("none", "other"):
    a = json.load(open(f"{w}/key-{who}.json"))
    assert a["accepted"] == 0 and a["notes_started"] == 0 and a["rejected_by_reason"]["unauthenticated"] > 300, (who, a)
a = json.load(open(f"{w}/key-same.json"))
assert a["accepted"] > 300 and a["rejected_by_reason"]["unauthenticated"] == 0 and a["notes_started"] > 3, a
print("ok: with a key, unsigned and foreign-signed packets are counted and ignored; signed ones are followed")
PY
printf 'short' > "$WORK/short.key"
expect_exit 1 "a key must hold at least 16 bytes" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --listen 127.0.0.1:0 --key "$WORK/short.key"
expect_exit 1 "multicast interface 'nowhere' is not an IPv4 address" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --listen "$GROUP:$PORT" --multicast-if nowhere
echo "listeners test passed"
