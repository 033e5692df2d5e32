"""The shipped DOT-lite weights: they load, and reproduce the stored detections of a fixed tiny frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crowdtrack.io.weights import SHIPPED_LOCALISER, load_localiser
from crowdtrack.localise.infer import Localiser
from crowdtrack.sim.clip import plan
from crowdtrack.sim.config import load_preset
from crowdtrack.sim.render import Appearance, Renderer

STORED = Path(__file__).parents[1] / "fixtures" / "localise" / "tiny_seed7_frame5.txt"


def rendered_frame_bgr(preset: str = "tiny", seed: int = 7, frame: int = 5) -> np.ndarray:
    """A frame of a preset, as rendered (before any video codec), BGR; by default the one whose
    detections are stored (``STORED``)."""
    config, base = load_preset(preset)
    flight, crowd, scene = plan(config, seed, base)
    renderer = Renderer(scene, config.camera.intrinsics, config.look, config.imaging, seed=seed)
    looks = Appearance.random(crowd.num_ids + 1, config.look, np.random.default_rng(seed))
    here = crowd.present[frame]
    ids = crowd.ids[frame][here]
    look = Appearance(looks.hair[ids], looks.clothes[ids], looks.phase[ids])
    image, _, _, _ = renderer.render(flight.at(frame), crowd.xy[frame][here], crowd.heading[frame][here],
                                     crowd.moving[frame][here], look, frame, flight.at(frame - 1))
    return np.ascontiguousarray(image[..., ::-1])


@pytest.mark.skipif(not SHIPPED_LOCALISER.exists(), reason="no shipped weights in this checkout")
def test_shipped_weights_reproduce_the_stored_detections() -> None:
    """To within what another CPU or OpenCV release changes: the rendered frame's pixels can differ
    in the last grey level (numpy's and OpenCV's vector code differ by processor; on an AMD EPYC
    with OpenCV 5.1 the peaks were all where they were stored, confidences within 0.013; with
    OpenCV 4.14 one peak near the 0.2 threshold was gone), so each stored peak must be found
    within one mask pixel (2 px) at nearly its confidence, all but one of them."""
    found, feats = load_localiser()(rendered_frame_bgr())
    stored = np.loadtxt(STORED, ndmin=2)
    assert feats.shape == (16, 90, 160)
    assert abs(len(found) - len(stored)) <= 1
    gap = np.hypot(*(stored[:, None, :2] - found[None, :, :2]).transpose(2, 0, 1))
    nearest = gap.argmin(axis=1)
    same = (gap.min(axis=1) <= 2.0) & (np.abs(found[nearest, 2] - stored[:, 2]) < 0.03)
    assert same.sum() >= len(stored) - 1 and len(set(nearest[same].tolist())) == same.sum()



@pytest.mark.skipif(not SHIPPED_LOCALISER.exists(), reason="no shipped weights in this checkout")
def test_tiles_give_the_whole_frames_detections() -> None:
    """A 1080p frame in 512 px tiles (eight seams) finds what the whole frame finds."""
    frame = rendered_frame_bgr("dronecrowd-like", 31, 3)
    whole = load_localiser()
    tiled = Localiser(whole.model, tile=512, takes_raw_bgr=True)
    w_points, w_feats = whole(frame)
    t_points, t_feats = tiled(frame)
    assert len(w_points) > 100
    np.testing.assert_array_equal(t_points[:, :2], w_points[:, :2])
    np.testing.assert_allclose(t_points[:, 2], w_points[:, 2], atol=1e-4)
    np.testing.assert_allclose(t_feats, w_feats, atol=1e-3 * float(w_feats.max()))


if __name__ == "__main__":  # writes the stored detections (after training new shipped weights)
    points, _ = load_localiser()(rendered_frame_bgr())
    np.savetxt(STORED, points, fmt="%.17g", header="x y confidence of the shipped DOT-lite on tiny seed 7 frame 5")
    print(f"wrote {len(points)} detections to {STORED}")


def test_the_fast_weights_are_thinner_and_find_the_people_the_shipped_ones_find() -> None:
    """``--weights fast``: half the widths of the shipped DOT-lite, the same outputs, and on the stored
    tiny frame most of the shipped weights' confident people within a mask pixel or two."""
    from crowdtrack.io.weights import FAST_LOCALISER, named_localiser
    from crowdtrack.jobs.track_video import weight_files

    assert named_localiser("fast") == FAST_LOCALISER and weight_files(Path("fast")) == (FAST_LOCALISER, None)
    fast, shipped = load_localiser("fast"), load_localiser("shipped")
    assert sum(p.numel() for p in fast.model.parameters()) < 0.35 * sum(p.numel() for p in shipped.model.parameters())
    frame = rendered_frame_bgr()
    (f_points, f_feats), (s_points, s_feats) = fast(frame), shipped(frame)
    assert f_feats.shape == s_feats.shape
    confident = s_points[s_points[:, 2] > 0.5]
    assert len(confident) >= 5
    gap = np.hypot(*(confident[:, None, :2] - f_points[None, :, :2]).transpose(2, 0, 1)).min(axis=1)
    assert np.mean(gap <= 3.0) >= 0.8
