"""Parity check for tests/test_model.cpp.

argv: weights (C++ torch::save of the UNet), case file (pickle: options, input,
C++ outputs in train and eval mode, RNG seed). Loads the weights by name into
the reference network, reruns both modes and exits non-zero when any output
differs by more than 1e-5 relative (to the output's largest magnitude).
"""
import sys

import torch

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from hsunet import UNet, num_parameters  # noqa: E402

weights, case_path = sys.argv[1], sys.argv[2]
case = torch.load(case_path)
width, depth, out_channels, dropout, seed = (int(case["width"]), int(case["depth"]), int(case["out_channels"]),
                                             float(case["dropout"]), int(case["seed"]))
net = UNet(1, out_channels, width, depth, dropout).double() if case["input"].dtype == torch.float64 \
    else UNet(1, out_channels, width, depth, dropout)
cpp = torch.jit.load(weights)
state = {k: v for k, v in cpp.state_dict().items()}
missing = set(net.state_dict()) ^ set(state)
if missing:
    print("name mismatch:", sorted(missing))
    sys.exit(2)
net.load_state_dict(state)
ok = True
for mode in ("eval", "train"):
    net.train(mode == "train")
    torch.manual_seed(seed)
    with torch.no_grad():
        y = net(case["input"])
    ref = case[mode]
    err = (y - ref).abs().max().item() / max(ref.abs().max().item(), 1e-30)
    print(f"{mode}: max relative difference {err:.3e}")
    ok &= err < 1e-5
if num_parameters(UNet(1, 4, 64, 4, 0.1)) != int(case["params64"]):
    print("width-64 parameter count differs:", num_parameters(UNet(1, 4, 64, 4, 0.1)), int(case["params64"]))
    ok = False
sys.exit(0 if ok else 1)
