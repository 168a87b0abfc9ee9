"""The segmenter network (PyTorch): a small U-Net predicting the alpha matte.

Four stride-2 stages (input sides must be multiples of ``STRIDE``), bilinear upsampling
with skip connections, a sigmoid head. About 0.2 M parameters at the default widths;
every op exports to ONNX opset 13 and runs in OpenCV's DNN module.
"""

import torch
from torch import nn
import torch.nn.functional as F

STRIDE = 16
WIDTHS = (8, 16, 32, 48, 64)


def _block(cin, cout, *, stride=1):
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False), nn.BatchNorm2d(cout),
                         nn.ReLU(inplace=True))


class LashNet(nn.Module):
    """(n, 3, h, w) sRGB in [0, 1] -> (n, 1, h, w) alpha in [0, 1]; h, w multiples of 16."""

    def __init__(self, widths=WIDTHS, stem_depth=1):
        super().__init__()
        w = tuple(int(x) for x in widths)
        if len(w) != 5:
            raise ValueError(f"widths: expected 5 channel counts, got {widths}")
        self.widths = w
        # more than one full-resolution conv sees a one-pixel lash before the first downsampling
        self.stem = nn.Sequential(_block(3, w[0]), *(_block(w[0], w[0]) for _ in range(int(stem_depth) - 1)))
        self.down = nn.ModuleList(nn.Sequential(_block(w[i], w[i + 1], stride=2), _block(w[i + 1], w[i + 1]))
                                  for i in range(4))
        self.up = nn.ModuleList(_block(w[i] + w[i + 1], w[i]) for i in range(4))
        self.head = nn.Conv2d(w[0], 1, 1)
        nn.init.constant_(self.head.bias, -2.5)  # start near "no lash" (lashes cover a few % of pixels)

    def forward(self, x):
        x = (x - 0.45) / 0.25
        skips = [self.stem(x)]
        for d in self.down:
            skips.append(d(skips[-1]))
        y = skips[-1]
        for i in (3, 2, 1, 0):
            y = F.interpolate(y, scale_factor=2.0, mode="bilinear", align_corners=False)
            y = self.up[i](torch.cat([y, skips[i]], 1))
        return torch.sigmoid(self.head(y))


def n_params(model):
    return sum(p.numel() for p in model.parameters())
