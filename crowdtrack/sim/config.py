"""A simulated clip's whole configuration, and the YAML presets that ship with crowdtrack.

A preset is a YAML file of the fields of :class:`SimConfig` (nested sections for the camera, the
flight, the crowd, the scene, how people look and the sensor); anything left out keeps its
default, an unknown key is an error. ``crowdtrack sim --preset FILE`` takes a user's copy too.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from crowdtrack.config import load, read_yaml
from crowdtrack.errors import ConfigError, require
from crowdtrack.geo.camera import Intrinsics
from crowdtrack.sim.crowd import CrowdConfig
from crowdtrack.sim.flight import FlightConfig
from crowdtrack.sim.render import Imaging, PeopleLook
from crowdtrack.sim.scene import SceneConfig

#: Presets shipped in ``crowdtrack/sim/presets``.
PRESET_NAMES = ("dronecrowd-like", "upcount-like", "dense", "tiny", "demo")


#: Frames a clip may have: ten hours at 25 fps (each frame is rendered, so a longer one is a typo).
MAX_FRAMES = 900_000
#: The largest image side a clip may have, px (8K video is 7680 x 4320).
MAX_IMAGE_SIDE = 8192


@dataclass(frozen=True, slots=True)
class CameraConfig:
    """Image size and horizontal field of view (DJI Mini 2 video: about 69 degrees)."""

    width: int = 1920
    height: int = 1080
    hfov_deg: float = 69.0

    def __post_init__(self) -> None:
        require(self, ("width", "height"), lambda v: 16 <= v <= MAX_IMAGE_SIDE and v % 2 == 0,
                f"even and from 16 to {MAX_IMAGE_SIDE:,} px")
        require(self, ("hfov_deg",), lambda v: 0 < v < 180, "in (0, 180) degrees")

    @property
    def intrinsics(self) -> Intrinsics:
        """The pinhole model."""
        return Intrinsics.from_hfov(self.width, self.height, self.hfov_deg)


@dataclass(frozen=True, slots=True)
class TrajectorySource:
    """Real trajectories instead of the procedural crowd.

    Attributes:
        path: a MOT ground-truth file (``gt/gt.txt``), relative to the preset file or absolute.
        altitude_m: the altitude its image scale stands for (DroneCrowd: 100 or 50, see its README).
        image_width, image_height: the size of the images it was annotated on.
        hfov_deg: the field of view that, with ``altitude_m``, gives its metres per pixel.
    """

    path: str = ""
    altitude_m: float = 100.0
    image_width: int = 1920
    image_height: int = 1080
    hfov_deg: float = 69.0


@dataclass(frozen=True, slots=True)
class SimConfig:
    """Everything that makes a clip (with the seed).

    Attributes:
        name: the sequence name (the output folder).
        frames: clip length.
        fps: frame rate.
        ground_m_per_px: resolution of the ground mosaic; 0 picks one from the lowest altitude.
        video_crf: H.264 quality (lower is better; 23 is the x264 default).
    """

    name: str = "sim"
    frames: int = 300
    fps: float = 25.0
    camera: CameraConfig = field(default_factory=CameraConfig)
    flight: FlightConfig = field(default_factory=FlightConfig)
    crowd: CrowdConfig = field(default_factory=CrowdConfig)
    trajectories: TrajectorySource | None = None
    scene: SceneConfig = field(default_factory=SceneConfig)
    look: PeopleLook = field(default_factory=PeopleLook)
    imaging: Imaging = field(default_factory=Imaging)
    ground_m_per_px: float = 0.0
    video_crf: int = 23

    def __post_init__(self) -> None:
        require(self, ("frames",), lambda v: 1 <= v <= MAX_FRAMES, f"between 1 and {MAX_FRAMES:,}")
        require(self, ("fps",), lambda v: 0 < v <= 1000, "in (0, 1000]")
        require(self, ("ground_m_per_px",), lambda v: 0 <= v <= 100, "in [0, 100] m")
        require(self, ("video_crf",), lambda v: 0 <= v <= 51, "in [0, 51]")
        check_name(self.name, "name")


#: A sequence name: it names a folder, a video and the ``<seq>.txt`` files every reader looks up, and is a
#: field of seqinfo.ini and a line of a seqmap, so it keeps to characters that survive all of them (no
#: separators, spaces, newlines or shell specials; not hidden; short enough for any file system).
SEQUENCE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]{0,99}")


def check_name(name: str, field: str) -> str:
    """Refuse a sequence name outside :data:`SEQUENCE_NAME` (naming ``field``, the option or setting): a
    name such as ``a\\nb`` would write a clip that no reader can find again."""
    if not isinstance(name, str) or not SEQUENCE_NAME.fullmatch(name):
        raise ConfigError(field, f"must be 1 to 100 letters, digits, '.', '_' or '-', not starting with '.' or "
                                 f"'-', got {name!r}")
    return name


def load_preset(name_or_path: str) -> tuple[SimConfig, Path | None]:
    """A shipped preset by name, or a user's YAML file; also the folder relative paths start from."""
    if name_or_path in PRESET_NAMES:
        ref = resources.files("crowdtrack") / "sim" / "presets" / f"{name_or_path}.yaml"
        with resources.as_file(ref) as path:
            return load(SimConfig, read_yaml(path), path), None
    path = Path(name_or_path)
    if not path.suffix and not path.exists():
        raise ConfigError("preset", f"unknown preset {name_or_path!r}; shipped: {', '.join(PRESET_NAMES)}, "
                                    "or give a YAML file")
    return load(SimConfig, read_yaml(path), path), path.parent
