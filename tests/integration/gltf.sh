#!/usr/bin/env bash
# glTF/VRM through a validator that is not the project's: the Khronos glTF-Validator
# (tests/third_party, run with Node.js) over what `duet avatar` writes (.glb and .gltf), over a
# third-party VRM (tests/data/models/cryptovoxels.vrm, not written by this project), over that
# VRM after the project's loader and writer, and the VRM rendered playing.
source "$(dirname "$0")/lib.sh" "$@"
command -v node >/dev/null || fail "node is not installed (scripts/deps test installs nodejs)"
V="node $SRC/tests/support/validate_gltf.js"
VRM="$SRC/tests/data/models/cryptovoxels.vrm"

"$BIN/duet" avatar --out "$WORK/avatar.glb" 2>/dev/null
"$BIN/duet" avatar --out "$WORK/avatar.gltf" 2>/dev/null
"$BIN/duet" avatar --avatar "$WORK/avatar.glb" --out "$WORK/again.glb" 2>/dev/null
"$BIN/duet" avatar --avatar "$VRM" --out "$WORK/vrm-again.glb" 2>/dev/null
$V "$WORK/avatar.glb" "$WORK/avatar.gltf" "$WORK/again.glb" "$VRM" "$WORK/vrm-again.glb" > "$WORK/report.jsonl" \
  || fail "the validator found errors: $(cat "$WORK/report.jsonl")"
python3 - "$WORK/report.jsonl" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
for r in rows:
    print("validator:", r)
    assert r["errors"] == 0, r
# What the project writes is clean: no warnings either (measured: 0; before this session's fix,
# 50+ for skinned-node placement and unused joint indices). The third-party VRM keeps its own.
for r in rows:
    if not r["file"].endswith("cryptovoxels.vrm"):
        assert r["warnings"] == 0, r
print("ok: the Khronos validator finds no error in any file and no warning in the project's")
PY

# The third-party VRM drawn playing: the figure fills part of the frame. (The renderer draws
# materials' base colours, not textures: this voxel model's base colour is white.)
xvfb-run -a -s "-screen 0 640x480x24 -noreset" "$BIN/duet" avatar --avatar "$VRM" --png "$WORK/vrm.png" --size 320x180 2>/dev/null \
  || fail "the VRM did not render"
"$BIN/duet" avatar --png "$WORK/none.png" --avatar "$WORK/missing.vrm" 2>/dev/null && fail "a missing avatar was accepted"
python3 - "$WORK/vrm.png" <<'PY'
import struct, sys, zlib
data = open(sys.argv[1], "rb").read()
assert data[:8] == b"\x89PNG\r\n\x1a\n"
w, h = struct.unpack(">II", data[16:24])
idat = b"".join(data[i + 8:i + 8 + struct.unpack(">I", data[i:i + 4])[0]]
                for i in range(8, len(data)) if data[i + 4:i + 8] == b"IDAT")
raw = zlib.decompress(idat)
stride = 1 + 3 * w
rows = []
prev = bytearray(3 * w)
for y in range(h):  # PNG filters: undo them to count the figure's pixels
    f, line = raw[y * stride], bytearray(raw[y * stride + 1:(y + 1) * stride])
    for x in range(3 * w):
        a = line[x - 3] if x >= 3 else 0
        b = prev[x]
        c = prev[x - 3] if x >= 3 else 0
        if f == 1: line[x] = (line[x] + a) & 255
        elif f == 2: line[x] = (line[x] + b) & 255
        elif f == 3: line[x] = (line[x] + (a + b) // 2) & 255
        elif f == 4:
            p = a + b - c; pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
            line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
    rows.append(line); prev = line
# The figure: near-white pixels (the stage and the backdrop are darker). Measured 1.9%.
white = sum(1 for line in rows for x in range(0, 3 * w, 3) if min(line[x:x + 3]) > 200)
share = white / (w * h)
print(f"ok: the VRM rendered at {w}x{h}, the figure {100 * share:.1f}% of the frame")
assert share > 0.01, share
PY
echo "gltf passed"
