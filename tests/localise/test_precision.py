"""The localiser's arithmetic: chosen from the CPU, bf16 finding what fp32 finds."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from crowdtrack.errors import ConfigError
from crowdtrack.localise import precision
from crowdtrack.localise.precision import choose_precision, with_precision


def test_auto_takes_bf16_only_where_the_cpu_has_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(precision, "native_bf16", lambda: False)
    assert choose_precision("auto")[0] == "fp32"
    monkeypatch.setattr(precision, "native_bf16", lambda: True)
    assert choose_precision("auto") == ("bf16", "the CPU computes bf16 natively (AMX or AVX-512 BF16)")
    assert choose_precision("fp32")[0] == "fp32" and choose_precision("bf16")[0] == "bf16"
    with pytest.raises(ConfigError, match="--precision"):
        choose_precision("int4")


def test_bf16_finds_the_people_fp32_finds(tmp_path) -> None:
    from dataclasses import replace

    from crowdtrack.io.training_data import read_rgb
    from crowdtrack.io.weights import load_localiser
    from crowdtrack.sim.clip import simulate_clip
    from crowdtrack.sim.config import load_preset

    config, base = load_preset("upcount-like")
    config = replace(config, frames=1, camera=replace(config.camera, width=320, height=192))
    clip = simulate_clip(config, 5, tmp_path / "clip", base, images=True)
    bgr = np.ascontiguousarray(read_rgb(next((clip / "img1").iterdir()))[..., ::-1])
    fp32 = load_localiser()
    bf16 = with_precision(fp32, "bf16")
    assert next(fp32.model.parameters()).dtype.is_floating_point and bf16.model is not fp32.model
    (p32, f32), (p16, f16) = fp32(bgr), bf16(bgr)
    assert f16.dtype == np.float32 and f16.shape == f32.shape
    confident = p32[p32[:, 2] > 0.5]
    assert len(confident) >= 5
    dist, _ = cKDTree(p16[:, :2]).query(confident[:, :2])
    assert np.mean(dist <= 2.0) >= 0.9
    assert with_precision(fp32, "fp32") is fp32
