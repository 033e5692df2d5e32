"""Tracker configuration: the paper's defaults, the authors' code, and crowdtrack's improvements.

Every behaviour that differs between the paper's text, the authors' published code and what
works best here is a setting, so that the ablation can switch each one alone. The settings come in
small groups (:class:`GateConfig`, :class:`LifecycleConfig`, :class:`ConfirmationConfig`,
:class:`RelinkConfig`, :class:`OutputConfig`, :class:`ScoreConfig`, beside the correlation filters'
``dcf`` and the Kalman filter's ``kalman``), and each has a dotted name, ``gate.radius_px``, by
which ``--set`` and :func:`with_overrides` change it. Presets:

* ``paper``: the paper's text. Gate 10 px, a track is confirmed after 30 matched frames (not
  necessarily consecutive) and deleted after more than 60 unmatched ones, confirmed or not; only
  confirmed tracks matched in the frame are output, at the Kalman-corrected position.
* ``paper-alt``: ``paper`` with the altitude-aware gate (ALT).
* ``reference``: what the authors' code does where it changes results: a 20 px gate (it clips at
  twice the radius), 30 *consecutive* hits, every detection of the first non-empty frame confirmed
  at once, the Kalman prediction written instead of the corrected position. Its other quirks
  (skipped predict steps, truncation to integers, border kills) are bugs and not reproduced.
* ``crowdtrack``: ours (``docs/tracker-notes.md`` gives how each part came about and what it
  changed on the replay benchmark):
  - association: the altitude-aware gate, never tighter than 5 times the measured
    prediction-to-detection gap (robust, per axis: a noisier detector does not break every
    track), widening by 1 px per unmatched frame up to 1.5 times; the matching maximises the sum
    of ``1 - (distance / radius)^2``, each pair's depth inside its own gate as a share of that
    gate, in squared distances (``gate.relative_gain``, ``gate.gain_power``: the paper's
    ``radius - distance`` lets a coasting track's grown gate outbid a track matched in the last
    frame, and ties the straight and crossed pairings of two people walking in single file); a
    second pass gives detections below confidence 0.3 to confirmed tracks only (they never start
    a track);
  - life: a track is confirmed after 25 matched frames (the paper: 30; a person is shown 5
    frames sooner, which the short sequences of the benchmarks show in HOTA) whose detections'
    mean confidence is at least 0.5 (``confirmation.min_mean_score``; this and the 0.3 above are
    for a detector whose confidences' upper quartile is 0.8, and scale with the running upper
    quartile of the detector at hand: ``scores.reference``); with the crop classifier, when the
    mean probability of its crops exceeds 0.5 (the paper: 0.8); tentative tracks
    are dropped after 3 misses; confirmed ones coast, and are shown at their prediction, for up
    to 300 unmatched frames (the paper deletes after 60; under its CLEAR protocol a person whose
    track stays in the output keeps their id, so this cuts ID switches at a small cost in HOTA),
    unless their prediction leaves the image (``lifecycle.drop_outside``);
  - the scene's motion, an affine field fitted to the matched tracks each frame, carries what was
    not measured (``lifecycle.scene_flow``): coasting velocities relax towards it by 3 % a frame;
  - relinking: a newly confirmed track takes over the id of a confirmed track lost up to 300
    frames before its birth when it starts within 1.5 gates plus 0.5 px per frame of the gap (in
    the gate's scale) from where that one was last seen, so a person lost and found again is
    counted once and keeps their id;
  - the confidence shown: the last detection's, fading by 3 % per coasting frame
    (``output.coast_score_decay``) and times ``hits / (hits + 30)``, the evidence gathered
    (``output.evidence_hits``): trajectory AP ranks whole tracks by mean
    confidence, and fragments confirmed just before they were lost or the sequence ended had
    ranked among the best.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, is_dataclass, replace

import yaml

from crowdtrack.errors import ConfigError, require
from crowdtrack.track.dcf import DcfConfig
from crowdtrack.track.kalman import KalmanParams


@dataclass(frozen=True, slots=True)
class GateConfig:
    """Which detections a track may take: the gate around its prediction and how pairs are ranked.

    Attributes:
        radius_px: gate radius, px (paper: 10, half the 20 px object size).
        altitude: scale the gate with altitude, ``max(radius, radius * altitude_ref_m / altitude)``
            (the paper's ALT: ``max(10, 100 / altitude * 10)``).
        altitude_ref_m: altitude at which the gate is ``radius_px``, m.
        coast_growth_px: widen a track's gate by this much per unmatched frame ...
        max_radius_px: ... up to this radius (never below the base gate).
        adaptive_sigmas: widen the base gate to this many times the measured per-axis gap between
            predictions and detections, when that is larger (0: off).
        relative_gain: the assignment maximises the sum of ``1 - distance / radius`` (how far inside
            its own gate each pair lies, as a share of the gate; ``1 - (distance / radius) ** p`` with
            ``gain_power``) instead of ``radius - distance``, so a coasting track's grown gate does
            not outbid a track matched in the last frame.
        gain_power: the assignment's gains are ``radius ** p - distance ** p`` (2: squared distances,
            as a Gaussian likelihood ranks them; with 1 the straight and crossed pairings of two
            people walking in single file, each step longer than their spacing, tie).
    """

    radius_px: float = 10.0
    altitude: bool = False
    altitude_ref_m: float = 100.0
    coast_growth_px: float = 0.0
    max_radius_px: float = 10.0
    adaptive_sigmas: float = 0.0
    relative_gain: bool = False
    gain_power: float = 1.0

    def __post_init__(self) -> None:
        require(self, ("radius_px", "altitude_ref_m", "gain_power"), _positive, "a finite number > 0")
        require(self, ("coast_growth_px", "max_radius_px", "adaptive_sigmas"), _non_negative,
                "a finite number >= 0")


@dataclass(frozen=True, slots=True)
class LifecycleConfig:
    """How long tracks live without detections, and what moves them meanwhile.

    Attributes:
        max_age: unmatched frames after which a confirmed track is deleted (more than this; paper: 60).
        tentative_max_age: the same for a track not yet confirmed (paper text: the same 60).
        drop_outside: delete an unmatched track whose prediction has left the image (when the frame
            size is known): it has left the view, and shown while coasting it is a false positive.
        duplicate_radius: a track left without a detection within this many base gates of a track
            that got one is the same person's: the junior of the two is deleted, the senior keeping
            the match (0: off, the paper; BoT-SORT removes duplicates the same way).
        scene_flow: fit the scene's image motion (an affine field of position) to the velocities of
            the tracks matched in each frame, and move with it what was not measured: unmatched
            tracks' velocities relax towards it, and the points relinking compares ride with it.
        coast_velocity_decay: ... by this factor per unmatched frame (1: they keep their own velocity).
    """

    max_age: int = 60
    tentative_max_age: int = 60
    drop_outside: bool = False
    duplicate_radius: float = 0.0
    scene_flow: bool = False
    coast_velocity_decay: float = 1.0

    def __post_init__(self) -> None:
        require(self, ("max_age", "tentative_max_age", "duplicate_radius"), _non_negative, "a finite number >= 0")
        require(self, ("coast_velocity_decay",), _fraction, "in [0, 1]")


@dataclass(frozen=True, slots=True)
class ConfirmationConfig:
    """When a tentative track becomes a person (and gets an id).

    Attributes:
        min_hits: matched frames before a track is confirmed (paper: 30).
        consecutive_hits: count only an unbroken run of matches (the authors' code) instead of all.
        first_frame: confirm every detection of the first non-empty frame (the authors' code).
        min_mean_score: a track is confirmed only once the mean confidence of its matched
            detections is at least this (0: off): head-like clutter is detected often but weakly, and
            over ``min_hits`` detections its mean confidence falls below a person's.
        classify_frames: with the crop classifier (``TrackerConfig.classify``, the paper's CLS), the
            crop at each of the last this many matches before ``min_hits`` is classified (the
            paper's 3) ...
        classify_min_prob: ... and the track is confirmed if their mean probability exceeds this
            (the paper's 0.8), dropped otherwise.
    """

    min_hits: int = 30
    consecutive_hits: bool = False
    first_frame: bool = False
    min_mean_score: float = 0.0
    classify_frames: int = 3
    classify_min_prob: float = 0.8

    def __post_init__(self) -> None:
        require(self, ("min_hits", "classify_frames"), lambda v: v >= 1, ">= 1")
        require(self, ("min_mean_score", "classify_min_prob"), _fraction, "in [0, 1]")


@dataclass(frozen=True, slots=True)
class RelinkConfig:
    """Giving a person lost and found again their old id (so they are counted once).

    Attributes:
        frames: a newly confirmed track takes the id of a confirmed track lost up to this many
            frames before it was born, when it starts near where that one was last seen (0: off).
        speed_px: ... within the base gate times ``base_scale`` plus this many px per frame of the gap ...
        gate_scaled: ... the walking allowance multiplied by the base gate / ``GateConfig.radius_px``
            (scaled as the altitude-aware gate is).
        base_scale: relinking's reach starts at this many base gates (plus the walking allowance).
    """

    frames: int = 0
    speed_px: float = 1.0
    gate_scaled: bool = False
    base_scale: float = 1.0

    def __post_init__(self) -> None:
        require(self, ("frames", "speed_px"), _non_negative, "a finite number >= 0")
        require(self, ("base_scale",), _positive, "a finite number > 0")


@dataclass(frozen=True, slots=True)
class OutputConfig:
    """What is written for each frame: which tracks, where, and with what confidence.

    Attributes:
        prediction: write the Kalman prediction, not the corrected position (the authors' code).
        coasting: show a confirmed track for up to this many unmatched frames, at its prediction.
        coast_score_decay: a coasting track is shown with its last detection's confidence times this
            factor per unmatched frame (how sure we still are that the person is where it is shown).
        evidence_hits: the shown confidence is also multiplied by ``hits / (hits + this)``, the
            evidence the track has gathered so far, so that a track seen for long ranks above a
            fragment just confirmed (0: off).
    """

    prediction: bool = False
    coasting: int = 0
    coast_score_decay: float = 1.0
    evidence_hits: float = 0.0

    def __post_init__(self) -> None:
        require(self, ("coasting", "evidence_hits"), _non_negative, "a finite number >= 0")
        require(self, ("coast_score_decay",), _fraction, "in [0, 1]")


@dataclass(frozen=True, slots=True)
class ScoreConfig:
    """The detector's confidences: which detections are weak, and the scale the thresholds assume.

    Attributes:
        low_score: detections below this confidence only extend confirmed tracks, in a second pass
            (they never start a track; 0: off).
        reference: the upper quartile of confidence of the detector ``low_score`` and
            ``ConfirmationConfig.min_mean_score`` were set for; the tracker scales both by its
            running upper quartile of the detections' confidences over this, so they mean the same
            for a detector whose scores run lower (0: the thresholds are absolute).
    """

    low_score: float = 0.0
    reference: float = 0.0

    def __post_init__(self) -> None:
        require(self, ("low_score",), _fraction, "in [0, 1]")
        require(self, ("reference",), _fraction, "in [0, 1]")


@dataclass(frozen=True, slots=True)
class TrackerConfig:
    """How the point tracker behaves; the defaults are the paper's (preset ``paper``).

    Attributes:
        gate: which detections a track may take (the paper's gate and ALT).
        lifecycle: how long tracks live unmatched, and what moves them meanwhile.
        confirmation: when a tentative track is confirmed (and how the crop classifier decides).
        relinking: giving a person lost and found again their old id.
        output: what is written for each frame.
        scores: the detector's confidences and the scale of the thresholds.
        classify: validate a trajectory by the crop classifier before confirming it (the paper's CLS;
            the tracker then needs a ``CropClassifier`` and the frames' images).
        ddcf: carry confirmed tracks that find no detection by correlation filters on the localiser's
            feature map (the paper's DDCF; the frames then carry their features): the filter's
            estimate takes a leftover detection in the gate or, within an object's diameter of the
            track's prediction, is itself the track's detection (``dcf.carry``).
        dcf: the correlation filters' settings.
        kalman: the filter's noise levels.
    """

    gate: GateConfig = field(default_factory=GateConfig)
    lifecycle: LifecycleConfig = field(default_factory=LifecycleConfig)
    confirmation: ConfirmationConfig = field(default_factory=ConfirmationConfig)
    relinking: RelinkConfig = field(default_factory=RelinkConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    scores: ScoreConfig = field(default_factory=ScoreConfig)
    classify: bool = False
    ddcf: bool = False
    dcf: DcfConfig = field(default_factory=DcfConfig)
    kalman: KalmanParams = field(default_factory=KalmanParams)

    def __post_init__(self) -> None:
        if self.classify and self.confirmation.min_hits < 2:
            raise ConfigError("classify", "needs confirmation.min_hits >= 2 (a track is classified at its matches "
                                          "after birth)")
        if self.output.coasting > self.lifecycle.max_age:
            raise ConfigError("output.coasting", "cannot exceed lifecycle.max_age (the track is gone by then)")

    def with_modules(self, *, alt: bool | None = None, cls: bool | None = None, ddcf: bool | None = None
                     ) -> TrackerConfig:
        """This configuration with the paper's modules switched: the altitude-aware gate (ALT), the crop
        classifier (CLS) and the correlation filters (DDCF); None leaves one as it is.

        >>> preset("paper").with_modules(alt=True, cls=True).gate.altitude
        True
        """
        config = self if alt is None else replace(self, gate=replace(self.gate, altitude=alt))
        return replace(config, classify=config.classify if cls is None else cls,
                       ddcf=config.ddcf if ddcf is None else ddcf)


def _positive(value: float) -> bool:
    return math.isfinite(value) and value > 0


def _non_negative(value: float) -> bool:
    return math.isfinite(value) and value >= 0


def _fraction(value: float) -> bool:
    return 0.0 <= value <= 1.0


PRESETS: dict[str, TrackerConfig] = {
    "paper": TrackerConfig(),
    "paper-alt": TrackerConfig(gate=GateConfig(altitude=True)),
    "reference": TrackerConfig(gate=GateConfig(radius_px=20.0, max_radius_px=20.0),
                               confirmation=ConfirmationConfig(consecutive_hits=True, first_frame=True),
                               output=OutputConfig(prediction=True)),
    "crowdtrack": TrackerConfig(
        gate=GateConfig(altitude=True, coast_growth_px=1.0, max_radius_px=15.0, adaptive_sigmas=5.0,
                        relative_gain=True, gain_power=2.0),
        lifecycle=LifecycleConfig(max_age=300, tentative_max_age=3, drop_outside=True, scene_flow=True,
                                  coast_velocity_decay=0.97),
        confirmation=ConfirmationConfig(min_hits=25, min_mean_score=0.5, classify_min_prob=0.5),
        relinking=RelinkConfig(frames=300, speed_px=0.5, gate_scaled=True, base_scale=1.5),
        output=OutputConfig(coasting=300, coast_score_decay=0.97, evidence_hits=30.0),
        scores=ScoreConfig(low_score=0.3, reference=0.8)),
}

#: The flat setting names of earlier versions and where each lives now (for a helpful error).
FORMER_NAMES = {
    "gate_px": "gate.radius_px", "altitude_gating": "gate.altitude", "altitude_ref_m": "gate.altitude_ref_m",
    "coast_gate_growth_px": "gate.coast_growth_px", "max_gate_px": "gate.max_radius_px",
    "adaptive_gate_sigmas": "gate.adaptive_sigmas", "gate_relative_gain": "gate.relative_gain",
    "gate_gain_power": "gate.gain_power", "max_age": "lifecycle.max_age",
    "tentative_max_age": "lifecycle.tentative_max_age", "drop_outside": "lifecycle.drop_outside",
    "duplicate_radius": "lifecycle.duplicate_radius", "scene_flow": "lifecycle.scene_flow",
    "coast_velocity_decay": "lifecycle.coast_velocity_decay", "min_hits": "confirmation.min_hits",
    "consecutive_hits": "confirmation.consecutive_hits", "confirm_first_frame": "confirmation.first_frame",
    "confirm_min_mean_score": "confirmation.min_mean_score", "classify_frames": "confirmation.classify_frames",
    "classify_min_prob": "confirmation.classify_min_prob", "relink_frames": "relinking.frames",
    "relink_speed_px": "relinking.speed_px", "relink_gate_scaled": "relinking.gate_scaled",
    "relink_base_scale": "relinking.base_scale", "output_prediction": "output.prediction",
    "output_coasting": "output.coasting", "coast_score_decay": "output.coast_score_decay",
    "score_evidence_hits": "output.evidence_hits", "low_score": "scores.low_score",
    "score_reference": "scores.reference",
}


def preset(name: str) -> TrackerConfig:
    """A named configuration (``paper``, ``paper-alt``, ``reference``, ``crowdtrack``)."""
    if name not in PRESETS:
        raise ConfigError("preset", f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")
    return PRESETS[name]


def with_overrides(config: TrackerConfig, values: Mapping[str, object] | None = None, /,
                   **named: object) -> TrackerConfig:
    """``config`` with single settings changed by their dotted names (``{"gate.radius_px": 12}``; keyword
    arguments name top-level fields, ``classify=True``), refusing an unknown name or a value of the
    wrong type with a :class:`ConfigError` instead of a TypeError (an int is accepted for a float).

    >>> with_overrides(preset("paper"), {"gate.radius_px": 12, "lifecycle.max_age": 90}).gate.radius_px
    12.0
    """
    for key, value in {**(values or {}), **named}.items():
        config = _override(config, key.split("."), value, key)
    return config


def setting_names(config: object = None, prefix: str = "") -> list[str]:
    """Every dotted setting name of a tracker configuration (the names ``--set`` takes).

    >>> "gate.radius_px" in setting_names() and "kalman.accel_std" in setting_names()
    True
    """
    config = TrackerConfig() if config is None else config
    names = []
    for f in fields(config):  # type: ignore[arg-type]
        value = getattr(config, f.name)
        names += setting_names(value, f"{prefix}{f.name}.") if is_dataclass(value) else [prefix + f.name]
    return names


def _override(config: object, path: list[str], value: object, key: str) -> object:
    names = {f.name for f in fields(config)}  # type: ignore[arg-type]
    head = path[0]
    if head not in names:
        former = FORMER_NAMES.get(key)
        hint = f"did you mean {former}?" if former else f"known: {', '.join(setting_names())}"
        raise ConfigError(key, f"not a tracker setting; {hint}")
    current = getattr(config, head)
    if len(path) > 1:
        if not is_dataclass(current):
            raise ConfigError(key, f"{head} is a single setting, not a group")
        return replace(config, **{head: _override(current, path[1:], value, key)})  # type: ignore[type-var]
    if is_dataclass(current):
        if not isinstance(value, type(current)):
            raise ConfigError(key, f"is a group of settings; set its members, e.g. {key}.{fields(current)[0].name}")
        return replace(config, **{head: value})  # type: ignore[type-var]
    want = type(current)
    number = isinstance(value, int | float) and not isinstance(value, bool)
    ok = isinstance(value, bool) if want is bool else number and (want is float or isinstance(value, int))
    if not ok:
        kind = {bool: "true or false", int: "a whole number"}.get(want, "a number")
        raise ConfigError(key, f"must be {kind}, got {value!r}")
    try:
        return replace(config, **{head: float(value) if want is float else value})  # type: ignore[type-var]
    except ConfigError as err:
        raise ConfigError(key, err.problem) from None


def parse_settings(items: list[str]) -> dict[str, object]:
    """``["lifecycle.max_age=60", "gate.altitude=false"]`` -> ``{"lifecycle.max_age": 60, ...}``.

    The command lines' ``--set NAME=VALUE``; values are read as YAML scalars, and ``with_overrides``
    checks the names and types.

    >>> parse_settings(["lifecycle.max_age=60", "lifecycle.drop_outside=false", "scores.low_score=0.25"])
    {'lifecycle.max_age': 60, 'lifecycle.drop_outside': False, 'scores.low_score': 0.25}
    """
    out: dict[str, object] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError("--set", f"expected NAME=VALUE, got {item!r}")
        try:
            out[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError:
            raise ConfigError(key.strip(), f"cannot read the value {value!r}") from None
    return out
