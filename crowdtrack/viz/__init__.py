"""The crowd-monitoring report page (video and map side by side) and the video it plays."""

from crowdtrack.viz.report import ReportConfig, ensure_h264, raster_layer, write_report

__all__ = ["ReportConfig", "ensure_h264", "raster_layer", "write_report"]
