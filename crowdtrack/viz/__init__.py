"""What people look at: the crowd-monitoring report page (video and map side by side), its data, and
frames with the tracks drawn on them.
"""

from crowdtrack._lazy import exports

_PUBLIC = {
    "write_report": "crowdtrack.viz.report", "ReportConfig": "crowdtrack.viz.report",
    "ensure_h264": "crowdtrack.viz.report", "raster_layer": "crowdtrack.viz.report",
    "report_data": "crowdtrack.viz.report_data", "annotate": "crowdtrack.viz.annotate",
}
__all__ = sorted(_PUBLIC)
__getattr__, __dir__ = exports(__name__, _PUBLIC)
