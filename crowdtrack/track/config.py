"""Tracker configuration: the paper's defaults, the authors' code, and crowdtrack's improvements.

Every behaviour that differs between the paper's text, the authors' code (their tracker in
``up-count/uav-dot-track``) and what works best here is a field, so that the
ablation can switch each one alone (``dataclasses.replace``). Presets:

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
    gate, in squared distances (``gate_relative_gain``, ``gate_gain_power``: the paper's
    ``radius - distance`` lets a coasting track's grown gate outbid a track matched in the last
    frame, and ties the straight and crossed pairings of two people walking in single file); a
    second pass gives detections below confidence 0.3 to confirmed tracks only (they never start
    a track);
  - life: a track is confirmed after 25 matched frames (the paper: 30; a person is shown 5
    frames sooner, which the short sequences of the benchmarks show in HOTA) whose detections'
    mean confidence is at least 0.5 (``confirm_min_mean_score``; this and the 0.3 above are
    for a detector whose confidences' upper quartile is 0.8, and scale with the running upper
    quartile of the detector at hand: ``score_reference``); with the crop classifier, when the
    mean probability of its crops exceeds 0.5 (the paper: 0.8); tentative tracks
    are dropped after 3 misses; confirmed ones coast, and are shown at their prediction, for up
    to 300 unmatched frames (the paper deletes after 60; under its CLEAR protocol a person whose
    track stays in the output keeps their id, so this cuts ID switches at a small cost in HOTA),
    unless their prediction leaves the image (``drop_outside``);
  - the scene's motion, an affine field fitted to the matched tracks each frame, carries what was
    not measured (``scene_flow``): coasting velocities relax towards it by 3 % a frame;
  - relinking: a newly confirmed track takes over the id of a confirmed track lost up to 300
    frames before its birth when it starts within 1.5 gates plus 0.5 px per frame of the gap (in
    the gate's scale) from where that one was last seen, so a person lost and found again is
    counted once and keeps their id;
  - the confidence shown: the last detection's, fading by 3 % per coasting frame
    (``coast_score_decay``) and times ``hits / (hits + 30)``, the evidence gathered
    (``score_evidence_hits``): trajectory AP ranks whole tracks by mean
    confidence, and fragments confirmed just before they were lost or the sequence ended had
    ranked among the best.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import yaml

from crowdtrack.errors import ConfigError, require
from crowdtrack.track.dcf import DcfConfig
from crowdtrack.track.kalman import KalmanParams

#: DroneCrowd's emulated altitude per sequence number (the paper, section 4.3.2): "small
#: objects" sequences are taken as 100 m, "large objects" as 50 m.
DRONECROWD_ALTITUDE_M = {
    **{n: 100.0 for n in (11, 15, 16, 22, 23, 24, 34, 35, 42, 43, 44, 61, 62, 63, 65, 69, 70, 74)},
    **{n: 50.0 for n in (17, 18, 75, 82, 88, 95, 101, 103, 105, 108, 111, 112)},
}


@dataclass(frozen=True, slots=True)
class TrackerConfig:
    """How the point tracker behaves; the defaults are the paper's (preset ``paper``).

    Attributes:
        gate_px: gate radius, px (paper: 10, half the 20 px object size).
        altitude_gating: scale the gate with altitude, ``max(gate, gate * altitude_ref_m / altitude)``
            (the paper's ALT: ``max(10, 100 / altitude * 10)``).
        altitude_ref_m: altitude at which the gate is ``gate_px``, m.
        min_hits: matched frames before a track is confirmed (paper: 30).
        consecutive_hits: count only an unbroken run of matches (the authors' code) instead of all.
        max_age: unmatched frames after which a confirmed track is deleted (more than this; paper: 60).
        tentative_max_age: the same for a track not yet confirmed (paper text: the same 60).
        confirm_first_frame: confirm every detection of the first non-empty frame (the authors' code).
        output_prediction: write the Kalman prediction, not the corrected position (the authors' code).
        output_coasting: show a confirmed track for up to this many unmatched frames, at its prediction.
        coast_gate_growth_px: widen a track's gate by this much per unmatched frame ...
        max_gate_px: ... up to this radius (never below the base gate).
        low_score: detections below this confidence only extend confirmed tracks, in a second pass.
        adaptive_gate_sigmas: widen the base gate to this many times the measured per-axis gap
            between predictions and detections, when that is larger (0: off).
        relink_frames: a newly confirmed track takes the id of a confirmed track lost up to this many
            frames before it was born, when it starts near where that one was last seen (0: off).
        relink_speed_px: ... within the gate plus this many px per frame of the gap ...
        relink_gate_scaled: ... multiplied by the base gate / ``gate_px`` (scaled as the
            altitude-aware gate is).
        drop_outside: delete an unmatched track whose prediction has left the image (when the frame
            size is known): it has left the view, and shown while coasting it is a false positive.
        scene_flow: fit the scene's image motion (an affine field of position) to the velocities of
            the tracks matched in each frame, and move with it what was not measured: unmatched
            tracks' velocities relax towards it, and the points relinking compares ride with it.
        coast_velocity_decay: ... by this factor per unmatched frame (1: they keep their own velocity).
        coast_score_decay: a coasting track is shown with its last detection's confidence times this
            factor per unmatched frame (how sure we still are that the person is where it is shown).
        score_evidence_hits: the shown confidence is also multiplied by ``hits / (hits + this)``, the
            evidence the track has gathered so far, so that a track seen for long ranks above a
            fragment just confirmed (0: off).
        gate_relative_gain: the assignment maximises the sum of ``1 - distance / radius`` (how far inside
            its own gate each pair lies, as a share of the gate; ``1 - (distance / radius) ** p`` with
            ``gate_gain_power``) instead of ``radius - distance``, so a coasting track's grown gate does
            not outbid a track matched in the last frame.
        gate_gain_power: the assignment's gains are ``radius ** p - distance ** p`` (2: squared distances,
            as a Gaussian likelihood ranks them; with 1 the straight and crossed pairings of two people
            walking in single file, each step longer than their spacing, tie).
        relink_base_scale: relinking's reach starts at this many base gates (plus the walking allowance).
        classify: validate a trajectory by the crop classifier before confirming it (the paper's CLS;
            the tracker then needs a ``CropClassifier`` and the frames' images): from
            ``classify_frames`` matches before ``min_hits`` the crop at each match is classified, and at
            ``min_hits`` the track is confirmed if the mean probability exceeds ``classify_min_prob``,
            dropped otherwise.
        classify_frames: ... (the paper's 3) ...
        classify_min_prob: ... (the paper's 0.8).
        confirm_min_mean_score: a track is confirmed only once the mean confidence of its matched
            detections is at least this (0: off): head-like clutter is detected often but weakly, and
            over ``min_hits`` detections its mean confidence falls below a person's.
        duplicate_radius: a track left without a detection within this many base gates of a track
            that got one is the same person's: the junior of the two is deleted, the senior keeping
            the match (0: off, the paper; BoT-SORT removes duplicates the same way).
        score_reference: the upper quartile of confidence of the detector ``low_score`` and
            ``confirm_min_mean_score`` were set for; the tracker scales both by its running upper
            quartile of the detections' confidences over this, so they mean the same for a detector
            whose scores run lower (0: the thresholds are absolute).
        ddcf: carry confirmed tracks that find no detection by correlation filters on the localiser's
            feature map (the paper's DDCF; the frames then carry their features): the filter's
            estimate takes a leftover detection in the gate or, within an object's diameter of the
            track's prediction, is itself the track's detection (``dcf.carry``).
        dcf: the correlation filters' settings.
        kalman: the filter's noise levels.
    """

    gate_px: float = 10.0
    altitude_gating: bool = False
    altitude_ref_m: float = 100.0
    min_hits: int = 30
    consecutive_hits: bool = False
    max_age: int = 60
    tentative_max_age: int = 60
    confirm_first_frame: bool = False
    output_prediction: bool = False
    output_coasting: int = 0
    coast_gate_growth_px: float = 0.0
    max_gate_px: float = 10.0
    low_score: float = 0.0
    adaptive_gate_sigmas: float = 0.0
    relink_frames: int = 0
    relink_speed_px: float = 1.0
    relink_gate_scaled: bool = False
    drop_outside: bool = False
    scene_flow: bool = False
    coast_velocity_decay: float = 1.0
    coast_score_decay: float = 1.0
    score_evidence_hits: float = 0.0
    gate_relative_gain: bool = False
    gate_gain_power: float = 1.0
    relink_base_scale: float = 1.0
    confirm_min_mean_score: float = 0.0
    duplicate_radius: float = 0.0
    score_reference: float = 0.0
    classify: bool = False
    classify_frames: int = 3
    classify_min_prob: float = 0.8
    ddcf: bool = False
    dcf: DcfConfig = field(default_factory=DcfConfig)
    kalman: KalmanParams = field(default_factory=KalmanParams)

    def __post_init__(self) -> None:
        require(self, ("gate_px", "altitude_ref_m", "gate_gain_power", "relink_base_scale"), lambda v: v > 0, "> 0")
        require(self, ("min_hits", "classify_frames"), lambda v: v >= 1, ">= 1")
        require(self, ("max_age", "tentative_max_age", "output_coasting", "coast_gate_growth_px",
                       "adaptive_gate_sigmas", "relink_frames", "relink_speed_px", "score_evidence_hits",
                       "duplicate_radius", "score_reference"),
                lambda v: v >= 0, ">= 0")
        require(self, ("low_score", "coast_velocity_decay", "coast_score_decay", "confirm_min_mean_score",
                       "classify_min_prob"),
                lambda v: 0.0 <= v <= 1.0,
                "in [0, 1]")
        if self.classify and self.min_hits < 2:
            raise ConfigError("classify", "needs min_hits >= 2 (a track is classified at its matches after birth)")
        if self.output_coasting > self.max_age:
            raise ConfigError("output_coasting", "cannot exceed max_age (the track is gone by then)")


PRESETS: dict[str, TrackerConfig] = {
    "paper": TrackerConfig(),
    "paper-alt": TrackerConfig(altitude_gating=True),
    "reference": TrackerConfig(gate_px=20.0, max_gate_px=20.0, consecutive_hits=True, confirm_first_frame=True,
                               output_prediction=True),
    "crowdtrack": TrackerConfig(altitude_gating=True, min_hits=25, max_age=300, tentative_max_age=3,
                                output_coasting=300, coast_gate_growth_px=1.0, max_gate_px=15.0, low_score=0.3,
                                adaptive_gate_sigmas=5.0, relink_frames=300, relink_speed_px=0.5,
                                relink_gate_scaled=True, drop_outside=True, scene_flow=True,
                                coast_velocity_decay=0.97, coast_score_decay=0.97, score_evidence_hits=30.0,
                                gate_relative_gain=True, gate_gain_power=2.0, relink_base_scale=1.5,
                                confirm_min_mean_score=0.5, score_reference=0.8, classify_min_prob=0.5),
}


def preset(name: str) -> TrackerConfig:
    """A named configuration (``paper``, ``paper-alt``, ``reference``, ``crowdtrack``)."""
    if name not in PRESETS:
        raise ConfigError("preset", f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")
    return PRESETS[name]


def with_overrides(config: TrackerConfig, **values: object) -> TrackerConfig:
    """``dataclasses.replace`` that names an unknown field or a value of the wrong type instead of a
    TypeError (an int is accepted for a float field)."""
    defaults = TrackerConfig()
    known = {f.name for f in fields(TrackerConfig) if f.name not in ("kalman", "dcf")}
    for key, value in values.items():
        if key not in known:
            raise ConfigError(key, f"not a tracker setting; known: {', '.join(sorted(known))}")
        want = type(getattr(defaults, key))
        number = isinstance(value, int | float) and not isinstance(value, bool)
        ok = isinstance(value, bool) if want is bool else number and (want is float or isinstance(value, int))
        if not ok:
            kind = {bool: "true or false", int: "a whole number"}.get(want, "a number")
            raise ConfigError(key, f"must be {kind}, got {value!r}")
    return replace(config, **values)  # type: ignore[arg-type]


def parse_settings(items: list[str]) -> dict[str, object]:
    """``["max_age=60", "drop_outside=false"]`` -> ``{"max_age": 60, "drop_outside": False}``.

    The command lines' ``--set FIELD=VALUE``; values are read as YAML scalars, and ``with_overrides``
    checks the names and types.

    >>> parse_settings(["max_age=60", "drop_outside=false", "low_score=0.25"])
    {'max_age': 60, 'drop_outside': False, 'low_score': 0.25}
    """
    out: dict[str, object] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError("--set", f"expected FIELD=VALUE, got {item!r}")
        try:
            out[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError:
            raise ConfigError(key.strip(), f"cannot read the value {value!r}") from None
    return out
