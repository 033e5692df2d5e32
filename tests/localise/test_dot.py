"""DOT (+PD): output geometry, the authors' state-dict layout (spec A8), and loading Lightning-shaped checkpoints.

All forward passes run at small sizes (mask 128×128 or less) so that the file stays fast on a 2-core CPU; the
full-size geometry is checked through ``DotModel.mask_size``.
"""

from __future__ import annotations

import collections
import os
import sys
import types
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from crowdtrack.errors import ConfigError, InputError
from crowdtrack.io.weights import InertPlaceholder, load_classifier, load_localiser, read_authors_checkpoint
from crowdtrack.io.weights import load_authors_dot as load_authors_checkpoint
from crowdtrack.localise.checkpoint import LIGHTNING_PREFIX
from crowdtrack.localise.dot import DotModel
from crowdtrack.localise.mit import EfficientSelfAttention

MIT_B2_STAGE_DEPTHS = (3, 4, 6, 3)


@pytest.fixture(scope="module", autouse=True)
def one_intra_op_thread() -> Iterator[None]:
    """One thread: on a shared 2-core machine, OpenMP threads stall under other jobs' load (spec A10)."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


@pytest.fixture(scope="module")
def dronecrowd_model() -> DotModel:
    """DOT+PD, mit_b2, down 2: the paper's DroneCrowd model, random weights, eval mode."""
    torch.manual_seed(0)
    return DotModel("mit_b2", down_scale=2, pixel_distill=True).eval()


def _run(model: DotModel, height: int, width: int, seed: int = 1) -> tuple[list[torch.Tensor], torch.Tensor]:
    generator = torch.Generator().manual_seed(seed)
    with torch.inference_mode():
        return model(torch.randn(1, 3, height, width, generator=generator))


# --- geometry -------------------------------------------------------------------------------------------------


def test_full_size_geometry_of_both_datasets(dronecrowd_model: DotModel) -> None:
    # DroneCrowd: 1920×1088 input -> 960×544 maps; UP-COUNT: 3840×2176 -> 960×544 (spec A1). Sizes are (H, W).
    assert dronecrowd_model.mask_size(1088, 1920) == (544, 960)
    assert DotModel("mit_b0", down_scale=4).mask_size(2176, 3840) == (544, 960)
    # A 960×544 frame at down 2 would need a 480×272 mask, and 272 is not a multiple of 32.
    with pytest.raises(InputError, match="multiples of 64"):
        dronecrowd_model.mask_size(544, 960)
    logits, features = _run(dronecrowd_model, 128, 192)  # the same network, at a size the CPU runs fast
    assert [tuple(logit.shape) for logit in logits] == [(1, 1, 64, 96)] * 3
    assert tuple(features.shape) == (1, 16, 64, 96)


@pytest.mark.parametrize(
    ("down_scale", "pixel_distill", "input_hw"),
    [
        pytest.param(2, True, (256, 256), id="pd-down2"),
        pytest.param(4, True, (512, 512), id="pd-down4"),
        pytest.param(2, False, (256, 256), id="plain-down2"),
    ],
)
def test_outputs_are_at_mask_size(down_scale: int, pixel_distill: bool, input_hw: tuple[int, int]) -> None:
    torch.manual_seed(0)
    model = DotModel("mit_b0", down_scale=down_scale, pixel_distill=pixel_distill).eval()
    logits, features = _run(model, *input_hw)
    assert len(logits) == 3
    assert all(tuple(logit.shape) == (1, 1, 128, 128) for logit in logits)
    assert tuple(features.shape) == (1, 16, 128, 128)


def test_dronecrowd_model_outputs_at_mask_size_and_features_are_non_negative(dronecrowd_model: DotModel) -> None:
    logits, features = _run(dronecrowd_model, 256, 256)
    assert all(tuple(logit.shape) == (1, 1, 128, 128) for logit in logits)
    assert tuple(features.shape) == (1, 16, 128, 128)
    assert features.min().item() >= 0.0 and features.max().item() > 0.0
    assert all(torch.isfinite(logit).all() for logit in logits)


def test_head_zero_is_the_features_seen_through_head_zero(dronecrowd_model: DotModel) -> None:
    # The 16-channel map is exactly the input of segmentation_head[0] (spec A3).
    logits, features = _run(dronecrowd_model, 128, 128)
    with torch.inference_mode():
        head_zero = dronecrowd_model.segmentation_head[0](features)
    torch.testing.assert_close(logits[0], head_zero, rtol=0, atol=1e-5)


def test_encoder_returns_smp_six_maps(dronecrowd_model: DotModel) -> None:
    encoder = dronecrowd_model.encoder
    with torch.inference_mode():
        maps = encoder(torch.zeros(2, 3, 64, 128))
    assert [tuple(m.shape) for m in maps] == [
        (2, 3, 64, 128), (2, 0, 32, 64), (2, 64, 16, 32), (2, 128, 8, 16), (2, 320, 4, 8), (2, 512, 2, 4)]
    assert encoder.out_channels == (3, 0, 64, 128, 320, 512)


def test_efficient_attention_equals_the_explicit_softmax_of_smp() -> None:
    # smp computes softmax(q kᵀ · head_dim^-0.5) v by hand; we call scaled_dot_product_attention.
    torch.manual_seed(0)
    attention = EfficientSelfAttention(dim=64, num_heads=2, sr_ratio=4).eval()
    tokens, height, width = torch.randn(1, 16 * 8, 64), 16, 8
    head_dim = 32
    query = attention.q(tokens).reshape(1, -1, 2, head_dim).permute(0, 2, 1, 3)
    grid = tokens.permute(0, 2, 1).reshape(1, 64, height, width)
    reduced = attention.norm(attention.sr(grid).reshape(1, 64, -1).permute(0, 2, 1))
    key, value = attention.kv(reduced).reshape(1, -1, 2, 2, head_dim).permute(2, 0, 3, 1, 4)
    weights = ((query @ key.transpose(-2, -1)) * head_dim**-0.5).softmax(dim=-1)
    expected = attention.proj((weights @ value).transpose(1, 2).reshape(1, -1, 64))
    with torch.inference_mode():
        torch.testing.assert_close(attention(tokens, height, width), expected, rtol=0, atol=1e-5)


def test_bad_architecture_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="down_scale"):
        DotModel("mit_b0", down_scale=3)
    with pytest.raises(ConfigError, match="encoder"):
        DotModel("resnet34")


# --- state-dict layout (spec A8) ------------------------------------------------------------------------------


def test_dronecrowd_pd_state_dict_has_the_authors_483_keys(dronecrowd_model: DotModel) -> None:
    state = {LIGHTNING_PREFIX + key: value for key, value in dronecrowd_model.state_dict().items()}
    assert len(state) == 483
    groups = collections.Counter(key.split(".")[1] for key in state)
    assert groups == {"encoder": 332, "decoder": 60, "segmentation_head": 10, "pre": 81}
    assert sum(key.endswith("num_batches_tracked") for key in state) == 19

    shapes = {key: tuple(value.shape) for key, value in state.items()}
    assert shapes["network.pre.blocks.0.conv.weight"] == (16, 3, 3, 3)
    assert shapes["network.pre.blocks.3.attn.conv1.weight"] == (8, 16, 1, 1)
    assert shapes["network.pre.blocks.3.attn.conv_w.weight"] == (16, 8, 1, 1)
    assert shapes["network.pre.conv_1.weight"] == (32, 64, 3, 3)
    assert shapes["network.pre.conv_2.weight"] == (3, 32, 1, 1)
    conv1_inputs = [shapes[f"network.decoder.blocks.{i}.conv1.0.weight"][1] for i in range(5)]
    assert conv1_inputs == [832, 384, 192, 64, 32]
    heads = [shapes[f"network.segmentation_head.{i}.0.weight"] for i in range(5)]
    assert heads == [(1, c, 3, 3) for c in (16, 32, 64, 128, 256)]
    assert all(shapes[f"network.segmentation_head.{i}.0.bias"] == (1,) for i in range(5))
    assert shapes["network.encoder.patch_embed1.proj.weight"] == (64, 3, 7, 7)
    assert shapes["network.encoder.patch_embed2.proj.weight"] == (128, 64, 3, 3)
    assert shapes["network.encoder.block1.0.attn.kv.weight"] == (128, 64)
    assert shapes["network.encoder.block3.5.mlp.dwconv.dwconv.weight"] == (1280, 1, 3, 3)
    assert [shapes[f"network.encoder.block{s}.0.attn.sr.weight"][-1] for s in (1, 2, 3)] == [8, 4, 2]
    assert not any(key.startswith("network.encoder.block4.") and ".attn.sr." in key for key in state)
    assert not any(key.startswith("network.encoder.block4.") and ".attn.norm." in key for key in state)
    for stage, depth in enumerate(MIT_B2_STAGE_DEPTHS, start=1):
        assert f"network.encoder.block{stage}.{depth - 1}.norm1.weight" in state
        assert f"network.encoder.block{stage}.{depth}.norm1.weight" not in state
        assert f"network.encoder.norm{stage}.weight" in state


def test_layer_norm_eps_follows_smp(dronecrowd_model: DotModel) -> None:
    encoder = dronecrowd_model.encoder
    assert encoder.block1[0].norm1.eps == 1e-6 and encoder.norm4.eps == 1e-6
    assert encoder.patch_embed1.norm.eps == 1e-5 and encoder.block1[0].attn.norm.eps == 1e-5


def test_parameter_counts_match_the_measured_ones(dronecrowd_model: DotModel) -> None:
    # Spec A2: 27.50 M in total; encoder 24.20 M, decoder 3.28 M, PD 22.3 k, heads 4.5 k.
    def count(module: torch.nn.Module) -> int:
        return sum(parameter.numel() for parameter in module.parameters())

    assert round(count(dronecrowd_model) / 1e6, 2) == 27.50
    assert round(count(dronecrowd_model.encoder) / 1e6, 2) == 24.20
    assert round(count(dronecrowd_model.decoder) / 1e6, 2) == 3.28
    assert round(count(dronecrowd_model.pre) / 1e3, 1) == 22.3
    assert round(count(dronecrowd_model.segmentation_head) / 1e3, 1) == 4.5


def test_upcount_pd_has_the_same_keys_and_a_wider_first_conv() -> None:
    down2, down4 = DotModel("mit_b0", down_scale=2), DotModel("mit_b0", down_scale=4)
    assert down2.state_dict().keys() == down4.state_dict().keys()
    assert tuple(down4.state_dict()["pre.blocks.0.conv.weight"].shape) == (16, 12, 3, 3)


def test_plain_dot_has_no_pre_keys() -> None:
    keys = DotModel("mit_b0", pixel_distill=False).state_dict().keys()
    assert not any(key.startswith("pre.") for key in keys)


# --- checkpoints ----------------------------------------------------------------------------------------------


class ListConfig:
    """Throw-away stand-in for omegaconf's ListConfig; pickled under a fake module name."""

    def __init__(self, content: list[float]) -> None:
        self._content = content


class AttributeDict(dict):
    """Throw-away stand-in for Lightning's AttributeDict (a dict subclass: pickled with SETITEMS)."""


def _save_lightning_checkpoint(path: Path, model: DotModel, monkeypatch: pytest.MonkeyPatch) -> None:
    """Save like Lightning 2.x does, with classes from packages that are absent when the file is loaded."""
    fakes = {"omegaconf.listconfig": ListConfig, "lightning.fabric.utilities.data": AttributeDict}
    with monkeypatch.context() as patch:
        for module_name, cls in fakes.items():
            root = module_name.split(".")[0]
            patch.setitem(sys.modules, root, types.ModuleType(root))
            module = types.ModuleType(module_name)
            setattr(module, cls.__name__, cls)
            patch.setitem(sys.modules, module_name, module)
            patch.setattr(cls, "__module__", module_name)
        hyper_parameters = AttributeDict(
            encoder_name="mit_b2", spatial_mode="pixel", lr=3e-4,
            image_size=ListConfig([1920, 1088]), mask_size=ListConfig([960, 544]),
        )
        checkpoint = {
            "epoch": 41,
            "global_step": 12345,
            "pytorch-lightning_version": "2.2.4",
            "state_dict": collections.OrderedDict(
                (LIGHTNING_PREFIX + key, value) for key, value in model.state_dict().items()),
            "hparams_name": "kwargs",
            "hyper_parameters": hyper_parameters,
            "datamodule_hyper_parameters": {"data_mean": ListConfig([0.38, 0.387, 0.375]),
                                            "histogram": np.arange(4.0)},
        }
        torch.save(checkpoint, path)
    for module_name in fakes:  # loading must go through the tolerant unpickler, not the fakes
        assert module_name not in sys.modules


def test_lightning_checkpoint_round_trips_bit_identically(
        dronecrowd_model: DotModel, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    torch.manual_seed(3)
    for module in dronecrowd_model.modules():  # non-trivial BN statistics, so that they are checked too
        if isinstance(module, torch.nn.BatchNorm2d):
            module.running_mean.uniform_(-0.1, 0.1)
            module.running_var.uniform_(0.5, 1.5)
            module.num_batches_tracked.fill_(1000)
    path = tmp_path / "dot_dronecrowd.ckpt"
    _save_lightning_checkpoint(path, dronecrowd_model, monkeypatch)
    with pytest.raises(ModuleNotFoundError, match="omegaconf|lightning"):
        torch.load(path, map_location="cpu", weights_only=False)  # what a plain load does without omegaconf

    loaded = load_authors_checkpoint(path)

    assert loaded.architecture == dronecrowd_model.architecture
    assert not loaded.training
    original, restored = dronecrowd_model.state_dict(), loaded.state_dict()
    assert original.keys() == restored.keys() and len(restored) == 483
    assert all(torch.equal(original[key], restored[key]) for key in original)
    (logits_a, features_a), (logits_b, features_b) = _run(dronecrowd_model, 128, 128), _run(loaded, 128, 128)
    assert all(torch.equal(a, b) for a, b in zip(logits_a, logits_b, strict=True))
    assert torch.equal(features_a, features_b)


def test_plain_dot_checkpoint_loads_with_the_given_geometry(tmp_path: Path) -> None:
    torch.manual_seed(0)
    model = DotModel("mit_b0", down_scale=4, pixel_distill=False).eval()
    path = tmp_path / "plain.ckpt"
    torch.save({"state_dict": {LIGHTNING_PREFIX + k: v for k, v in model.state_dict().items()}}, path)
    loaded = load_authors_checkpoint(path, down_scale_without_pd=4)
    assert (loaded.architecture.encoder, loaded.down_scale, loaded.architecture.pixel_distill) == ("mit_b0", 4, False)
    image = torch.randn(1, 3, 256, 256)
    with torch.inference_mode():
        assert torch.equal(model(image)[1], loaded(image)[1])
        # plain DOT's encoder sees the image resized as the authors' Upsample(1/down, align_corners=True) does
        resized = F.interpolate(image, scale_factor=0.25, mode="bilinear", align_corners=True)
        assert torch.equal(loaded(image)[1], loaded.decoder(loaded.encoder(resized))[0])


def test_wrong_architecture_names_the_missing_and_unexpected_keys(tmp_path: Path) -> None:
    torch.manual_seed(0)
    state = {LIGHTNING_PREFIX + k: v for k, v in DotModel("mit_b0").state_dict().items()}
    del state["network.decoder.blocks.2.conv2.1.running_var"]
    state["network.decoder.blocks.9.conv1.0.weight"] = torch.zeros(1)
    path = tmp_path / "other.ckpt"
    torch.save({"state_dict": state}, path)
    with pytest.raises(InputError) as caught:
        load_authors_checkpoint(path)
    message = str(caught.value)
    assert str(path) in message
    assert "1 missing keys: decoder.blocks.2.conv2.1.running_var" in message
    assert "1 unexpected keys: decoder.blocks.9.conv1.0.weight" in message


def test_wrong_shapes_are_reported(tmp_path: Path) -> None:
    state = {LIGHTNING_PREFIX + k: v for k, v in DotModel("mit_b0").state_dict().items()}
    state["network.segmentation_head.0.0.weight"] = torch.zeros(2, 16, 3, 3)
    path = tmp_path / "resized.ckpt"
    torch.save({"state_dict": state}, path)
    with pytest.raises(InputError, match=r"1 keys of another shape: segmentation_head\.0\.0\.weight"):
        load_authors_checkpoint(path)


def test_missing_file_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such checkpoint file"):
        load_authors_checkpoint(tmp_path / "absent.ckpt")


def test_not_a_checkpoint_is_an_input_error(tmp_path: Path) -> None:
    path = tmp_path / "notes.ckpt"
    path.write_text("not a checkpoint")
    with pytest.raises(InputError, match="not a PyTorch file"):
        load_authors_checkpoint(path)
    torch.save({"epoch": 1}, path)
    with pytest.raises(InputError, match="no 'state_dict'"):
        load_authors_checkpoint(path)


def test_placeholders_keep_what_the_pickle_gave_them(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "hparams.ckpt"
    _save_lightning_checkpoint(path, DotModel("mit_b0"), monkeypatch)
    checkpoint = read_authors_checkpoint(path)
    hyper_parameters = checkpoint["hyper_parameters"]
    assert isinstance(hyper_parameters, InertPlaceholder)
    assert hyper_parameters.mapping["image_size"].state == {"_content": [1920, 1088]}
    assert repr(hyper_parameters.mapping["mask_size"]) == "<placeholder for omegaconf.listconfig.ListConfig>"
    assert checkpoint["epoch"] == 41
    # numpy arrays are not tensors: they stay inert too (only the network's tensors are used)
    assert isinstance(checkpoint["datamodule_hyper_parameters"]["histogram"], InertPlaceholder)


class _Payload:
    """Pickles as a call of ``function(*args)``: what a crafted checkpoint uses to run code."""

    def __init__(self, function: object, *args: object) -> None:
        self.function, self.args = function, args

    def __reduce__(self) -> tuple[object, tuple[object, ...]]:
        return (self.function, self.args)


@pytest.mark.parametrize("make", [
    pytest.param(lambda marker: _Payload(eval, f"open({str(marker)!r}, 'w')"), id="eval"),
    pytest.param(lambda marker: _Payload(exec, f"open({str(marker)!r}, 'w')"), id="exec"),
    pytest.param(lambda marker: _Payload(os.system, f"touch {marker}"), id="os.system"),
    pytest.param(lambda marker: _Payload(np.testing.assert_, _Payload(Path.touch, marker)), id="nested"),
    pytest.param(lambda marker: _Payload(getattr(np.testing, "runstring", exec),
                                         f"open({str(marker)!r}, 'w')", {}), id="numpy.testing.runstring"),
])
def test_code_in_a_crafted_checkpoint_never_runs(tmp_path: Path, make: object) -> None:
    marker = tmp_path / "ran"
    for name in ("exploit.ckpt", "exploit.pt"):
        path = tmp_path / name
        torch.save({"state_dict": {}, "payload": make(marker)}, path)  # type: ignore[operator]
        content = read_authors_checkpoint(path)
        assert isinstance(content["payload"], InertPlaceholder)
        with pytest.raises(InputError, match=str(path)):
            load_authors_checkpoint(path)
        with pytest.raises(InputError, match=str(path)):
            load_localiser(path)
        with pytest.raises(InputError, match="could run code"):
            load_classifier(path)
    assert not marker.exists()


class TrainerFn:
    """Throw-away stand-in for an enum of a package absent at load time."""


class EnumMemberByName:
    """Pickles the way Python 3.12 pickles an enum member: ``getattr(EnumClass, name)``."""

    def __reduce__(self) -> tuple[object, tuple[type, str]]:
        return (getattr, (TrainerFn, "FITTING"))


def test_getattr_only_ever_builds_a_placeholder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "enum.ckpt"
    with monkeypatch.context() as patch:
        for module_name in ("lightning", "lightning.trainer"):
            module = types.ModuleType(module_name)
            module.TrainerFn = TrainerFn  # type: ignore[attr-defined]
            patch.setitem(sys.modules, module_name, module)
        patch.setattr(TrainerFn, "__module__", "lightning.trainer")
        torch.save({"loops": {"fn": EnumMemberByName()}}, path)
    member = read_authors_checkpoint(path)["loops"]["fn"]
    assert repr(member) == "<placeholder for builtins.getattr>"
    assert repr(member.args[0]) == "<class 'lightning.trainer.TrainerFn'>" and member.args[1] == "FITTING"

    class Sneaky:
        def __reduce__(self) -> tuple[object, tuple[type, str]]:
            return (getattr, (torch.Tensor, "add_"))

    torch.save({"payload": Sneaky()}, path)
    assert isinstance(read_authors_checkpoint(path)["payload"], InertPlaceholder)
