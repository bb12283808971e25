"""The article's way of training, for bench/train_throughput.sh: PyTorch eager
fp32, torch.nn.ConvTranspose2d upsampling, the same objective, optimiser and
schedule as hsure-train.

  train_reference.py speed --width W --size S --batch B --steps N --threads T [--skilled [--dtype fp32]]
      random data; prints {"ms_per_step": ...} over N steps after one warm-up step.
      --skilled: what a skilled PyTorch user writes for a CPU with bf16: the
      upsampling as a 1x1 convolution + PixelShuffle, channels-last network
      and input, bf16 autocast (with --dtype fp32 no autocast: what such a
      user writes for a CPU without native bf16)
  train_reference.py fit --data ds.h5 --freq high --width W --epochs E --threads T
      trains on the dataset's train split like configs/cpu-demo.yaml and
      prints the validation loss/MSE after each epoch
"""
import argparse
import json
import math
import sys
import time

import torch

sys.path.insert(0, __file__.rsplit("/", 1)[0] + "/../../tests/reference")  # the network oracle, hsunet.py
from hsunet import UNet, bound_log_variance  # noqa: E402


def loss_fn(pred, target, mask, beta):
    count = mask.sum((1, 2, 3))
    r2 = (pred[:, :2] - target) ** 2
    mse = ((r2.sum(1, keepdim=True) * mask).sum((1, 2, 3)) / count).mean()
    ls = bound_log_variance(pred[:, 2:4])
    nll_px = (r2 * torch.exp(-ls) * 0.5 + 0.5 * ls).sum(1, keepdim=True)
    nll = ((nll_px * mask).sum((1, 2, 3)) / count).mean()
    return mse + beta * nll, mse, nll


def speed(a):
    torch.manual_seed(0)
    net = UNet(1, 4, a.width, 4, 0.1)
    x = torch.rand(a.batch, 1, a.size, a.size)
    t = torch.randn(a.batch, 2, a.size, a.size) * 0.2
    m = torch.ones(a.batch, 1, a.size, a.size)
    if a.skilled:
        for i, up in enumerate(net.up):
            net.up[i] = torch.nn.Sequential(torch.nn.Conv2d(up.in_channels, 4 * up.out_channels, 1),
                                            torch.nn.PixelShuffle(2))
        net = net.to(memory_format=torch.channels_last)
        x = x.contiguous(memory_format=torch.channels_last)
    opt = torch.optim.AdamW(net.parameters(), lr=5e-4, weight_decay=1e-4)

    def forward():
        if not a.skilled or a.dtype == "fp32":
            return net(x)
        with torch.autocast("cpu", dtype=torch.bfloat16):
            return net(x).float()

    def step():
        opt.zero_grad()
        loss, _, _ = loss_fn(forward(), t, m, 0.04)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
        opt.step()

    step()
    start = time.perf_counter()
    for _ in range(a.steps):
        step()
    print(json.dumps({"ms_per_step": 1000 * (time.perf_counter() - start) / a.steps}))


def fit(a):
    import h5py
    import numpy as np
    f = h5py.File(a.data, "r")
    i = f.attrs["frequency_names"].split(",").index(a.freq)
    split = f["split"][()]

    def tensors(code):
        idx = np.where(split == code)[0]
        x = torch.from_numpy(f["hfcf"][idx].astype(np.float32) / 255.0)[:, None]
        t = torch.from_numpy(np.stack([f["n_star"][idx, i], f["d_star"][idx, i]], 1))
        m = torch.from_numpy(f["mask"][idx].astype(np.float32))[:, None]
        return x, t, m

    xt, tt, mt = tensors(0)
    xv, tv, mv = tensors(1)
    torch.manual_seed(a.seed)
    net = UNet(1, 4, a.width, 4, 0.1)
    opt = torch.optim.AdamW(net.parameters(), lr=5e-4, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.CosineAnnealingWarmRestarts(opt, T_0=5, T_mult=1)
    iters = math.ceil(len(xt) / 4)
    g = torch.Generator().manual_seed(a.seed)
    for epoch in range(a.epochs):
        beta = 0.04 * min(1.0, epoch / 8)
        net.train()
        order = torch.randperm(len(xt), generator=g)
        start = time.perf_counter()
        for it in range(iters):
            b = order[it * 4:(it + 1) * 4]
            opt.zero_grad()
            loss, _, _ = loss_fn(net(xt[b]), tt[b], mt[b], beta)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
            opt.step()
            sched.step(epoch + it / iters)
        seconds = time.perf_counter() - start
        net.eval()
        with torch.no_grad():
            vl, vm, _ = loss_fn(net(xv), tv, mv, 0.04)
        print(json.dumps({"epoch": epoch + 1, "val_loss": vl.item(), "val_mse": vm.item(),
                          "images_per_second": len(xt) / seconds}))


p = argparse.ArgumentParser()
p.add_argument("mode", choices=["speed", "fit"])
p.add_argument("--width", type=int, default=64)
p.add_argument("--size", type=int, default=256)
p.add_argument("--batch", type=int, default=4)
p.add_argument("--steps", type=int, default=3)
p.add_argument("--threads", type=int, default=0)
p.add_argument("--data")
p.add_argument("--freq", default="high")
p.add_argument("--epochs", type=int, default=3)
p.add_argument("--seed", type=int, default=0)
p.add_argument("--skilled", action="store_true")
p.add_argument("--dtype", choices=["bf16", "fp32"], default="bf16")
a = p.parse_args()
if a.threads:
    torch.set_num_threads(a.threads)
speed(a) if a.mode == "speed" else fit(a)
