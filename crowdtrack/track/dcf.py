"""Deep discriminative correlation filters (DDCF): carrying confirmed tracks through missed detections.

When a confirmed track finds no detection, a correlation filter learnt on the localiser's own
feature map (16 channels at half the image's resolution: no extra network pass) around the track
locates its person in the current frame's map. This is the paper's DDCF (section 4.4), ECO-style,
but as one bank of filters updated and evaluated
together, never one object (and thread) per person:

* multi-channel filter on the feature crop, a factorised projection of the 16 channels to
  ``channels`` by each filter's own PCA at its creation (ECO's projection, fixed after init);
* crops energy-normalised (mean square 1) and Hann-windowed; a Gaussian label of sigma
  ``max(0.5, d / 8)`` (``d`` the object's diameter in feature px, ECO's output_sigma_factor 1/8);
* a closed-form ridge solution per filter (``A = y conj(z)``, ``B = sum |z|^2``, ridge
  ``ridge * mean(B)``) in place of ECO's Gauss-Newton / conjugate gradient with the SRDCF
  regulariser, and a running average with ``learning_rate`` (ECO's 0.01) in place of its sample
  GMM;
* the peak of the response with a parabolic sub-pixel refinement per axis, and its peak-to-sidelobe
  ratio (PSR) as a confidence, which ECO does not report.

Geometry (B3): the patch side is ECO's image sample ``16 (m + 1 + m mod 2)`` frame px with
``m = ceil(3 r / 16)`` (r the altitude-aware object radius), in feature px; crops replicate the map's
border. All filters of a frame share that side (one altitude per frame): when it changes, the
filters are made again.

Cost per filter and frame: a gather of C P^2 values, the projection, D real FFTs of P x P and one
inverse; about 0.1 ms at P = 24 (83-114 us for 50-500 filters, ``benchmarks/dcf_speed.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.fft

from crowdtrack.errors import require
from crowdtrack.track.assign import best_matching, gated_pairs


@dataclass(frozen=True, slots=True)
class DcfConfig:
    """Knobs of the filter bank.

    Attributes:
        channels: projected channels per filter (D; the authors' ECO: 10).
        learning_rate: weight of each new sample in the running model (ECO's 0.01).
        ridge: ridge regulariser as a share of the mean spectral energy.
        sigma_factor: label sigma as a share of the object's diameter in feature px (ECO's 1/8).
        min_psr: a response whose peak-to-sidelobe ratio is below this is unreliable: the filter is
            dropped and gives no estimate (0: never, the authors' behaviour).
        max_frames: a filter carries its track for at most this many frames in a row.
        max_offset_radii: the estimate is the track's pseudo-detection only within this many object
            radii of the track's own prediction (2: one diameter, the authors' ``S > 0``).
        init_at_last_match: learn a new filter around where its track was last matched (the
            paper's "last-measured localisation", in the previous frame's image, which the filter
            is learnt on); False: at the track's prediction for the current frame, as the authors'
            code does, off by one frame of the camera's and the person's motion (on two unseen
            simulated sequences of the ablation this was worse: moving drone Tr-nMAE 0.352 against
            0.273, HOTA 0.476 against 0.491; hovering Tr-nMAE 0.069 against 0.060).
        follow_camera: move each filter's search centre by the frame's camera-motion warp (CMC)
            before it is stepped, so that it searches where its object has gone in the image
            (the authors search around the last estimate, in the previous frame's coordinates:
            on a moving drone the camera's motion then pulls the estimate back towards them
            through the window).
        leftover_radii: an estimate takes a leftover detection within this many object radii of
            it (the authors' ``S > 0``: 2, one diameter); 0: within the track's own gate, which the
            altitude-aware and coasting gates scale.
    """

    channels: int = 8
    learning_rate: float = 0.01
    ridge: float = 1e-2
    sigma_factor: float = 1.0 / 8.0
    min_psr: float = 0.0
    max_frames: int = 60
    max_offset_radii: float = 2.0
    init_at_last_match: bool = True
    follow_camera: bool = True
    leftover_radii: float = 0.0

    def __post_init__(self) -> None:
        require(self, ("channels", "max_frames"), lambda v: v >= 1, ">= 1")
        require(self, ("learning_rate",), lambda v: 0 < v <= 1, "in (0, 1]")
        require(self, ("ridge", "sigma_factor", "max_offset_radii"), lambda v: v > 0, "> 0")
        require(self, ("min_psr", "leftover_radii"), lambda v: v >= 0, ">= 0")


#: The authors' DDCF where it differs from ours (their tracker's filter set-up, update and acceptance):
#: 10 projected channels, a new filter learnt at the track's prediction, its search not moved with
#: the camera, no limit on how long a filter carries its track (theirs stays while its estimates
#: are accepted), leftover detections taken within one object diameter of the estimate. Their Q4
#: (an estimate accepted near *another* track's prediction) is a bug and is not reproduced.
AUTHORS_DCF = DcfConfig(channels=10, max_frames=1 << 30, init_at_last_match=False, follow_camera=False,
                        leftover_radii=2.0)


def patch_side(radius_px: float, feature_scale: float) -> int:
    """ECO's square image sample for an object of ``radius_px``, in feature px (even).

    >>> patch_side(10.0, 0.5), patch_side(20.0, 0.5)
    (24, 40)
    """
    m = math.ceil(3.0 * radius_px / 16.0)
    side = round(16 * (m + 1 + m % 2) * feature_scale)
    return max(8, side + side % 2)


def _hann(p: int) -> np.ndarray:
    """(P, P) cosine window without its zero end points (``hanning(P + 2)[1:-1]``)."""
    w = np.hanning(p + 2)[1:-1]
    return np.outer(w, w).astype(np.float32)


def _label_spectrum(p: int, sigma: float) -> np.ndarray:
    """rfft2 of a Gaussian peaked at index (0, 0) (wrapped), sigma in feature px."""
    d = np.minimum(np.arange(p), p - np.arange(p)).astype(np.float64)
    g = np.exp(-0.5 * (d[:, None] ** 2 + d[None, :] ** 2) / sigma**2)
    return scipy.fft.rfft2(g).astype(np.complex64)


class FilterBank:
    """The correlation filters of the tracks being carried, as arrays (one row per filter).

    >>> bank = FilterBank()
    >>> len(bank)
    0
    """

    def __init__(self, config: DcfConfig = DcfConfig()) -> None:
        self.config = config
        self.clear()

    def clear(self) -> None:
        self.key = np.zeros(0, np.int64)  # the tracks' ids
        self.pos = np.zeros((0, 2))  # feature px, continuous (pixel j covers [j, j + 1))
        self.frames = np.zeros(0, np.int64)
        self._side = 0
        self._proj = np.zeros((0, 0, 0), np.float32)  # (K, D, C)
        self._num = np.zeros((0, 0, 0, 0), np.complex64)  # (K, D, P, P/2 + 1)
        self._den = np.zeros((0, 0, 0), np.float32)  # (K, P, P/2 + 1)
        self._label = np.zeros((0, 0), np.complex64)
        self._window = np.zeros((0, 0), np.float32)
        self._freq_y = self._freq_x = np.zeros((1, 0))
        self._centre = np.zeros((0, 0), np.float32)

    def __len__(self) -> int:
        return len(self.key)

    def keep(self, mask: np.ndarray) -> None:
        """Keep the filters where ``mask`` (K,) is True."""
        self.key, self.pos, self.frames = self.key[mask], self.pos[mask], self.frames[mask]
        self._proj, self._num, self._den = self._proj[mask], self._num[mask], self._den[mask]

    def _geometry(self, radius_px: float, feature_scale: float) -> int:
        side = patch_side(radius_px, feature_scale)
        if side != self._side:  # another altitude: filters of the old size cannot be stepped
            self.clear()
            self._side = side
            sigma = max(0.5, self.config.sigma_factor * 2.0 * radius_px * feature_scale)
            self._label = _label_spectrum(side, sigma)
            self._window = _hann(side)
            self._freq_y, self._freq_x = np.fft.fftfreq(side)[None, :], np.fft.rfftfreq(side)[None, :]
            # a roll by -P/2, putting the crop's middle pixel at index 0, flips every other frequency's sign
            self._centre = (((-1.0) ** np.arange(side))[:, None]
                            * ((-1.0) ** np.arange(side // 2 + 1))[None, :]).astype(np.float32)
        return side

    def create(self, keys: np.ndarray, features: np.ndarray, xy: np.ndarray, radius_px: float,
               feature_scale: float) -> None:
        """New filters for ``keys`` learnt on ``features`` (C, h, w) around frame points ``xy`` (K, 2)."""
        if len(keys) == 0:
            return
        side = self._geometry(radius_px, feature_scale)
        pos = np.asarray(xy, dtype=np.float64) * feature_scale
        x = _crops(features, pos, side)  # (K, C, P, P), normalised
        k, c = x.shape[:2]
        flat = x.reshape(k, c, -1)
        centred = flat - flat.mean(axis=2, keepdims=True)
        cov = centred @ centred.transpose(0, 2, 1)  # (K, C, C)
        _, vectors = np.linalg.eigh(cov)  # ascending eigenvalues
        d = min(self.config.channels, c)
        proj = np.ascontiguousarray(vectors[:, :, ::-1][:, :, :d].transpose(0, 2, 1)).astype(np.float32)
        z = self._spectrum(proj, x, pos)
        num = self._label[None, None] * np.conj(z)
        den = (z.real**2 + z.imag**2).sum(axis=1).astype(np.float32)
        self.key = np.concatenate([self.key, keys])
        self.pos = np.concatenate([self.pos, pos])
        self.frames = np.concatenate([self.frames, np.zeros(k, np.int64)])
        self._proj = np.concatenate([self._proj, proj]) if len(self._proj) else proj
        self._num = np.concatenate([self._num, num]) if len(self._num) else num
        self._den = np.concatenate([self._den, den]) if len(self._den) else den

    def _spectrum(self, proj: np.ndarray, x: np.ndarray, pos: np.ndarray) -> np.ndarray:
        """rfft2 of the projected, windowed crops, shifted so that ``pos`` (not the crop's pixel) is at 0."""
        k, c, p, _ = x.shape
        z = (proj @ x.reshape(k, c, p * p)).reshape(k, -1, p, p) * self._window
        spec = scipy.fft.rfft2(z, workers=1)
        offset = pos - (np.floor(pos) + 0.5)  # sub-pixel offset of the true position from the crop centre
        # the sample centred on pos: multiply by exp(+2 pi i f offset) (a shift by -offset)
        ramp_y = np.exp(2j * np.pi * self._freq_y * offset[:, 1:2]).astype(np.complex64)
        ramp_x = np.exp(2j * np.pi * self._freq_x * offset[:, 0:1]).astype(np.complex64)
        return spec * (ramp_y[:, None, :, None] * ramp_x[:, None, None, :] * self._centre)

    def step(self, features: np.ndarray, feature_scale: float) -> tuple[np.ndarray, np.ndarray]:
        """Locate every filter's object in ``features``; return frame positions (K, 2) and PSRs (K,).

        The model then learns from the sample at the new position (learning rate), and filters whose
        PSR is below ``min_psr`` or that have carried their track ``max_frames`` are dropped
        afterwards by the caller through ``keep`` (their estimates are returned as NaN).
        """
        k = len(self)
        if k == 0:
            return np.zeros((0, 2)), np.zeros(0)
        cfg, p = self.config, self._side
        x = _crops(features, self.pos, p)
        z = self._spectrum(self._proj, x, self.pos)
        lam = cfg.ridge * self._den.mean(axis=(1, 2), keepdims=True)
        response = scipy.fft.irfft2((self._num * z).sum(axis=1) / (self._den + lam), s=(p, p), workers=1)
        flat = response.reshape(k, -1)
        peak = flat.argmax(axis=1)
        py, px = np.divmod(peak, p)
        best = flat[np.arange(k), peak]
        dy, dx = _subpixel(response, py, px), _subpixel(response.transpose(0, 2, 1), px, py)
        shift = np.stack([(px + p // 2) % p - p // 2 + dx, (py + p // 2) % p - p // 2 + dy], axis=1)
        psr = _psr(flat, response, py, px, best)
        self.pos = self.pos + shift
        self.frames += 1
        # Learn from this frame's sample, centred on the new position: instead of cutting and
        # transforming it again, the label moves by the shift (the same thing, D times cheaper).
        ramp = (np.exp(-2j * np.pi * self._freq_y * shift[:, 1:2])[:, :, None]
                * np.exp(-2j * np.pi * self._freq_x * shift[:, 0:1])[:, None, :]).astype(np.complex64)
        eta = cfg.learning_rate
        self._num *= 1 - eta
        self._num += eta * (self._label[None] * ramp)[:, None] * np.conj(z)
        self._den *= 1 - eta
        self._den += eta * (z.real**2 + z.imag**2).sum(axis=1)
        out = self.pos / feature_scale
        bad = (psr < cfg.min_psr) | ~np.isfinite(out).all(axis=1)
        out[bad] = np.nan
        return out, psr


def _crops(features: np.ndarray, pos: np.ndarray, side: int) -> np.ndarray:
    """(K, C, P, P) crops whose middle pixel ``P // 2`` is the pixel under ``pos``, border replicated,
    plus 1e-6 and energy-normalised (mean square 1), as ECO's deep-heatmap feature does."""
    _, h, w = features.shape
    origin = np.floor(pos).astype(np.int64) - side // 2
    steps = np.arange(side)
    rows = np.clip(origin[:, 1:2] + steps, 0, h - 1)
    cols = np.clip(origin[:, 0:1] + steps, 0, w - 1)
    c = features.shape[0]
    flat = (rows[:, :, None] * w + cols[:, None, :]).ravel()
    x = features.reshape(c, -1)[:, flat].reshape(c, len(pos), side, side)  # one gather for all crops
    x = np.ascontiguousarray(x.transpose(1, 0, 2, 3), dtype=np.float32)
    x += 1e-6
    x *= 1.0 / np.sqrt((x * x).mean(axis=(1, 2, 3), keepdims=True))
    return x


def _subpixel(response: np.ndarray, py: np.ndarray, px: np.ndarray) -> np.ndarray:
    """Parabolic sub-pixel offset of the peak along the first image axis (wrapped neighbours)."""
    k, p = len(py), response.shape[1]
    idx = np.arange(k)
    a, b, c = response[idx, (py - 1) % p, px], response[idx, py, px], response[idx, (py + 1) % p, px]
    curvature = a - 2 * b + c
    with np.errstate(divide="ignore", invalid="ignore"):
        off = np.where(curvature < 0, 0.5 * (a - c) / curvature, 0.0)
    return np.clip(off, -0.5, 0.5)


def _psr(flat: np.ndarray, response: np.ndarray, py: np.ndarray, px: np.ndarray, best: np.ndarray) -> np.ndarray:
    """Peak-to-sidelobe ratio: (peak - sidelobe mean) / sidelobe std, the sidelobe outside 5 x 5 round the
    peak, from sums (no masking)."""
    k, p = len(py), response.shape[1]
    idx = np.arange(k)
    wy = (py[:, None] + np.arange(-2, 3)) % p
    wx = (px[:, None] + np.arange(-2, 3)) % p
    window = response[idx[:, None, None], wy[:, :, None], wx[:, None, :]]
    n = flat.shape[1] - 25
    total, total2 = flat.sum(axis=1) - window.sum(axis=(1, 2)), (flat**2).sum(axis=1) - (window**2).sum(axis=(1, 2))
    mean = total / n
    std = np.sqrt(np.maximum(total2 / n - mean**2, 1e-12))
    return (best - mean) / std


@dataclass(frozen=True, slots=True, eq=False)
class Carried:
    """What the filters say about the tracks that primary association left without a detection.

    Attributes:
        detection: (K,) index into the leftover detections that a filter's estimate took, or -1.
        pseudo: (K, 2) the filter's estimate, frame px, for the tracks it carries without a detection
            (NaN where there is none: no filter, an unreliable response, or an estimate too far from
            the track's prediction).
    """

    detection: np.ndarray
    pseudo: np.ndarray


def carry(bank: FilterBank, ids: np.ndarray, predicted: np.ndarray, gate: np.ndarray, previous: np.ndarray,
          features: np.ndarray, feature_scale: float, radius_px: float, leftover: np.ndarray,
          last_seen: np.ndarray | None = None, warp: np.ndarray | None = None) -> Carried:
    """The paper's DDCF step (section 4.5: filters for the unmatched confirmed tracks) for the confirmed tracks
    ``ids`` that found no detection, with their predictions (K, 2) and gate radii (K,).

    1. Filters of tracks no longer in ``ids`` (matched again) or past ``max_frames`` are dropped; the
       tracks without one get a filter learnt on the ``previous`` frame's features at their
       prediction (the authors' init point) or, with ``init_at_last_match``, at ``last_seen``
       (K, 2); with ``follow_camera`` the filters' positions (in the previous frame's image) go
       through the camera-motion ``warp`` (2 x 3, frame px); every filter is stepped on ``features``.
    2. Each estimate may take a ``leftover`` detection (M, 2) inside the track's gate (or within
       ``leftover_radii`` object radii of it; the best total
       of ``1 - (d / r)^2``, the tracker's own assignment); the filter stays and keeps its estimate.
    3. Otherwise the estimate itself is the track's pseudo-detection if it lies within one object
       diameter of the track's own prediction (the authors compare it with every track's prediction,
       a bug not reproduced); a filter whose estimate is refused is dropped.
    """
    k = len(ids)
    detection, pseudo = np.full(k, -1), np.full((k, 2), np.nan)
    bank.keep(np.isin(bank.key, ids) & (bank.frames < bank.config.max_frames))
    fresh = ~np.isin(ids, bank.key)
    old = len(bank)
    at_last = bank.config.init_at_last_match and last_seen is not None
    if fresh.any():
        bank.create(ids[fresh], previous, (last_seen if at_last else predicted)[fresh], radius_px, feature_scale)
    if bank.config.follow_camera and warp is not None:
        moved = slice(None) if at_last else slice(0, old)  # a filter learnt at the prediction is there already
        bank.pos[moved] = (bank.pos[moved] / feature_scale @ warp[:, :2].T + warp[:, 2]) * feature_scale
    est_bank, _ = bank.step(features, feature_scale)
    order = np.argsort(ids)
    row = order[np.searchsorted(ids, bank.key, sorter=order)]  # the track of each filter
    est = np.full((k, 2), np.nan)
    est[row] = est_bank
    ok = np.isfinite(est).all(axis=1)
    if bank.config.leftover_radii > 0:
        gate = np.full(k, bank.config.leftover_radii * radius_px)
    if len(leftover) and ok.any():
        have = ok.nonzero()[0]
        t, d, dist = gated_pairs(est[have], gate[have], leftover)
        if len(t):
            r2 = gate[have].take(t) ** 2
            chosen = best_matching(t, d, 1.0 - dist**2 / r2, est[have, 0], leftover[:, 0])
            detection[have[t[chosen]]] = d[chosen]
    near = np.hypot(*(est - predicted).T) < bank.config.max_offset_radii * radius_px
    use = ok & (detection < 0) & near
    pseudo[use] = est[use]
    bank.keep(np.isin(bank.key, ids[(detection >= 0) | use]))
    return Carried(detection, pseudo)
