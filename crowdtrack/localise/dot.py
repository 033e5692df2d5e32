"""The paper's Dot Localisation network (DOT) with Pixel Distill (PD), checkpoint-compatible with the authors' weights.

Why this module: the tracker needs DOT's head-0 logits (the detections) and the 16-channel map that feeds
that head (the DDCF features), and it must load the authors' Lightning checkpoints without smp, timm or
Lightning. So the layout here copies theirs key for key: ``pre`` (Pixel Distill, when used),
``encoder`` (our MiT, :mod:`crowdtrack.localise.mit`), ``decoder`` (smp-style U-Net decoder, 5 blocks) and
``segmentation_head`` (5 Conv3×3 heads, of which the first 3 are used). For DroneCrowd (1920×1088 input, down 2) the
state dict has 483 tensors.

Geometry: the input (B,3,H,W) is brought to the mask size (H/down, W/down) by PD, or by bilinear resizing for plain
DOT; the mask size must be divisible by 32 (960×544 is; 480×272 is not).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from crowdtrack.errors import ConfigError, InputError
from crowdtrack.localise.mit import MIT_CONFIGS, build_mit

DECODER_CHANNELS = (256, 128, 64, 32, 16)
"""Output channels of the five decoder blocks, coarsest first (the authors' DotModel)."""
USED_HEADS = 3
"""Heads whose logits the model returns: full, ½ and ¼ of the mask resolution (heads 3 and 4 never reach a loss)."""
ENCODER_STRIDE = 32
"""The mask size must be a multiple of this, so that every skip of the U-Net lines up."""


@dataclass(frozen=True, slots=True)
class DotArchitecture:
    """What decides DOT's parameter layout.

    Attributes:
        encoder: MiT variant (the paper: ``"mit_b2"``).
        down_scale: input size over mask size: 2 for DroneCrowd (1920×1088 -> 960×544), 4 for UP-COUNT
            (3840×2176 -> 960×544).
        pixel_distill: True for DOT+PD (the paper's model); False for plain DOT, whose encoder sees the image
            bilinearly resized to the mask size.
    """

    encoder: str = "mit_b2"
    down_scale: int = 2
    pixel_distill: bool = True

    def __post_init__(self) -> None:
        if self.encoder not in MIT_CONFIGS:
            raise ConfigError("encoder", f"must be one of {', '.join(MIT_CONFIGS)}, got {self.encoder}")
        if self.pixel_distill and (self.down_scale < 2 or self.down_scale % 2):
            raise ConfigError("down_scale", f"must be an even number >= 2 with Pixel Distill, got {self.down_scale}")
        if self.down_scale < 1:
            raise ConfigError("down_scale", f"must be >= 1, got {self.down_scale}")


class HardSwish(nn.Module):
    """x·ReLU6(x+3)/6, the authors' ``h_swish`` (no parameters)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * F.relu6(x + 3.0) / 6.0


class CoordinateAttention(nn.Module):
    """Coordinate attention (Hou et al. 2021): re-weight by one gate per row and one per column.

    Keys ``conv1``, ``bn1``, ``conv_h``, ``conv_w`` as in the authors' ``CoordAtt``; mid = max(8, channels/32).
    """

    def __init__(self, channels: int, reduction: int = 32) -> None:
        super().__init__()
        mid = max(8, channels // reduction)
        self.conv1 = nn.Conv2d(channels, mid, 1)
        self.bn1 = nn.BatchNorm2d(mid)
        self.act = HardSwish()
        self.conv_h = nn.Conv2d(mid, channels, 1)
        self.conv_w = nn.Conv2d(mid, channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        height, width = x.shape[-2:]
        rows = x.mean(dim=3, keepdim=True)  # C×H×1
        columns = x.mean(dim=2, keepdim=True).transpose(2, 3)  # C×W×1
        mixed = self.act(self.bn1(self.conv1(torch.cat([rows, columns], dim=2))))
        rows, columns = torch.split(mixed, [height, width], dim=2)
        gate_h = self.conv_h(rows).sigmoid()
        gate_w = self.conv_w(columns.transpose(2, 3)).sigmoid()
        return x * gate_w * gate_h


class PixelDistillBranch(nn.Module):
    """One sub-pixel phase: [PixelUnshuffle], Conv3×3 (bias), BN, ReLU, coordinate attention."""

    def __init__(self, in_channels: int, channels: int, extra_down: int) -> None:
        super().__init__()
        self.down: nn.Module = nn.PixelUnshuffle(extra_down) if extra_down > 1 else nn.Identity()
        self.conv = nn.Conv2d(in_channels * extra_down**2, channels, 3, padding=1)
        self.bn = nn.BatchNorm2d(channels)
        self.relu = nn.ReLU()
        self.attn = CoordinateAttention(channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.attn(self.relu(self.bn(self.conv(self.down(x)))))


class PixelDistill(nn.Module):
    """Learned down-sampling by ``down_scale`` in place of bilinear resizing (the authors' PixelDistill).

    PixelUnshuffle(2) splits the frame into 4 phases (channel = colour·4 + 2·dy + dx); branch i sees the RGB of
    phase i (channels i, i+4, i+8) and, for down 4, unshuffles it once more. The 4×16 branch outputs are fused by
    Conv3×3 64->32, BN, ReLU and Conv1×1 32->3: an RGB-like image at the mask size for the encoder.
    """

    PHASES = 4

    def __init__(self, down_scale: int, in_channels: int = 3, features: int = 32) -> None:
        super().__init__()
        self.unshuffle = nn.PixelUnshuffle(2)
        self.blocks = nn.ModuleList(
            PixelDistillBranch(in_channels, features // 2, down_scale // 2) for _ in range(self.PHASES)
        )
        self.conv_1 = nn.Conv2d(self.PHASES * (features // 2), features, 3, padding=1)
        self.bn_1 = nn.BatchNorm2d(features)
        self.relu = nn.ReLU()
        self.conv_2 = nn.Conv2d(features, in_channels, 1)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        phases = self.unshuffle(image)
        branches = [block(phases[:, phase::self.PHASES]) for phase, block in enumerate(self.blocks)]
        return self.conv_2(self.relu(self.bn_1(self.conv_1(torch.cat(branches, dim=1)))))


class ConvBnRelu(nn.Sequential):
    """Conv3×3 (no bias), BN, ReLU: keys ``0.weight`` and ``1.*`` as smp's ``Conv2dReLU``."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__(
            nn.Conv2d(in_channels, out_channels, 3, padding=1, bias=False),
            nn.BatchNorm2d(out_channels),
            nn.ReLU(inplace=True),
        )


class DecoderBlock(nn.Module):
    """Nearest ×2 up-sampling, concatenation of the skip (if any), then two Conv-BN-ReLU."""

    def __init__(self, in_channels: int, skip_channels: int, out_channels: int) -> None:
        super().__init__()
        self.conv1 = ConvBnRelu(in_channels + skip_channels, out_channels)
        self.conv2 = ConvBnRelu(out_channels, out_channels)

    def forward(self, x: torch.Tensor, skip: torch.Tensor | None) -> torch.Tensor:
        x = F.interpolate(x, scale_factor=2.0, mode="nearest")
        if skip is not None:
            x = torch.cat([x, skip], dim=1)
        return self.conv2(self.conv1(x))


class UnetDecoder(nn.Module):
    """smp's U-Net decoder without centre block or attention; returns the 5 block outputs finest-first."""

    def __init__(self, encoder_channels: tuple[int, ...], decoder_channels: tuple[int, ...] = DECODER_CHANNELS):
        super().__init__()
        coarse_first = encoder_channels[1:][::-1]  # drops the full-resolution input map
        in_channels = [coarse_first[0], *decoder_channels[:-1]]
        skip_channels = [*coarse_first[1:], 0]
        self.blocks = nn.ModuleList(
            DecoderBlock(inp, skip, out) for inp, skip, out in zip(in_channels, skip_channels, decoder_channels,
                                                                   strict=True)
        )

    def forward(self, features: list[torch.Tensor]) -> list[torch.Tensor]:
        coarse_first = features[1:][::-1]
        x, skips = coarse_first[0], coarse_first[1:]
        outputs = []
        for index, block in enumerate(self.blocks):
            x = block(x, skips[index] if index < len(skips) else None)
            outputs.append(x)
        return outputs[::-1]


class SegmentationHead(nn.Sequential):
    """Conv3×3 -> 1 logit, wrapped like smp's ``SegmentationHead`` so that its keys are ``0.weight``/``0.bias``."""

    def __init__(self, in_channels: int) -> None:
        super().__init__(nn.Conv2d(in_channels, 1, 3, padding=1))


class DotModel(nn.Module):
    """DOT (+PD): image -> 3 logit maps at mask size, plus the 16-channel feature map.

    Args:
        encoder: MiT variant (``"mit_b2"`` in the paper).
        down_scale: input size over mask size (2 DroneCrowd, 4 UP-COUNT).
        pixel_distill: True for DOT+PD; False for plain DOT (bilinear resize, align_corners=True, as the authors'
            ``Upsample(scale_factor=1/down)``).

    ``forward(image)`` takes the normalised image (B,3,H,W), H and W multiples of 32·down_scale, and returns
    ``(logits, features)``: ``logits`` is a list of 3 maps (B,1,H/down,W/down), heads 0, 1, 2 bilinearly resized
    (align_corners=True) to the mask size as the authors' ``DotRegressor.forward`` does, and ``features`` is the
    output of decoder block 4, (B,16,H/down,W/down), non-negative (it went through a ReLU).

    Weights are random: use :func:`crowdtrack.localise.checkpoint.load_authors_checkpoint` for the authors'.

    >>> model = DotModel("mit_b0", down_scale=2).eval()
    >>> model.mask_size(1088, 1920)
    (544, 960)
    >>> with torch.inference_mode():
    ...     logits, features = model(torch.zeros(1, 3, 128, 64))
    >>> [tuple(logit.shape) for logit in logits], tuple(features.shape)
    ([(1, 1, 64, 32), (1, 1, 64, 32), (1, 1, 64, 32)], (1, 16, 64, 32))
    """

    def __init__(self, encoder: str = "mit_b2", down_scale: int = 2, pixel_distill: bool = True) -> None:
        super().__init__()
        self.architecture = DotArchitecture(encoder, down_scale, pixel_distill)
        self.down_scale = down_scale
        self.pre: nn.Module = PixelDistill(down_scale) if pixel_distill else nn.Identity()
        self.encoder = build_mit(encoder)
        self.decoder = UnetDecoder(self.encoder.out_channels)
        self.segmentation_head = nn.ModuleList(SegmentationHead(width) for width in DECODER_CHANNELS[::-1])
        _init_decoder_like_smp(self.decoder, self.segmentation_head)

    def mask_size(self, height: int, width: int) -> tuple[int, int]:
        """(H, W) of the output maps for an (H, W) input, after checking that the input fits the network.

        Raises:
            InputError: H or W is not a multiple of 32·down_scale.
        """
        step = ENCODER_STRIDE * self.down_scale
        if height % step or width % step:
            raise InputError("DotModel input", f"height and width must be multiples of {step} "
                             f"(32 x down_scale {self.down_scale}), got {height}x{width}; resize the frame first")
        return height // self.down_scale, width // self.down_scale

    def forward(self, image: torch.Tensor) -> tuple[list[torch.Tensor], torch.Tensor]:
        mask_hw = self.mask_size(*image.shape[-2:])
        if self.architecture.pixel_distill:
            encoder_input = self.pre(image)
        elif self.down_scale > 1:
            encoder_input = F.interpolate(image, size=mask_hw, mode="bilinear", align_corners=True)
        else:
            encoder_input = image
        decoded = self.decoder(self.encoder(encoder_input))
        logits = [
            F.interpolate(head(decoded[index]), size=mask_hw, mode="bilinear", align_corners=True)
            for index, head in enumerate(self.segmentation_head[:USED_HEADS])
        ]
        return logits, decoded[0]


def _init_decoder_like_smp(decoder: nn.Module, heads: nn.Module) -> None:
    """smp's ``initialize_decoder`` and ``initialize_head``, for random-weight runs that resemble the authors'."""
    for module in decoder.modules():
        if isinstance(module, nn.Conv2d):
            nn.init.kaiming_uniform_(module.weight, mode="fan_in", nonlinearity="relu")
        elif isinstance(module, nn.BatchNorm2d):
            nn.init.ones_(module.weight)
            nn.init.zeros_(module.bias)
    for module in heads.modules():
        if isinstance(module, nn.Conv2d):
            nn.init.xavier_uniform_(module.weight)
            if module.bias is not None:
                nn.init.zeros_(module.bias)
