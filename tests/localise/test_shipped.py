"""The shipped DOT-lite weights: they load, and reproduce the stored detections of a fixed tiny frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crowdtrack.localise.infer import SHIPPED_WEIGHTS, Localiser
from crowdtrack.sim.clip import plan
from crowdtrack.sim.config import load_preset
from crowdtrack.sim.render import Appearance, Renderer

STORED = Path(__file__).parents[1] / "fixtures" / "localise" / "tiny_seed7_frame5.txt"


def tiny_frame_bgr() -> np.ndarray:
    """Frame 5 of the tiny preset with seed 7, as rendered (before any video codec), BGR."""
    config, base = load_preset("tiny")
    flight, crowd, scene = plan(config, 7, base)
    renderer = Renderer(scene, config.camera.intrinsics, config.look, config.imaging, seed=7)
    looks = Appearance.random(crowd.num_ids + 1, config.look, np.random.default_rng(7))
    here = crowd.present[5]
    ids = crowd.ids[5][here]
    image, _, _, _ = renderer.render(flight.pose(5), crowd.xy[5][here], crowd.heading[5][here], crowd.moving[5][here],
                                  Appearance(looks.hair[ids], looks.clothes[ids], looks.phase[ids]), 5, flight.pose(4))
    return np.ascontiguousarray(image[..., ::-1])


@pytest.mark.skipif(not SHIPPED_WEIGHTS.exists(), reason="no shipped weights in this checkout")
def test_shipped_weights_reproduce_the_stored_detections() -> None:
    found, feats = Localiser.from_checkpoint()(tiny_frame_bgr())
    stored = np.loadtxt(STORED, ndmin=2)
    assert feats.shape == (16, 90, 160)
    np.testing.assert_array_equal(found[:, :2], stored[:, :2])
    np.testing.assert_allclose(found[:, 2], stored[:, 2], atol=1e-4)


if __name__ == "__main__":  # writes the stored detections (after training new shipped weights)
    points, _ = Localiser.from_checkpoint()(tiny_frame_bgr())
    np.savetxt(STORED, points, fmt="%.17g", header="x y confidence of the shipped DOT-lite on tiny seed 7 frame 5")
    print(f"wrote {len(points)} detections to {STORED}")
