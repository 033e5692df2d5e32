"""DOT-lite: a small U-Net with DOT's contract, fast enough for a CPU.

Same outputs as the paper's DOT: head logits at the working resolution and at a half and a
quarter of it (up-sampled to the working resolution, as the authors' wrapper does), and the
16-channel non-negative feature map of the last decoder block, which the correlation filters
track on. The working resolution is half the frame (a pixel-unshuffle front), like DOT's
mask = image / 2, so one feature pixel is two frame pixels for the filters too; frame sides must
be multiples of 32 (the working resolution of 16).

For inference, ``fuse_for_inference`` folds every batch norm into its convolution, makes each
convolution + ReLU one oneDNN call, and runs channels-last (about 1.3-1.7x faster on the
development machine's CPU); ``fold_input_normalisation`` then lets the network take raw uint8 BGR frames.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from crowdtrack.errors import ConfigError, InputError

#: Stages of the encoder and of the decoder: four halvings of the half-resolution stem. The Localiser
#: pads frames to the multiple of 32 that exactly four need, so a layout of another depth cannot run.
STAGES = 4
#: The widest layer a layout may ask for: the shipped DOT-lite's widest is 64 channels; 1024 would be
#: a network of over a hundred million parameters, far from a CPU model, so a larger width is a
#: damaged or foreign ``model_config``, not a real one (and one of 10⁹ would exhaust memory).
MAX_WIDTH = 1024


@dataclass(frozen=True, slots=True)
class DotLiteConfig:
    """Channel widths (about 0.25 M parameters, 5 GFLOP per 960 x 544 frame).

    Checked on creation, since a checkpoint's ``model_config`` builds one: a negative or absurd width
    would fail (or exhaust memory) deep inside torch.

    >>> DotLiteConfig(stem=0)
    Traceback (most recent call last):
    ...
    crowdtrack.errors.ConfigError: stem: must be a whole number from 1 to 1024, got 0
    """

    stem: int = 16
    encoder: tuple[int, ...] = (24, 32, 48, 64)
    decoder: tuple[int, ...] = (48, 32, 24, 16)

    def __post_init__(self) -> None:
        _check_width("stem", self.stem)
        for name in ("encoder", "decoder"):
            widths = getattr(self, name)
            if not isinstance(widths, tuple) or len(widths) != STAGES:
                raise ConfigError(name, f"must be {STAGES} channel widths, got {widths!r}")
            for k, width in enumerate(widths):
                _check_width(f"{name}[{k}]", width)


def _check_width(name: str, width: object) -> None:
    """Refuse a channel width that is not a whole number in [1, :data:`MAX_WIDTH`]."""
    if isinstance(width, bool) or not isinstance(width, int) or not 1 <= width <= MAX_WIDTH:
        raise ConfigError(name, f"must be a whole number from 1 to {MAX_WIDTH}, got {width!r}")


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
        self.space_to_depth = nn.PixelUnshuffle(2)  # Pixel Distill's front; folded away for inference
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
        x = self.stem(self.space_to_depth(x))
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
    """The model for inference: eval mode, channels-last, every batch norm folded into its
    convolution and every convolution + ReLU one call (``_Conv2dReLU``)."""
    model = model.eval()
    for seq in model.modules():
        if isinstance(seq, nn.Sequential) and len(seq) == 3 and isinstance(seq[1], nn.BatchNorm2d):
            conv, bn = seq[0], seq[1]
            fused = _Conv2dReLU(conv.in_channels, conv.out_channels, conv.kernel_size, conv.stride, conv.padding)
            scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)
            with torch.no_grad():
                fused.weight.copy_(conv.weight * scale[:, None, None, None])
                fused.bias.copy_(bn.bias - bn.running_mean * scale)
            seq[0], seq[1], seq[2] = fused, nn.Identity(), nn.Identity()
    return model.to(memory_format=torch.channels_last)


def _onednn_conv_pointwise() -> object | None:
    """oneDNN's convolution with a fused element-wise op (what ``torch.compile`` emits on CPU), or
    None where this torch build lacks it."""
    try:
        return torch.ops.mkldnn._convolution_pointwise.default if torch.backends.mkldnn.is_available() else None
    except (AttributeError, RuntimeError):
        return None


_CONV_POINTWISE = _onednn_conv_pointwise()


class _Conv2dReLU(nn.Conv2d):
    """A convolution followed by ReLU. Without gradients on a CPU it is one oneDNN call whose
    output is written once (a separate in-place ReLU was 5 % of a DOT-lite frame); the same
    numbers as ``relu(conv2d(x))``."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if _CONV_POINTWISE is not None and x.device.type == "cpu" and x.dtype == torch.float32 \
                and not torch.is_grad_enabled():
            return _CONV_POINTWISE(x, self.weight, self.bias, list(self.padding), list(self.stride),  # type: ignore[operator]
                                   list(self.dilation), self.groups, "relu", [], "")
        return F.relu(F.conv2d(x, self.weight, self.bias, self.stride, self.padding, self.dilation, self.groups))


def fold_input_normalisation(model: DotLite, mean: np.ndarray, std: np.ndarray) -> DotLite:
    """The (fused) model taking raw BGR values 0-255 (any real dtype, uint8 included) instead of
    normalised RGB.

    The per-channel ``(x / 255 - mean) / std``, the colour order and the pixel-unshuffle are folded
    into the first convolution: a 3 x 3 convolution over the 12 unshuffled channels is a 6 x 6
    convolution of stride 2 over the 3 colours of the frame (unshuffled channel ``colour * 4 + 2i + j``
    at half-resolution ``(Y, X)`` is frame pixel ``(2Y + i, 2X + j)``). That drops a normalising pass
    and the unshuffle's copy, whose 3-value inner runs made it the slowest step of a 960 x 544
    frame; the fold alone is about a quarter of the frame time on this CPU.
    """
    conv = model.stem[0]
    colour = np.arange(12) // 4  # pixel_unshuffle: channel = colour * 4 + phase, colour in RGB order
    scale = torch.tensor(1.0 / (255.0 * std[colour]), dtype=conv.weight.dtype)
    shift = torch.tensor(-mean[colour] / std[colour], dtype=conv.weight.dtype)
    bgr_to_rgb = torch.tensor((2 - colour) * 4 + np.arange(12) % 4)  # input channel k of a BGR frame
    with torch.no_grad():
        weight = (conv.weight * scale[None, :, None, None])[:, bgr_to_rgb]  # the permutation swaps B and R
        bias = (conv.bias if conv.bias is not None else torch.zeros(conv.out_channels)) + \
            (conv.weight * shift[None, :, None, None]).sum(dim=(1, 2, 3))
        # (o, colour * 4 + 2i + j, ky, kx) -> (o, colour, 2ky + i, 2kx + j)
        c_out, k = conv.out_channels, conv.kernel_size[0]
        weight6 = weight.view(c_out, 3, 2, 2, k, k).permute(0, 1, 4, 2, 5, 3).reshape(c_out, 3, 2 * k, 2 * k)
        fill = 255.0 * mean[::-1]  # raw BGR value of a normalised 0: the normalised zero padding, in raw values
        stem = _RawStem(weight6, bias, 2 * conv.padding[0], fill)
    model.space_to_depth = nn.Identity()
    model.stem[0] = stem
    return model


class _RawStem(_Conv2dReLU):
    """The stride-2 convolution (and its ReLU) over raw BGR frames (see ``fold_input_normalisation``).

    The border is padded with the raw values that normalise to 0, as the unfolded network pads
    its normalised input with zeros, so folding changes no output pixel beyond rounding. The
    padded frame is built in one float buffer (the dtype conversion is part of the copy).
    """

    fill: torch.Tensor

    def __init__(self, weight: torch.Tensor, bias: torch.Tensor, padding: int, fill: np.ndarray) -> None:
        super().__init__(weight.shape[1], weight.shape[0], weight.shape[2], stride=2)
        with torch.no_grad():
            self.weight.copy_(weight)
            self.bias.copy_(bias)  # type: ignore[union-attr]
        self.pad_width = padding
        self.register_buffer("fill", torch.tensor(fill.copy(), dtype=weight.dtype))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        p = self.pad_width
        b, _, h, w = x.shape
        padded = torch.empty(b, h + 2 * p, w + 2 * p, 3, dtype=self.weight.dtype)  # channels-last memory
        padded[:, :p], padded[:, -p:], padded[:, :, :p], padded[:, :, -p:] = self.fill, self.fill, self.fill, self.fill
        padded[:, p:-p, p:-p] = x.permute(0, 2, 3, 1)
        return super().forward(padded.permute(0, 3, 1, 2))


def dot_lite_config(state: Mapping[str, Any], source: str) -> DotLiteConfig:
    """The network layout a DOT-lite checkpoint records.

    Raises:
        InputError: naming ``source`` when the state is not a DOT-lite checkpoint's.
    """
    if not (isinstance(state, Mapping) and state.get("architecture") == "dot-lite" and "model" in state
            and isinstance(state.get("model_config"), Mapping)):
        raise InputError(source, "not a DOT-lite checkpoint (no architecture 'dot-lite' with its model and "
                                 "model_config)")
    try:
        return DotLiteConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in state["model_config"].items()})
    except ConfigError as err:
        raise InputError(source, f"a DOT-lite checkpoint whose model_config is not a layout: {err}") from None
    except (TypeError, ValueError) as err:
        raise InputError(source, f"a DOT-lite checkpoint with an unknown layout ({err})") from None
