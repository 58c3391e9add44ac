#!/usr/bin/env python3
"""The PyTorch reference of aggrevated's parsing policies, for scripts/bench_reference.sh.

Reads the fixture that `aggrevated bench reference --out DIR` wrote (the parameters, one fixed
batch, and what aggrevated computed on it), rebuilds the dual-LSTM seq2seq and the MLP[1000]
policies in idiomatic PyTorch with those parameters, checks that they compute the same Eq. 7
loss and gradient, the same K per-episode score vectors (through their Gram matrix, S g and two
whole rows) and the same natural direction, then times the same two iterations:

- regular: roll-out (encoder, then every decoder step of all K rows, sampling), forward and
  backward of the Eq. 7 loss, an SGD step;
- natural: the same roll-out and gradient, the K score vectors grad log rho(tau_i), the
  Woodbury solve of (c^2 S^T S + lambda I) x = g and the KL-bounded step.

Per-episode score vectors are the slow part of an autograd framework. Two ways are timed and
the faster counts: a forward and backward per episode ("loop") and torch.func's vmap of grad
over a hand-written LSTM ("vmap"); a third, K backward passes through one batched graph
("retain"), computes the agreement check's scores.

Prints one JSON object. Usage: torch_reference.py FIXTURE_DIR --threads N [--repeats R]
"""

import argparse
import json
import math
import os
import statistics
import sys
import time

import numpy as np
import torch
from torch import nn
from torch.nn.utils.rnn import pack_padded_sequence, pad_packed_sequence


def load(dir_, name, dtype, shape):
    a = np.fromfile(os.path.join(dir_, name), dtype=dtype)
    return torch.from_numpy(a.reshape(shape).copy())


class Fixture:
    def __init__(self, d):
        with open(os.path.join(d, "fixture.json")) as f:
            self.h = json.load(f)
        c = self.h["config"]
        self.cfg = c
        self.k, self.t, self.te = self.h["episodes"], self.h["steps"], self.h["context_steps"]
        din, a = c["input_dim"], c["actions"]
        self.lengths = torch.tensor(self.h["lengths"])
        self.ctx_lengths = torch.tensor(self.h["context_lengths"])
        self.ctx = load(d, "context.f32", "<f4", (self.te, self.k, din))
        self.obs = load(d, "obs.f32", "<f4", (self.t, self.k, din))
        self.legal = load(d, "legal.u8", "u1", (self.t, self.k, a)).bool()
        self.adv = load(d, "advantages.f32", "<f4", (self.t, self.k, a))
        self.actions = load(d, "actions.i32", "<i4", (self.t, self.k)).long()
        self.valid = torch.arange(self.t)[:, None] < self.lengths[None, :]
        # Padded steps: every action legal, so that a masked softmax stays finite there.
        self.legal_any = self.legal | ~self.valid[:, :, None]
        self.dir = d

    def ours(self, name):
        e = self.h[name]
        n = e["params"]
        return {
            "params": load(self.dir, f"{name}_params.f32", "<f4", (n,)),
            "grad": load(self.dir, f"{name}_grad.f32", "<f4", (n,)),
            "gram": load(self.dir, f"{name}_gram.f64", "<f8", (self.k, self.k)),
            "scores_g": load(self.dir, f"{name}_scores_g.f64", "<f8", (self.k,)),
            "score_rows": load(self.dir, f"{name}_score_rows.f32", "<f4", (2, n)),
            "direction": load(self.dir, f"{name}_direction.f32", "<f4", (n,)),
            "blocks": {b["name"]: b for b in e["blocks"]},
            "loss": e["loss"],
            "eta": e["eta"],
            "rows": e["score_rows"],
        }


def block(flat, b):
    return flat[b["offset"] : b["offset"] + b["rows"] * b["cols"]].view(b["rows"], b["cols"])


class Seq2Seq(nn.Module):
    """aggrevated's seq2seq policy: encoder LSTM, its final state starts the decoder LSTM,
    a linear layer to the logits. Gate order i, f, g, o is PyTorch's as well as ours."""

    def __init__(self, din, hidden, actions):
        super().__init__()
        self.enc = nn.LSTM(din, hidden)
        self.dec = nn.LSTM(din, hidden)
        self.out = nn.Linear(hidden, actions)

    def load_ours(self, flat, blocks):
        with torch.no_grad():
            for name, lstm in (("enc", self.enc), ("dec", self.dec)):
                lstm.weight_ih_l0.copy_(block(flat, blocks[f"{name}.wx"]).t())
                lstm.weight_hh_l0.copy_(block(flat, blocks[f"{name}.wh"]).t())
                lstm.bias_ih_l0.copy_(block(flat, blocks[f"{name}.b"])[0])
                lstm.bias_hh_l0.zero_()
            self.out.weight.copy_(block(flat, blocks["out.w"]).t())
            self.out.bias.copy_(block(flat, blocks["out.b"])[0])

    def flat_grad(self, blocks, n, grads=None):
        """The gradient in our flat layout. PyTorch's two LSTM biases enter the gates as their
        sum, our one bias, so each has our bias's gradient; the input one is taken."""
        g = grads or {k: p.grad for k, p in self.named_parameters()}
        flat = torch.zeros(n)
        put = lambda name, v: block(flat, blocks[name]).copy_(v)
        for name in ("enc", "dec"):
            put(f"{name}.wx", g[f"{name}.weight_ih_l0"].t())
            put(f"{name}.wh", g[f"{name}.weight_hh_l0"].t())
            put(f"{name}.b", g[f"{name}.bias_ih_l0"][None, :])
        put("out.w", g["out.weight"].t())
        put("out.b", g["out.bias"][None, :])
        return flat

    def encode(self, fx):
        packed = pack_padded_sequence(fx.ctx, fx.ctx_lengths, enforce_sorted=False)
        _, state = self.enc(packed)
        return state

    def logits(self, fx):
        state = self.encode(fx)
        packed = pack_padded_sequence(fx.obs, fx.lengths, enforce_sorted=False)
        y, _ = self.dec(packed, state)
        y, _ = pad_packed_sequence(y, total_length=fx.t)
        return self.out(y)

    def rollout(self, fx, gen):
        with torch.no_grad():
            h, c = self.encode(fx)
            for t in range(fx.t):
                y, (h, c) = self.dec(fx.obs[t : t + 1], (h, c))
                p = masked_softmax(self.out(y[0]), fx.legal_any[t])
                torch.multinomial(p, 1, generator=gen)


class Mlp(nn.Module):
    """aggrevated's MLP policy: one ReLU layer, then the logits."""

    def __init__(self, din, hidden, actions):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(din, hidden), nn.ReLU(), nn.Linear(hidden, actions))

    def load_ours(self, flat, blocks):
        with torch.no_grad():
            for i in (0, 1):
                self.net[2 * i].weight.copy_(block(flat, blocks[f"mlp.{i}.w"]).t())
                self.net[2 * i].bias.copy_(block(flat, blocks[f"mlp.{i}.b"])[0])

    def flat_grad(self, blocks, n, grads=None):
        g = grads or {k: p.grad for k, p in self.named_parameters()}
        flat = torch.zeros(n)
        for i in (0, 1):
            block(flat, blocks[f"mlp.{i}.w"]).copy_(g[f"net.{2 * i}.weight"].t())
            block(flat, blocks[f"mlp.{i}.b"]).copy_(g[f"net.{2 * i}.bias"][None, :])
        return flat

    def logits(self, fx):
        # Only the valid steps go through the network (17% of a padded K = 50 batch is padding).
        out = torch.zeros(fx.t, fx.k, self.net[2].out_features)
        out[fx.valid] = self.net(fx.obs[fx.valid])
        return out

    def rollout(self, fx, gen):
        with torch.no_grad():
            for t in range(fx.t):
                p = masked_softmax(self.net(fx.obs[t]), fx.legal_any[t])
                torch.multinomial(p, 1, generator=gen)


def masked_softmax(logits, legal):
    return torch.softmax(logits.masked_fill(~legal, -math.inf), dim=-1)


def log_probs(logits, fx):
    return torch.log_softmax(logits.masked_fill(~fx.legal_any, -math.inf), dim=-1)


def eq7_loss(logits, fx):
    """Eq. 7: sum over valid steps of sum_a pi(a|s) A(s, a) over legal actions."""
    p = torch.softmax(logits.masked_fill(~fx.legal_any, -math.inf), dim=-1)
    w = (fx.legal & fx.valid[:, :, None]).to(p.dtype)
    return (p * fx.adv * w).sum()


def episode_log_rho(logits, fx):
    """log rho(tau_e) = sum_t log pi(a_t | s_t) per episode, (K,)."""
    lp = log_probs(logits, fx).gather(2, fx.actions[:, :, None])[:, :, 0]
    return torch.where(fx.valid, lp, torch.zeros_like(lp)).sum(0)


class EpisodeView:
    """Episode e of the batch alone (batch size 1, no padding)."""

    def __init__(self, fx, e):
        n, m = int(fx.lengths[e]), int(fx.ctx_lengths[e])
        self.k, self.t = 1, n
        self.lengths, self.ctx_lengths = fx.lengths[e : e + 1], fx.ctx_lengths[e : e + 1]
        self.ctx = fx.ctx[:m, e : e + 1]
        self.obs = fx.obs[:n, e : e + 1]
        self.legal = fx.legal[:n, e : e + 1]
        self.legal_any = fx.legal_any[:n, e : e + 1]
        self.adv = fx.adv[:n, e : e + 1]
        self.actions = fx.actions[:n, e : e + 1]
        self.valid = torch.ones(n, 1, dtype=torch.bool)


def scores_loop(model, fx):
    rows = []
    for e in range(fx.k):
        model.zero_grad(set_to_none=True)
        episode_log_rho(model.logits(EpisodeView(fx, e)), EpisodeView(fx, e)).sum().backward()
        rows.append(torch.cat([p.grad.reshape(-1) for p in model.parameters()]))
    return torch.stack(rows)


def scores_retain(model, fx):
    lr = episode_log_rho(model.logits(fx), fx)
    params = list(model.parameters())
    rows = []
    for e in range(fx.k):
        gs = torch.autograd.grad(lr[e], params, retain_graph=e + 1 < fx.k, allow_unused=True)
        rows.append(
            torch.cat([(g if g is not None else torch.zeros_like(p)).reshape(-1) for g, p in zip(gs, params)])
        )
    return torch.stack(rows)


def lstm_cell(x, h, c, wih, whh, bih, bhh):
    i, f, g, o = (x @ wih.t() + bih + h @ whh.t() + bhh).chunk(4, -1)
    c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
    return torch.sigmoid(o) * torch.tanh(c), c


def scores_vmap_fn(model, fx):
    """vmap(grad) of one episode's log rho, over padded episodes with masks."""
    from torch.func import functional_call, grad, vmap

    params = {k: v.detach() for k, v in model.named_parameters()}
    is_s2s = isinstance(model, Seq2Seq)
    ctx_valid = torch.arange(fx.te)[:, None] < fx.ctx_lengths[None, :]

    def log_rho(p, ctx, cv, obs, v, legal, act):
        if is_s2s:
            hid = p["enc.weight_hh_l0"].shape[1]
            h = torch.zeros(hid)
            c = torch.zeros(hid)
            for t in range(ctx.shape[0]):
                h2, c2 = lstm_cell(ctx[t], h, c, *(p[f"enc.{n}_l0"] for n in ("weight_ih", "weight_hh", "bias_ih", "bias_hh")))
                h, c = torch.where(cv[t], h2, h), torch.where(cv[t], c2, c)
            ys = []
            for t in range(obs.shape[0]):
                h, c = lstm_cell(obs[t], h, c, *(p[f"dec.{n}_l0"] for n in ("weight_ih", "weight_hh", "bias_ih", "bias_hh")))
                ys.append(h)
            logits = torch.stack(ys) @ p["out.weight"].t() + p["out.bias"]
        else:
            sub = {k[len("net.") :]: v for k, v in p.items()}
            logits = functional_call(model.net, sub, (obs,))
        lp = torch.log_softmax(logits.masked_fill(~legal, -math.inf), dim=-1)
        lp = lp.gather(1, act[:, None])[:, 0]
        return torch.where(v, lp, torch.zeros_like(lp)).sum()

    def run():
        g = vmap(grad(log_rho), in_dims=(None, 1, 1, 1, 1, 1, 1))(
            params, fx.ctx, ctx_valid, fx.obs, fx.valid, fx.legal_any, fx.actions
        )
        return torch.cat([g[k].reshape(fx.k, -1) for k, _ in model.named_parameters()], dim=1)

    return run


def woodbury_step(s, g, scale, lam, max_kl):
    """x = (c^2 S^T S + lam I)^{-1} g by Woodbury (the K x K system in float64), then
    eta = sqrt(delta / g^T x) and the quadratic model's KL, as aggrevated's step."""
    s64 = s.double()
    gram = s64 @ s64.t()
    h = s64 @ g.double()
    a = scale * scale * gram + lam * torch.eye(s.shape[0], dtype=torch.float64)
    y = torch.linalg.solve(a, scale * h)
    x = (g - scale * (s.t() @ y.float())) / lam
    gx = float(g.double() @ x.double())
    eta = math.sqrt(max_kl / gx)
    return x, eta


def rel(a, b):
    a, b = a.double(), b.double()
    return float((a - b).norm() / max(b.norm(), 1e-30))


def agreement(name, model, fx, ours):
    n = ours["params"].numel()
    model.zero_grad(set_to_none=True)
    loss = eq7_loss(model.logits(fx), fx)
    loss.backward()
    loss = float(loss.detach())
    grad = model.flat_grad(ours["blocks"], n)
    s = scores_retain(model, fx)
    grads = {}
    off = 0
    for k, p in model.named_parameters():
        grads[k] = s[:, off : off + p.numel()].reshape(fx.k, *p.shape)
        off += p.numel()
    flat = torch.stack([model.flat_grad(ours["blocks"], n, {k: v[r] for k, v in grads.items()}) for r in range(fx.k)])
    rows = flat[ours["rows"]]
    x, eta = woodbury_step(flat, grad, fx.h["fisher_scale"], fx.cfg["lambda"], fx.cfg["max_kl"])
    checks = {
        "loss": abs(loss - ours["loss"]) / max(abs(ours["loss"]), 1e-30),
        "gradient": rel(grad, ours["grad"]),
        "score_gram": rel(flat.double() @ flat.double().t(), ours["gram"]),
        "scores_times_g": rel(flat.double() @ ours["grad"].double(), ours["scores_g"]),
        "score_rows": rel(rows, ours["score_rows"]),
        "direction": rel(x, ours["direction"]),
        "eta": abs(eta - ours["eta"]) / ours["eta"],
    }
    return checks


def median_ms(f, repeats):
    f()
    v = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        v.append((time.perf_counter() - t) * 1e3)
    return statistics.median(v)


def timings(model, fx, ours, repeats, seed):
    lr = fx.cfg["lr"]
    gen = torch.Generator().manual_seed(seed)
    init = ours["params"]
    scale, lam, max_kl = fx.h["fisher_scale"], fx.cfg["lambda"], fx.cfg["max_kl"]

    def reset():
        model.load_ours(init, ours["blocks"])

    def regular():
        reset()
        model.rollout(fx, gen)
        model.zero_grad(set_to_none=True)
        eq7_loss(model.logits(fx), fx).backward()
        with torch.no_grad():
            for p in model.parameters():
                p -= lr * p.grad

    # K backwards through one graph ("retain", used by the agreement check) measured slowest of
    # the three at the full size (6.7 s against 1.7 s per natural seq2seq iteration on 2
    # threads), so it is not timed.
    methods = {"loop": lambda: scores_loop(model, fx)}
    try:
        methods["vmap"] = scores_vmap_fn(model, fx)
    except Exception as e:  # noqa: BLE001 (reported, not fatal)
        print(f"vmap unavailable: {e}", file=sys.stderr)

    def natural(score_fn):
        def run():
            reset()
            model.rollout(fx, gen)
            model.zero_grad(set_to_none=True)
            eq7_loss(model.logits(fx), fx).backward()
            g = torch.cat([p.grad.reshape(-1) for p in model.parameters()])
            s = score_fn()
            x, eta = woodbury_step(s, g, scale, lam, max_kl)
            with torch.no_grad():
                off = 0
                for p in model.parameters():
                    p -= eta * x[off : off + p.numel()].view_as(p)
                    off += p.numel()

        return run

    def rollout_only():
        reset()
        model.rollout(fx, gen)

    out = {
        "regular_ms": median_ms(regular, repeats),
        "rollout_ms": median_ms(rollout_only, repeats),
        "natural_ms_by_scores": {},
    }
    for name, fn in methods.items():
        try:
            out["natural_ms_by_scores"][name] = median_ms(natural(fn), repeats)
        except Exception as e:  # noqa: BLE001
            print(f"scores by {name} failed: {e}", file=sys.stderr)
    best = min(out["natural_ms_by_scores"], key=out["natural_ms_by_scores"].get)
    out["natural_ms"] = out["natural_ms_by_scores"][best]
    out["natural_scores_method"] = best
    reset()
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("fixture")
    ap.add_argument("--threads", type=int, required=True)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--check-only", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    fx = Fixture(args.fixture)
    c = fx.cfg
    result = {"torch": torch.__version__, "threads": torch.get_num_threads(), "checks": {}}
    for name, model in (
        ("seq2seq", Seq2Seq(c["input_dim"], c["hidden"], c["actions"])),
        ("mlp", Mlp(c["input_dim"], c["mlp_hidden"], c["actions"])),
    ):
        ours = fx.ours(name)
        model.load_ours(ours["params"], ours["blocks"])
        result["checks"][name] = agreement(name, model, fx, ours)
        if not args.check_only:
            result[name] = timings(model, fx, ours, args.repeats, c["seed"])
    print(json.dumps(result))


if __name__ == "__main__":
    main()
