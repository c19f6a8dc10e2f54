#!/usr/bin/python3
"""Trains the paper's audio-to-body model (Section 5.2) on data made by `duet motion-data`.

128-band log-mel features at 30 fps -> LSTM (200 hidden) -> fully connected -> 45 outputs (15
joints x 3), the output delayed by 6 frames. Samples of 300 frames are cut at downbeats; inputs
and outputs are z-scored with the training set's statistics; L1 loss; Adam (beta1 0.9, beta2
0.98, eps 1e-9, lr 0.001); dropout 0.1 on the LSTM's output. Writes the weight file that
animator/motion/audio_model.hpp reads (its layout is documented there).

Usage: scripts/train-motion --data DIR --out models/motion-lstm.bin [--epochs 30] [--minutes 20] [--init FILE]
       scripts/train-motion --parity DIR   (a small random model, an input and its output, for the C++ test)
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


def write_weights(path, model, in_mean, in_std, out_mean, out_std, delay, rate=22050, fps=30, fft=2048):
    lstm, fc = model.lstm, model.fc
    d, h, o = lstm.input_size, lstm.hidden_size, fc.out_features
    with open(path, "wb") as f:
        f.write(MAGIC)
        f.write(struct.pack("<8I", 1, d, h, o, delay, rate, fps, fft))
        for a in (in_mean, in_std, lstm.weight_ih_l0, lstm.weight_hh_l0, lstm.bias_ih_l0, lstm.bias_hh_l0,
                  fc.weight, fc.bias, out_mean, out_std):
            arr = a.detach().cpu().numpy() if torch.is_tensor(a) else np.asarray(a)
            f.write(np.ascontiguousarray(arr, dtype="<f4").tobytes())


def read_weights(path, model):
    """Loads a weight file written by write_weights (to continue training from it)."""
    raw = open(path, "rb").read()
    assert raw[:8] == MAGIC, f"{path}: not a DUETLSTM file"
    version, d, h, o, delay, rate, fps, fft = struct.unpack("<8I", raw[8:40])
    arr = np.frombuffer(raw[40:], dtype="<f4")
    lstm, fc = model.lstm, model.fc
    pos = 2 * d  # skip inMean, inStd (recomputed from the data)
    for p in (lstm.weight_ih_l0, lstm.weight_hh_l0, lstm.bias_ih_l0, lstm.bias_hh_l0, fc.weight, fc.bias):
        n = p.numel()
        with torch.no_grad():
            p.copy_(torch.tensor(arr[pos:pos + n].reshape(p.shape)))
        pos += n


def load(data):
    index = json.load(open(os.path.join(data, "index.json")))
    pieces = []
    for p in index:
        n, d, o = p["frames"], p["bands"], p["outputs"]
        x = np.fromfile(os.path.join(data, p["name"] + ".features.f32"), dtype="<f4").reshape(n, d)
        y = np.fromfile(os.path.join(data, p["name"] + ".poses.f32"), dtype="<f4").reshape(n, o)
        pieces.append((x, y, p["downbeats"]))
    return pieces


def samples(pieces, length, delay):
    xs, ys = [], []
    for x, y, downbeats in pieces:
        for b in downbeats:
            if b + length + delay <= len(x):
                xs.append(x[b:b + length + delay])
                ys.append(y[b:b + length])
    return np.stack(xs), np.stack(ys)


def train(args):
    torch.manual_seed(args.seed)
    np.random.seed(args.seed)
    torch.set_num_threads(max(1, os.cpu_count() or 1))
    pieces = load(args.data)
    allx = np.concatenate([p[0] for p in pieces]); ally = np.concatenate([p[1] for p in pieces])
    in_mean, in_std = allx.mean(0), np.maximum(allx.std(0), 1e-3)
    out_mean, out_std = ally.mean(0), np.maximum(ally.std(0), 1e-3)
    norm = [((x - in_mean) / in_std, (y - out_mean) / out_std, b) for x, y, b in pieces]
    X, Y = samples(norm, args.length, args.delay)
    X, Y = torch.tensor(X, dtype=torch.float32), torch.tensor(Y, dtype=torch.float32)
    print(f"train-motion: {len(pieces)} pieces, {len(allx)} frames, {len(X)} samples of {args.length} frames", flush=True)
    model = Model(X.shape[2], args.hidden, Y.shape[2], 0.1)
    if args.init:
        read_weights(args.init, model)
        print(f"train-motion: continuing from {args.init}", flush=True)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3, betas=(0.9, 0.98), eps=1e-9)
    loss_fn = nn.L1Loss()
    start = time.time()
    for epoch in range(args.epochs):
        model.train()
        perm = torch.randperm(len(X))
        total = 0.0
        for i in range(0, len(X), args.batch):
            idx = perm[i:i + args.batch]
            out = model(X[idx])[:, args.delay:, :]  # the pose of frame t comes out at step t + delay
            loss = loss_fn(out, Y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        print(f"train-motion: epoch {epoch + 1}/{args.epochs}: L1 (z-scored) {total / len(X):.4f}, "
              f"{time.time() - start:.0f} s", flush=True)
        if args.minutes and time.time() - start > 60 * args.minutes:
            print("train-motion: time budget reached", flush=True)
            break
    model.eval()
    write_weights(args.out, model, in_mean, in_std, out_mean, out_std, args.delay)
    print(f"train-motion: wrote {args.out}", flush=True)


def parity(out_dir):
    """A small random model, a random input, and the network's raw output, for the C++ test."""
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
    print(f"train-motion: parity fixture in {out_dir} (D {d}, H {h}, O {o}, T {t})")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data"); ap.add_argument("--out"); ap.add_argument("--parity")
    ap.add_argument("--epochs", type=int, default=30); ap.add_argument("--minutes", type=float, default=0)
    ap.add_argument("--length", type=int, default=300); ap.add_argument("--delay", type=int, default=6)
    ap.add_argument("--hidden", type=int, default=200); ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--init", help="continue from this weight file")
    a = ap.parse_args()
    if a.parity:
        parity(a.parity)
    elif a.data and a.out:
        train(a)
    else:
        ap.error("need --data DIR --out FILE, or --parity DIR")
