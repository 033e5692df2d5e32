"""Telemetry to video frames: interpolation at frame times, angles unwrapped, quantised GPS smoothed.

Frame ``f`` (1-based) is read at telemetry time ``(f - 1) / fps + offset_s``. One-row-per-frame
dialects (crowdtrack's CSV, UP-COUNT-TRACK's GPS files) put row ``k`` at ``(k - 1) / fps`` whatever
their time column says, because "row N is frame N" is those formats' contract and a rounded time
column would otherwise blend neighbouring rows; with ``offset_s = 0`` every frame then lands exactly
on its row, so crowdtrack's own telemetry comes back bit for bit.

Angles are unwrapped before ``np.interp`` so that 359 -> 1 passes through 0, not 180. GPS written
with 5 or fewer decimals (DJI subtitles: 1e-4 deg is 11 m) moves in steps, which would make every
tracked person jump together; it is smoothed in local metres (Savitzky-Golay, order 2, which keeps
a constant-velocity or constant-acceleration flight unbiased) over at least 2 s, longer where the
steps are far apart (:func:`smoothing_window_s`). Full-precision telemetry is never smoothed unless
asked for.
"""

from __future__ import annotations

import math
from datetime import timedelta

import numpy as np
import pymap3d
from scipy.signal import savgol_filter

from crowdtrack.errors import MAX_FRAMES, ConfigError, InputError
from crowdtrack.geo.georef import great_circle_m
from crowdtrack.io.telemetry.model import ONE_ROW_PER_FRAME, FrameTelemetry, Telemetry, check_altitude_range

#: Frames may lie this many sample intervals beyond the telemetry's ends (they get the end value).
HOLD_INTERVALS = 1.5
#: Bounds of the smoothing window chosen when ``smooth_gps_s`` is None and the file is quantised, s.
DEFAULT_SMOOTH_S, MAX_SMOOTH_S = 2.0, 10.0
#: That window spans the time to cross this many quantisation steps at the median speed.
STEPS_PER_WINDOW = 3
#: Baseline of the median-speed estimate, s (long enough to see through the quantisation).
SPEED_BASELINE_S = 10.0
#: Mean Earth radius, m (for the length of a latitude step; the window needs no better).
EARTH_RADIUS_M = 6_371_000.0
#: A latitude step coarser than this (5 or fewer decimals) counts as quantised.
QUANTISED_ABOVE_DEG = 1.5e-6
#: Default gimbal pitch and roll when the file has none: looking straight down, level.
NADIR_PITCH_DEG, LEVEL_ROLL_DEG = -90.0, 0.0
#: The open ranges of the file's pitch and roll, degrees, as of ``--pitch`` and ``--roll``: a camera at or
#: above the horizon sees no ground to map people on (a flight log's rows before take-off, gimbal level,
#: are not checked: only the samples the video uses are).
PITCH_RANGE_DEG, ROLL_RANGE_DEG = (-180.0, 0.0), (-90.0, 90.0)
#: Faster than any camera drone flies, m/s (DJI's fastest, the FPV, tops out at 39 m/s; sport mode of the
#: others at 20-30): consecutive positions farther apart than this allows are a glitch, not a flight.
MAX_SPEED_MPS = 150.0
#: What one position may be off besides the flight, m: GPS error and re-acquisition jumps (a few tens of
#: metres) plus, for coarse files, the quantisation step (added per file), so a 1e-4-degree SRT at 30 blocks a
#: second, whose rows jump 11 m at a time, is not taken for 300 m/s.
POSITION_SLACK_M = 50.0


def align(tel: Telemetry, num_frames: int, fps: float, *, offset_s: float = 0.0, heading_deg: float | None = None,
          pitch_deg: float | None = None, roll_deg: float | None = None,
          smooth_gps_s: float | None = None) -> FrameTelemetry:
    """Telemetry at each of ``num_frames`` video frames.

    Args:
        tel: as read by :func:`~crowdtrack.io.telemetry.read_telemetry`.
        num_frames: F, the video's frame count.
        fps: the video's frame rate.
        offset_s: telemetry time of frame 1, s (positive when the log runs ahead of the video).
        heading_deg, pitch_deg, roll_deg: constants that replace the file's values; required for the
            heading only when the file has none; pitch defaults to -90 (nadir) and roll to 0.
        smooth_gps_s: GPS smoothing window, s: None smooths only quantised files (5 or fewer decimals;
            the window from :func:`smoothing_window_s`, 2-10 s), 0 never, > 0 always with that window.

    Returns:
        A :class:`FrameTelemetry`; ``assumed`` names the fields the file did not have.

    Raises:
        InputError: the file has no heading and none was given; a one-row-per-frame file whose row
            count is not ``num_frames``; frames more than 1.5 sample intervals outside the telemetry's
            time span; an altitude the frames use outside (0, 2000] m.
        ConfigError: a non-positive ``fps`` or ``num_frames``, a negative ``smooth_gps_s``, a
            non-finite option.

    >>> import numpy as np
    >>> tel = Telemetry("t.srt", "dji-srt-comma", np.array([0.0, 1.0]), np.array([52.0, 52.0]),
    ...                 np.array([16.0, 16.0]), np.array([60.0, 70.0]), np.array([359.0, 1.0]), None, None,
    ...                 None, None, np.array([3, 7]), 1e-6)
    >>> ft = align(tel, 3, 2.0)
    >>> ft.alt_m.tolist(), ft.heading_deg.tolist(), ft.assumed
    ([60.0, 65.0, 70.0], [359.0, 0.0, 1.0], ('pitch_deg', 'roll_deg', 'start_utc'))
    """
    _check_options(num_frames, fps, offset_s, heading_deg, pitch_deg, roll_deg, smooth_gps_s)
    if heading_deg is None and tel.heading_deg is None:
        raise InputError(tel.source, "the file has no heading (which way the camera faces); pass --heading "
                                     "DEGREES, clockwise from north")
    t = _sample_times(tel, num_frames, fps)
    _check_span(tel, t, np.array([offset_s, (num_frames - 1) / fps + offset_s]))  # before sizing by num_frames
    frame = np.arange(1, num_frames + 1)
    video_t = (frame - 1) / fps
    query = video_t + offset_s
    used = _used_samples(t, query)
    check_altitude_range(tel, used)
    _check_angle_ranges(tel, used, pitch_deg, roll_deg)
    lat, lon = _positions(tel, t, smooth_gps_s)
    angles, assumed = _angles(tel, t, query, {"heading_deg": heading_deg, "pitch_deg": pitch_deg,
                                              "roll_deg": roll_deg})
    if tel.start_utc is None:
        assumed.append("start_utc")
    start = tel.start_utc + timedelta(seconds=offset_s) if tel.start_utc is not None else None
    return FrameTelemetry(tel.source, tel.dialect, frame, video_t, np.interp(query, t, lat),
                          _wrap(_interp_angle(query, t, lon), -180.0), np.interp(query, t, tel.alt_m),
                          start_utc=start, assumed=tuple(assumed), **angles)


def _angles(tel: Telemetry, t: np.ndarray, query: np.ndarray, options: dict[str, float | None]
            ) -> tuple[dict[str, np.ndarray], list[str]]:
    """Heading, pitch and roll at ``query``: an option's constant, else the file's (interpolated), else the
    default; with the names of those the file lacked."""
    defaults = {"heading_deg": math.nan, "pitch_deg": NADIR_PITCH_DEG, "roll_deg": LEVEL_ROLL_DEG}
    angles, assumed = {}, []
    for name, option in options.items():
        values = getattr(tel, name)
        if values is None:
            assumed.append(name)
        if option is not None or values is None:
            angles[name] = np.full(len(query), option if option is not None else defaults[name])
        else:
            angles[name] = _interp_angle(query, t, values)
    angles["heading_deg"] = _wrap(angles["heading_deg"], 0.0)
    return angles, assumed


def _check_angle_ranges(tel: Telemetry, used: np.ndarray, pitch: float | None, roll: float | None) -> None:
    """Refuse the first pitch or roll of the samples ``used`` outside :data:`PITCH_RANGE_DEG` /
    :data:`ROLL_RANGE_DEG` (the file's values an option replaces are not read, so not checked)."""
    for name, option, (low, high) in (("pitch_deg", pitch, PITCH_RANGE_DEG), ("roll_deg", roll, ROLL_RANGE_DEG)):
        values = getattr(tel, name)
        if values is None or option is not None:
            continue
        bad = np.flatnonzero(~((values[used] > low) & (values[used] < high)))
        if len(bad):
            i = used[bad[0]]
            word = "gimbal pitch" if name == "pitch_deg" else "gimbal roll"
            why = " (0 is the horizon, -90 straight down)" if name == "pitch_deg" else ""
            raise InputError(tel.source, f"{word} {values[i]:g} degrees must be in ({low:g}, {high:g}){why}",
                             line=int(tel.line[i]))


def check_flight_speed(tel: Telemetry, num_frames: int, fps: float, offset_s: float = 0.0) -> None:
    """Refuse consecutive positions, among the samples a video of ``num_frames`` at ``fps`` uses (as
    :func:`align` reads them), that the drone could only have covered above :data:`MAX_SPEED_MPS`: one
    bad row would put everyone on the map far away. Separate from :func:`align`, which interpolates
    whatever it is given (its tests fly synthetic paths no drone could).

    Raises:
        InputError: naming the first row that jumps.
    """
    t = _sample_times(tel, num_frames, fps)
    query = np.arange(num_frames) / fps + offset_s
    used = _used_samples(t, query)
    first, last = int(used.min()), int(used.max())
    if last <= first:
        return
    lat, lon = tel.lat[first:last + 1], tel.lon[first:last + 1]
    metres = great_circle_m(lat[:-1], lon[:-1], lat[1:], lon[1:])
    step_m = 2 * math.radians(tel.lat_resolution_deg) * EARTH_RADIUS_M  # a step of both lat and lon
    allowed = MAX_SPEED_MPS * np.diff(t[first:last + 1]) + POSITION_SLACK_M + step_m
    bad = np.flatnonzero(metres > allowed)
    if len(bad):
        i = first + bad[0] + 1
        dt = t[i] - t[i - 1]
        raise InputError(tel.source, f"position jumps {metres[bad[0]]:.0f} m from the row before in {dt:.3g} s "
                                     f"(faster than {MAX_SPEED_MPS:g} m/s, which no drone flies): a GPS glitch "
                                     "or a corrupted row", line=int(tel.line[i]))


def _check_options(num_frames: int, fps: float, offset_s: float, heading: float | None, pitch: float | None,
                   roll: float | None, smooth: float | None) -> None:
    if not 1 <= num_frames <= MAX_FRAMES:
        raise ConfigError("num_frames", f"must be from 1 to {MAX_FRAMES:,}, got {num_frames}")
    if not (math.isfinite(fps) and fps > 0):
        raise ConfigError("fps", f"must be > 0, got {fps}")
    for name, value in (("telemetry_offset", offset_s), ("heading", heading), ("pitch", pitch), ("roll", roll),
                        ("smooth_gps_s", smooth)):
        if value is not None and not math.isfinite(value):
            raise ConfigError(name, f"must be a finite number, got {value}")
    if smooth is not None and smooth < 0:
        raise ConfigError("smooth_gps_s", f"must be >= 0 (0: no smoothing), got {smooth}")


def _sample_times(tel: Telemetry, num_frames: int, fps: float) -> np.ndarray:
    """Telemetry time of each sample: the file's, or ``(row - 1) / fps`` for one-row-per-frame dialects."""
    if tel.dialect not in ONE_ROW_PER_FRAME:
        return tel.time_s
    if len(tel) != num_frames:
        raise InputError(tel.source, f"{len(tel)} rows for {num_frames} frames (this format has one row per "
                                     "video frame)")
    step = _interval(tel.time_s)
    if tel.dialect == "crowdtrack-csv" and step > 0 and abs(step * fps - 1) > 0.05:
        # the file's own times say another frame rate: the video's fps (or the file) is wrong
        raise InputError(tel.source, f"rows {step:.4g} s apart, but the video runs at {fps:g} fps ({1 / fps:.4g} s "
                                     "a frame); give the right --fps")
    return np.arange(len(tel)) / fps


def _interval(t: np.ndarray) -> float:
    return float(np.median(np.diff(t))) if len(t) > 1 else 0.0


def _check_span(tel: Telemetry, t: np.ndarray, query: np.ndarray) -> None:
    slack = HOLD_INTERVALS * _interval(t) + 1e-9
    if query[0] < t[0] - slack or query[-1] > t[-1] + slack:
        raise InputError(tel.source, f"telemetry covers {t[0]:.1f}-{t[-1]:.1f} s, the video {query[0]:.1f}-"
                                     f"{query[-1]:.1f} s; use --telemetry-offset or check the file")


def _used_samples(t: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Indices of the samples that ``np.interp`` reads for ``query`` (both neighbours of each)."""
    right = np.searchsorted(t, query, side="left").clip(0, len(t) - 1)
    left = (np.searchsorted(t, query, side="right") - 1).clip(0, len(t) - 1)
    return np.unique(np.concatenate([left, right]))


def _interp_angle(query: np.ndarray, t: np.ndarray, deg: np.ndarray) -> np.ndarray:
    """``np.interp`` of degrees along the shorter arc between samples (unwrapped, not wrapped back).

    A query that falls exactly on a sample gets that sample's value as written: unwrapping adds and
    removes 360, which would change it in the last bit.
    """
    out = np.interp(query, t, np.unwrap(deg, period=360.0))
    at = np.searchsorted(t, query).clip(0, len(t) - 1)
    exact = t[at] == query
    out[exact] = deg[at[exact]]
    return out


def _wrap(deg: np.ndarray, low: float) -> np.ndarray:
    """Degrees into [low, low + 360), leaving values already there untouched (bit for bit)."""
    inside = (deg >= low) & (deg < low + 360.0)
    return np.where(inside, deg, (deg - low) % 360.0 + low)


def smoothing_window_s(tel: Telemetry, smooth_gps_s: float | None = None, time_s: np.ndarray | None = None) -> float:
    """The GPS smoothing window :func:`align` uses, s (0: none).

    Given ``smooth_gps_s``, that. Otherwise none for full-precision files, and for quantised ones
    the time the drone takes to cross 3 quantisation steps at its median speed, within [2, 10] s:
    a window shorter than one step cannot average a staircase away (at 1e-4 deg, 11 m, and 5 m/s a
    2 s window lowers the RMS error only 1.5x, 6-8 s lowers it 7-13x; see
    tests/io/test_telemetry_align.py), while at 1e-5 deg it is the 2 s floor.

    Args:
        tel: the telemetry.
        smooth_gps_s: the caller's window, or None.
        time_s: (N,) sample times if not ``tel.time_s`` (one-row-per-frame dialects).

    >>> import numpy as np
    >>> t = np.arange(0, 20, 0.5)
    >>> tel = Telemetry("t.txt", "dji-srt-comma", t, 52.0 + np.round(t * 4.5e-5, 4), np.full(40, 16.0),
    ...                 np.full(40, 60.0), None, None, None, None, None, np.arange(1, 41), 1e-4)
    >>> round(smoothing_window_s(tel), 1), smoothing_window_s(tel, 0), smoothing_window_s(tel, 5.0)
    (6.0, 0, 5.0)
    """
    if smooth_gps_s is not None:
        return smooth_gps_s
    if tel.lat_resolution_deg <= QUANTISED_ABOVE_DEG:
        return 0.0
    t = tel.time_s if time_s is None else time_s
    east, north, _ = _local(tel)
    span = min(len(t) - 1, max(1, round(SPEED_BASELINE_S / max(_interval(t), 1e-9))))
    speed = float(np.median(np.hypot(east[span:] - east[:-span], north[span:] - north[:-span])
                            / (t[span:] - t[:-span]))) if len(t) > 1 else 0.0
    step_m = math.radians(tel.lat_resolution_deg) * EARTH_RADIUS_M
    return float(np.clip(STEPS_PER_WINDOW * step_m / max(speed, 1e-6), DEFAULT_SMOOTH_S, MAX_SMOOTH_S))


def _local(tel: Telemetry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """East, north, up of the samples around the first one, m."""
    e, n, u = pymap3d.geodetic2enu(tel.lat, tel.lon, np.zeros(len(tel)), float(tel.lat[0]), float(tel.lon[0]), 0.0)
    return np.atleast_1d(e), np.atleast_1d(n), np.atleast_1d(u)


def _positions(tel: Telemetry, t: np.ndarray, smooth_gps_s: float | None) -> tuple[np.ndarray, np.ndarray]:
    """The samples' latitude and longitude, smoothed in local east/north metres when the window asks for it."""
    window_s = smoothing_window_s(tel, smooth_gps_s, t)
    n = len(t)
    if window_s <= 0 or n < 3:
        return tel.lat, tel.lon
    samples = 2 * math.ceil(window_s / (2 * _interval(t))) + 1
    samples = min(samples, n if n % 2 else n - 1)
    if samples < 3:
        return tel.lat, tel.lon
    east, north, up = _local(tel)
    east, north = (savgol_filter(v, samples, polyorder=2) for v in (east, north))
    lat, lon, _ = pymap3d.enu2geodetic(east, north, up, float(tel.lat[0]), float(tel.lon[0]), 0.0)
    return np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)
