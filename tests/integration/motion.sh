#!/usr/bin/env bash
# Motion from music, as a user runs it: the score-driven generator, the paper's metrics, the
# training data tool and the learned model with the shipped weights, and their errors.
source "$(dirname "$0")/lib.sh" "$@"
"$BIN/duet" excerpt --midi "$SRC/pieces/kreutzer-presto/score.mid" --out "$WORK/score.mid" --from-bar 1 --to-bar 13 2>/dev/null
"$BIN/duet" motion --midi "$WORK/score.mid" --out "$WORK/gen.csv" > "$WORK/gen.json"
head -1 "$WORK/gen.csv" | grep -q '^time_s,hips_x,hips_y,hips_z' || fail "pose CSV header"
# The metrics: a sequence against itself, and against itself two frames late.
"$BIN/duet" eval motion --pred "$WORK/gen.csv" --truth "$WORK/gen.csv" --midi "$WORK/score.mid" --plot "$WORK/motion.png" > "$WORK/self.json"
python3 - "$WORK" <<'PY'
import csv, json, sys
w = sys.argv[1]
rows = list(csv.reader(open(f"{w}/gen.csv")))
with open(f"{w}/late.csv", "w", newline="") as f:
    out = csv.writer(f); out.writerow(rows[0])
    body = rows[1:]
    for i, r in enumerate(body): out.writerow([r[0]] + body[max(0, i - 2)][1:])
s = json.load(open(f"{w}/self.json"))
assert s["l1"] == 0 and s["delta_frames"] == 1 and s["f1"]["avg"] == 1.0, s
assert set(s["f1"]) == {"x", "y", "z", "avg"} and set(s["baseline_f1"]) == {"x", "y", "z", "avg"}, s
assert s["baseline_f1"]["x"] < 0.6, s
print("ok: eval motion on identical sequences: L1 0, F1 1; baseline", s["baseline_f1"])
PY
[ -s "$WORK/motion.png" ] || fail "eval motion drew no PNG"
"$BIN/duet" eval motion --pred "$WORK/late.csv" --truth "$WORK/gen.csv" > "$WORK/late.json"
python3 -c "import json; s=json.load(open('$WORK/late.json')); assert s['f1']['x'] == 0 and s['l1'] > 0 and s['baseline_f1'] is None, s; print('ok: two frames late at delta 1: F1 0')"
# The learned model with the shipped weights, on a held-out piece of its training distribution.
"$BIN/duet" motion-data --out "$WORK/data" --seeds 777-777 --seconds 20 > /dev/null 2>&1
"$BIN/duet" motion --audio "$WORK/data/part-777.wav" --out "$WORK/learned.csv" > "$WORK/learned.json"
"$BIN/duet" motion --midi "$WORK/data/part-777.mid" --out "$WORK/truth.csv" > /dev/null
"$BIN/duet" eval motion --pred "$WORK/learned.csv" --truth "$WORK/truth.csv" --midi "$WORK/data/part-777.mid" > "$WORK/learned-score.json"
python3 - "$WORK" <<'PY'
import json, sys
s = json.load(open(f"{sys.argv[1]}/learned-score.json"))
print("learned model:", s)
# Measured (deterministic: fixed weights, the same render): L1 0.0135, F1 0.67 / 0.63 / 0.67 on
# x / y / z against a beat baseline of 0.0-0.11. Bounds: 1.5x the L1, 0.1 under each F1.
assert s["l1"] < 0.02 and s["frames"] > 500, s
for axis, measured in (("x", 0.667), ("y", 0.625), ("z", 0.667)):
    assert s["f1"][axis] > measured - 0.1 and s["f1"][axis] > s["baseline_f1"][axis] + 0.4, (axis, s)
PY
# The pose file itself, not only the program's summary: the header, one row per frame at the
# model's rate, finite values. Its bow arm's amplitude is printed, not bounded: measured
# (2026-12-21) the regression's right wrist moves 0.4 mm (std of x) where the generator's truth
# moves 197 mm; the attack F1 above is scored on those small turns (animator/README.md).
python3 - "$WORK/learned.csv" "$WORK/learned.json" <<'PY'
import csv, json, math, sys, statistics
rows = list(csv.reader(open(sys.argv[1])))
header, data = rows[0], [[float(v) for v in r] for r in rows[1:]]
joints = ["hips", "r_hip", "r_knee", "l_hip", "l_knee", "spine", "thorax", "neck", "head",
          "l_shoulder", "l_elbow", "l_wrist", "r_shoulder", "r_elbow", "r_wrist"]
assert header == ["time_s"] + [f"{j}_{a}" for j in joints for a in "xyz"], header[:4]
assert len(data) > 500 and all(len(r) == len(header) for r in data), len(data)
assert all(math.isfinite(v) for r in data for v in r), "a non-finite value"
dt = [b[0] - a[0] for a, b in zip(data, data[1:])]
assert all(abs(d - dt[0]) < 1e-3 for d in dt) and abs(1 / dt[0] - 30) < 0.5, dt[:3]
wrist = header.index("r_wrist_x")
print(f"ok: learned.csv: {len(data)} frames at {1 / dt[0]:.0f} fps; the bow wrist's x spread "
      f"{1000 * statistics.pstdev(r[wrist] for r in data):.1f} mm")
PY
pass "the learned model predicts a pose sequence from audio, its bow turns above the beat baseline"
"$BIN/duet" motion --audio "$WORK/data/part-777.wav" --no-stroke-shaping --out "$WORK/regression.csv" > "$WORK/regression.json"
python3 -c "import json; s=json.load(open('$WORK/regression.json')); assert s['attack_heads'] == 3 and s['stroke_shaping'] is False, s"
# Installed, the shipped weights are found beside the binary, not in the source tree.
cmake --install "$BIN/.." --prefix "$WORK/prefix" > /dev/null
"$WORK/prefix/bin/duet" motion --audio "$WORK/data/part-777.wav" --out "$WORK/installed.csv" > "$WORK/installed.json"
python3 -c "import json; s=json.load(open('$WORK/installed.json')); assert s['model'] == '$WORK/prefix/share/duet/models/motion-lstm.bin', s"
pass "an installed duet finds its model in <prefix>/share/duet"
mkdir -p "$WORK/empty"
expect_exit 1 "$WORK/empty/models/motion-lstm.bin" -- env DUET_DATA_DIR="$WORK/empty" "$WORK/prefix/bin/duet" motion --audio "$WORK/data/part-777.wav" --out "$WORK/x.csv"
expect_exit 1 "no DUETLSTM header" -- "$BIN/duet" motion --audio "$WORK/data/part-777.wav" --model "$WORK/score.mid" --out "$WORK/x.csv"
expect_exit 2 "--model needs --audio" -- "$BIN/duet" motion --midi "$WORK/score.mid" --model x.bin --out "$WORK/x.csv"
expect_exit 2 "--no-stroke-shaping needs --audio" -- "$BIN/duet" motion --midi "$WORK/score.mid" --no-stroke-shaping --out "$WORK/x.csv"
expect_exit 1 "score.mid:1: the header must be" -- "$BIN/duet" eval motion --pred "$WORK/score.mid" --truth "$WORK/gen.csv"
echo '{"motion": {"bowSpeed": -1, "slurs": 3}}' > "$WORK/bad.json"
expect_exit 1 "motion.bowSpeed = -1" -- "$BIN/duet" motion --midi "$WORK/score.mid" --out "$WORK/x.csv" --config "$WORK/bad.json"
expect_exit 1 "motion.slurs: unknown key" -- "$BIN/duet" motion --midi "$WORK/score.mid" --out "$WORK/x.csv" --config "$WORK/bad.json"
echo "motion passed"
