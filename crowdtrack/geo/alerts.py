"""Thresholds on live crowd measures, with hysteresis and a minimum duration.

A zone's density (persons/m²) or occupancy, or a counting line's flow (crossings per minute), is
compared each frame with its rule's threshold. Crowd-safety practice acts on *sustained* density
(about 4 persons/m² in a moving crowd, 5-6 standing), and a count flickers by a person or two from
frame to frame, so a rule

- **raises** only once its value has stayed at or above the threshold for ``for_s`` seconds of video
  (one dip below the threshold restarts that clock), and
- **clears** only once the value falls below ``clear_ratio`` times the threshold (0.8 by default):
  between the two it stays as it is, so a value hovering at the threshold raises once, not once
  a frame.

Pure arithmetic on numbers and times: no files, no clocks of its own (the caller passes the video
time), so the same inputs give the same alerts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from crowdtrack.errors import ConfigError

#: The measures a rule can watch, by the kind of shape it belongs to.
METRICS = {"zone": ("density_per_m2", "occupancy"), "line": ("flow_per_min",)}
#: Below this share of the threshold a raised alert clears.
CLEAR_RATIO = 0.8


@dataclass(frozen=True, slots=True)
class AlertRule:
    """One threshold of one zone or line.

    Attributes:
        kind: ``zone`` or ``line``.
        name: the zone's or line's name.
        metric: ``density_per_m2`` or ``occupancy`` (zones), ``flow_per_min`` (lines).
        threshold: the value that raises the alert (> 0).
        for_s: how long the value must stay at or above it, s of video (>= 0).
        clear_ratio: the alert clears below ``clear_ratio * threshold`` (in (0, 1]).
    """

    kind: str
    name: str
    metric: str
    threshold: float
    for_s: float = 0.0
    clear_ratio: float = CLEAR_RATIO

    def __post_init__(self) -> None:
        if self.kind not in METRICS:
            raise ConfigError("alert", f"kind must be zone or line, got {self.kind!r}")
        if self.metric not in METRICS[self.kind]:
            raise ConfigError("alert", f"a {self.kind} takes {' or '.join(METRICS[self.kind])}, not {self.metric!r}")
        if not (math.isfinite(self.threshold) and self.threshold > 0):
            raise ConfigError(self.metric, f"must be a finite number > 0, got {self.threshold}")
        if not (math.isfinite(self.for_s) and 0 <= self.for_s <= 86_400):
            raise ConfigError("for_s", f"must be a finite number in [0, 86400] s, got {self.for_s}")
        if not (math.isfinite(self.clear_ratio) and 0 < self.clear_ratio <= 1):
            raise ConfigError("clear_ratio", f"must be in (0, 1], got {self.clear_ratio}")


@dataclass(frozen=True, slots=True)
class AlertEvent:
    """A rule that changed state: ``raised`` or ``cleared`` at video time ``time_s``."""

    rule: AlertRule
    state: str
    value: float
    time_s: float


@dataclass(slots=True)
class AlertWatch:
    """One rule's state over time; :meth:`update` gives an event when it raises or clears."""

    rule: AlertRule
    active: bool = False
    above_since: float | None = None
    value: float = 0.0
    peak: float = field(default=0.0)

    def update(self, value: float, time_s: float) -> AlertEvent | None:
        """Take the value at video time ``time_s`` (non-decreasing); NaN (not measurable now, e.g. no
        telemetry) counts as below the threshold for raising and changes nothing once raised.

        >>> w = AlertWatch(AlertRule("zone", "stage", "density_per_m2", 4.0, for_s=1.0))
        >>> [w.update(v, t) for v, t in ((4.2, 0.0), (4.5, 0.5))]
        [None, None]
        >>> w.update(4.1, 1.0).state, w.update(3.5, 1.5), w.update(3.1, 2.0).state
        ('raised', None, 'cleared')
        """
        rule = self.rule
        self.value = value
        if math.isnan(value):
            self.above_since = None if not self.active else self.above_since
            return None
        if self.active:
            self.peak = max(self.peak, value)
            if value < rule.clear_ratio * rule.threshold:
                self.active, self.above_since = False, None
                return AlertEvent(rule, "cleared", value, time_s)
            return None
        if value < rule.threshold:
            self.above_since = None
            return None
        if self.above_since is None:
            self.above_since = time_s
        if time_s - self.above_since >= rule.for_s - 1e-9:
            self.active, self.peak = True, value
            return AlertEvent(rule, "raised", value, time_s)
        return None


def parse_alert(kind: str, name: str, entry: object) -> tuple[AlertRule, ...]:
    """The rules of one zone's or line's ``alert: {density_per_m2: 4.0, for_s: 10}`` mapping.

    Raises:
        ConfigError: not a mapping, an unknown key, no threshold, a value out of range.

    >>> [(r.metric, r.threshold, r.for_s) for r in parse_alert("zone", "a", {"occupancy": 50, "for_s": 5})]
    [('occupancy', 50.0, 5.0)]
    """
    if not isinstance(entry, dict):
        raise ConfigError("alert", f"must be a mapping like {{{METRICS[kind][0]}: 4.0, for_s: 10}}")
    known = (*METRICS[kind], "for_s", "clear_ratio")
    unknown = sorted(str(k) for k in entry if k not in known)
    if unknown:
        raise ConfigError("alert", f"unknown key(s) {', '.join(map(repr, unknown))}; a {kind} takes "
                                   f"{', '.join(known)}")
    numbers = {}
    for key, value in entry.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"alert.{key}", f"must be a number, got {value!r}")
        numbers[key] = float(value)
    metrics = [m for m in METRICS[kind] if m in numbers]
    if not metrics:
        raise ConfigError("alert", f"names no threshold; a {kind} takes {' or '.join(METRICS[kind])}")
    return tuple(AlertRule(kind, name, m, numbers[m], numbers.get("for_s", 0.0),
                           numbers.get("clear_ratio", CLEAR_RATIO)) for m in metrics)
