"""The live page's HTML: the report's look (its style sheet, Leaflet) with a script fed by the server.

Like the report, the page carries everything inline (Leaflet 1.9.4 from ``static/leaflet``, the
report's and the live page's style, the script), so it works where the control room has no
internet; it loads nothing but its own ``/events`` stream. The token the page was opened with is
put into it, so its event stream carries it too.
"""

from __future__ import annotations

import html
import json
import string

from crowdtrack.viz.report import STATIC, _inline_script


def render_live_page(title: str, token: str | None, density_limits: tuple[float, ...] = ()) -> str:
    """The page's HTML.

    >>> page = render_live_page("a < b", "s3cret-token")
    >>> "<title>a &lt; b</title>" in page, '"s3cret-token"' in page, page.count("</script>")
    (True, True, 3)
    """
    template = string.Template((STATIC / "live.html").read_text(encoding="utf-8"))
    config = {"token": token, "density_limits": list(density_limits)}
    return template.substitute(
        title=html.escape(title),
        leaflet_css=(STATIC / "leaflet" / "leaflet.css").read_text(encoding="utf-8"),
        report_css=(STATIC / "report.css").read_text(encoding="utf-8"),
        live_css=(STATIC / "live.css").read_text(encoding="utf-8"),
        leaflet_js=_inline_script(STATIC / "leaflet" / "leaflet.js"),
        live_js=_inline_script(STATIC / "live.js"),
        config=json.dumps(config).replace("<", "\\u003c"),
    )
