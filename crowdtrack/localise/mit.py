"""SegFormer's Mix Transformer (MiT) encoder in plain PyTorch, laid out exactly like segmentation-models-pytorch.

Why our own copy: the authors' DOT uses smp's ``get_encoder("mit_b2")``, but smp and timm cannot be imported beside
this torch build (they need a matching torchvision). This module rebuilds the encoder with smp's parameter
names, shapes and output convention, so the authors' checkpoints load with ``strict=True``, and it uses
:func:`torch.nn.functional.scaled_dot_product_attention`, which is also faster on the CPU than smp's explicit
softmax.

Layout (smp 0.3.3 and 0.6.0 give the same keys): ``patch_embed{1..4}.{proj,norm}``,
``block{1..4}.{i}.{norm1, attn.q, attn.kv, attn.proj, attn.sr, attn.norm, norm2, mlp.fc1, mlp.dwconv.dwconv,
mlp.fc2}`` (``attn.sr``/``attn.norm`` only where the spatial-reduction ratio exceeds 1) and the stage norms
``norm{1..4}``. LayerNorm eps is 1e-6 in the blocks and stage norms and 1e-5 in the patch embeddings and the
sr-norm, as in smp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from crowdtrack.errors import ConfigError

BLOCK_NORM_EPS = 1e-6
"""LayerNorm eps of the transformer blocks and stage norms (smp's ``partial(LayerNorm, eps=1e-6)``)."""
EMBED_NORM_EPS = 1e-5
"""LayerNorm eps of the patch embeddings and the spatial-reduction norm (PyTorch's default, as in smp)."""


@dataclass(frozen=True, slots=True)
class MitConfig:
    """Hyper-parameters of one MiT variant (SegFormer, Xie et al. 2021, Table 6; smp's ``mit_b*`` settings).

    Attributes:
        embed_dims: channels of the four stages.
        num_heads: attention heads per stage.
        depths: transformer blocks per stage.
        sr_ratios: spatial-reduction ratio of the keys and values per stage (1 = none).
        mlp_ratio: hidden width of the Mix-FFN over the stage width.
        drop_path_rate: stochastic-depth rate of the last block (linearly ramped from 0); training only.
    """

    embed_dims: tuple[int, int, int, int]
    num_heads: tuple[int, int, int, int]
    depths: tuple[int, int, int, int]
    sr_ratios: tuple[int, int, int, int] = (8, 4, 2, 1)
    mlp_ratio: int = 4
    drop_path_rate: float = 0.1

    def __post_init__(self) -> None:
        for dim, heads in zip(self.embed_dims, self.num_heads, strict=True):
            if dim % heads:
                raise ConfigError("num_heads", f"must divide embed_dims, got {dim} channels and {heads} heads")
        if not 0.0 <= self.drop_path_rate < 1.0:
            raise ConfigError("drop_path_rate", f"must be in [0, 1), got {self.drop_path_rate}")


_WIDE = (64, 128, 320, 512)
_HEADS = (1, 2, 5, 8)
MIT_CONFIGS: dict[str, MitConfig] = {
    "mit_b0": MitConfig(embed_dims=(32, 64, 160, 256), num_heads=_HEADS, depths=(2, 2, 2, 2)),
    "mit_b1": MitConfig(embed_dims=_WIDE, num_heads=_HEADS, depths=(2, 2, 2, 2)),
    "mit_b2": MitConfig(embed_dims=_WIDE, num_heads=_HEADS, depths=(3, 4, 6, 3)),
    "mit_b3": MitConfig(embed_dims=_WIDE, num_heads=_HEADS, depths=(3, 4, 18, 3)),
    "mit_b4": MitConfig(embed_dims=_WIDE, num_heads=_HEADS, depths=(3, 8, 27, 3)),
    "mit_b5": MitConfig(embed_dims=_WIDE, num_heads=_HEADS, depths=(3, 6, 40, 3)),
}
"""smp's MiT variants by name. The paper's DOT uses ``mit_b2``; ``mit_b0`` is the small one for quick runs."""


class DropPath(nn.Module):
    """Stochastic depth: drop a whole residual branch per sample while training (no parameters)."""

    def __init__(self, rate: float) -> None:
        super().__init__()
        self.rate = rate

    def forward(self, branch: torch.Tensor) -> torch.Tensor:
        if self.rate == 0.0 or not self.training:
            return branch
        keep = 1.0 - self.rate
        mask = branch.new_empty((branch.shape[0],) + (1,) * (branch.ndim - 1)).bernoulli_(keep)
        return branch * mask / keep


class OverlapPatchEmbed(nn.Module):
    """Overlapping patch embedding: a strided conv, then LayerNorm over channels (smp: ``patch_embed{s}``)."""

    def __init__(self, in_channels: int, embed_dim: int, patch_size: int, stride: int) -> None:
        super().__init__()
        self.proj = nn.Conv2d(in_channels, embed_dim, patch_size, stride=stride, padding=patch_size // 2)
        self.norm = nn.LayerNorm(embed_dim, eps=EMBED_NORM_EPS)

    def forward(self, image: torch.Tensor) -> tuple[torch.Tensor, int, int]:
        """(B,C,H,W) -> tokens (B, H'·W', D), H', W'."""
        grid = self.proj(image)
        height, width = grid.shape[-2:]
        return self.norm(grid.flatten(2).transpose(1, 2)), height, width


class EfficientSelfAttention(nn.Module):
    """Multi-head attention whose keys and values come from a grid reduced by ``sr_ratio`` (smp: ``attn``)."""

    def __init__(self, dim: int, num_heads: int, sr_ratio: int) -> None:
        super().__init__()
        self.num_heads = num_heads
        self.q = nn.Linear(dim, dim)
        self.kv = nn.Linear(dim, 2 * dim)
        self.proj = nn.Linear(dim, dim)
        self.reduces = sr_ratio > 1
        # smp 0.6.0 keeps parameter-free Identities where smp 0.3.3 had nothing: no keys either way.
        self.sr: nn.Module = nn.Conv2d(dim, dim, sr_ratio, stride=sr_ratio) if self.reduces else nn.Identity()
        self.norm: nn.Module = nn.LayerNorm(dim, eps=EMBED_NORM_EPS) if self.reduces else nn.Identity()

    def forward(self, tokens: torch.Tensor, height: int, width: int) -> torch.Tensor:
        batch, count, dim = tokens.shape
        head_dim = dim // self.num_heads
        query = self.q(tokens).view(batch, count, self.num_heads, head_dim).transpose(1, 2)
        source = tokens
        if self.reduces:
            grid = tokens.transpose(1, 2).reshape(batch, dim, height, width)
            source = self.norm(self.sr(grid).flatten(2).transpose(1, 2))
        key_value = self.kv(source).view(batch, -1, 2, self.num_heads, head_dim).permute(2, 0, 3, 1, 4)
        attended = F.scaled_dot_product_attention(query, key_value[0], key_value[1])  # scale head_dim**-0.5
        return self.proj(attended.transpose(1, 2).reshape(batch, count, dim))


class DepthwiseConv(nn.Module):
    """The 3×3 depthwise conv inside Mix-FFN, applied on the token grid (smp: ``mlp.dwconv.dwconv``)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.dwconv = nn.Conv2d(dim, dim, 3, padding=1, groups=dim)

    def forward(self, tokens: torch.Tensor, height: int, width: int) -> torch.Tensor:
        batch, _, dim = tokens.shape
        grid = tokens.transpose(1, 2).reshape(batch, dim, height, width)
        return self.dwconv(grid).flatten(2).transpose(1, 2)


class MixFeedForward(nn.Module):
    """Mix-FFN: Linear, depthwise 3×3 conv, GELU, Linear (smp: ``mlp``)."""

    def __init__(self, dim: int, hidden: int) -> None:
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.dwconv = DepthwiseConv(hidden)
        self.act = nn.GELU()
        self.fc2 = nn.Linear(hidden, dim)

    def forward(self, tokens: torch.Tensor, height: int, width: int) -> torch.Tensor:
        return self.fc2(self.act(self.dwconv(self.fc1(tokens), height, width)))


class TransformerBlock(nn.Module):
    """Pre-norm residual block: attention, then Mix-FFN (smp: ``block{s}.{i}``)."""

    def __init__(self, dim: int, num_heads: int, sr_ratio: int, mlp_ratio: int, drop_path: float) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, eps=BLOCK_NORM_EPS)
        self.attn = EfficientSelfAttention(dim, num_heads, sr_ratio)
        self.norm2 = nn.LayerNorm(dim, eps=BLOCK_NORM_EPS)
        self.mlp = MixFeedForward(dim, dim * mlp_ratio)
        self.drop_path = DropPath(drop_path)

    def forward(self, tokens: torch.Tensor, height: int, width: int) -> torch.Tensor:
        tokens = tokens + self.drop_path(self.attn(self.norm1(tokens), height, width))
        return tokens + self.drop_path(self.mlp(self.norm2(tokens), height, width))


class MixVisionTransformer(nn.Module):
    """The MiT encoder with smp's 6-map output convention.

    Args:
        config: the variant, e.g. ``MIT_CONFIGS["mit_b2"]``.
        in_channels: channels of the input image.

    ``forward(image)`` takes (B, C, H, W) with H and W divisible by 32 and returns
    ``[image, empty (B,0,H/2,W/2), f1 (1/4), f2 (1/8), f3 (1/16), f4 (1/32)]``; the empty map stands in for the
    ½-scale skip smp's U-Net expects, exactly as in smp. :attr:`out_channels` lists the channels of the six maps.

    >>> encoder = MixVisionTransformer(MIT_CONFIGS["mit_b0"])
    >>> encoder.out_channels
    (3, 0, 32, 64, 160, 256)
    >>> [tuple(map_.shape) for map_ in encoder(torch.zeros(1, 3, 64, 96))]
    [(1, 3, 64, 96), (1, 0, 32, 48), (1, 32, 16, 24), (1, 64, 8, 12), (1, 160, 4, 6), (1, 256, 2, 3)]
    """

    def __init__(self, config: MitConfig, in_channels: int = 3) -> None:
        super().__init__()
        self.config = config
        self.out_channels: tuple[int, ...] = (in_channels, 0, *config.embed_dims)
        rates = torch.linspace(0, config.drop_path_rate, sum(config.depths)).tolist()
        widths = (in_channels, *config.embed_dims)
        first = 0
        for stage, depth in enumerate(config.depths):
            patch, stride = (7, 4) if stage == 0 else (3, 2)
            dim = config.embed_dims[stage]
            self.add_module(f"patch_embed{stage + 1}", OverlapPatchEmbed(widths[stage], dim, patch, stride))
            blocks = [
                TransformerBlock(dim, config.num_heads[stage], config.sr_ratios[stage], config.mlp_ratio, rate)
                for rate in rates[first:first + depth]
            ]
            self.add_module(f"block{stage + 1}", nn.ModuleList(blocks))
            self.add_module(f"norm{stage + 1}", nn.LayerNorm(dim, eps=BLOCK_NORM_EPS))
            first += depth
        self.apply(_init_like_smp)

    def forward(self, image: torch.Tensor) -> list[torch.Tensor]:
        batch, _, height, width = image.shape
        half_scale = image.new_empty((batch, 0, height // 2, width // 2))
        maps = [image, half_scale]
        grid = image
        for stage in range(1, 5):
            tokens, grid_h, grid_w = getattr(self, f"patch_embed{stage}")(grid)
            for block in getattr(self, f"block{stage}"):
                tokens = block(tokens, grid_h, grid_w)
            tokens = getattr(self, f"norm{stage}")(tokens)
            grid = tokens.transpose(1, 2).reshape(batch, -1, grid_h, grid_w).contiguous()
            maps.append(grid)
        return maps


def _init_like_smp(module: nn.Module) -> None:
    """SegFormer's initialisation, so that a randomly initialised encoder behaves like smp's."""
    if isinstance(module, nn.Linear):
        nn.init.trunc_normal_(module.weight, std=0.02)
        if module.bias is not None:
            nn.init.zeros_(module.bias)
    elif isinstance(module, nn.LayerNorm):
        nn.init.ones_(module.weight)
        nn.init.zeros_(module.bias)
    elif isinstance(module, nn.Conv2d):
        fan_out = module.kernel_size[0] * module.kernel_size[1] * module.out_channels // module.groups
        nn.init.normal_(module.weight, 0.0, math.sqrt(2.0 / fan_out))
        if module.bias is not None:
            nn.init.zeros_(module.bias)


def build_mit(name: str, in_channels: int = 3) -> MixVisionTransformer:
    """Build the named MiT variant with random weights (no download: load a checkpoint afterwards).

    Args:
        name: one of :data:`MIT_CONFIGS` (``"mit_b0"`` … ``"mit_b5"``).
        in_channels: channels of the input image.

    >>> build_mit("mit_b0").out_channels
    (3, 0, 32, 64, 160, 256)
    >>> build_mit("mit_b9")
    Traceback (most recent call last):
    ...
    crowdtrack.errors.ConfigError: encoder: must be one of mit_b0, mit_b1, mit_b2, mit_b3, mit_b4, mit_b5, got mit_b9
    """
    if name not in MIT_CONFIGS:
        raise ConfigError("encoder", f"must be one of {', '.join(MIT_CONFIGS)}, got {name}")
    return MixVisionTransformer(MIT_CONFIGS[name], in_channels)
