"""The authors' DOT Lightning checkpoints as our :class:`~crowdtrack.localise.dot.DotModel`.

The published ``.ckpt`` files are Lightning 2.x dicts whose ``state_dict`` holds the network under
``network.``; reading the file safely (no code of the file's runs) is
:func:`crowdtrack.io.weights.read_authors_checkpoint`'s job, and this module turns what it read
into a model, loaded with ``strict=True``.

The geometry is read from the weights, not from the (untrusted) hyper-parameters: the input width of
``pre.blocks.0.conv.weight`` gives ``down_scale`` (3 -> 2, 12 -> 4), no ``pre.*`` keys means plain DOT, and the
patch-embedding width and block counts give the MiT variant.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any

import torch

from crowdtrack.errors import InputError
from crowdtrack.localise.dot import DotArchitecture, DotModel
from crowdtrack.localise.mit import MIT_CONFIGS

LIGHTNING_PREFIX = "network."
"""The attribute under which the authors' ``DotRegressor`` holds its ``DotModel``."""
KEYS_SHOWN = 10
"""How many missing or unexpected keys an error message lists (it always gives the counts)."""


def network_state_dict(path: str, checkpoint: Mapping[str, Any]) -> dict[str, torch.Tensor]:
    """The ``DotModel`` tensors of a Lightning checkpoint, ``network.`` stripped (other keys are kept as they are).

    >>> network_state_dict("x.ckpt", {"state_dict": {"network.pre.conv_2.bias": torch.zeros(3)}})
    {'pre.conv_2.bias': tensor([0., 0., 0.])}
    """
    state = checkpoint.get("state_dict")
    if not isinstance(state, Mapping):
        raise InputError(path, "no 'state_dict' in the checkpoint; is this a Lightning checkpoint of DOT?")
    return {key.removeprefix(LIGHTNING_PREFIX): value for key, value in state.items()}


def infer_architecture(state: Mapping[str, torch.Tensor], down_scale_without_pd: int = 2) -> DotArchitecture:
    """Read DOT's architecture from its weights; unknown layouts fall back to the paper's defaults.

    Args:
        state: the network state dict, ``network.`` stripped.
        down_scale_without_pd: plain DOT has no weights that reveal the geometry: 2 for DroneCrowd, 4 for UP-COUNT.

    A layout that matches nothing still yields an architecture; the strict load then reports the key differences.

    >>> infer_architecture({"pre.blocks.0.conv.weight": torch.zeros(16, 12, 3, 3)})
    DotArchitecture(encoder='mit_b2', down_scale=4, pixel_distill=True)
    """
    pd_conv = state.get("pre.blocks.0.conv.weight")
    pixel_distill = any(key.startswith("pre.") for key in state)
    down_scale = down_scale_without_pd
    if isinstance(pd_conv, torch.Tensor) and pd_conv.ndim == 4:
        phase_factor = math.isqrt(max(pd_conv.shape[1] // 3, 1))  # 3·(down/2)² input channels
        down_scale = 2 * phase_factor
    return DotArchitecture(_infer_encoder(state), down_scale, pixel_distill)


def _infer_encoder(state: Mapping[str, torch.Tensor]) -> str:
    first_embed = state.get("encoder.patch_embed1.proj.weight")
    depths = []
    for stage in range(1, 5):
        indices = {int(match.group(1)) for key in state if (match := re.match(rf"encoder\.block{stage}\.(\d+)\.", key))}
        depths.append(max(indices) + 1 if indices else 0)
    for name, config in MIT_CONFIGS.items():
        width_fits = isinstance(first_embed, torch.Tensor) and first_embed.shape[0] == config.embed_dims[0]
        if width_fits and tuple(depths) == config.depths:
            return name
    return "mit_b2"


def _listing(keys: list[str]) -> str:
    shown = ", ".join(keys[:KEYS_SHOWN])
    return shown + (f", … ({len(keys) - KEYS_SHOWN} more)" if len(keys) > KEYS_SHOWN else "")


def _shape(value: Any) -> str:
    """A tensor's shape, or what the value is instead (a crafted file may hold anything under a key)."""
    return str(tuple(value.shape)) if isinstance(value, torch.Tensor) else f"(a {type(value).__name__}, not a tensor)"


def _check_layout(path: str, model: DotModel, state: Mapping[str, torch.Tensor]) -> None:
    expected = model.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    resized = sorted(
        f"{key} {_shape(state[key])} != {tuple(expected[key].shape)}"
        for key in set(expected) & set(state)
        if not isinstance(state[key], torch.Tensor) or state[key].shape != expected[key].shape
    )
    if missing or unexpected or resized:
        problems = [f"the weights do not fit DOT {model.architecture}"]
        if missing:
            problems.append(f"{len(missing)} missing keys: {_listing(missing)}")
        if unexpected:
            problems.append(f"{len(unexpected)} unexpected keys: {_listing(unexpected)}")
        if resized:
            problems.append(f"{len(resized)} keys of another shape: {_listing(resized)}")
        raise InputError(path, "; ".join(problems))


def authors_model(checkpoint: Mapping[str, Any], source: str, down_scale_without_pd: int = 2) -> DotModel:
    """A :class:`DotModel` (eval mode, CPU) from one of the authors' Lightning checkpoints, as read by
    :func:`crowdtrack.io.weights.read_authors_checkpoint`.

    Args:
        checkpoint: the checkpoint's top-level dict.
        source: where it came from, for messages.
        down_scale_without_pd: input over mask size for plain-DOT checkpoints, whose weights cannot tell
            (2 DroneCrowd, 4 UP-COUNT); PD checkpoints ignore it.

    Raises:
        InputError: no ``state_dict``, or weights of another architecture (the message lists the
            missing and unexpected keys with their counts).

    >>> model = DotModel("mit_b0", down_scale=4)
    >>> checkpoint = {"state_dict": {LIGHTNING_PREFIX + k: v for k, v in model.state_dict().items()}, "epoch": 7}
    >>> authors_model(checkpoint, "dot.ckpt").architecture
    DotArchitecture(encoder='mit_b0', down_scale=4, pixel_distill=True)
    """
    state = network_state_dict(source, checkpoint)
    architecture = infer_architecture(state, down_scale_without_pd)
    model = DotModel(architecture.encoder, architecture.down_scale, architecture.pixel_distill)
    _check_layout(source, model, state)
    model.load_state_dict(state, strict=True)
    return model.eval()
