"""Learning rates of PyTorch's own CosineAnnealingWarmRestarts stepped per
iteration as its documentation shows; tests/test_train.cpp compares ours.
argv: T_0 T_mult eta_min base_lr iters epochs. Prints one rate per line: the
rate used by each optimiser step.
"""
import sys

import torch

T_0, T_mult, eta_min, base, iters, epochs = (int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]),
                                            float(sys.argv[4]), int(sys.argv[5]), int(sys.argv[6]))
p = torch.nn.Parameter(torch.zeros(1))
opt = torch.optim.AdamW([p], lr=base)
sched = torch.optim.lr_scheduler.CosineAnnealingWarmRestarts(opt, T_0=T_0, T_mult=T_mult, eta_min=eta_min)
for epoch in range(epochs):
    for i in range(iters):
        print(repr(opt.param_groups[0]["lr"]))
        opt.step()
        sched.step(epoch + i / iters)
