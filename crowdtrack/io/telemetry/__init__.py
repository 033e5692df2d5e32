"""Flight telemetry: every format users have, read into one :class:`Telemetry` and aligned to frames.

>>> from crowdtrack.io.telemetry import read_telemetry, align  # doctest: +SKIP
>>> frames = align(read_telemetry("DJI_0001.SRT"), num_frames=900, fps=29.97)  # doctest: +SKIP

Formats (``Telemetry.dialect``): crowdtrack's own CSV (``crowdtrack-csv``), UP-COUNT-TRACK's GPS
files (``upcount-gps``), DJI subtitles (``dji-srt-comma``, ``dji-srt-bracket``, ``dji-srt-pry``)
and flight-log CSVs (``airdata-csv``, ``flightreader-csv``). One module per format; the types and
their validation are in :mod:`.model`, alignment, GPS smoothing and the
flight-speed check in :mod:`.align`.
:func:`read_altitudes` and :func:`check_altitudes` are the tracker's altitude-only readers.
"""

from crowdtrack.io.telemetry.align import align, check_flight_speed, smoothing_window_s
from crowdtrack.io.telemetry.crowdtrack_csv import check_altitudes, read_altitudes
from crowdtrack.io.telemetry.model import DIALECTS, ONE_ROW_PER_FRAME, FrameTelemetry, Telemetry
from crowdtrack.io.telemetry.reader import FORMATS, read_telemetry, sniff, sniff_file

__all__ = ["DIALECTS", "FORMATS", "ONE_ROW_PER_FRAME", "FrameTelemetry", "Telemetry", "align", "check_altitudes",
           "check_flight_speed", "read_altitudes", "read_telemetry", "smoothing_window_s", "sniff", "sniff_file"]
