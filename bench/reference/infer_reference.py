"""The article's way of inference, for bench/infer_throughput.sh: twelve
networks (3 frequencies x 4 snapshots) in PyTorch eager fp32 with
ConvTranspose2d, eval mode. argv: --width W --size S --frames F --threads T
[--device cuda]. Prints {"ms_per_frame": ...} after one warm-up pass."""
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
a = p.parse_args()
if a.threads:
    torch.set_num_threads(a.threads)
torch.manual_seed(0)
nets = [UNet(1, 4, a.width, 4, 0.1).eval().to(a.device) for _ in range(12)]
x = torch.rand(a.frames, 1, a.size, a.size, device=a.device)
sync = torch.cuda.synchronize if a.device.startswith("cuda") else (lambda: None)
with torch.no_grad():
    for n in nets:
        n(x)
    sync()
    start = time.perf_counter()
    for n in nets:
        n(x)
    sync()
print(json.dumps({"ms_per_frame": 1000 * (time.perf_counter() - start) / a.frames, "device": a.device,
                  "width": a.width, "size": a.size}))
