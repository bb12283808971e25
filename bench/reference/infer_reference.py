"""The article's way of inference, for bench/infer_throughput.sh: twelve
networks (3 frequencies x 4 snapshots) in PyTorch eager fp32 with
ConvTranspose2d, eval mode. argv: --width W --size S --frames F --threads T
[--device cuda] [--skilled [--dtype fp32]]. Prints {"ms_per_frame": ...} after one warm-up
pass, and the one-time cost: seconds from the trained networks to the first
result (preparing the networks and the first pass).

--skilled: what a skilled PyTorch user writes for a CPU with bf16 (bench/
cpu_family.sh): BatchNorm folded into the convolutions, dropout removed, the
upsampling as a 1x1 convolution + PixelShuffle (the same function), bf16
weights, channels-last network and input; with --dtype fp32 the same in
fp32 (what such a user writes for a CPU without native bf16)."""
import argparse
import json
import sys
import time

import torch

sys.path.insert(0, __file__.rsplit("/", 1)[0] + "/../../tests/reference")  # the network oracle, hsunet.py
from hsunet import UNet  # noqa: E402

p = argparse.ArgumentParser()
p.add_argument("--width", type=int, default=64)
p.add_argument("--size", type=int, default=256)
p.add_argument("--frames", type=int, default=1)
p.add_argument("--threads", type=int, default=0)
p.add_argument("--device", default="cpu")
p.add_argument("--skilled", action="store_true")
p.add_argument("--dtype", choices=["bf16", "fp32"], default="bf16")
a = p.parse_args()
if a.threads:
    torch.set_num_threads(a.threads)
torch.manual_seed(0)
nets = [UNet(1, 4, a.width, 4, 0.1).eval().to(a.device) for _ in range(12)]
x = torch.rand(a.frames, 1, a.size, a.size, device=a.device)
dtype = torch.bfloat16 if a.dtype == "bf16" else torch.float32
sync = torch.cuda.synchronize if a.device.startswith("cuda") else (lambda: None)


def skilled(net):
    from torch.nn.utils.fusion import fuse_conv_bn_eval
    for block in list(net.enc) + [net.bottleneck] + list(net.dec):
        block.conv1 = fuse_conv_bn_eval(block.conv1, block.bn1)
        block.conv2 = fuse_conv_bn_eval(block.conv2, block.bn2)
        block.bn1 = block.bn2 = torch.nn.Identity()
        block.drop = torch.nn.Identity()
    for i, up in enumerate(net.up):
        # y[o, 2i+dy, 2j+dx] = sum_c w[c, o, dy, dx] x[c, i, j] + b[o]: channel o*4 + dy*2 + dx of a 1x1 conv.
        conv = torch.nn.Conv2d(up.in_channels, 4 * up.out_channels, 1)
        conv.weight.data = up.weight.data.permute(1, 2, 3, 0).reshape(4 * up.out_channels, up.in_channels, 1, 1)
        conv.bias.data = up.bias.data.repeat_interleave(4)
        net.up[i] = torch.nn.Sequential(conv, torch.nn.PixelShuffle(2))
    return net.to(dtype).to(memory_format=torch.channels_last)


start = time.perf_counter()
with torch.no_grad():
    if a.skilled:
        nets = [skilled(n) for n in nets]
        x = x.to(dtype).contiguous(memory_format=torch.channels_last)
    for n in nets:
        n(x)
    sync()
    first = time.perf_counter() - start
    start = time.perf_counter()
    for n in nets:
        n(x)
    sync()
print(json.dumps({"ms_per_frame": 1000 * (time.perf_counter() - start) / a.frames, "device": a.device,
                  "width": a.width, "size": a.size, "skilled": a.skilled, "dtype": a.dtype,
                  "first_result_after_s": first}))
