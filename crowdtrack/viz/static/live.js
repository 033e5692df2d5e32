/* crowdtrack live page: the server's event stream drawn as it comes.
 *
 * The first event is the whole state (with the chart's history and the latest frame image); each
 * later one is the state after one more frame. Drawing an update moves the markers that exist,
 * adds the new and removes the gone, so it costs in proportion to the people in view.
 * Positions: people as [lon, lat] from the server (geo-referenced there with the frame's telemetry
 * pose), and x, y in the frame's pixels for the picture.
 */
(function () {
  "use strict";

  const CONFIG = JSON.parse(document.getElementById("live-config").textContent);
  const TOKEN = CONFIG.token;
  // persons/m2 class limits, as the report's density legend; crowd-safety guidance acts from about 4-5
  const DENSITY_LIMITS = [0.25, 0.5, 1, 2, 3.5, 5];
  const DENSITY_COLOURS = ["#fff7bc", "#fee391", "#fec44f", "#fe9929", "#ec7014", "#cc4c02", "#800026"];
  const LINE_COLOUR = "#d95f02";
  const CHART_S = 60;

  const live = {
    frame: 0, connected: false, updates: 0, images: 0, beeps: 0, latencies: [], alerts: [], log: [], state: null,
    markerLatLngs: function () { return markerList().map(function (m) { return [m.getLatLng().lat, m.getLatLng().lng]; }); },
    markerIds: function () { return markerList().map(function (m) { return m.options.personId; }); },
    markerCount: function () { return markers.size; },
  };
  window.__live = live;

  function trackColour(id) {  // as the report: a track's colour from a hash of its id
    const hue = Math.floor((Math.imul(id | 0, 2654435761) >>> 0) / 4294967296 * 360);
    return "hsl(" + hue + ", 80%, 42%)";
  }

  function densityColour(d) {
    let k = 0;
    while (k < DENSITY_LIMITS.length && d >= DENSITY_LIMITS[k]) k++;
    return DENSITY_COLOURS[k];
  }

  function densityText(d) {  // two decimals where they matter, two significant digits below 0.1
    return d >= 0.1 || d === 0 ? d.toFixed(2) : d.toPrecision(2);
  }

  function withToken(path) {
    return TOKEN ? path + (path.indexOf("?") < 0 ? "?" : "&") + "token=" + encodeURIComponent(TOKEN) : path;
  }

  /* ---------- the map ---------- */

  const map = L.map("map", { zoomControl: true, attributionControl: false, preferCanvas: false });
  map.createPane("zones").style.zIndex = 390;
  const markers = new Map();
  let drone = null, footprint = null, fitted = false;
  const zoneLayers = new Map(), lineLayers = new Map();
  map.setView([0, 0], 2);

  function markerList() {
    return Array.from(markers.values()).sort(function (a, b) { return a.options.personId - b.options.personId; });
  }

  function drawMap(state) {
    const seen = new Set();
    for (const p of state.people) {
      if (p.lat === undefined) continue;
      seen.add(p.id);
      let m = markers.get(p.id);
      if (!m) {
        m = L.circleMarker([p.lat, p.lon], { radius: 4, weight: 1, color: "#fff", fillColor: trackColour(p.id),
          fillOpacity: 0.95, className: "ct-person", personId: p.id });
        m.addTo(map);
        markers.set(p.id, m);
      } else {
        m.setLatLng([p.lat, p.lon]);
      }
    }
    for (const [id, m] of markers) if (!seen.has(id)) { m.remove(); markers.delete(id); }
    if (state.drone) {
      const ll = [state.drone.lat, state.drone.lon];
      const ring = state.drone.footprint.map(function (q) { return [q[1], q[0]]; });
      if (!drone) {
        footprint = L.polygon(ring, { color: "#3366cc", weight: 1, fillOpacity: 0.05, interactive: false }).addTo(map);
        drone = L.circleMarker(ll, { radius: 6, color: "#111", weight: 2, fillColor: "#ffd400", fillOpacity: 1,
          className: "ct-drone" }).addTo(map);
      } else {
        drone.setLatLng(ll);
        footprint.setLatLngs(ring);
      }
      if (!fitted) { map.fitBounds(footprint.getBounds(), { padding: [10, 10] }); fitted = true; }
    }
    for (const z of state.zones) {
      let layer = zoneLayers.get(z.name);
      if (!layer) {
        layer = L.polygon(z.ring.map(function (q) { return [q[1], q[0]]; }),
          { pane: "zones", color: "#6a3d9a", weight: 2, fillOpacity: 0.35 }).addTo(map);
        layer.bindTooltip("", { permanent: true, direction: "center", className: "map-label" });
        zoneLayers.set(z.name, layer);
      }
      const d = z.density_per_m2;
      layer.setStyle({ fillColor: d === null ? "#999" : densityColour(d) });
      layer.setTooltipContent(z.name + ": " + (z.occupancy === null ? "?" : z.occupancy) +
        (d === null ? "" : " (" + densityText(d) + "/m\u00b2)"));
    }
    for (const ln of state.lines) {
      let layer = lineLayers.get(ln.name);
      if (!layer) {
        layer = L.polyline(ln.coords.map(function (q) { return [q[1], q[0]]; }), { color: LINE_COLOUR, weight: 3 }).addTo(map);
        layer.bindTooltip("", { permanent: true, className: "map-label" });
        lineLayers.set(ln.name, layer);
      }
      layer.setTooltipContent(ln.name + ": in " + ln.in + " / out " + ln.out);
    }
  }

  /* ---------- the frame ---------- */

  const canvas = document.getElementById("frame");
  const ctx = canvas.getContext("2d");
  const picture = new Image();
  let pictureFrame = 0, lastPeople = [], lastSize = null;
  picture.onload = function () { drawFrame(); };

  function drawFrame() {
    const size = lastSize || [picture.naturalWidth || 320, picture.naturalHeight || 180];
    if (canvas.width !== size[0] || canvas.height !== size[1]) { canvas.width = size[0]; canvas.height = size[1]; }
    if (picture.complete && picture.naturalWidth) ctx.drawImage(picture, 0, 0, size[0], size[1]);
    else { ctx.fillStyle = "#111"; ctx.fillRect(0, 0, size[0], size[1]); }
    const r = Math.max(3, size[0] / 240);
    for (const p of lastPeople) {
      ctx.beginPath();
      ctx.arc(p.x, p.y, r, 0, 2 * Math.PI);
      ctx.lineWidth = Math.max(1, r / 2);
      ctx.strokeStyle = trackColour(p.id);
      ctx.stroke();
    }
  }

  /* ---------- chart, tables, alerts ---------- */

  let history = [];
  const chart = document.getElementById("count-chart");

  function drawChart(fps) {
    const w = chart.clientWidth || 400, h = chart.clientHeight || 150;
    if (chart.width !== w) chart.width = w;
    if (chart.height !== h) chart.height = h;
    const c = chart.getContext("2d");
    c.clearRect(0, 0, w, h);
    if (!history.length) return;
    const last = history[history.length - 1][0], first = last - CHART_S * fps;
    const shown = history.filter(function (q) { return q[0] >= first; });
    const top = Math.max(5, Math.max.apply(null, shown.map(function (q) { return q[1]; })) * 1.15);
    c.strokeStyle = "#2b6cb0";
    c.lineWidth = 1.5;
    c.beginPath();
    shown.forEach(function (q, i) {
      const x = (q[0] - first) / (CHART_S * fps) * w, y = h - 4 - q[1] / top * (h - 14);
      if (i === 0) c.moveTo(x, y); else c.lineTo(x, y);
    });
    c.stroke();
    c.fillStyle = "#555";
    c.font = "11px system-ui, sans-serif";
    c.fillText(String(Math.round(top)), 2, 10);
  }

  function fillTable(id, rows) {
    const table = document.getElementById(id), body = table.querySelector("tbody");
    table.hidden = rows.length === 0;
    body.replaceChildren.apply(body, rows.map(function (cells) {
      const tr = document.createElement("tr");
      for (const v of cells) { const td = document.createElement("td"); td.textContent = v; tr.appendChild(td); }
      return tr;
    }));
  }

  function alertText(a) {
    const what = a.kind === "source" ? "source: " + (a.note || "no frames") :
      a.kind === "telemetry" ? "telemetry: " + (a.note || "missing") :
      a.kind + " " + a.name + ": " + a.metric + " " + a.value + " (threshold " + a.threshold + ")";
    return what + " \u00b7 frame " + a.frame;
  }

  const heard = new Set();
  let audio = null;

  function beep() {
    try {
      audio = audio || new (window.AudioContext || window.webkitAudioContext)();
      const osc = audio.createOscillator(), gain = audio.createGain();
      osc.frequency.value = 880;
      gain.gain.value = 0.15;
      osc.connect(gain).connect(audio.destination);
      osc.start();
      osc.stop(audio.currentTime + 0.25);
      live.beeps++;
    } catch (err) { /* no audio device: the banner still shows */ }
  }

  function drawAlerts(state) {
    live.alerts = state.alerts;
    live.log = state.recent_alerts;
    const banner = document.getElementById("alert-banner");
    banner.hidden = state.alerts.length === 0;
    banner.textContent = state.alerts.map(alertText).join("  |  ");
    const list = document.getElementById("alerts");
    list.replaceChildren.apply(list, state.alerts.map(function (a) {
      const li = document.createElement("li");
      li.textContent = alertText(a);
      return li;
    }));
    const log = document.getElementById("alert-log");
    log.replaceChildren.apply(log, state.recent_alerts.slice().reverse().map(function (a) {
      const li = document.createElement("li");
      li.className = a.state;
      li.textContent = a.time_utc.slice(11, 19) + " " + a.state + ": " + alertText(a);
      return li;
    }));
    for (const a of state.alerts) {
      const key = a.kind + ":" + a.name + ":" + a.metric + ":" + a.time_utc;
      if (!heard.has(key)) { heard.add(key); beep(); }
    }
  }

  /* ---------- one update ---------- */

  function update(state) {
    live.state = state;
    live.frame = state.frame;
    live.updates++;
    document.getElementById("now-count").textContent = state.in_view;
    document.getElementById("unique-count").textContent = state.unique;
    document.getElementById("clock").textContent = "frame " + state.frame + " \u00b7 " + state.time_s.toFixed(1) + " s" +
      (state.finished ? " \u00b7 flight ended" : "");
    const stalled = state.source === "stalled";
    document.getElementById("link-dot").className = "dot " + (stalled ? "bad" : "ok");
    document.getElementById("link-text").textContent = stalled ? "source stalled: no frames" :
      state.finished ? "finished" : "live";
    if (state.history) history = state.history.slice();
    else if (state.history_point && (!history.length || history[history.length - 1][0] < state.history_point[0])) {
      history.push(state.history_point);
      if (history.length > 3000) history.splice(0, history.length - 3000);
    }
    lastPeople = state.people;
    lastSize = state.size || lastSize;
    drawMap(state);
    fillTable("lines-table", state.lines.map(function (l) { return [l.name, l.in, l.out, l.flow_per_min.toFixed(1)]; }));
    fillTable("zones-table", state.zones.map(function (z) {
      return [z.name, z.occupancy === null ? "?" : z.occupancy,
        z.density_per_m2 === null ? "?" : densityText(z.density_per_m2), z.area_m2];
    }));
    drawAlerts(state);
    drawChart(state.fps || 25);
    if (state.image) showPicture(state.image);
    drawFrame();
    const processed = state.processed_ms;
    if (processed) {
      // drawn: the next animation frame has painted what this update changed
      requestAnimationFrame(function () {
        live.latencies.push(performance.timeOrigin + performance.now() - processed);
        if (live.latencies.length > 10000) live.latencies.shift();
      });
    }
  }

  function showPicture(image) {  // a newer frame's JPEG; the tracks are drawn over it by drawFrame
    if (image.frame === pictureFrame || !image.jpeg) return;
    pictureFrame = image.frame;
    picture.src = "data:image/jpeg;base64," + image.jpeg;
  }

  /* ---------- the stream ---------- */

  function connect() {
    const source = new EventSource(withToken("events"));
    source.onopen = function () { live.connected = true; };
    source.onmessage = function (ev) { update(JSON.parse(ev.data)); };
    source.addEventListener("image", function (ev) { showPicture(JSON.parse(ev.data)); live.images++; });
    source.onerror = function () {
      live.connected = false;
      document.getElementById("link-dot").className = "dot bad";
      document.getElementById("link-text").textContent = "connection lost, retrying";
    };
  }

  connect();
  window.__mapReady = true;
})();
