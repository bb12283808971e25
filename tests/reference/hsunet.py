"""HSU-Net in plain PyTorch, the article's way: the reference the C++ network
is checked against (tests/test_model.cpp) and benchmarked against (bench/).

Module and parameter names match src/model/unet.h, so a state dict moves
between the two by name. Upsampling is torch.nn.ConvTranspose2d(2, stride 2).
"""
import torch
import torch.nn as nn
import torch.nn.functional as F


class ConvBlock(nn.Module):
    def __init__(self, cin, cout, dropout):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, padding=1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.drop = nn.Dropout2d(dropout)
        self.conv2 = nn.Conv2d(cout, cout, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)

    def forward(self, x):
        x = self.drop(F.relu(self.bn1(self.conv1(x))))
        return F.relu(self.bn2(self.conv2(x)))


class UNet(nn.Module):
    def __init__(self, in_channels=1, out_channels=4, width=64, depth=4, dropout=0.1):
        super().__init__()
        self.depth = depth
        self.enc = nn.ModuleList()
        self.up = nn.ModuleList()
        self.dec = nn.ModuleList()
        cin = in_channels
        for k in range(depth):
            self.enc.append(ConvBlock(cin, width << k, dropout))
            cin = width << k
        self.bottleneck = ConvBlock(cin, width << depth, dropout)
        cin = width << depth
        for k in reversed(range(depth)):
            w = width << k
            self.up.append(nn.ConvTranspose2d(cin, cin // 2, 2, stride=2))
            self.dec.append(ConvBlock(cin // 2 + w, w, dropout))
            cin = w
        self.head = nn.Conv2d(cin, out_channels, 1)

    def forward(self, x):
        H, W = x.shape[-2:]
        m = 1 << self.depth
        ph, pw = (m - H % m) % m, (m - W % m) % m
        if ph or pw:
            x = F.pad(x, (0, pw, 0, ph), mode="replicate")
        skips = []
        for block in self.enc:
            x = block(x)
            skips.append(x)
            x = F.max_pool2d(x, 2, 2)
        x = self.bottleneck(x)
        for k, (up, dec) in enumerate(zip(self.up, self.dec)):
            x = dec(torch.cat([skips[-1 - k], up(x)], 1))
        x = self.head(x)
        return x[..., :H, :W]


def num_parameters(model):
    return sum(p.numel() for p in model.parameters())


def bound_log_variance(raw, lo=-16.0, hi=2.0):
    """model::bound_log_variance: the log-variance channels softly bounded to [lo, hi] (loss.logvar_min/max)."""
    return lo + F.softplus((hi - F.softplus(hi - raw)) - lo)
