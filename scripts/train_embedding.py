#!/usr/bin/python3
"""Trains the tracker's frame embedding with a hidden layer (tracker/embedding.hpp, version 2).

The material is the C++ trainer's (`duet-train-embedding --export FILE`): random piano textures,
each rendered several times through other pianos, rooms, noise, the violin leaking and (with
`--perform`) another pianist's loudness, lengths, spread and pedal, all with the same timing, so
frame t of one rendering is frame t of another. The linear projection of a version 1 model
(`--init`, the discriminant analysis) is the start, and a hidden layer is added as a residual:

    z = x - mean,   e = W z + W2 relu(W1 z + b1),   cost = 1 - <e/|e|, e'/|e'|>

The loss is the DTW's question, asked of every frame: among the frames of another rendering near
in time (5-100 frames away) and the same moment, is the same moment the closest? (InfoNCE over
cosine similarities, temperature --temperature.) W starts at the projection, W2 at zero, so
training starts from the version 1 model's embedding.

Usage: scripts/train_embedding.py --data FILE --init models/frame-embedding-v1.bin --out FILE
           [--hidden 128] [--steps 4000] [--batch 256] [--negatives 32] [--lr 1e-3]
           [--temperature 0.1] [--val-textures 2] [--threads 2] [--seed 1] [--weight-decay 1e-4]
           [--eval-every 1000] [--keep-scale 0]
The weights written are those of the best held-out check (the first --val-textures textures of
the export, never trained on), so a longer run cannot make the file worse.
"""
import argparse, struct, sys, time
import numpy as np
import torch

MAGIC = b"DUETEMB\0"


def read_model(path):
    """A version 1 (or 2) weight file: header fields, eigenvalues, mean, W (and the hidden layer)."""
    with open(path, "rb") as f:
        b = f.read()
    if b[:8] != MAGIC:
        sys.exit(f"{path}: not a frame-embedding model")
    o = 8
    def u32():
        nonlocal o
        v = struct.unpack_from("<I", b, o)[0]
        o += 4
        return v
    version, bins, lags, onsets, out, rate, hop, window = (u32() for _ in range(8))
    lag_list = [u32() for _ in range(lags)]
    n_in = (bins + 1) * (lags + (1 if onsets else 0))
    def floats(n):
        nonlocal o
        v = np.frombuffer(b, dtype="<f4", count=n, offset=o).copy()
        o += 4 * n
        return v
    eig = floats(out)
    mean = floats(n_in)
    w = floats(n_in * out).reshape(out, n_in)
    return dict(version=version, bins=bins, lags=lag_list, onsets=onsets, out=out, rate=rate, hop=hop,
                window=window, eig=eig, mean=mean, w=w, n_in=n_in)


def write_model(path, m, b1, w1, w2):
    with open(path, "wb") as f:
        f.write(MAGIC)
        f.write(struct.pack("<8I", 2, m["bins"], len(m["lags"]), m["onsets"], m["out"], m["rate"], m["hop"], m["window"]))
        f.write(struct.pack(f"<{len(m['lags'])}I", *m["lags"]))
        for a in (m["eig"], m["mean"], m["w"]):
            f.write(np.ascontiguousarray(a, dtype="<f4").tobytes())
        f.write(struct.pack("<I", len(b1)))
        for a in (b1, w1, w2):
            f.write(np.ascontiguousarray(a, dtype="<f4").tobytes())


def read_data(path):
    """`duet-train-embedding --export`: "DUETEMBX", then per texture uint32 frames, renderings,
    inputs and renderings x frames x inputs float32."""
    textures = []
    with open(path, "rb") as f:
        if f.read(8) != b"DUETEMBX":
            sys.exit(f"{path}: not an embedding export")
        while True:
            head = f.read(12)
            if not head:
                break
            n, r, d = struct.unpack("<3I", head)
            a = np.fromfile(f, dtype="<f4", count=n * r * d)
            if a.size != n * r * d:
                sys.exit(f"{path}: truncated")
            textures.append(a.reshape(r, n, d))
    return textures


class Embedding(torch.nn.Module):
    def __init__(self, m, hidden):
        super().__init__()
        self.mean = torch.nn.Parameter(torch.tensor(m["mean"]), requires_grad=False)
        self.w = torch.nn.Parameter(torch.tensor(m["w"]))
        self.l1 = torch.nn.Linear(m["n_in"], hidden)
        self.w2 = torch.nn.Parameter(torch.zeros(m["out"], hidden))

    def forward(self, x):
        z = x - self.mean
        e = z @ self.w.T + torch.relu(self.l1(z)) @ self.w2.T
        return torch.nn.functional.normalize(e, dim=-1)


def batch(textures, rng, size, negatives):
    """Anchors (one rendering), their same moments (another) and negatives near them (another)."""
    t = textures[rng.integers(len(textures))]
    r, n, _ = t.shape
    i = rng.integers(100, n - 100, size)
    a = rng.integers(r, size=size)
    b = (a + rng.integers(1, r, size=size)) % r
    off = rng.integers(5, 101, (size, negatives)) * rng.choice([-1, 1], (size, negatives))
    j = i[:, None] + off
    return (torch.from_numpy(t[a, i]), torch.from_numpy(t[b, i]), torch.from_numpy(t[b[:, None], j]))


def top1(model, textures):
    """The trainer's check on these textures: is the same moment cheaper than every frame 3-50 away?"""
    hits = total = 0
    with torch.no_grad():
        for t in textures:
            e = model(torch.from_numpy(t))  # r x n x out
            r, n, _ = e.shape
            for a in range(r):
                b = (a + 1) % r
                for i in range(60, n - 60, 3):
                    s = (e[b, i - 50:i + 51] @ e[a, i]).clone()
                    same = float(s[50])
                    s[48:53] = -2
                    hits += int(same > float(s.max()))
                    total += 1
    return 100.0 * hits / max(total, 1)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True)
    ap.add_argument("--init", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--hidden", type=int, default=128)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--negatives", type=int, default=32)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--temperature", type=float, default=0.1)
    ap.add_argument("--val-textures", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--weight-decay", type=float, default=1e-4)
    ap.add_argument("--eval-every", type=int, default=1000)
    ap.add_argument("--keep-scale", type=float, default=0.0,
                    help="adds this x the mean squared difference between the batch's cosine similarities and "
                         "those of the --init model: the tracker's thresholds are costs on that model's scale")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    rng = np.random.default_rng(a.seed)
    m = read_model(a.init)
    textures = read_data(a.data)
    if textures[0].shape[2] != m["n_in"]:
        sys.exit(f"the export's inputs ({textures[0].shape[2]}) are not the model's ({m['n_in']})")
    val, train = textures[:a.val_textures], textures[a.val_textures:]
    print(f"{len(train)} training textures, {len(val)} held out; {textures[0].shape[0]} renderings each", flush=True)
    model = Embedding(m, a.hidden)
    w0, mean0 = torch.tensor(m["w"]), torch.tensor(m["mean"])
    def initial(x):  # the --init model's embedding (its projection alone), fixed
        return torch.nn.functional.normalize((x - mean0) @ w0.T, dim=-1)
    print(f"start: held-out top-1 {top1(model, val):.1f}%", flush=True)
    opt = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], lr=a.lr, weight_decay=a.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, a.steps)
    best, best_state, t0 = -1.0, None, time.time()
    for step in range(1, a.steps + 1):
        xa, xp, xn = batch(train, rng, a.batch, a.negatives)
        ea, ep, en = model(xa), model(xp), model(xn)
        logits = torch.cat([(ea * ep).sum(-1, keepdim=True), torch.einsum("bd,bkd->bk", ea, en)], 1) / a.temperature
        loss = torch.nn.functional.cross_entropy(logits, torch.zeros(a.batch, dtype=torch.long))
        if a.keep_scale > 0:
            with torch.no_grad():
                ia, ip, inn = initial(xa), initial(xp), initial(xn)
                s0 = torch.cat([(ia * ip).sum(-1, keepdim=True), torch.einsum("bd,bkd->bk", ia, inn)], 1)
            loss = loss + a.keep_scale * ((logits * a.temperature - s0) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if step % a.eval_every == 0 or step == a.steps:
            score = top1(model, val)
            print(f"step {step}: loss {loss.item():.3f}, held-out top-1 {score:.1f}% ({time.time() - t0:.0f} s)", flush=True)
            if score > best:
                best, best_state = score, {k: v.clone() for k, v in model.state_dict().items()}
    model.load_state_dict(best_state)
    m["w"] = model.w.detach().numpy()
    write_model(a.out, m, model.l1.bias.detach().numpy(), model.l1.weight.detach().numpy(), model.w2.detach().numpy())
    print(f"wrote {a.out} (held-out top-1 {best:.1f}%)")


if __name__ == "__main__":
    main()
