#!/usr/bin/env bash
# Bad inputs give one clear message and exit code 1 (bad data) or 2 (bad usage), never a crash.
source "$(dirname "$0")/lib.sh" "$@"
make_piece

for b in duet duet-tracker duet-animator; do
  for h in --help -h; do
    # Captured whole: `| grep -q` closes the pipe at the first match, and a long help written
    # after that dies of SIGPIPE (a race, under pipefail).
    out=$("$BIN/$b" $h) || fail "$b $h exited $?"
    grep -q "Usage" <<<"$out" || fail "$b $h printed no usage"
  done
  out=$("$BIN/$b" --version) || fail "$b --version exited $?"
  grep -q "protocol duet/1" <<<"$out" || fail "$b --version lacks the protocol version"
done
# Every command of the tool has its own help, with -h too, and exits 0.
for c in render prepare mix excerpt inspect "eval trace" "eval onsets" "eval tracking" "eval motion" eval play relay motion motion-data pose avatar; do
  for h in --help -h; do
    out=$("$BIN/duet" $c $h) || fail "duet $c $h exited $?"
    grep -q "Usage" <<<"$out" || fail "duet $c $h printed no usage: $out"
  done
done
pass "--help and -h for every program and command, and --version"

# An option given twice is an error unless it is declared repeatable.
expect_exit 2 "--loss was given more than once" -- "$BIN/duet" relay --forward 127.0.0.1:9 --loss 2 --loss 0.1
expect_exit 2 "--trace was given more than once" -- "$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --trace a.csv --trace b.csv
expect_exit 2 "--idle-exit was given more than once" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --idle-exit 1 --idle-exit 2
expect_exit 2 "--window was given more than once" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --window --window
"$BIN/duet" mix --out "$WORK/mix.wav" --input "$WORK/live.wav@-0.5" --input "$WORK/rehearsal.wav@0.5" 2>/dev/null \
  || fail "duet mix --input is repeatable"
expect_exit 2 "--vmc-fps: Value 500 not in range" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --vmc-fps 500
# The console's, OSC's and the cues' addresses and the token.
expect_exit 2 "--console 0.0.0.0 is not a loopback interface" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --console 0.0.0.0:0
expect_exit 2 "--console-token must be 8 to 128 characters" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --console 127.0.0.1:0 --console-token abc
expect_exit 2 "--console-token and --console-url-file need --console" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --console-token abcdefghij
expect_exit 2 "--osc-control 10.1.2.3:9000 is not on this machine" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --osc-control 10.1.2.3:9000
expect_exit 2 "--tracker-control '127.0.0.1:0': port 0 is not a destination" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --tracker-control 127.0.0.1:0
expect_exit 2 "--control 8.8.8.8:1 is not on this machine" -- "$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --control 8.8.8.8:1
expect_exit 2 "--vmc-fps needs --vmc HOST:PORT" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --vmc-fps 30
expect_exit 2 "--threads: Value 0 not in range" -- "$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --threads 0
pass "repeated options and ranges"

# duet inspect takes the file as its argument, says non-UTF-8 names safely and rounds.
python3 - "$WORK/latin1.mid" <<'PY'
import struct, sys
name = "Klavier f\xfcr zwei H\xe4nde".encode("latin-1")  # not UTF-8
trk = b"\x00\xff\x03" + bytes([len(name)]) + name + b"\x00\xc0\x00\x00\x90\x3c\x40\x83\x60\x80\x3c\x00\x00\xff\x2f\x00"
open(sys.argv[1], "wb").write(b"MThd" + struct.pack(">IHHH", 6, 0, 1, 480) + b"MTrk" + struct.pack(">I", len(trk)) + trk)
PY
"$BIN/duet" inspect "$WORK/latin1.mid" > "$WORK/inspect.json" || fail "duet inspect on a Latin-1 track name"
python3 - "$WORK/inspect.json" <<'PY' || fail "duet inspect output"
import json, sys
j = json.load(open(sys.argv[1], encoding="utf-8"))
name = j["tracks"][0]["name"]
assert name.startswith("Klavier f") and "\ufffd" in name, name
assert j["duration_s"] == round(j["duration_s"], 3), j["duration_s"]
PY
pass "duet inspect: positional file, UTF-8-safe, rounded"

expect_exit 2 "unknown option '--frobnicate'" -- "$BIN/duet-tracker" --frobnicate
expect_exit 2 "unknown option '--colour'" -- "$BIN/duet-animator" --colour red
expect_exit 2 "unknown command 'dance'" -- "$BIN/duet" dance
expect_exit 2 "missing required option '--input'" -- "$BIN/duet-tracker" --bundle "$WORK/bundle"
expect_exit 2 "needs a value" -- "$BIN/duet" render --midi
expect_exit 2 "--offline excludes --realtime" -- "$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --offline --realtime
expect_exit 2 "must be HOST:PORT" -- "$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --offline --send nowhere
# Nothing crosses the network unless asked.
expect_exit 2 "--send 10.1.2.3:9870 is not on this machine" -- "$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --offline --send 10.1.2.3:9870
expect_exit 2 "add --allow-network" -- "$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --offline --osc 192.0.2.7:57120
expect_exit 2 "--multicast-if 192.0.2.1 is not a loopback interface" -- "$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --offline --send 239.255.0.9:9870 --multicast-if 192.0.2.1
expect_exit 2 "--listen 0.0.0.0:9870 is not on this machine" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --listen 0.0.0.0:9870
expect_exit 1 "audio file not found" -- "$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/missing.wav" --offline
expect_exit 1 "bundle folder not found" -- "$BIN/duet-tracker" --bundle "$WORK/nobundle" --input "$WORK/live.wav" --offline
expect_exit 1 "cannot open MIDI file" -- "$BIN/duet" prepare --midi "$WORK/none.mid" --out "$WORK/b2"

head -c 300 /dev/urandom > "$WORK/corrupt.mid"
expect_exit 1 "not a Standard MIDI File" -- "$BIN/duet" prepare --midi "$WORK/corrupt.mid" --out "$WORK/b3"
head -c 40 "$WORK/score.mid" > "$WORK/truncated.mid"
expect_exit 1 "corrupt MIDI file" -- "$BIN/duet" render --midi "$WORK/truncated.mid" --out "$WORK/x.wav"
printf 'RIFF\x24\x00\x00\x00WAVEjunkjunkjunk' > "$WORK/corrupt.wav"
expect_exit 1 "corrupt.wav" -- "$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/corrupt.wav" --offline

echo '{"tracker": {"odtw": {"backSeconds": -2}, "gateFrame": 3}}' > "$WORK/bad.json"
expect_exit 1 "tracker.odtw.backSeconds = -2: must be in [0, 30]" -- "$BIN/duet-tracker" --config "$WORK/bad.json" --dump-config
expect_exit 1 "tracker.gateFrame: unknown key" -- "$BIN/duet-tracker" --config "$WORK/bad.json" --dump-config
echo '{"animator": {"synth": {"gain": "loud"}}}' > "$WORK/bad2.json"
expect_exit 1 "animator.synth.gain: expected a number, got string" -- "$BIN/duet-animator" --config "$WORK/bad2.json" --dump-config
echo '{"animator": ' > "$WORK/bad3.json"
expect_exit 1 "not valid JSON" -- "$BIN/duet-animator" --config "$WORK/bad3.json" --dump-config
expect_exit 1 "soundfont not found" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --soundfont /nope.sf2
expect_exit 2 "--record needs --record-piano FILE" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --record "$WORK/d.wav"
expect_exit 1 "/nope.wav" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --record "$WORK/d.wav" --record-piano /nope.wav
echo '{"animator": {"output": {"subBlockSecs": 0.001}}}' > "$WORK/bad4.json"
expect_exit 1 "animator.output.subBlockSecs" -- "$BIN/duet-animator" --config "$WORK/bad4.json" --dump-config
echo '{"animator": {"gate": {"positionJumpSeconds": 0.5}, "follower": {"resyncSeconds": 0.4}}}' > "$WORK/bad5.json"
expect_exit 1 "animator.gate.positionJumpSeconds = 0.500000: must be below animator.follower.resyncSeconds" -- "$BIN/duet-animator" --config "$WORK/bad5.json" --dump-config
echo '{"animator": {"gate": {"confirmPackets": 0}}}' > "$WORK/bad6.json"
expect_exit 1 "animator.gate.confirmPackets" -- "$BIN/duet-animator" --config "$WORK/bad6.json" --dump-config
expect_exit 2 "--loss must be in [0, 1]" -- "$BIN/duet" relay --forward 127.0.0.1:9 --loss 2
expect_exit 2 "--gap expects A:B" -- "$BIN/duet" relay --forward 127.0.0.1:9 --gap 5
expect_exit 1 "no column 'live_s'" -- "$BIN/duet" eval onsets --notes "$WORK/bad2.json" --truth "$WORK/bad2.json"
expect_exit 2 "usage: duet eval trace|onsets|tracking" -- "$BIN/duet" eval nothing
expect_exit 2 "--motion-audio needs --motion" -- "$BIN/duet" prepare --midi "$WORK/score.mid" --out "$WORK/b2" --motion-audio "$WORK/live.wav"
printf 'time_s,hips_x\n0,1\n' > "$WORK/poses.csv"
expect_exit 1 "poses.csv:1: the header must be" -- "$BIN/duet" prepare --midi "$WORK/score.mid" --out "$WORK/b3" --motion "$WORK/poses.csv"

# A bundle whose manifest is from the future, or damaged.
cp -r "$WORK/bundle" "$WORK/future"
sed -i 's/"version": 1/"version": 7/' "$WORK/future/manifest.json"
expect_exit 1 "bundle format version 7 is not supported" -- "$BIN/duet-tracker" --bundle "$WORK/future" --input "$WORK/live.wav" --offline
cp -r "$WORK/bundle" "$WORK/damaged"
head -c 100 "$WORK/bundle/rehearsal.features" > "$WORK/damaged/rehearsal.features"
expect_exit 1 "features file is truncated" -- "$BIN/duet-tracker" --bundle "$WORK/damaged" --input "$WORK/live.wav" --offline

# The animator's port already taken.
"$BIN/duet-animator" --bundle "$WORK/bundle" --listen 127.0.0.1:0 --port-file "$WORK/port" --quiet >/dev/null &
PIDS+=($!)
for _ in $(seq 50); do [ -s "$WORK/port" ] && break; sleep 0.1; done
expect_exit 1 "cannot listen on 127.0.0.1:$(cat "$WORK/port")" -- "$BIN/duet-animator" --bundle "$WORK/bundle" --listen "127.0.0.1:$(cat "$WORK/port")"
# The shipped configs are the defaults and load cleanly.
"$BIN/duet-tracker" --config "$SRC/configs/tracker.json" --dump-config | diff - "$SRC/configs/tracker.json" || fail "configs/tracker.json"
"$BIN/duet-animator" --config "$SRC/configs/animator.json" --dump-config | diff - "$SRC/configs/animator.json" || fail "configs/animator.json"
"$BIN/duet" prepare --midi "$WORK/score.mid" --config "$SRC/configs/prepare.json" --out "$WORK/b4" >/dev/null 2>&1 || fail "configs/prepare.json"
pass "shipped configs load"
echo "all CLI error checks passed"
