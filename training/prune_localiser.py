"""A thinner DOT-lite cut from the shipped weights: every layer keeps the channels whose batch-norm
scale is largest, so that fine-tuning starts from most of what the wide network learnt instead of
from random weights.

Usage: python training/prune_localiser.py OUT.pt [--from WEIGHTS]

The thin layout is half the shipped widths (stem 8, encoder 12-16-24-32, decoder 24-16-12-16; the
last decoder stage keeps its 16 channels, which are the feature map the correlation filters
read). ``training/train_fast.sh`` fine-tunes the result into the shipped ``dot-lite-fast.pt``.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import torch
from torch import nn

from crowdtrack.io.weights import SHIPPED_LOCALISER
from crowdtrack.localise.dot_lite import DotLite, DotLiteConfig, dot_lite_config

THIN = DotLiteConfig(8, (12, 16, 24, 32), (24, 16, 12, 16))


def _strongest(bn: nn.BatchNorm2d, k: int) -> torch.Tensor:
    """The ``k`` channels of largest |scale|, in their order."""
    return torch.argsort(bn.weight.detach().abs(), descending=True)[:k].sort().values


def _copy(src: nn.Sequential, dst: nn.Sequential, keep_in: torch.Tensor) -> torch.Tensor:
    """Copy a conv + batch norm block's kept channels; returns the output channels kept."""
    keep_out = _strongest(src[1], dst[0].out_channels)
    with torch.no_grad():
        dst[0].weight.copy_(src[0].weight[keep_out][:, keep_in])
        for name in ("weight", "bias", "running_mean", "running_var"):
            getattr(dst[1], name).copy_(getattr(src[1], name)[keep_out])
    return keep_out


def prune(wide: DotLite, thin_config: DotLiteConfig = THIN) -> DotLite:
    """``wide`` cut to ``thin_config``'s widths (see the module docstring)."""
    thin = DotLite(thin_config)
    keep = _copy(wide.stem, thin.stem, torch.arange(wide.stem[0].in_channels))
    skips = [keep]
    for wide_block, thin_block in zip(wide.down, thin.down, strict=True):
        for src, dst in zip(wide_block, thin_block, strict=True):
            keep = _copy(src, dst, keep)
        skips.append(keep)
    channels = wide.down[-1][-1][0].out_channels  # of x in the decoder's cat([x up, skip])
    outputs = []
    for k, (wide_block, thin_block) in enumerate(zip(wide.up, thin.up, strict=True)):
        keep_in = torch.cat([keep, channels + skips[-2 - k]])
        for j, (src, dst) in enumerate(zip(wide_block, thin_block, strict=True)):
            keep = _copy(src, dst, keep_in if j == 0 else keep)
        channels = wide_block[-1][0].out_channels
        outputs.append(keep)
    with torch.no_grad():
        for wide_head, thin_head, kept in zip(wide.heads, thin.heads, outputs[::-1], strict=False):
            thin_head.weight.copy_(wide_head.weight[:, kept])
            thin_head.bias.copy_(wide_head.bias)
    return thin


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--from", dest="source", type=Path, default=SHIPPED_LOCALISER)
    args = parser.parse_args()
    state = torch.load(args.source, map_location="cpu", weights_only=True)
    wide = DotLite(dot_lite_config(state, str(args.source)))
    wide.load_state_dict(state["model"], strict=False)
    thin = prune(wide.eval())
    torch.save({"architecture": "dot-lite", "model_config": dataclasses.asdict(THIN), "model": thin.state_dict()},
               args.out)
    print(f"{args.out}: {sum(p.numel() for p in thin.parameters()):,} parameters")


if __name__ == "__main__":
    main()
