"""DOT-lite: a small U-Net with DOT's contract, fast enough for a CPU (spec A11).

Same outputs as the paper's DOT: head logits at the working resolution and at a half and a
quarter of it (up-sampled to the working resolution, as the authors' wrapper does), and the
16-channel non-negative feature map of the last decoder block, which the correlation filters
track on. The working resolution is half the frame (a pixel-unshuffle front), like DOT's
mask = image / 2, so one feature pixel is two frame pixels for the filters too; frame sides must
be multiples of 32 (the working resolution of 16).

For inference, ``fuse_for_inference`` folds every batch norm into its convolution and the model
runs channels-last (about 1.3-1.7x faster on this CPU, spec A11).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn


@dataclass(frozen=True, slots=True)
class DotLiteConfig:
    """Channel widths (spec A11, probe L1: about 0.25 M parameters, 5 GFLOP per 960 x 544 frame)."""

    stem: int = 16
    encoder: tuple[int, ...] = (24, 32, 48, 64)
    decoder: tuple[int, ...] = (48, 32, 24, 16)


def _conv_bn_relu(c_in: int, c_out: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True))


class DotLite(nn.Module):
    """Frame (B, 3, H, W), normalised RGB -> (logit maps (B, 1, H/2, W/2), features (B, 16, H/2, W/2)).

    Three logit maps in training (the loss uses all heads), only head 0's in eval mode.

    >>> m = DotLite()
    >>> logits, feats = m(torch.zeros(2, 3, 64, 96))
    >>> [tuple(x.shape) for x in logits], tuple(feats.shape)
    ([(2, 1, 32, 48), (2, 1, 32, 48), (2, 1, 32, 48)], (2, 16, 32, 48))
    >>> len(m.eval()(torch.zeros(1, 3, 64, 96))[0])
    1
    """

    def __init__(self, config: DotLiteConfig = DotLiteConfig()) -> None:
        super().__init__()
        self.config = config
        self.stem = _conv_bn_relu(12, config.stem)
        widths = (config.stem, *config.encoder)
        self.down = nn.ModuleList(nn.Sequential(_conv_bn_relu(a, b, 2), _conv_bn_relu(b, b))
                                  for a, b in zip(widths[:-1], widths[1:], strict=True))
        skips = widths[:-1][::-1]  # finest last
        ups, c = [], widths[-1]
        for k, (skip, out) in enumerate(zip(skips, config.decoder, strict=True)):
            last = k == len(config.decoder) - 1
            layers = [_conv_bn_relu(c + skip, out)] + ([] if last else [_conv_bn_relu(out, out)])
            ups.append(nn.Sequential(*layers))
            c = out
        self.up = nn.ModuleList(ups)
        self.heads = nn.ModuleList(nn.Conv2d(ch, 1, 3, padding=1) for ch in config.decoder[::-1][:3])
        for head in self.heads:  # start from a low person prior (CenterNet's trick): the focal loss is stable
            nn.init.constant_(head.bias, -4.0)

    def forward(self, x: torch.Tensor) -> tuple[list[torch.Tensor], torch.Tensor]:
        x = self.stem(F.pixel_unshuffle(x, 2))
        skips = [x]
        for block in self.down:
            x = block(x)
            skips.append(x)
        outs = []
        for block, skip in zip(self.up, skips[-2::-1], strict=True):
            x = block(torch.cat([F.interpolate(x, size=skip.shape[-2:], mode="nearest"), skip], dim=1))
            outs.append(x)
        finest = outs[::-1]  # working resolution first
        size = finest[0].shape[-2:]
        used = 3 if self.training else 1  # heads 1 and 2 only feed the loss
        logits = [head(f) for head, f in zip(self.heads[:used], finest[:used], strict=True)]
        logits = [lg if lg.shape[-2:] == size else F.interpolate(lg, size=size, mode="bilinear", align_corners=True)
                  for lg in logits]
        return logits, finest[0]


def fuse_for_inference(model: DotLite) -> DotLite:
    """The model with batch norms folded into the convolutions, in eval mode and channels-last."""
    model = model.eval()
    for seq in model.modules():
        if isinstance(seq, nn.Sequential) and len(seq) == 3 and isinstance(seq[1], nn.BatchNorm2d):
            conv, bn = seq[0], seq[1]
            fused = nn.Conv2d(conv.in_channels, conv.out_channels, conv.kernel_size, conv.stride, conv.padding,
                              bias=True)
            scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)
            with torch.no_grad():
                fused.weight.copy_(conv.weight * scale[:, None, None, None])
                fused.bias.copy_(bn.bias - bn.running_mean * scale)
            seq[0], seq[1] = fused, nn.Identity()
    return model.to(memory_format=torch.channels_last)


def fold_input_normalisation(model: DotLite, mean: np.ndarray, std: np.ndarray) -> DotLite:
    """The (fused) model taking raw BGR values 0-255 instead of normalised RGB: the per-channel
    ``(x / 255 - mean) / std`` and the colour order are folded into the first convolution, which
    saves a pass over the frame in numpy (a fifth of the time of a 960 x 544 frame)."""
    conv = model.stem[0]
    colour = np.arange(12) // 4  # pixel_unshuffle: channel = colour * 4 + phase, colour in RGB order
    scale = torch.tensor(1.0 / (255.0 * std[colour]), dtype=conv.weight.dtype)
    shift = torch.tensor(-mean[colour] / std[colour], dtype=conv.weight.dtype)
    bgr_to_rgb = torch.tensor((2 - colour) * 4 + np.arange(12) % 4)  # input channel k of a BGR frame
    with torch.no_grad():
        weight = conv.weight * scale[None, :, None, None]
        bias = (conv.bias if conv.bias is not None else torch.zeros(conv.out_channels)) + \
            (conv.weight * shift[None, :, None, None]).sum(dim=(1, 2, 3))
        folded = nn.Conv2d(12, conv.out_channels, conv.kernel_size, conv.stride, 0, bias=True)
        folded.weight.copy_(weight[:, bgr_to_rgb])  # the permutation swaps the B and R blocks: its own inverse
        folded.bias.copy_(bias)
    fill = torch.tensor(255.0 * mean[colour][bgr_to_rgb], dtype=conv.weight.dtype)  # raw value of a normalised 0
    model.stem[0] = _PadWith(folded, fill, conv.padding[0])
    return model


class _PadWith(nn.Module):
    """A convolution whose zero padding is in the normalised space: the border is padded with the
    raw values that normalise to 0, so folding the normalisation changes no output pixel."""

    def __init__(self, conv: nn.Conv2d, fill: torch.Tensor, padding: int) -> None:
        super().__init__()
        self.conv, self.padding = conv, padding
        self.register_buffer("fill", fill[None, :, None, None])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        p = self.padding
        padded = F.pad(x - self.fill, (p, p, p, p)) + self.fill
        return self.conv(padded.contiguous(memory_format=torch.channels_last))  # F.pad drops channels-last
