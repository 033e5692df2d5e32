"""Load the authors' DOT Lightning checkpoints without Lightning, omegaconf, smp or timm.

Why: the published ``.ckpt`` files are Lightning 2.x dicts that also pickle omegaconf ``ListConfig`` objects and
Lightning classes in their hyper-parameters, so a plain ``torch.load`` fails (``weights_only=True`` refuses them;
``weights_only=False`` needs those packages installed). We only need ``state_dict``: a tolerant unpickler resolves
torch, numpy and standard-library globals normally and turns every other global into an inert placeholder, then the
weights go into our own :class:`~crowdtrack.localise.dot.DotModel` with ``strict=True`` (spec A8).

The geometry is read from the weights, not from the (untrusted) hyper-parameters: the input width of
``pre.blocks.0.conv.weight`` gives ``down_scale`` (3 -> 2, 12 -> 4), no ``pre.*`` keys means plain DOT, and the
patch-embedding width and block counts give the MiT variant.

Security: this still unpickles, and torch and numpy globals can do more than build tensors. Only load files you
trust.
"""

from __future__ import annotations

import _compat_pickle
import functools
import io
import math
import pickle
import re
import types
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch

from crowdtrack.errors import InputError
from crowdtrack.localise.dot import DotArchitecture, DotModel
from crowdtrack.localise.mit import MIT_CONFIGS

LIGHTNING_PREFIX = "network."
"""The attribute under which the authors' ``DotRegressor`` holds its ``DotModel``."""
TRUSTED_MODULE_ROOTS = frozenset({"torch", "collections", "builtins", "numpy", "_codecs", "copyreg"})
"""Top-level modules whose globals are resolved for real; everything else becomes a placeholder."""
REFUSED_BUILTINS = frozenset({
    "eval", "exec", "compile", "open", "input", "breakpoint", "__import__", "setattr", "delattr",
    "globals", "locals", "vars", "exit", "quit", "help",
})
"""Builtins no checkpoint needs and a malicious pickle would: refused outright. (``getattr`` is narrowed instead:
Python 3.12 pickles enum members as ``getattr(EnumClass, name)``.)"""
KEYS_SHOWN = 10
"""How many missing or unexpected keys an error message lists (it always gives the counts)."""


class InertPlaceholder:
    """Stands in for a class the checkpoint names but we do not import (omegaconf, Lightning, …).

    It accepts any constructor arguments, pickle state, list items and dict items, and keeps them for inspection;
    it runs no code of the original class. Pickle may skip ``__init__`` (``copyreg._reconstructor``), so every
    record has a class-level default and is created on first write.

    >>> stand_in = InertPlaceholder(1, two=2)
    >>> stand_in.__setstate__({"_content": [3]})
    >>> stand_in.append(4)
    >>> stand_in.args, stand_in.kwargs, stand_in.state, stand_in.items
    ((1,), {'two': 2}, {'_content': [3]}, [4])
    """

    qualified_name = "?"
    args: tuple[Any, ...] = ()
    kwargs: Mapping[str, Any] = types.MappingProxyType({})
    state: Any = None
    items: Sequence[Any] = ()
    mapping: Mapping[Any, Any] = types.MappingProxyType({})

    def __new__(cls, *args: Any, **kwargs: Any) -> InertPlaceholder:
        return super().__new__(cls)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args = args
        self.kwargs = kwargs

    def __setstate__(self, state: Any) -> None:
        self.state = state

    def append(self, item: Any) -> None:
        self.extend([item])

    def extend(self, items: Any) -> None:
        self.items = [*self.items, *items]

    def __setitem__(self, key: Any, value: Any) -> None:
        self.mapping = {**self.mapping, key: value}

    def __repr__(self) -> str:
        return f"<placeholder for {self.qualified_name}>"


@functools.cache
def placeholder_class(module: str, name: str) -> type[InertPlaceholder]:
    """One inert class per foreign global, named like it so that reprs and errors stay readable.

    >>> placeholder_class("omegaconf.listconfig", "ListConfig")()
    <placeholder for omegaconf.listconfig.ListConfig>
    """
    return type(name, (InertPlaceholder,), {"__module__": module, "qualified_name": f"{module}.{name}"})


def _placeholder_getattr(owner: object, name: str, *default: object) -> InertPlaceholder:
    """``getattr`` for pickles, allowed on placeholders only (an enum member of a class we do not import)."""
    is_placeholder = isinstance(owner, InertPlaceholder) or (
        isinstance(owner, type) and issubclass(owner, InertPlaceholder))
    if not is_placeholder:
        raise pickle.UnpicklingError(f"refusing getattr({type(owner).__name__}, {name!r}) in a checkpoint")
    return placeholder_class(owner.qualified_name, name)()  # type: ignore[union-attr]


class TolerantUnpickler(pickle.Unpickler):
    """An Unpickler that resolves only trusted modules and maps every other global to a placeholder class."""

    def find_class(self, module: str, name: str) -> Any:
        # torch.save writes protocol 2, which names builtins the Python 2 way (``__builtin__``); map them back
        # first, as pickle itself does, so that the checks below see Python 3 names.
        module, name = _compat_pickle.NAME_MAPPING.get((module, name), (module, name))
        module = _compat_pickle.IMPORT_MAPPING.get(module, module)
        root = module.split(".", 1)[0]
        if root == "builtins" and name in REFUSED_BUILTINS:
            raise pickle.UnpicklingError(f"refusing builtins.{name} in a checkpoint")
        if root == "builtins" and name == "getattr":
            return _placeholder_getattr
        if root in TRUSTED_MODULE_ROOTS:
            return super().find_class(module, name)
        return placeholder_class(module, name)


def _load(file: Any, **kwargs: Any) -> Any:
    return TolerantUnpickler(file, **kwargs).load()


def _loads(data: bytes, **kwargs: Any) -> Any:
    return TolerantUnpickler(io.BytesIO(data), **kwargs).load()


TOLERANT_PICKLE = types.ModuleType("crowdtrack_tolerant_pickle", "pickle, with unknown globals made inert")
"""A module-like object for ``torch.load(pickle_module=...)``: torch subclasses its ``Unpickler``."""
TOLERANT_PICKLE.Unpickler = TolerantUnpickler  # type: ignore[attr-defined]
TOLERANT_PICKLE.load = _load  # type: ignore[attr-defined]
TOLERANT_PICKLE.loads = _loads  # type: ignore[attr-defined]
TOLERANT_PICKLE.UnpicklingError = pickle.UnpicklingError  # type: ignore[attr-defined]


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """Unpickle a torch checkpoint with the tolerant unpickler (CPU tensors). Only load files you trust.

    Raises:
        InputError: the file is missing or is not a torch checkpoint holding a dict.

    >>> read_checkpoint("/nonexistent/dot.ckpt")
    Traceback (most recent call last):
    ...
    crowdtrack.errors.InputError: /nonexistent/dot.ckpt: no such file; give the path of the authors' .ckpt file
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such file; give the path of the authors' .ckpt file")
    try:
        content = torch.load(path, map_location="cpu", weights_only=False, pickle_module=TOLERANT_PICKLE)
    except (pickle.UnpicklingError, zipfile.BadZipFile, EOFError, RuntimeError, ValueError) as error:
        raise InputError(path, f"not a readable torch checkpoint ({type(error).__name__}: {error})") from error
    if not isinstance(content, dict):
        raise InputError(path, f"expected a checkpoint dict, found {type(content).__name__}")
    return content


def network_state_dict(path: str | Path, checkpoint: Mapping[str, Any]) -> dict[str, torch.Tensor]:
    """The ``DotModel`` tensors of a Lightning checkpoint, ``network.`` stripped (other keys are kept as they are).

    >>> network_state_dict("x.ckpt", {"state_dict": {"network.pre.conv_2.bias": torch.zeros(3)}})
    {'pre.conv_2.bias': tensor([0., 0., 0.])}
    """
    state = checkpoint.get("state_dict")
    if not isinstance(state, Mapping):
        raise InputError(path, "no 'state_dict' in the checkpoint; is this a Lightning checkpoint of DOT?")
    return {key.removeprefix(LIGHTNING_PREFIX): value for key, value in state.items()}


def infer_architecture(state: Mapping[str, torch.Tensor], down_scale_without_pd: int = 2) -> DotArchitecture:
    """Read DOT's architecture from its weights (spec A8); unknown layouts fall back to the paper's defaults.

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


def _check_layout(path: str | Path, model: DotModel, state: Mapping[str, torch.Tensor]) -> None:
    expected = model.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    resized = sorted(
        f"{key} {tuple(state[key].shape)} != {tuple(expected[key].shape)}"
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


def load_authors_checkpoint(path: str | Path, down_scale_without_pd: int = 2) -> DotModel:
    """Build a :class:`DotModel` from one of the authors' Lightning ``.ckpt`` files, in eval mode, on the CPU.

    Only load files you trust: this unpickles (with unknown classes made inert, but torch and numpy globals live).

    Args:
        path: the checkpoint (DOT+PD or plain DOT, DroneCrowd or UP-COUNT geometry).
        down_scale_without_pd: input over mask size for plain-DOT checkpoints, whose weights cannot tell
            (2 DroneCrowd, 4 UP-COUNT); PD checkpoints ignore it.

    Raises:
        InputError: missing or unreadable file, no ``state_dict``, or weights of another architecture (the message
            lists the missing and unexpected keys with their counts).

    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     model = DotModel("mit_b0", down_scale=4)
    ...     state = {LIGHTNING_PREFIX + key: value for key, value in model.state_dict().items()}
    ...     torch.save({"state_dict": state, "epoch": 7}, f"{folder}/dot.ckpt")
    ...     load_authors_checkpoint(f"{folder}/dot.ckpt").architecture
    DotArchitecture(encoder='mit_b0', down_scale=4, pixel_distill=True)
    """
    checkpoint = read_checkpoint(path)
    state = network_state_dict(path, checkpoint)
    architecture = infer_architecture(state, down_scale_without_pd)
    model = DotModel(architecture.encoder, architecture.down_scale, architecture.pixel_distill)
    _check_layout(path, model, state)
    model.load_state_dict(state, strict=True)
    return model.eval()
