#!/usr/bin/python3
"""Trains the paper's audio-to-body model (Section 5.2) on data made by `duet motion-data`.

128-band log-mel features at 30 fps -> LSTM (200 hidden) -> fully connected -> 45 outputs (15
joints x 3), the output delayed by 6 frames. Samples of 300 frames are cut at downbeats; inputs
and outputs are z-scored with the training set's statistics; L1 loss; Adam (beta1 0.9, beta2
0.98, eps 1e-9, lr 0.001); dropout 0.1 on the LSTM's output. Writes the weight file that
animator/motion/audio_model.hpp reads (its layout is documented there).

Beyond the paper, all optional:
- --attack-heads adds three outputs: per frame, the logit that the right wrist turns there along
  x, y and z (targets from the training poses: 1 at a turn, 0.5 beside it; binary cross-entropy
  with positives weighted up to 10x). AudioModel::predict makes the wrist monotone between the
  picked attacks. Weight file version 2, with the threshold that did best on the held-out pieces.
- --val-pieces N holds N whole pieces out (or --val-data DIRS names them); after every epoch
  the model predicts them as the C++ side does (denormalised, 5-frame median, stroke shaping)
  and is scored with the bowing-attack F1 of `duet eval motion` (right wrist, x/y/z, delta 1).
  The weights with the best held-out F1 are the ones written, so a longer run cannot make the
  shipped file worse; --patience stops early.
- --samples-per-epoch N draws N of the (overlapping, downbeat-cut) samples each epoch, so a large
  data set costs the same per epoch and every epoch sees other music.
- --velocity-weight W adds W x the L1 of the frame-to-frame difference to the loss: the attack
  metric is about the sign of the wrist's velocity, which the position loss alone hardly sees.
- --data and --val-data take several folders, comma-separated.

Usage: scripts/train-motion --data DIRS --out models/motion-lstm.bin [--epochs 30] [--minutes 20] [--init FILE]
                            [--attack-heads] [--val-pieces 20 | --val-data DIRS] [--samples-per-epoch 800]
                            [--velocity-weight 1] [--patience 10] [--threads N]
       scripts/train-motion --parity DIR   (small random models, an input and their outputs, for the C++ tests)
"""
import argparse, json, os, struct, sys, time
import numpy as np
import torch
from torch import nn

MAGIC = b"DUETLSTM"


class Model(nn.Module):
    def __init__(self, d=128, h=200, o=45, dropout=0.1):
        super().__init__()
        self.lstm = nn.LSTM(d, h, batch_first=True)
        self.drop = nn.Dropout(dropout)
        self.fc = nn.Linear(h, o)

    def forward(self, x):
        y, _ = self.lstm(x)
        return self.fc(self.drop(y))


def write_weights(path, model, in_mean, in_std, out_mean, out_std, delay, rate=22050, fps=30, fft=2048,
                  heads=0, threshold=0.5):
    """Version 1 without attack heads (the paper's model), version 2 with them: `heads` more FC
    rows (the right wrist's attack logits per axis) and the held-out-chosen threshold."""
    lstm, fc = model.lstm, model.fc
    d, h = lstm.input_size, lstm.hidden_size
    o = fc.out_features - heads
    with open(path, "wb") as f:
        f.write(MAGIC)
        if heads:
            f.write(struct.pack("<9I", 2, d, h, o, delay, rate, fps, fft, heads))
            f.write(struct.pack("<f", threshold))
        else:
            f.write(struct.pack("<8I", 1, d, h, o, delay, rate, fps, fft))
        for a in (in_mean, in_std, lstm.weight_ih_l0, lstm.weight_hh_l0, lstm.bias_ih_l0, lstm.bias_hh_l0,
                  fc.weight, fc.bias, out_mean, out_std):
            arr = a.detach().cpu().numpy() if torch.is_tensor(a) else np.asarray(a)
            f.write(np.ascontiguousarray(arr, dtype="<f4").tobytes())


def read_weights(path, model):
    """Loads a weight file written by write_weights (to continue training from it). The FC rows
    it has are copied; attack rows it lacks keep their fresh initialisation."""
    raw = open(path, "rb").read()
    assert raw[:8] == MAGIC, f"{path}: not a DUETLSTM file"
    version = struct.unpack("<I", raw[8:12])[0]
    if version == 1:
        _, d, h, o, delay, rate, fps, fft = struct.unpack("<8I", raw[8:40])
        heads, start = 0, 40
    else:
        _, d, h, o, delay, rate, fps, fft, heads = struct.unpack("<9I", raw[8:44])
        start = 48
    arr = np.frombuffer(raw[start:], dtype="<f4")
    lstm, fc = model.lstm, model.fc
    pos = 2 * d  # skip inMean, inStd (recomputed from the data)
    for p in (lstm.weight_ih_l0, lstm.weight_hh_l0, lstm.bias_ih_l0, lstm.bias_hh_l0):
        n = p.numel()
        with torch.no_grad():
            p.copy_(torch.tensor(arr[pos:pos + n].reshape(p.shape)))
        pos += n
    rows = min(o + heads, fc.out_features)
    w = arr[pos:pos + (o + heads) * h].reshape(o + heads, h)
    b = arr[pos + (o + heads) * h:pos + (o + heads) * (h + 1)]
    with torch.no_grad():
        fc.weight[:rows] = torch.tensor(w[:rows])
        fc.bias[:rows] = torch.tensor(b[:rows])


def load(data):
    """Every piece of one or more data folders (comma-separated)."""
    if "," in data:
        return [p for d in data.split(",") for p in load(d)]
    index = json.load(open(os.path.join(data, "index.json")))
    pieces = []
    for p in index:
        n, d, o = p["frames"], p["bands"], p["outputs"]
        x = np.fromfile(os.path.join(data, p["name"] + ".features.f32"), dtype="<f4").reshape(n, d)
        y = np.fromfile(os.path.join(data, p["name"] + ".poses.f32"), dtype="<f4").reshape(n, o)
        pieces.append((x, y, p["downbeats"]))
    return pieces


def attack_targets(y):
    """Per frame and axis of the right wrist: 1 at an attack, 0.5 beside it (the metric forgives
    a frame either way), else 0."""
    t = np.zeros((len(y), 3), dtype=np.float32)
    for axis in range(3):
        a = attack_frames(y[:, 3 * RWRIST + axis])
        for k, v in ((-1, 0.5), (1, 0.5), (0, 1.0)):
            i = np.clip(a + k, 0, len(y) - 1)
            t[i, axis] = np.maximum(t[i, axis], v)
    return t


def samples(pieces, length, delay, heads=0):
    xs, ys = [], []
    for x, y, downbeats in pieces:
        if heads:
            y = np.concatenate([y, attack_targets(y)], axis=1)
        for b in downbeats:
            if b + length + delay <= len(x):
                xs.append(x[b:b + length + delay])
                ys.append(y[b:b + length])
    return np.stack(xs), np.stack(ys)


THRESHOLDS = (0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6)  # tried on the held-out pieces; the best is written
RWRIST = 14  # animator/motion/pose.hpp: the right wrist's x, y, z are outputs 42..44


def attack_frames(s):
    """The frames where the first difference changes sign (a zero difference keeps the direction),
    as tools/duet/eval_motion.cpp's attackFrames."""
    d = np.sign(np.diff(s))
    idx = np.nonzero(d)[0]
    sg = d[idx]
    return idx[1:][sg[1:] != sg[:-1]]


def attack_f1(truth, pred, delta=1):
    """One hit per true attack within +-delta frames, as scoreAttacks."""
    if len(truth) == 0 and len(pred) == 0:
        return 1.0
    hits, j = 0, 0
    for t in truth:
        while j < len(pred) and pred[j] < t - delta:
            j += 1
        if j < len(pred) and pred[j] <= t + delta:
            hits += 1
            j += 1
    p = hits / len(pred) if len(pred) else 0.0
    r = hits / len(truth) if len(truth) else 0.0
    return 2 * p * r / (p + r) if p + r > 0 else 0.0


def median5(y):
    """AudioModel::predict's 5-frame running median (the window shrinks at the ends)."""
    out = np.empty_like(y)
    for i in range(len(y)):
        out[i] = np.median(y[max(0, i - 2):i + 3], axis=0)
    return out


def isotonic(y, increasing):
    """The closest (least squares) monotone sequence: pool adjacent violators."""
    z = y if increasing else -y
    vals, weights, lens = [], [], []
    for v in z:
        vals.append(float(v)); weights.append(1.0); lens.append(1)
        while len(vals) > 1 and vals[-2] > vals[-1]:
            v2, w2, l2 = vals.pop(), weights.pop(), lens.pop()
            vals[-1] = (vals[-1] * weights[-1] + v2 * w2) / (weights[-1] + w2)
            weights[-1] += w2
            lens[-1] += l2
    out = np.concatenate([np.full(n, v) for v, n in zip(vals, lens)])
    return out if increasing else -out


def pick_attacks(p, threshold, radius=2):
    """Frames whose probability reaches the threshold and is the largest within +-radius (the
    first of equals), as AudioModel::predict picks them."""
    out = []
    for t in range(len(p)):
        lo, hi = max(0, t - radius), min(len(p), t + radius + 1)
        if p[t] >= threshold and p[t] == p[lo:hi].max() and not (p[lo:t] == p[t]).any():
            out.append(t)
    return out


def shape_strokes(s, attacks, ramp=1e-5):
    """The series made monotone between consecutive attacks, alternating direction, the start
    direction the one closer to the series; a ramp of `ramp` per frame keeps each stroke strictly
    monotone, so the turns fall on the attacks. As AudioModel::predict does."""
    bounds = [0] + [a for a in attacks if 0 < a < len(s) - 1] + [len(s) - 1]
    best = None
    for first in (1, -1):
        out, d, last_end = s.copy(), first, 0.0
        for k, (a, e) in enumerate(zip(bounds[:-1], bounds[1:])):
            out[a:e + 1] = isotonic(s[a:e + 1], d > 0) + d * ramp * np.arange(e - a + 1)
            if k > 0:  # the turn frame is the extreme of both strokes it joins
                out[a] = max(last_end, out[a]) + ramp if d < 0 else min(last_end, out[a]) - ramp
            last_end = out[e]
            d = -d
        err = np.abs(out - s).sum()
        if best is None or err < best[0]:
            best = (err, out)
    return best[1]


def predict_piece(model, xz, out_mean, out_std, delay, heads=0):
    """The pose of every frame of one piece before any stroke shaping, as AudioModel::predict
    computes it (the last frame's features repeated `delay` times after the end), and the attack
    probabilities (T x heads)."""
    x = np.vstack([xz, np.repeat(xz[-1:], delay, 0)])
    with torch.no_grad():
        z = model(torch.tensor(x, dtype=torch.float32)[None])[0].numpy()[delay:]
    o = z.shape[1] - heads
    y = median5(z[:, :o] * out_std + out_mean)
    return y, 1.0 / (1.0 + np.exp(-z[:, o:]))


def shaped(y, probs, threshold):
    y = y.copy()
    for axis in range(probs.shape[1]):
        c = 3 * RWRIST + axis
        y[:, c] = shape_strokes(y[:, c], pick_attacks(probs[:, axis], threshold))
    return y


def held_out_f1(model, val, out_mean, out_std, delay, heads=0, thresholds=(0.5,)):
    """Mean over the held-out pieces of the attack F1 per axis (x, y, z) and the L1, for each
    threshold (with attack heads); returns (f1, l1, threshold) of the best threshold."""
    model.eval()
    preds = [(predict_piece(model, xz, out_mean, out_std, delay, heads), y) for xz, y in val]
    best = None
    for th in (thresholds if heads else (None,)):
        f1, l1 = np.zeros(3), 0.0
        for (pose, probs), y in preds:
            pred = shaped(pose, probs, th) if heads else pose
            for axis in range(3):
                c = 3 * RWRIST + axis
                f1[axis] += attack_f1(attack_frames(y[:, c]), attack_frames(pred[:, c]))
            l1 += np.abs(pred - y).mean()
        f1, l1 = f1 / len(val), l1 / len(val)
        if best is None or f1.mean() > best[0].mean():
            best = (f1, l1, th if th is not None else 0.5)
    return best


def train(args):
    torch.manual_seed(args.seed)
    np.random.seed(args.seed)
    torch.set_num_threads(args.threads or max(1, os.cpu_count() or 1))
    pieces = load(args.data)
    val_raw = []
    if args.val_data:
        val_raw = load(args.val_data)
    elif args.val_pieces:
        if args.val_pieces >= len(pieces):
            sys.exit(f"train-motion: --val-pieces {args.val_pieces} leaves no piece to train on ({len(pieces)} in all)")
        order = np.random.permutation(len(pieces))
        val_raw = [pieces[i] for i in order[:args.val_pieces]]
        pieces = [pieces[i] for i in order[args.val_pieces:]]
    allx = np.concatenate([p[0] for p in pieces]); ally = np.concatenate([p[1] for p in pieces])
    in_mean, in_std = allx.mean(0), np.maximum(allx.std(0), 1e-3)
    out_mean, out_std = ally.mean(0), np.maximum(ally.std(0), 1e-3)
    norm = [((x - in_mean) / in_std, (y - out_mean) / out_std, b) for x, y, b in pieces]
    heads = 3 if args.attack_heads else 0
    X, Y = samples(norm, args.length, args.delay, heads)
    X, Y = torch.tensor(X, dtype=torch.float32), torch.tensor(Y, dtype=torch.float32)
    val = [((x - in_mean) / in_std, y) for x, y, _ in val_raw]
    print(f"train-motion: {len(pieces)} pieces, {len(allx)} frames, {len(X)} samples of {args.length} frames"
          f"{f', {len(val)} pieces held out' if val else ''}", flush=True)
    model = Model(X.shape[2], args.hidden, Y.shape[2], 0.1)
    o = Y.shape[2] - heads
    pos_weight = None
    if heads:
        frac = float((Y[:, :, o:] > 0).float().mean())
        pos_weight = torch.full((heads,), min(10.0, (1 - frac) / max(frac, 1e-6)))
    if args.init:
        read_weights(args.init, model)
        print(f"train-motion: continuing from {args.init}", flush=True)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3, betas=(0.9, 0.98), eps=1e-9)
    loss_fn = nn.L1Loss()
    # The velocity term in units of the data's mean frame-to-frame motion (z-scored), so that a
    # weight of 1 makes it about as large as the position term.
    vel_scale = 1.0 / max(float(np.abs(np.diff(Y[:, :, :o].numpy(), axis=1)).mean()), 1e-6)
    bce = nn.BCEWithLogitsLoss(pos_weight=pos_weight) if heads else None
    start = time.time()
    best, since_best = -1.0, 0
    per_epoch = min(args.samples_per_epoch or len(X), len(X))
    for epoch in range(args.epochs):
        model.train()
        perm = torch.randperm(len(X))[:per_epoch]
        total = 0.0
        for i in range(0, per_epoch, args.batch):
            idx = perm[i:i + args.batch]
            full = model(X[idx])[:, args.delay:, :]  # the pose of frame t comes out at step t + delay
            out, target = full[:, :, :o], Y[idx][:, :, :o]
            loss = loss_fn(out, target)
            if args.velocity_weight:
                dv = (out[:, 1:] - out[:, :-1]) - (target[:, 1:] - target[:, :-1])
                loss = loss + args.velocity_weight * (dv.abs() * vel_scale).mean()
            if heads:
                loss = loss + args.attack_weight * bce(full[:, :, o:], Y[idx][:, :, o:])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        line = f"train-motion: epoch {epoch + 1}/{args.epochs}: loss {total / per_epoch:.4f}"
        if val:
            f1, l1, th = held_out_f1(model, val, out_mean, out_std, args.delay, heads, THRESHOLDS)
            line += f", held-out L1 {l1:.4f} F1 x {f1[0]:.3f} y {f1[1]:.3f} z {f1[2]:.3f} avg {f1.mean():.3f}"
            if heads:
                line += f" (threshold {th:.2f})"
            if f1.mean() > best:
                best, since_best = f1.mean(), 0
                write_weights(args.out, model, in_mean, in_std, out_mean, out_std, args.delay, heads=heads, threshold=th)
                line += " (best: written)"
            else:
                since_best += 1
        print(line + f", {time.time() - start:.0f} s", flush=True)
        if val and args.patience and since_best >= args.patience:
            print(f"train-motion: no better held-out F1 for {args.patience} epochs: stopping", flush=True)
            break
        if args.minutes and time.time() - start > 60 * args.minutes:
            print("train-motion: time budget reached", flush=True)
            break
    if not val:
        model.eval()
        write_weights(args.out, model, in_mean, in_std, out_mean, out_std, args.delay, heads=heads)
        print(f"train-motion: wrote {args.out}", flush=True)
    else:
        print(f"train-motion: wrote {args.out} (held-out F1 avg {best:.3f})", flush=True)


def parity(out_dir):
    """Small random models (without and with attack heads), a random input, and the networks' raw
    outputs, for the C++ test."""
    torch.manual_seed(7)
    os.makedirs(out_dir, exist_ok=True)
    d, h, o, t = 6, 5, 45, 12
    model = Model(d, h, o).eval()
    x = torch.randn(1, t, d)
    with torch.no_grad():
        y = model(x)[0]
    write_weights(os.path.join(out_dir, "parity.bin"), model, np.zeros(d), np.ones(d), np.zeros(o), np.ones(o), delay=2)
    np.ascontiguousarray(x[0].numpy(), dtype="<f4").tofile(os.path.join(out_dir, "parity-input.f32"))
    np.ascontiguousarray(y.numpy(), dtype="<f4").tofile(os.path.join(out_dir, "parity-output.f32"))
    heads = Model(d, h, o + 3).eval()
    with torch.no_grad():
        yh = heads(x)[0]
    write_weights(os.path.join(out_dir, "parity-heads.bin"), heads, np.zeros(d), np.ones(d), np.zeros(o), np.ones(o),
                  delay=2, heads=3, threshold=0.4)
    np.ascontiguousarray(yh.numpy(), dtype="<f4").tofile(os.path.join(out_dir, "parity-heads-output.f32"))
    print(f"train-motion: parity fixtures in {out_dir} (D {d}, H {h}, O {o} and {o} + 3 heads, T {t})")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data"); ap.add_argument("--out"); ap.add_argument("--parity")
    ap.add_argument("--epochs", type=int, default=30); ap.add_argument("--minutes", type=float, default=0)
    ap.add_argument("--length", type=int, default=300); ap.add_argument("--delay", type=int, default=6)
    ap.add_argument("--hidden", type=int, default=200); ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--init", help="continue from this weight file")
    ap.add_argument("--val-pieces", type=int, default=0, help="hold out N pieces; keep the weights with their best F1")
    ap.add_argument("--val-data", help="held-out pieces from these folders instead of --val-pieces")
    ap.add_argument("--samples-per-epoch", type=int, default=0, help="draw N samples per epoch (default: all)")
    ap.add_argument("--velocity-weight", type=float, default=0.0, help="weight of the L1 of frame differences")
    ap.add_argument("--patience", type=int, default=0, help="stop after N epochs without a better held-out F1")
    ap.add_argument("--attack-heads", action="store_true",
                    help="three more outputs: the right wrist's attack probability per axis (weight file v2)")
    ap.add_argument("--attack-weight", type=float, default=1.0, help="weight of the attack heads' loss")
    ap.add_argument("--threads", type=int, default=0, help="torch threads (default: every core)")
    a = ap.parse_args()
    if a.parity:
        parity(a.parity)
    elif a.data and a.out:
        train(a)
    else:
        ap.error("need --data DIR --out FILE, or --parity DIR")
