"""Making one simulated sequence: flight, crowd, scene, frames, and every file the rest reads.

``simulate_clip`` writes, in ``OUT/<name>/``: the video ``<name>.mp4`` (H.264), the visible
people's image ground truth as a MOT sequence (``gt/gt.txt``, ``seqinfo.ini``; rows of people in
the image but hidden under a canopy carry confidence 0, so the evaluation ignores them), the
head-like clutter painted on the ground where it is in the image (``gt/clutter.txt``, the same MOT
rows, ids numbering the clutter: hard negatives for ``crowdtrack train classifier``), the same
people on the ground (``ground.csv``: metres and WGS84), ``telemetry.csv``, ``camera.json`` and
``sim.yaml`` (the configuration, seed and preset that made it). Ground truth and video are written frame
by frame, so an interrupted run keeps what it made.

Random streams are split by purpose (flight, crowd, scene, looks, sensor) from one seed, so
changing the crowd does not change the flight.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pymap3d
import yaml

from crowdtrack.config import dump
from crowdtrack.errors import ConfigError
from crowdtrack.geo.camera import footprint, in_view, project
from crowdtrack.io.mot import read_mot
from crowdtrack.io.video import VideoWriter, write_image
from crowdtrack.sim.config import SimConfig
from crowdtrack.sim.crowd import Crowd, procedural_crowd, trajectory_crowd
from crowdtrack.sim.flight import Flight, fly, write_telemetry
from crowdtrack.sim.render import Appearance, Renderer, visible_heads
from crowdtrack.sim.scene import Scene, build_scene
from crowdtrack.types import MotTable

#: Largest ground mosaic, pixels (about 120 MB of RGB plus its canopy layer).
MAX_MOSAIC_PX = 40_000_000


#: Bytes the crowd's arrays take per frame and person slot (positions, heading, id, flags).
CROWD_BYTES = 40


def memory_estimate(config: SimConfig) -> float:
    """Bytes a clip takes while it is made: the crowd over all frames, the ground mosaic (RGB and its
    layers) and a few frames of the renderer."""
    people = config.crowd.people if config.trajectories is None else 1000
    frame = config.camera.width * config.camera.height * 3
    return config.frames * max(people, 1) * CROWD_BYTES + MAX_MOSAIC_PX * 6 + 12 * frame


def plan(config: SimConfig, seed: int, base_dir: Path | None = None) -> tuple[Flight, Crowd, Scene]:
    """The clip's flight, crowd and scene (what does not depend on rendering)."""
    streams = np.random.SeedSequence(seed).spawn(5)
    flight = fly(config.flight, config.frames, config.fps, np.random.default_rng(streams[0]))
    intr = config.camera.intrinsics
    corners = np.concatenate([footprint(intr, flight.at(f), max_range_m=400.0)
                              for f in range(0, len(flight), max(1, len(flight) // 20))])
    west, east = float(corners[:, 0].min()), float(corners[:, 0].max())
    south, north = float(corners[:, 1].min()), float(corners[:, 1].max())
    crowd = _trajectories(config, base_dir) if config.trajectories is not None else None
    if crowd is not None and crowd.present.any():
        people = crowd.xy[crowd.present]
        west, east = min(west, float(people[:, 0].min())), max(east, float(people[:, 0].max()))
        south, north = min(south, float(people[:, 1].min())), max(north, float(people[:, 1].max()))
    margin = 10.0
    bounds = (west - margin, south - margin, east + margin, north + margin)
    mpp = config.ground_m_per_px or float(flight.alt_m.min()) / intr.fx  # the finest ground sampling needed
    mpp = max(mpp, math.sqrt((bounds[2] - bounds[0]) * (bounds[3] - bounds[1]) / MAX_MOSAIC_PX))
    scene = build_scene(config.scene, *bounds, mpp, int(streams[2].generate_state(1)[0]))
    if crowd is None:  # people wherever the flight looks, off water and roofs
        crowd = procedural_crowd(config.crowd, config.frames, config.fps, (east - west, north - south),
                                 np.random.default_rng(streams[1]), ((west + east) / 2, (south + north) / 2),
                                 scene.walkable)
    return flight, crowd, scene


def _trajectories(config: SimConfig, base_dir: Path | None) -> Crowd:
    """The preset's real trajectories laid on the ground (paths relative to the preset's folder)."""
    src = config.trajectories
    if src is None or not src.path:
        raise ConfigError("trajectories.path", "name a MOT ground-truth file")
    path = Path(src.path)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    gt = read_mot(path)
    ground_width = 2.0 * src.altitude_m * math.tan(math.radians(src.hfov_deg) / 2.0)
    return trajectory_crowd(gt, config.frames, ground_width / src.image_width, (src.image_width, src.image_height))


def ground_truth(config: SimConfig, seed: int, base_dir: Path | None = None) -> tuple[MotTable, Flight]:
    """The clip's image ground truth (what ``gt/gt.txt`` holds) and flight, without rendering a pixel."""
    flight, crowd, scene = plan(config, seed, base_dir)
    intr = config.camera.intrinsics
    tables = []
    for f in range(config.frames):
        here = np.flatnonzero(crowd.present[f])
        heads, keep, visible = visible_heads(intr, flight.at(f), scene, crowd.xy[f, here])
        tables.append((np.full(int(keep.sum()), f + 1), crowd.ids[f, here][keep], heads[keep],
                       visible[keep].astype(float)))
    frame, ids, xy, conf = (np.concatenate([t[k] for t in tables]) for k in range(4))
    return MotTable.from_points(frame, ids, xy.reshape(-1, 2), conf), flight


def simulate_clip(config: SimConfig, seed: int, out_dir: Path, base_dir: Path | None = None,
                  progress: Callable[[int], None] | None = None, images: bool = False,
                  preset: str | None = None) -> Path:
    """Render ``config`` with ``seed`` into ``out_dir / config.name``; return that folder.

    ``preset`` is recorded in ``sim.yaml`` (default: the config's name), so that sequences made
    from one preset under other names can be grouped (``crowdtrack ablation``).

    With ``images`` every frame is also written as ``img1/000001.jpg`` ... (quality 95), the MOT
    layout a localiser trains on with ``gt/gt.txt`` as its point labels.
    """
    folder = out_dir / config.name
    if folder.exists() and any(folder.iterdir()):
        raise ConfigError("out", f"{folder} exists and is not empty")
    flight, crowd, scene = plan(config, seed, base_dir)  # every setting checked before a folder is made
    (folder / "gt").mkdir(parents=True, exist_ok=True)
    if images:
        (folder / "img1").mkdir()
    streams = np.random.SeedSequence(seed).spawn(5)
    intr = config.camera.intrinsics
    looks = Appearance.random(crowd.num_ids + 1, config.look, np.random.default_rng(streams[3]))
    renderer = Renderer(scene, intr, config.look, config.imaging, seed=int(streams[4].generate_state(1)[0] % 2**20))
    _write_metadata(folder, config, seed, flight, preset or config.name)
    video_path = folder / f"{config.name}.mp4"
    clutter_enu = np.column_stack([scene.clutter_xy, np.zeros(len(scene.clutter_xy))])
    with VideoWriter(video_path, intr.width, intr.height, config.fps, crf=config.video_crf) as video, \
            open(folder / "gt" / "gt.txt", "w") as gt_file, open(folder / "ground.csv", "w") as ground_file, \
            open(folder / "gt" / "clutter.txt", "w") as clutter_file:
        ground_file.write("frame,id,east_m,north_m,lat,lon,visible\n")
        for f in range(config.frames):
            here = np.flatnonzero(crowd.present[f])
            ids = crowd.ids[f, here]
            pose = flight.at(f)
            image, heads, in_image, visible = renderer.render(
                pose, crowd.xy[f, here], crowd.heading[f, here], crowd.moving[f, here],
                Appearance(looks.hair[ids % len(looks.hair)], looks.clothes[ids % len(looks.hair)],
                           looks.phase[ids % len(looks.hair)]), f, flight.at(f - 1) if f else None)
            video.write(image)
            if images:
                write_image(folder / "img1" / f"{f + 1:06d}.jpg", image)
            gt_file.write(_gt_lines(f + 1, ids[in_image], heads[in_image], visible[in_image]))
            ground_file.write(_ground_lines(f + 1, ids[in_image], crowd.xy[f, here][in_image], visible[in_image],
                                            config))
            uv, depth = project(intr, pose, clutter_enu)
            seen = in_view(intr, uv, depth)
            clutter_file.write(_gt_lines(f + 1, seen.nonzero()[0] + 1, uv[seen], np.ones(int(seen.sum()))))
            if progress is not None:
                progress(1)
    return folder


def _gt_lines(frame: int, ids: np.ndarray, uv: np.ndarray, visible: np.ndarray) -> str:
    """MOT rows: 20 x 20 boxes centred on the heads (full precision), confidence 1 if visible else 0."""
    return "".join(f"{frame},{i},{u - 10.0!r},{v - 10.0!r},20,20,{int(s)},1,{float(s)}\n"
                   for i, u, v, s in zip(ids.tolist(), uv[:, 0].tolist(), uv[:, 1].tolist(), visible.tolist(),
                                         strict=True))


def _ground_lines(frame: int, ids: np.ndarray, xy: np.ndarray, visible: np.ndarray, config: SimConfig) -> str:
    lat, lon, _ = pymap3d.enu2geodetic(xy[:, 0], xy[:, 1], np.zeros(len(xy)), config.flight.origin_lat,
                                       config.flight.origin_lon, 0.0)
    return "".join(f"{frame},{i},{e!r},{n!r},{a!r},{b!r},{int(s)}\n" for i, e, n, a, b, s in
                   zip(ids.tolist(), xy[:, 0].tolist(), xy[:, 1].tolist(), np.atleast_1d(lat).tolist(),
                       np.atleast_1d(lon).tolist(), visible.tolist(), strict=True))


def _write_metadata(folder: Path, config: SimConfig, seed: int, flight: Flight, preset: str) -> None:
    intr = config.camera.intrinsics
    (folder / "seqinfo.ini").write_text(
        f"[Sequence]\nname={config.name}\nimDir=img1\nframeRate={config.fps:g}\nseqLength={config.frames}\n"
        f"imWidth={intr.width}\nimHeight={intr.height}\nimExt=.jpg\n")
    (folder / "camera.json").write_text(json.dumps({
        "model": "pinhole", **intr.to_dict(), "pixel_convention": "pixel i covers [i, i+1)",
        "origin": {"lat": config.flight.origin_lat, "lon": config.flight.origin_lon, "ground_height_m": 0.0},
        "head_height_m": 1.7}, indent=2) + "\n")
    (folder / "sim.yaml").write_text(yaml.safe_dump({"seed": seed, "preset": preset, **dump(replace(config))},
                                                    sort_keys=False))
    write_telemetry(folder / "telemetry.csv", flight, config.flight)
