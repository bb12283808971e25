"""Snapshots of one frequency run together (stacked weights, grouped
convolutions) against one after another, for bench/infer_throughput.sh.

Both forms run the folded inference network of model::InferenceUNet (BatchNorm
folded, 1x1 conv + pixel shuffle, bf16 channels-last) through the same ATen
kernels LibTorch uses. The grouped form stacks the G snapshots' weights: the
first convolution (one shared input channel) becomes one convolution with
G x width outputs, every later one a convolution with groups = G, the skip
concatenation interleaves per snapshot. argv: --width W --size S --frames F
--snapshots G --threads T. Prints one JSON line: ms per frame for G
networks, separate and grouped, and the largest output difference."""
import argparse
import json
import time

import torch
import torch.nn.functional as F

p = argparse.ArgumentParser()
p.add_argument("--width", type=int, default=16)
p.add_argument("--size", type=int, default=128)
p.add_argument("--frames", type=int, default=1)
p.add_argument("--snapshots", type=int, default=4)
p.add_argument("--depth", type=int, default=4)
p.add_argument("--threads", type=int, default=0)
p.add_argument("--repeats", type=int, default=3)
a = p.parse_args()
if a.threads:
    torch.set_num_threads(a.threads)
torch.manual_seed(0)
CL = torch.channels_last
DT = torch.bfloat16


def conv_w(o, i, k):
    return (torch.randn(o, i, k, k) * (2.0 / (i * k * k)) ** 0.5, torch.randn(o) * 0.01)


def make_net(width, depth):
    """Folded weights of one network: list of layers as in InferenceUNet."""
    net, c_in, chans = {"enc": [], "up": [], "dec": []}, 1, []
    for d in range(depth):
        c = width << d
        net["enc"].append([conv_w(c, c_in, 3), conv_w(c, c, 3)])
        chans.append(c)
        c_in = c
    c = width << depth
    net["bottleneck"] = [conv_w(c, c_in, 3), conv_w(c, c, 3)]
    for d in reversed(range(depth)):
        out = width << d
        net["up"].append(conv_w(4 * out, c, 1))
        net["dec"].append([conv_w(out, 2 * out, 3), conv_w(out, out, 3)])
        c = out
    net["head"] = conv_w(4, width, 1)
    return net


def fast(wb):
    w, b = wb
    return w.to(DT).contiguous(memory_format=CL), b.to(DT)


def forward_one(net, x):
    def block(t, b):
        return F.relu(F.conv2d(F.relu(F.conv2d(t, *b[0], padding=1)), *b[1], padding=1))

    skips = []
    for b in net["enc"]:
        x = block(x, b)
        skips.append(x)
        x = F.max_pool2d(x, 2)
    x = block(x, net["bottleneck"])
    for k, (u, b) in enumerate(zip(net["up"], net["dec"])):
        x = F.pixel_shuffle(F.conv2d(x, *u), 2).contiguous(memory_format=CL)
        x = block(torch.cat([skips[-1 - k], x], 1), b)
    return F.conv2d(x, *net["head"])


def stack(nets, key_fn, first=False):
    ws = [key_fn(n) for n in nets]
    return (torch.cat([w for w, _ in ws]).contiguous(memory_format=CL), torch.cat([b for _, b in ws]))


def grouped_net(nets):
    G = len(nets)
    g = {"G": G, "enc": [], "up": [], "dec": []}
    for d in range(len(nets[0]["enc"])):
        g["enc"].append([stack(nets, lambda n: n["enc"][d][0]), stack(nets, lambda n: n["enc"][d][1])])
    g["bottleneck"] = [stack(nets, lambda n: n["bottleneck"][0]), stack(nets, lambda n: n["bottleneck"][1])]
    for k in range(len(nets[0]["up"])):
        g["up"].append(stack(nets, lambda n: n["up"][k]))
        g["dec"].append([stack(nets, lambda n: n["dec"][k][0]), stack(nets, lambda n: n["dec"][k][1])])
    g["head"] = stack(nets, lambda n: n["head"])
    return g


def interleave_cat(a, b, G):
    """cat per snapshot of two channels-last [B, G*Ca, H, W], [B, G*Cb, H, W] tensors."""
    B, _, H, W = a.shape
    an = a.permute(0, 2, 3, 1).reshape(B, H, W, G, -1)
    bn = b.permute(0, 2, 3, 1).reshape(B, H, W, G, -1)
    return torch.cat([an, bn], 4).reshape(B, H, W, -1).permute(0, 3, 1, 2)


def forward_grouped(g, x):
    G = g["G"]

    def conv(t, wb, padding, groups):
        return F.conv2d(t, wb[0], wb[1], padding=padding, groups=groups)

    skips = []
    for d, b in enumerate(g["enc"]):
        x = F.relu(conv(x, b[0], 1, 1 if d == 0 else G))
        x = F.relu(conv(x, b[1], 1, G))
        skips.append(x)
        x = F.max_pool2d(x, 2)
    x = F.relu(conv(F.relu(conv(x, g["bottleneck"][0], 1, G)), g["bottleneck"][1], 1, G))
    for k, (u, b) in enumerate(zip(g["up"], g["dec"])):
        x = F.pixel_shuffle(conv(x, u, 0, G), 2).contiguous(memory_format=CL)
        x = interleave_cat(skips[-1 - k], x, G)
        x = F.relu(conv(F.relu(conv(x, b[0], 1, G)), b[1], 1, G))
    return conv(x, g["head"], 0, G)


def to_fast(net):
    out = {}
    for k, v in net.items():
        if k == "head":
            out[k] = fast(v)
        elif k == "bottleneck":
            out[k] = [fast(c) for c in v]
        elif k == "up":
            out[k] = [fast(c) for c in v]
        else:
            out[k] = [[fast(c) for c in blk] for blk in v]
    return out


def timed(fn):
    fn()
    best = float("inf")
    for _ in range(a.repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return 1000 * best / a.frames


nets = [to_fast(make_net(a.width, a.depth)) for _ in range(a.snapshots)]
g = grouped_net(nets)
x = torch.rand(a.frames, 1, a.size, a.size).to(DT).contiguous(memory_format=CL)
with torch.no_grad():
    ref = torch.cat([forward_one(n, x) for n in nets], 1).float()
    got = forward_grouped(g, x).float()
    diff = ((got - ref).abs().max() / ref.abs().max()).item()
    sep_ms = timed(lambda: [forward_one(n, x) for n in nets])
    grp_ms = timed(lambda: forward_grouped(g, x))
print(json.dumps({"width": a.width, "size": a.size, "frames": a.frames, "snapshots": a.snapshots,
                  "separate_ms_per_frame": sep_ms, "grouped_ms_per_frame": grp_ms,
                  "max_relative_difference": diff}))
