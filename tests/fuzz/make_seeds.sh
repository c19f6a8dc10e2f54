#!/usr/bin/env bash
# Writes the seed corpora in corpus/ (committed; rerun only to change them). Each seed is small
# (libFuzzer mutates faster from small inputs) and reaches a different branch of its parser.
# Needs python3, ffmpeg, and a built duet (for the bundle manifest and the packets).
# Usage: tests/fuzz/make_seeds.sh [BUILD_BIN_DIR]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$here/../.."
bin="${1:-$root/build/bin}"
c="$here/corpus"
rm -rf "$c" && mkdir -p "$c"/{packet,midi,audio,manifest,config,stream}

# Packets: the protocol goldens (accepted and rejected), a signed one, hostile ones.
cp "$root"/tests/data/protocol/v1/*.json "$c/packet/"
canon="$(cat "$root/tests/data/protocol/v1/accept_canonical.json")"
printf '%s' "${canon%\}},\"auth\":\"$(printf '0%.0s' {1..64})\"}" > "$c/packet/signed_bad_tag.json"
printf '{"v":"duet/1","type":"position","seq":NaN}' > "$c/packet/nan_literal.json"
printf '{"v":"duet/1","type":"position","ref_s":1e400}' > "$c/packet/huge_number.json"
python3 -c "import sys; sys.stdout.write('{\"v\":\"duet/1\",\"pad\":\"' + 'x'*1500 + '\"}')" > "$c/packet/oversized.json"
printf '\x00\x01\x02garbage' > "$c/packet/binary.bin"

# MIDI: format 0 and 1, running status, tempo and time signature, SMPTE division, sustain
# pedal, a truncated file and a wrong chunk length.
python3 - "$c/midi" <<'PY'
import struct, sys
out = sys.argv[1]
def vlq(n):
    b = [n & 0x7F]; n >>= 7
    while n: b.append(0x80 | (n & 0x7F)); n >>= 7
    return bytes(reversed(b))
def track(events):
    body = b''.join(vlq(d) + e for d, e in events)
    return b'MTrk' + struct.pack('>I', len(body)) + body
def header(fmt, ntracks, division):
    return b'MThd' + struct.pack('>IHHH', 6, fmt, ntracks, division)
end = (0, b'\xff\x2f\x00')
tempo = (0, b'\xff\x51\x03\x07\xa1\x20')
timesig = (0, b'\xff\x58\x04\x03\x02\x18\x08')
notes = [(0, b'\xc0\x28'), (0, b'\x90\x45\x60'), (240, b'\x45\x00'), (0, b'\x47\x50'),
         (240, b'\x80\x47\x40'), (0, b'\xb0\x40\x7f'), (0, b'\x90\x49\x64'), (480, b'\x49\x00'),
         (0, b'\xb0\x40\x00')]
f0 = header(0, 1, 480) + track([tempo, timesig] + notes + [end])
open(f'{out}/format0.mid', 'wb').write(f0)
f1 = header(1, 2, 96) + track([tempo, (0, b'\xff\x03\x05Piano'), end]) + track(notes + [end])
open(f'{out}/format1.mid', 'wb').write(f1)
open(f'{out}/smpte.mid', 'wb').write(header(0, 1, 0xE728) + track(notes + [end]))
open(f'{out}/truncated.mid', 'wb').write(f0[:len(f0) - 7])
bad = bytearray(f0); bad[18:22] = struct.pack('>I', 0x7FFFFFFF)
open(f'{out}/bad_length.mid', 'wb').write(bytes(bad))
PY

# Audio: a 256-frame tone as WAV (16-bit, 24-bit, float, stereo), AIFF, FLAC and OGG.
tone() { ffmpeg -v error -y -f lavfi -i "sine=frequency=440:sample_rate=8000:duration=0.032" "$@"; }
tone -c:a pcm_s16le "$c/audio/s16.wav"
tone -c:a pcm_s24le "$c/audio/s24.wav"
tone -c:a pcm_f32le "$c/audio/f32.wav"
tone -ac 2 -c:a pcm_s16le "$c/audio/stereo.wav"
tone -c:a pcm_s16be "$c/audio/tone.aiff"
tone -c:a flac "$c/audio/tone.flac"
tone -c:a libvorbis "$c/audio/tone.ogg" 2>/dev/null || tone -c:a vorbis -strict -2 "$c/audio/tone.ogg"
head -c 44 "$c/audio/s16.wav" > "$c/audio/header_only.wav"

# Manifests: the bundled demo's, and one without its optional entries.
"$bin/duet" prepare --midi "$root/pieces/kreutzer-presto/score.mid" --out "$c/tmp-bundle" >/dev/null 2>&1
cp "$c/tmp-bundle/manifest.json" "$c/manifest/demo.json"
python3 - "$c/manifest" <<'PY'
import json, sys
d = json.load(open(f'{sys.argv[1]}/demo.json'))
d.pop('motion', None)
json.dump(d, open(f'{sys.argv[1]}/minimal.json', 'w'))
d['version'] = 99
json.dump(d, open(f'{sys.argv[1]}/future_version.json', 'w'))
PY
rm -rf "$c/tmp-bundle"

# Configs: the shipped ones, the dumps, one with an unknown key and one out of range.
cp "$root"/configs/{tracker,animator}.json "$c/config/"
printf '{"tracker":{"odtw":{"searchSeconds":-2},"detektor":{}}}' > "$c/config/errors.json"
printf '{"animator":{"synth":{"gain":"loud"},"output":{"subBlockSeconds":1e9}}}' > "$c/config/animator_errors.json"
# Streams (fuzz_stream.cpp scripts, one op byte then its arguments): a clean stream, one with
# forged extremes between real packets, a restart, a jump, an outage and a stalled clock.
python3 - "$c/stream" <<'PY'
import sys, struct
out = sys.argv[1]
real = lambda jitter=40, buffers=2: bytes([0, jitter, buffers])
def write(name, ops): open(f"{out}/{name}.bin", "wb").write(b"".join(ops))
write("clean", [real() for _ in range(150)])
forged = []
for i in range(120):
    forged.append(real())
    if i % 6 == 5: forged.append(bytes([2, i % 10, i % 11]))  # an extreme in field i % 10
write("forged_extremes", forged)
raw = [real() for _ in range(40)] + [bytes([2, 0x82]) + struct.pack(">d", 1e308), real(), bytes([2, 0x83]) + struct.pack(">d", -0.0)]
write("forged_raw", raw + [real() for _ in range(40)])
write("restart", [real() for _ in range(60)] + [bytes([3, 7])] + [real() for _ in range(60)])
write("jump", [real() for _ in range(60)] + [bytes([4, 255])] + [real() for _ in range(60)] + [bytes([5, 200])] + [real() for _ in range(30)])
write("outage", [real() for _ in range(50)] + [bytes([6, 60, 50])] + [real() for _ in range(50)] + [bytes([7, 250])] + [real() for _ in range(30)])
PY
echo "seeds: $(find "$c" -type f | wc -l) files in $c"
