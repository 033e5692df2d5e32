"""``crowdtrack sim``: a synthetic drone-crowd clip with exact ground truth, telemetry and camera file."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from crowdtrack.errors import ConfigError, InputError, check_seed
from crowdtrack.io.outputs import check_output_folder
from crowdtrack.sim.config import MAX_FRAMES, check_name


def simulate(preset: str = "tiny", out: str | Path = ".", *, seed: int = 0, frames: int | None = None,
             name: str | None = None, images: bool = False, progress: Callable[[int], None] | None = None) -> Path:
    """Render a ``crowdtrack sim`` clip into ``out/<name>/`` and return that folder.

    Args:
        preset: a shipped preset (``dronecrowd-like``, ``upcount-like``, ``dense``, ``tiny``,
            ``demo``) or a YAML file of the simulator's settings.
        seed: the same seed gives the same clip.
        frames: the clip's length (default: the preset's).
        name: the sequence's name (default: the preset's).
        images: also write every frame as ``img1/000001.jpg`` (training data).
        progress: called with the number of frames rendered since the last call.

    The folder holds the video ``<name>.mp4``, ``gt/gt.txt`` (every visible head, MOT rows),
    ``gt/clutter.txt``, ``ground.csv`` (ground positions), ``telemetry.csv``, ``camera.json``,
    ``seqinfo.ini`` and ``sim.yaml`` (the settings and seed).
    """
    from crowdtrack.io.memory import check_fits
    from crowdtrack.sim.clip import memory_estimate, simulate_clip
    from crowdtrack.sim.config import load_preset

    check_seed(seed)
    if frames is not None and not 1 <= frames <= MAX_FRAMES:
        raise ConfigError("--frames", f"must be between 1 and {MAX_FRAMES:,}, got {frames}")
    if name is not None:
        check_name(name, "--name")
    out = Path(out)
    check_output_folder(out, "--out")
    config, base = load_preset(preset)
    config = replace(config, **({"frames": frames} if frames is not None else {}),
                     **({"name": name} if name is not None else {}))
    check_fits(memory_estimate(config), f"a clip of {config.frames:,} frames of {config.crowd.people:,} people "
                                        f"at {config.camera.width} x {config.camera.height}",
               "--frames" if frames is not None else "--preset")
    try:
        return simulate_clip(config, seed, out, base, progress=progress, images=images,
                             preset=Path(preset).stem if base is not None else preset)
    except ConfigError as err:
        if base is None or err.field == "out":  # a shipped preset (the options are at fault), or the folder
            raise
        raise InputError(preset, str(err)) from None  # a setting of the user's preset file
