/* crowdtrack report page: the video left, the map right, both driven by one frame number.
 *
 * Everything comes from the JSON embedded in the page, because fetch() of local files fails under
 * file://. The expensive work happens once at start (the points indexed by frame, the static layers
 * drawn); moving in time only moves, adds or removes layers that already exist, so a frame step
 * costs in proportion to the people in view, not to the length of the video.
 *
 * Frames are 1-based: frame k is shown at video time (k - 1) / fps.
 */
(function () {
  "use strict";

  const t0 = performance.now();
  const DATA = JSON.parse(document.getElementById("report-data").textContent);
  const parseMs = performance.now() - t0;
  const META = DATA.meta;
  const VIEW = DATA.view;
  const FPS = META.fps;
  const NUM_FRAMES = META.num_frames;

  const EARTH_RADIUS_M = 6378137;
  const GRID_STEPS_M = [5, 10, 25, 50, 100, 250, 500, 1000];
  const GRID_MAX_LINES = 15;   // across the data's extent, which picks the step
  const GRID_MAX_DRAWN = 200;  // across the view, beyond which the grid is left out
  // persons/m2 class limits of the density legend; crowd-safety guidance puts crush risk from about 5
  const DENSITY_LIMITS = [0.25, 0.5, 1, 2, 3.5, 5];
  const DENSITY_COLOURS = ["#fff7bc", "#fee391", "#fec44f", "#fe9929", "#ec7014", "#cc4c02", "#800026"];
  const LINE_COLOUR = "#d95f02";
  const ZONE_COLOUR = "#6a3d9a";
  // a seek lands a tenth of a frame past the frame's start, so float rounding never shows the frame before
  const SEEK_OFFSET_FRAMES = 0.1;

  /* ---------- geometry: local metres east/north of the origin <-> lat/lon ---------- */

  // A local tangent plane at the origin: metres per degree on the WGS84 ellipsoid, as Python computes
  // them (meta.metres_per_degree, from geo.georef.metres_per_degree); a sphere of the equator's
  // radius otherwise, which is 0.2-0.7 % off. Over the few kilometres a flight covers the plane's own
  // error stays below 0.1 %, and there is no projection library to ship.
  const M_PER_DEG = META.metres_per_degree ||
    [EARTH_RADIUS_M * Math.PI / 180 * Math.cos(META.origin.lat * Math.PI / 180), EARTH_RADIUS_M * Math.PI / 180];
  const M_PER_DEG_LON = M_PER_DEG[0];
  const M_PER_DEG_LAT = M_PER_DEG[1];

  function toMetres(lon, lat) {
    return [(lon - META.origin.lon) * M_PER_DEG_LON, (lat - META.origin.lat) * M_PER_DEG_LAT];
  }

  function toLatLng(east, north) {
    return [META.origin.lat + north / M_PER_DEG_LAT, META.origin.lon + east / M_PER_DEG_LON];
  }

  function ringLatLngs(ring) {
    return ring.map(function (p) { return [p[1], p[0]]; });
  }

  // Two short strokes at `tip` making an arrowhead for a shaft coming from `tail` (both in metres).
  function arrowHead(tail, tip, size) {
    const angle = Math.atan2(tip[1] - tail[1], tip[0] - tail[0]);
    const wings = [];
    for (const side of [1, -1]) {
      const a = angle + Math.PI - side * 0.45;
      wings.push([toLatLng(tip[0] + size * Math.cos(a), tip[1] + size * Math.sin(a)), toLatLng(tip[0], tip[1])]);
    }
    return wings;
  }

  function clampFrame(k) {
    k = Math.round(k);
    return Number.isFinite(k) ? Math.min(NUM_FRAMES, Math.max(1, k)) : 1;
  }

  // The frame on screen at a time: the last one that started by then (a frame's timestamp is its
  // start; the small allowance absorbs float error in timestamps that are exact frame starts)
  function frameOfTime(seconds) {
    return clampFrame(Math.floor(seconds * FPS + 1e-3) + 1);
  }

  function timeOfFrame(k) {
    return (k - 1) / FPS;
  }

  // The index of the last value <= k in an ascending array, or -1.
  function lastAtOrBefore(sorted, k) {
    let lo = 0, hi = sorted.length - 1, found = -1;
    while (lo <= hi) {
      const mid = (lo + hi) >> 1;
      if (sorted[mid] <= k) { found = mid; lo = mid + 1; } else { hi = mid - 1; }
    }
    return found;
  }

  function textElement(text, tag) {
    const el = document.createElement(tag || "span");
    el.textContent = text;
    return el;
  }

  /* ---------- the points, indexed once ---------- */

  // Offsets per frame (frame k's points are start[k] .. start[k + 1] - 1, the points being sorted by
  // frame then track), and for every point the same track's point before it, which trails follow.
  function indexPoints(points) {
    const count = points.frame.length;
    const start = new Int32Array(NUM_FRAMES + 2);
    for (let i = 0; i < count; i++) start[points.frame[i] + 1]++;
    for (let k = 1; k < start.length; k++) start[k] += start[k - 1];
    const previous = new Int32Array(count).fill(-1);
    const last = new Map();
    for (let i = 0; i < count; i++) {
      const j = last.get(points.track[i]);
      if (j !== undefined) previous[i] = j;
      last.set(points.track[i], i);
    }
    let busiest = 0;
    for (let k = 1; k <= NUM_FRAMES; k++) busiest = Math.max(busiest, start[k + 1] - start[k]);
    return { start: start, previous: previous, busiest: busiest };
  }

  // A track's colour from a hash of its id: the same in every frame and every report, and
  // neighbouring ids far apart in hue (Knuth's multiplicative hash steps by the golden ratio).
  function trackColour(id) {
    const hue = Math.floor((Math.imul(id | 0, 2654435761) >>> 0) / 4294967296 * 360);
    return "hsl(" + hue + ", 80%, 42%)";
  }

  /* ---------- extent and the metre grid ---------- */

  function extentMetres() {
    const box = { minLon: Infinity, maxLon: -Infinity, minLat: Infinity, maxLat: -Infinity };
    function add(lon, lat) {
      if (lon === null || lat === null) return;
      if (lon < box.minLon) box.minLon = lon;
      if (lon > box.maxLon) box.maxLon = lon;
      if (lat < box.minLat) box.minLat = lat;
      if (lat > box.maxLat) box.maxLat = lat;
    }
    const drone = DATA.drone, pts = DATA.points;
    for (let i = 0; i < (drone.lon || []).length; i++) add(drone.lon[i], drone.lat[i]);
    for (let i = 0; i < pts.lon.length; i++) add(pts.lon[i], pts.lat[i]);
    for (const ring of (DATA.footprints.rings || [])) for (const p of ring) add(p[0], p[1]);
    for (const zone of DATA.zones) for (const p of zone.ring) add(p[0], p[1]);
    for (const line of DATA.lines) for (const p of line.coords) add(p[0], p[1]);
    if (!Number.isFinite(box.minLon)) add(META.origin.lon, META.origin.lat);
    const sw = toMetres(box.minLon, box.minLat), ne = toMetres(box.maxLon, box.maxLat);
    // at least 20 m across, so a single point still gets a readable grid and zoom
    const padE = Math.max(0, 20 - (ne[0] - sw[0])) / 2, padN = Math.max(0, 20 - (ne[1] - sw[1])) / 2;
    return { minE: sw[0] - padE, maxE: ne[0] + padE, minN: sw[1] - padN, maxN: ne[1] + padN };
  }

  function gridStep(extent) {
    const span = Math.max(extent.maxE - extent.minE, extent.maxN - extent.minN);
    for (const step of GRID_STEPS_M) if (span / step <= GRID_MAX_LINES) return step;
    return GRID_STEPS_M[GRID_STEPS_M.length - 1];
  }

  // Grid lines as geo-referenced polylines (a CSS grid would stay put on screen while the map moves),
  // on multiples of the step from the origin. The step is fixed by the data's extent; the lines are
  // laid out again over the visible area after each pan or zoom, and left out when they would be
  // too dense to read.
  function gridLayer(map, step) {
    const layer = L.polyline([], { pane: "grid", color: "#c9c9bf", weight: 1, interactive: false });
    function layout() {
      const b = map.getBounds(), sw = toMetres(b.getWest(), b.getSouth()), ne = toMetres(b.getEast(), b.getNorth());
      const e0 = Math.floor(sw[0] / step), e1 = Math.ceil(ne[0] / step);
      const n0 = Math.floor(sw[1] / step), n1 = Math.ceil(ne[1] / step);
      const lines = [];
      if (e1 - e0 <= GRID_MAX_DRAWN && n1 - n0 <= GRID_MAX_DRAWN) {
        for (let i = e0; i <= e1; i++) lines.push([toLatLng(i * step, n0 * step), toLatLng(i * step, n1 * step)]);
        for (let j = n0; j <= n1; j++) lines.push([toLatLng(e0 * step, j * step), toLatLng(e1 * step, j * step)]);
      }
      layer.setLatLngs(lines);
    }
    map.on("moveend", layout);
    map.whenReady(layout);
    return layer;
  }

  /* ---------- map controls ---------- */

  const NorthArrow = L.Control.extend({
    options: { position: "topright" },
    onAdd: function () {
      const div = L.DomUtil.create("div", "north-arrow");
      div.title = "north is up";
      div.innerHTML = '<svg width="22" height="38" viewBox="0 0 22 38" aria-label="north">' +
        '<text x="11" y="11" text-anchor="middle" font-size="11" font-weight="bold" fill="#222">N</text>' +
        '<path d="M11 14 L18 36 L11 30 L4 36 Z" fill="#222"/></svg>';
      return div;
    },
  });

  const MapNote = L.Control.extend({
    options: { position: "bottomleft" },
    onAdd: function () {
      const div = textElement(this.options.text, "div");
      div.className = "map-note";
      return div;
    },
  });

  function densityColour(value) {
    let i = 0;
    while (i < DENSITY_LIMITS.length && value >= DENSITY_LIMITS[i]) i++;
    return DENSITY_COLOURS[i];
  }

  const DensityLegend = L.Control.extend({
    options: { position: "bottomright" },
    onAdd: function () {
      const div = L.DomUtil.create("div", "legend");
      div.appendChild(textElement("persons / m\u00b2", "b"));
      for (let i = DENSITY_LIMITS.length; i >= 0; i--) {
        const row = document.createElement("div");
        const swatch = document.createElement("i");
        swatch.style.background = DENSITY_COLOURS[i];
        const label = i === DENSITY_LIMITS.length ? "\u2265 " + DENSITY_LIMITS[i - 1] + " (crush risk)"
          : (i === 0 ? "< " : DENSITY_LIMITS[i - 1] + " \u2013 ") + DENSITY_LIMITS[i];
        row.appendChild(swatch);
        row.appendChild(textElement(label));
        div.appendChild(row);
      }
      div.appendChild(textElement("max " + this.options.max.toFixed(2), "div"));
      return div;
    },
  });

  /* ---------- layers that change with time ---------- */

  // People: one circle marker and one trail per track, made the first time the track appears and
  // from then on only moved, added or removed.
  function People(map, points, index, renderers) {
    this.map = map;
    this.points = points;
    this.index = index;
    this.renderers = renderers;
    this.trails = L.layerGroup().addTo(map);
    this.markers = L.layerGroup().addTo(map);
    this.byTrack = new Map();   // track id -> {marker, trail}
    this.visible = new Map();   // track id -> the generation it was last shown in
    this.generation = 0;
    this.trailFrames = Math.round(VIEW.trail_s * FPS);
  }

  People.prototype.entry = function (track) {
    let entry = this.byTrack.get(track);
    if (entry === undefined) {
      const colour = trackColour(track);
      entry = {
        marker: L.circleMarker([0, 0], {
          renderer: this.renderers.people, radius: 4.5, weight: 1, color: "#ffffff", fillColor: colour,
          fillOpacity: 0.95, className: "ct-person",
        }).bindTooltip("track " + track),
        trail: L.polyline([], {
          renderer: this.renderers.trails, color: colour, weight: 2, opacity: 0.6, interactive: false,
        }),
      };
      this.byTrack.set(track, entry);
    }
    return entry;
  };

  // The track's positions over the last trail_s seconds, newest first, following `previous`.
  People.prototype.trail = function (i, k) {
    const p = this.points, previous = this.index.previous, oldest = k - this.trailFrames;
    const latlngs = [];
    for (let j = i; j >= 0 && p.frame[j] >= oldest; j = previous[j]) latlngs.push([p.lat[j], p.lon[j]]);
    return latlngs;
  };

  People.prototype.show = function (k) {
    const p = this.points, start = this.index.start[k], end = this.index.start[k + 1];
    const withTrails = this.map.hasLayer(this.trails);
    const generation = ++this.generation;
    for (let i = start; i < end; i++) {
      const track = p.track[i], entry = this.entry(track);
      entry.marker.setLatLng([p.lat[i], p.lon[i]]);
      if (withTrails) entry.trail.setLatLngs(this.trail(i, k));
      if (!this.visible.has(track)) {
        this.markers.addLayer(entry.marker);
        this.trails.addLayer(entry.trail);
      }
      this.visible.set(track, generation);
    }
    for (const [track, shownIn] of this.visible) {
      if (shownIn === generation) continue;
      const entry = this.byTrack.get(track);
      this.markers.removeLayer(entry.marker);
      this.trails.removeLayer(entry.trail);
      this.visible.delete(track);
    }
  };

  People.prototype.latLngs = function () {
    const tracks = Array.from(this.visible.keys()).sort(function (a, b) { return a - b; });
    return tracks.map(function (t) {
      const ll = this.byTrack.get(t).marker.getLatLng();
      return [ll.lat, ll.lng];
    }, this);
  };

  // The footprint of the latest frame at or before k that has one (they come every few frames).
  function Footprint(layer) {
    this.layer = layer;
    this.shown = -2;
    this.cache = new Map();
  }

  Footprint.prototype.show = function (k) {
    const fp = DATA.footprints, i = lastAtOrBefore(fp.frames || [], k);
    if (i === this.shown) return;
    this.shown = i;
    if (i < 0) { this.layer.setLatLngs([]); return; }
    if (!this.cache.has(i)) this.cache.set(i, ringLatLngs(fp.rings[i]));
    this.layer.setLatLngs(this.cache.get(i));
  };

  // The drone's position at frame k with a tick pointing along its heading.
  function Drone(position, heading, tickM) {
    this.position = position;
    this.heading = heading;
    this.tickM = tickM;
  }

  Drone.prototype.show = function (k) {
    const d = DATA.drone, i = k - 1;
    if (!d.lon || i >= d.lon.length || d.lon[i] === null || d.lat[i] === null) return;
    this.position.setLatLng([d.lat[i], d.lon[i]]);
    const h = d.heading_deg && d.heading_deg[i];
    if (h === null || h === undefined) { this.heading.setLatLngs([]); return; }
    const here = toMetres(d.lon[i], d.lat[i]), rad = h * Math.PI / 180;
    const tip = [here[0] + this.tickM * Math.sin(rad), here[1] + this.tickM * Math.cos(rad)];
    this.heading.setLatLngs([[d.lat[i], d.lon[i]], toLatLng(tip[0], tip[1])]);
  };

  /* ---------- static layers ---------- */

  function dronePathLayer() {
    const d = DATA.drone, latlngs = [];
    for (let i = 0; i < (d.lon || []).length; i++) {
      if (d.lon[i] !== null && d.lat[i] !== null) latlngs.push([d.lat[i], d.lon[i]]);
    }
    return L.polyline(latlngs, { color: "#000000", weight: 2, opacity: 0.85, interactive: false });
  }

  function densityLayer(density, renderer) {
    const group = L.featureGroup();
    for (const cell of density.cells) {
      const value = cell.persons_per_m2 || 0;
      L.polygon(ringLatLngs(cell.ring), {
        pane: "density", renderer: renderer, stroke: false, fillColor: densityColour(value),
        fillOpacity: value > 0 ? 0.6 : 0.15,
        text: value.toFixed(2) + " persons/m\u00b2, observed " + (cell.observed_s || 0).toFixed(1) + " s",
      }).addTo(group);
    }
    group.bindTooltip(function (layer) { return textElement(layer.options.text); }, { sticky: true });
    return group;
  }

  function flowLayer(flow) {
    const lines = [];
    for (const f of flow) {
      const a = toMetres(f.from[0], f.from[1]), b = toMetres(f.to[0], f.to[1]);
      const length = Math.hypot(b[0] - a[0], b[1] - a[1]);
      if (!(length > 0)) continue;
      lines.push([[f.from[1], f.from[0]], [f.to[1], f.to[0]]]);
      for (const wing of arrowHead(a, b, 0.35 * length)) lines.push(wing);
    }
    return L.polyline(lines, { color: "#1f4e9c", weight: 1.5, opacity: 0.9, interactive: false });
  }

  // A counting line, and an arrow from its middle into its "in" side: the left of the line drawn
  // from its first point to its second, on a north-up map.
  function countingLinesLayer(lines) {
    const group = L.layerGroup();
    for (const line of lines) {
      const a = toMetres(line.coords[0][0], line.coords[0][1]), b = toMetres(line.coords[1][0], line.coords[1][1]);
      const length = Math.hypot(b[0] - a[0], b[1] - a[1]) || 1;
      const left = [-(b[1] - a[1]) / length, (b[0] - a[0]) / length];
      const mid = [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2], arrow = 0.2 * length;
      const tip = [mid[0] + arrow * left[0], mid[1] + arrow * left[1]];
      L.polyline(ringLatLngs(line.coords), { color: LINE_COLOUR, weight: 4 }).addTo(group);
      // the name at the line's end, where it hides neither the arrow nor what crosses the middle
      L.tooltip({ permanent: true, direction: "top", className: "map-label" })
        .setLatLng([line.coords[1][1], line.coords[1][0]]).setContent(textElement(line.name)).addTo(group);
      const arrowLines = [[toLatLng(mid[0], mid[1]), toLatLng(tip[0], tip[1])]].concat(arrowHead(mid, tip, arrow * 0.4));
      L.polyline(arrowLines, { color: LINE_COLOUR, weight: 2, interactive: false }).addTo(group);
    }
    return group;
  }

  function zonesLayer(zones) {
    const group = L.layerGroup();
    for (const zone of zones) {
      L.polygon(ringLatLngs(zone.ring), { color: ZONE_COLOUR, weight: 2, dashArray: "6 4", fillOpacity: 0.06 })
        .bindTooltip(textElement(zone.name), { permanent: true, direction: "center", className: "map-label" })
        .addTo(group);
    }
    return group;
  }

  /* ---------- charts on plain canvases ---------- */

  // Ticks from 0 at a step of 1, 2 or 5 times a power of ten, about three of them up to max.
  function niceTicks(max) {
    const rough = max / 3, power = Math.pow(10, Math.floor(Math.log10(rough)));
    const step = [1, 2, 5, 10].map(function (m) { return m * power; }).find(function (s) { return s >= rough; });
    const ticks = [];
    for (let v = 0; v <= max + 1e-9; v += step) ticks.push(v);
    return ticks;
  }

  // The largest finite value, at least 1 (a loop: spreading a long series into Math.max overflows the stack).
  function largest(values) {
    let max = 1;
    for (const v of values) if (Number.isFinite(v) && v > max) max = v;
    return max;
  }

  // The chart is drawn once into an offscreen canvas; marking a frame copies it and draws one line,
  // which costs the same however long the video is.
  function LineChart(canvas, values) {
    this.canvas = canvas;
    this.values = values;
    this.max = largest(values);
    this.base = document.createElement("canvas");
    this.frame = 1;
    this.resize();
  }

  LineChart.prototype.box = function () {
    const r = window.devicePixelRatio || 1;
    return { left: 34 * r, right: this.canvas.width - 8 * r, top: 8 * r, bottom: this.canvas.height - 18 * r, r: r };
  };

  LineChart.prototype.x = function (k) {
    const b = this.box();
    return b.left + (b.right - b.left) * (NUM_FRAMES > 1 ? (k - 1) / (NUM_FRAMES - 1) : 0);
  };

  LineChart.prototype.resize = function () {
    const r = window.devicePixelRatio || 1;
    this.canvas.width = this.base.width = Math.max(1, Math.round(this.canvas.clientWidth * r));
    this.canvas.height = this.base.height = Math.max(1, Math.round(this.canvas.clientHeight * r));
    this.drawBase();
    this.mark(this.frame);
  };

  LineChart.prototype.drawBase = function () {
    const g = this.base.getContext("2d"), b = this.box(), max = this.max;
    g.clearRect(0, 0, this.base.width, this.base.height);
    g.font = 11 * b.r + "px sans-serif";
    g.fillStyle = "#666";
    g.strokeStyle = "#ddd";
    g.lineWidth = b.r;
    for (const v of niceTicks(max)) {
      const y = b.bottom - (b.bottom - b.top) * v / max;
      g.beginPath(); g.moveTo(b.left, y); g.lineTo(b.right, y); g.stroke();
      g.fillText(String(+v.toPrecision(6)), 2 * b.r, y + 4 * b.r);
    }
    g.fillText("0 s", b.left, this.base.height - 4 * b.r);
    const end = timeOfFrame(NUM_FRAMES).toFixed(1) + " s";
    g.fillText(end, b.right - g.measureText(end).width, this.base.height - 4 * b.r);
    g.strokeStyle = "#2c7fb8";
    g.lineWidth = 1.5 * b.r;
    g.beginPath();
    let drawing = false;
    for (let k = 1; k <= this.values.length; k++) {
      const v = this.values[k - 1];
      if (!Number.isFinite(v)) { drawing = false; continue; }
      const y = b.bottom - (b.bottom - b.top) * v / max;
      if (drawing) g.lineTo(this.x(k), y); else g.moveTo(this.x(k), y);
      drawing = true;
    }
    g.stroke();
  };

  LineChart.prototype.mark = function (k) {
    this.frame = k;
    const g = this.canvas.getContext("2d"), b = this.box(), x = this.x(k);
    g.clearRect(0, 0, this.canvas.width, this.canvas.height);
    g.drawImage(this.base, 0, 0);
    g.strokeStyle = "#d7301f";
    g.lineWidth = 1.5 * b.r;
    g.beginPath(); g.moveTo(x, b.top); g.lineTo(x, b.bottom); g.stroke();
  };

  LineChart.prototype.frameAt = function (clientX) {
    const rect = this.canvas.getBoundingClientRect(), b = this.box();
    const x = (clientX - rect.left) * b.r;
    return clampFrame(1 + (x - b.left) / (b.right - b.left) * (NUM_FRAMES - 1));
  };

  function drawHistogram(canvas, hist) {
    const r = window.devicePixelRatio || 1;
    canvas.width = Math.max(1, Math.round(canvas.clientWidth * r));
    canvas.height = Math.max(1, Math.round(canvas.clientHeight * r));
    const g = canvas.getContext("2d"), max = largest(hist.counts);
    const left = 8 * r, right = canvas.width - 8 * r, top = 6 * r, bottom = canvas.height - 18 * r;
    const lo = hist.edges[0], hi = hist.edges[hist.edges.length - 1], scale = (right - left) / ((hi - lo) || 1);
    g.fillStyle = "#74a9cf";
    hist.counts.forEach(function (c, i) {
      const x0 = left + (hist.edges[i] - lo) * scale, x1 = left + (hist.edges[i + 1] - lo) * scale;
      const h = (bottom - top) * c / max;
      g.fillRect(x0, bottom - h, Math.max(1, x1 - x0 - r), h);
    });
    g.fillStyle = "#666";
    g.font = 11 * r + "px sans-serif";
    g.fillText(lo.toFixed(1), left, canvas.height - 4 * r);
    const end = hi.toFixed(1);
    g.fillText(end, right - g.measureText(end).width, canvas.height - 4 * r);
  }

  /* ---------- tables ---------- */

  function fillRow(table, cells) {
    const row = document.createElement("tr");
    for (const text of cells) row.appendChild(textElement(String(text), "td"));
    table.tBodies[0].appendChild(row);
    return row;
  }

  function linesTable(lines) {
    const table = document.getElementById("lines-table");
    if (!lines.length) return;
    table.hidden = false;
    for (const l of lines) {
      fillRow(table, [l.name, l.in, l.out, l.in - l.out, Math.round(100 * (l.observed_fraction || 0)) + " %"]);
    }
  }

  // Zones' fixed numbers, and a cell per zone showing its occupancy at the current frame.
  function zonesTable(zones) {
    const table = document.getElementById("zones-table"), nowCells = [];
    if (zones.length) table.hidden = false;
    for (const z of zones) {
      const row = fillRow(table, [z.name, z.unique_visitors, (z.mean_dwell_s || 0).toFixed(1) + " s", ""]);
      nowCells.push(row.lastChild);
    }
    return function (k) {
      zones.forEach(function (z, i) {
        const v = (z.occupancy || [])[k - 1];
        nowCells[i].textContent = v === null || v === undefined ? "\u2013" : String(v);
      });
    };
  }

  /* ---------- the page ---------- */

  function formatClock(k) {
    const seconds = timeOfFrame(k);
    let text = "frame " + k + " / " + NUM_FRAMES + " \u00b7 " + seconds.toFixed(2) + " s";
    if (META.start_utc) {
      const when = new Date(Date.parse(META.start_utc) + seconds * 1000);
      if (!Number.isNaN(when.getTime())) text += " \u00b7 " + when.toISOString().slice(11, 19) + " UTC";
    }
    return text;
  }

  function showWarning() {
    if (!META.assumed.length) return;
    const el = document.getElementById("warning");
    el.textContent = "Assumed, not measured: " + META.assumed.join(", ") +
      ". Map positions depend on these guesses.";
    el.hidden = false;
  }

  function makeRenderers(busiest) {
    // canvas draws thousands of markers in one element; SVG keeps a DOM node each, which tests can count
    const canvas = busiest > VIEW.canvas_above;
    function make(pane) { return canvas ? L.canvas({ pane: pane, padding: 0.3 }) : L.svg({ pane: pane }); }
    return { people: make("people"), trails: make("trails"), kind: canvas ? "canvas" : "svg" };
  }

  function buildMap(extent, index) {
    const map = L.map("map", { zoomSnap: 0.25, maxZoom: 24, zoomControl: true });
    const panes = { grid: 250, density: 350, trails: 440, people: 450 };
    for (const name in panes) map.createPane(name).style.zIndex = panes[name];
    const renderers = makeRenderers(index.busiest);
    const step = gridStep(extent);
    map.fitBounds([toLatLng(extent.minE, extent.minN), toLatLng(extent.maxE, extent.maxN)], { padding: [12, 12] });
    const overlays = {};
    if (META.tile_url) {
      // the attribution is shown as text: it comes from the data, and the page writes no markup from data
      const attribution = (META.tile_attribution || "").replace(/[&<>"]/g, function (c) { return "&#" + c.charCodeAt(0) + ";"; });
      overlays["map tiles"] = L.tileLayer(META.tile_url, { maxZoom: 24, maxNativeZoom: 19, attribution: attribution }).addTo(map);
    }
    if (META.raster) {
      // a local picture of the ground (an orthophoto or a map export), embedded as a data: URL so it
      // needs no request; drawn in the tile pane, under the grid, density and people
      overlays["background image"] = L.imageOverlay(META.raster.image, META.raster.bounds, {
        pane: "tilePane", opacity: 0.9, interactive: false, className: "ct-raster",
      }).addTo(map);
    }
    overlays["metre grid (" + step + " m)"] = gridLayer(map, step).addTo(map);
    if (DATA.density && DATA.density.cells.length) {
      const renderer = DATA.density.cells.length > VIEW.canvas_above ? L.canvas({ pane: "density" }) : L.svg({ pane: "density" });
      overlays["density"] = densityLayer(DATA.density, renderer).addTo(map);
      const legend = new DensityLegend({ max: DATA.density.max || 0 }).addTo(map);
      map.on("overlayadd overlayremove", function (e) {
        if (e.layer === overlays["density"]) { if (e.type === "overlayadd") legend.addTo(map); else legend.remove(); }
      });
    }
    const footprint = L.polygon([], { color: "#666", weight: 1.5, fillColor: "#888", fillOpacity: 0.12, interactive: false });
    overlays["camera footprint"] = footprint.addTo(map);
    const path = dronePathLayer();
    const droneGroup = L.layerGroup([path]).addTo(map);
    const dronePosition = L.circleMarker([META.origin.lat, META.origin.lon], {
      radius: 6, color: "#ffffff", weight: 2, fillColor: "#000000", fillOpacity: 1, className: "ct-drone",
    }).bindTooltip("drone").addTo(droneGroup);
    const heading = L.polyline([], { color: "#000000", weight: 3, interactive: false }).addTo(droneGroup);
    overlays["drone path"] = droneGroup;
    if (DATA.flow && DATA.flow.length) overlays["flow"] = flowLayer(DATA.flow).addTo(map);
    if (DATA.zones.length) overlays["zones"] = zonesLayer(DATA.zones).addTo(map);
    if (DATA.lines.length) overlays["counting lines"] = countingLinesLayer(DATA.lines).addTo(map);
    const people = new People(map, DATA.points, index, renderers);
    overlays["people"] = people.markers;
    overlays["trails (" + VIEW.trail_s + " s)"] = people.trails;
    new NorthArrow().addTo(map);
    // collapsed behind a text toggle (report.css): Leaflet's layers.png icon is not shipped
    L.control.layers(null, overlays, { collapsed: true, position: "topright" }).addTo(map);
    L.control.scale({ metric: true, imperial: false, position: "bottomleft" }).addTo(map);
    new MapNote({ text: "grid " + step + " m \u00b7 people drawn as " + renderers.kind }).addTo(map);
    return {
      map: map, people: people, renderers: renderers, footprint: new Footprint(footprint),
      drone: new Drone(dronePosition, heading, 1.5 * step),
    };
  }

  /* ---------- time: the video, the slider and the play button ---------- */

  function start() {
    const t1 = performance.now();
    const index = indexPoints(DATA.points);
    const indexMs = performance.now() - t1;
    const extent = extentMetres();
    const view = buildMap(extent, index);
    const slider = document.getElementById("slider");
    const playButton = document.getElementById("play");
    const video = document.getElementById("video");
    const clock = document.getElementById("clock");
    const nowCount = document.getElementById("now-count");
    const counts = (DATA.counts && DATA.counts.per_frame) || [];
    const chart = new LineChart(document.getElementById("count-chart"), counts);
    const showZones = zonesTable(DATA.zones);
    const state = { frame: 0, ready: false, hasVideo: Boolean(META.video), playing: false };

    slider.max = String(NUM_FRAMES);
    document.getElementById("unique-count").textContent = META.unique_count === null ? "\u2013" : String(META.unique_count);
    showWarning();
    linesTable(DATA.lines);
    if (DATA.speed_hist && DATA.speed_hist.counts.length) {
      document.getElementById("speed-figure").hidden = false;
      drawHistogram(document.getElementById("speed-chart"), DATA.speed_hist);
    }

    // Draws frame k everywhere but in the video (which either drove this or is seeked separately).
    function showFrame(k, force) {
      k = clampFrame(k);
      if (k === state.frame && !force) return;
      state.frame = k;
      view.people.show(k);
      view.footprint.show(k);
      view.drone.show(k);
      showZones(k);
      chart.mark(k);
      slider.value = String(k);
      clock.textContent = formatClock(k);
      const c = counts[k - 1];
      nowCount.textContent = c === null || c === undefined ? "\u2013" : String(c);
    }

    // Shows k at once and moves the video there too; the video's next frame callback then agrees.
    function seek(k) {
      k = clampFrame(k);
      showFrame(k);
      if (state.hasVideo) video.currentTime = timeOfFrame(k) + SEEK_OFFSET_FRAMES / FPS;
    }

    // A server without HTTP range requests (python -m http.server is one) leaves the video unseekable;
    // the file is then fetched whole into a blob, which seeks. Under file:// every video seeks.
    function makeSeekable() {
      const s = video.seekable;
      const seeks = s.length > 0 && s.end(s.length - 1) >= video.duration - 0.5 / FPS;
      if (seeks || !/^https?:$/.test(location.protocol)) return;
      fetch(video.currentSrc)
        .then(function (response) { return response.ok ? response.blob() : Promise.reject(new Error(response.statusText)); })
        .then(function (blob) {
          // back to the frame the map shows: a seek asked for while the file was unseekable was lost
          video.src = URL.createObjectURL(blob);
          video.currentTime = timeOfFrame(state.frame) + SEEK_OFFSET_FRAMES / FPS;
        })
        .catch(function (err) { console.warn("the video stays unseekable:", err); });
    }

    function followVideo() {
      video.addEventListener("loadedmetadata", makeSeekable, { once: true });
      video.src = META.video;
      const onVideoTime = function () { showFrame(frameOfTime(video.currentTime)); };
      if ("requestVideoFrameCallback" in HTMLVideoElement.prototype) {
        // the timestamp of the frame actually presented, not the clock's time, so map and image agree
        const onFrame = function (now, metadata) {
          // a paused video's own time is the truth: a callback for a frame shown before a seek
          // finished would otherwise put the map back on the old frame, with nothing to correct it
          showFrame(frameOfTime(video.paused ? video.currentTime : metadata.mediaTime));
          video.requestVideoFrameCallback(onFrame);
        };
        video.requestVideoFrameCallback(onFrame);
      } else {
        video.addEventListener("timeupdate", onVideoTime);
      }
      video.addEventListener("seeked", onVideoTime);
      video.addEventListener("play", function () { playButton.innerHTML = "&#10074;&#10074;"; });
      video.addEventListener("pause", function () { playButton.innerHTML = "&#9654;"; });
      video.addEventListener("error", function () {
        // the map keeps working on its own clock when the browser cannot play the file
        state.hasVideo = false;
        const note = document.getElementById("video-error");
        note.textContent = "The video could not be played here (" + META.video + "); the map plays without it.";
        note.hidden = false;
      });
    }

    // Without a video the map plays on its own clock, at the video's frame rate.
    function playAlone() {
      const startTime = performance.now(), startFrame = state.frame >= NUM_FRAMES ? 1 : state.frame;
      state.playing = true;
      playButton.innerHTML = "&#10074;&#10074;";
      const tick = function (now) {
        if (!state.playing) return;
        const k = startFrame + Math.floor((now - startTime) / 1000 * FPS);
        showFrame(k);
        if (k >= NUM_FRAMES) { stopAlone(); return; }
        requestAnimationFrame(tick);
      };
      requestAnimationFrame(tick);
    }

    function stopAlone() {
      state.playing = false;
      playButton.innerHTML = "&#9654;";
    }

    playButton.addEventListener("click", function () {
      if (state.hasVideo) { if (video.paused) video.play(); else video.pause(); }
      else if (state.playing) stopAlone();
      else playAlone();
    });
    slider.addEventListener("input", function () { seek(Number(slider.value)); });
    chart.canvas.addEventListener("click", function (e) { seek(chart.frameAt(e.clientX)); });
    window.addEventListener("resize", function () { chart.resize(); });
    view.map.on("overlayadd", function () { showFrame(state.frame, true); });

    if (state.hasVideo) followVideo(); else document.getElementById("views").classList.add("no-video");
    view.map.invalidateSize();
    chart.resize();
    showFrame(1);

    state.ready = true;
    window.__report = {
      get ready() { return state.ready; },
      get frame() { return state.frame; },
      setFrame: seek,
      markerCount: function () { return view.people.visible.size; },
      markerLatLngs: function () { return view.people.latLngs(); },
      renderer: view.renderers.kind,
      timing: { parse_ms: parseMs, index_ms: indexMs, ready_ms: performance.now() },
    };
    window.__mapReady = true;
  }

  start();
})();
