// The live map of an HL-APF mission (gcs/web). Plain JavaScript, no build step.
//
// The server sends the mission once, then updates: every step recorded since
// the last update (the light record), the heat layer and sub-areas of the
// newest one, the status, the live vehicle list and, at the end, the summary.
// The page keeps every step, so the slider can show any of them; the heavy
// part of an older step is fetched from /api/step/K when it is shown.
//
// window.hlapf is a hook for tests and scripts: what is drawn now, seek, play.
"use strict";

(() => {
  const PALETTE = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
    "#17becf", "#bcbd22", "#7f7f7f", "#393b79", "#e6550d", "#31a354", "#843c39",
    "#7b4173", "#3182bd", "#fd8d3c", "#74c476", "#ad494a", "#a55194",
  ];
  const HEAVY_KEEP = 400; // heavy parts kept in memory (the newest ones)
  const LABELLED = 8; // sub-areas whose priority is written on the map
  const CHART_PERIOD_MS = 500; // the curves are redrawn at most this often
  const MARGIN = { left: 44, right: 10, top: 10, bottom: 34 };

  const S = {
    mission: null,
    partition: null,
    records: [],
    heavy: new Map(),
    fetching: new Set(),
    status: "connecting",
    reason: null,
    fleet: null,
    summary: null,
    shown: -1,
    follow: true,
    playing: false,
    updates: 0,
    statuses: [],
    renders: 0,
    renderMs: 0,
    connections: 0,
    missionKey: "",
    threatKnown: new Map(),
    detections: [],
    drawn: { step: -1, uavs: 0, alive: 0, heavyStep: -1, tracks: 0 },
    token: new URLSearchParams(location.hash.slice(1)).get("token"),
    layerCache: { step: -1, canvas: null },
    dirty: false,
    socket: null,
    timer: null,
  };

  const $ = (id) => document.getElementById(id);
  const canvas = $("map");
  const ctx = canvas.getContext("2d");

  // --- geometry -------------------------------------------------------------------

  function plotBox() {
    const a = S.mission.area;
    const w = canvas.width - MARGIN.left - MARGIN.right;
    const h = canvas.height - MARGIN.top - MARGIN.bottom;
    const scale = Math.min(w / a.size_km_x, h / a.size_km_y);
    return {
      x0: MARGIN.left,
      y0: MARGIN.top,
      w: a.size_km_x * scale,
      h: a.size_km_y * scale,
      scale,
    };
  }

  function toPx(box, xKm, yKm) {
    const a = S.mission.area;
    return [box.x0 + xKm * box.scale, box.y0 + (a.size_km_y - yKm) * box.scale];
  }

  function toKm(box, px, py) {
    const a = S.mission.area;
    return [(px - box.x0) / box.scale, a.size_km_y - (py - box.y0) / box.scale];
  }

  function bracket(values, v) {
    let i = 0;
    while (i < values.length - 2 && values[i + 1] <= v) i++;
    const t = (v - values[i]) / (values[i + 1] - values[i]);
    return [i, Math.max(0, Math.min(1, t))];
  }

  // Lat/lon by bilinear interpolation in the lattice the server computed with protocol.geo.
  function latLon(xKm, yKm) {
    const g = S.mission.geo;
    const [i, tx] = bracket(g.x_km, xKm);
    const [j, ty] = bracket(g.y_km, yKm);
    const p = g.lat_lon_deg;
    const out = [0, 1].map((c) =>
      (1 - ty) * ((1 - tx) * p[j][i][c] + tx * p[j][i + 1][c]) +
      ty * ((1 - tx) * p[j + 1][i][c] + tx * p[j + 1][i + 1][c]));
    return out;
  }

  // --- data -----------------------------------------------------------------------

  function reset(mission) {
    S.mission = mission;
    S.missionKey = `${mission.mission_id}:${++S.connections}`;
    S.partition = mission.partition;
    S.records = [];
    S.heavy.clear();
    S.threatKnown.clear();
    S.detections = [];
    S.shown = -1;
    S.layerCache = { step: -1, canvas: null };
    $("mission").textContent =
      `${mission.kind} · ${mission.scenario} · ${mission.planner} · seed ${mission.seed}` +
      ` · ${mission.uav_count} UAVs · ${mission.steps} steps` +
      (mission.mission_id != null ? ` · mission ${mission.mission_id}` : "");
    $("control").hidden = !(mission.control && S.token);
    $("slider").max = "0";
    buildLegend();
    charts.reset();
  }

  function absorb(rec) {
    for (const t of rec.threats) {
      if (!S.threatKnown.has(t.id)) S.threatKnown.set(t.id, { ...t, step: rec.step });
    }
    for (const d of rec.detections) S.detections.push(d);
    charts.push(rec);
  }

  function decodeHeavy(h) {
    const raw = atob(h.layer);
    const layer = new Uint8Array(raw.length);
    for (let i = 0; i < raw.length; i++) layer[i] = raw.charCodeAt(i);
    return { step: h.step, layer, subareas: h.subareas };
  }

  function keepHeavy(h) {
    S.heavy.set(h.step, h);
    while (S.heavy.size > HEAVY_KEEP) {
      const oldest = S.heavy.keys().next().value;
      if (oldest === S.shown) break;
      S.heavy.delete(oldest);
    }
  }

  function onUpdate(u) {
    for (let i = 0; i < u.steps.length; i++) {
      const k = u.first + i;
      if (k < S.records.length) continue;
      if (k > S.records.length) break; // never: each page is sent every step
      S.records.push(u.steps[i]);
      absorb(u.steps[i]);
    }
    if (u.heavy) keepHeavy(decodeHeavy(u.heavy));
    S.status = u.state.status;
    S.reason = u.state.reason;
    if (S.statuses[S.statuses.length - 1] !== S.status) S.statuses.push(S.status);
    S.fleet = u.fleet;
    if (u.summary) S.summary = u.summary;
    S.updates++;
    if (S.follow || S.shown < 0) S.shown = S.records.length - 1;
    invalidate();
  }

  function heavyFor(step) {
    if (step < 0) return null;
    if (!S.heavy.has(step) && !S.fetching.has(step)) {
      S.fetching.add(step);
      fetch(`/api/step/${step}`)
        .then((r) => (r.ok ? r.json() : null))
        .then((h) => { if (h) keepHeavy(decodeHeavy(h)); })
        .catch(() => {})
        .finally(() => { S.fetching.delete(step); invalidate(); });
    }
    for (let k = step; k >= Math.max(0, step - 50); k--) {
      const h = S.heavy.get(k);
      if (h) return h;
    }
    return null;
  }

  // --- connection -----------------------------------------------------------------

  function connect() {
    const scheme = location.protocol === "https:" ? "wss://" : "ws://";
    const ws = new WebSocket(scheme + location.host + "/ws");
    S.socket = ws;
    ws.onmessage = (ev) => {
      const msg = JSON.parse(ev.data);
      if (msg.type === "mission") reset(msg);
      else if (msg.type === "update") onUpdate(msg);
    };
    ws.onclose = () => {
      if (!["finished", "aborted", "replay"].includes(S.status)) {
        S.status = "disconnected";
        invalidate();
        setTimeout(connect, 2000);
      }
    };
  }

  // --- drawing --------------------------------------------------------------------

  // byte -> RGBA (little-endian Uint32): 0 (never searched) dark blue -> 255 (just searched)
  // yellow, viridis-like
  const HEAT = (() => {
    const stops = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
    const lut = new Uint32Array(256);
    for (let v = 0; v < 256; v++) {
      const t = (v / 255) * (stops.length - 1);
      const i = Math.min(stops.length - 2, Math.floor(t));
      const f = t - i;
      const [r, g, b] = stops[i].map((c, n) => Math.round(c + f * (stops[i + 1][n] - c)));
      lut[v] = (255 << 24) | (b << 16) | (g << 8) | r;
    }
    return lut;
  })();

  function layerCanvas(h) {
    if (S.layerCache.step === h.step && S.layerCache.heavy === h) return S.layerCache.canvas;
    const a = S.mission.area;
    const off = S.layerCache.canvas || document.createElement("canvas");
    off.width = a.cells_x;
    off.height = a.cells_y;
    const c = off.getContext("2d");
    const img = c.createImageData(a.cells_x, a.cells_y);
    const px = new Uint32Array(img.data.buffer);
    for (let y = 0; y < a.cells_y; y++) {
      const row = (a.cells_y - 1 - y) * a.cells_x;
      for (let x = 0; x < a.cells_x; x++) px[row + x] = HEAT[h.layer[y * a.cells_x + x]];
    }
    c.putImageData(img, 0, 0);
    S.layerCache = { step: h.step, heavy: h, canvas: off };
    return off;
  }

  function colorOf(u) { return PALETTE[u % PALETTE.length]; }

  // a UAV is named by its vehicle key: its system id, plus 256 x its MAVLink network
  function keyOf(u) { return S.mission.keys[u]; }

  function drawAxes(box) {
    const a = S.mission.area;
    ctx.strokeStyle = "#8a92a3";
    ctx.fillStyle = "#4a5263";
    ctx.font = "11px sans-serif";
    ctx.lineWidth = 1;
    ctx.strokeRect(box.x0, box.y0, box.w, box.h);
    const tick = niceStep(Math.max(a.size_km_x, a.size_km_y) / 8);
    ctx.textAlign = "center";
    ctx.textBaseline = "top";
    for (let x = 0; x <= a.size_km_x + 1e-9; x += tick) {
      const [px] = toPx(box, x, 0);
      ctx.beginPath(); ctx.moveTo(px, box.y0 + box.h); ctx.lineTo(px, box.y0 + box.h + 4); ctx.stroke();
      ctx.fillText(fmt(x), px, box.y0 + box.h + 6);
    }
    ctx.textAlign = "right";
    ctx.textBaseline = "middle";
    for (let y = 0; y <= a.size_km_y + 1e-9; y += tick) {
      const [, py] = toPx(box, 0, y);
      ctx.beginPath(); ctx.moveTo(box.x0 - 4, py); ctx.lineTo(box.x0, py); ctx.stroke();
      ctx.fillText(fmt(y), box.x0 - 6, py);
    }
    ctx.textAlign = "center";
    ctx.textBaseline = "bottom";
    ctx.fillText("x (km, east)", box.x0 + box.w / 2, canvas.height - 1);
    ctx.save();
    ctx.translate(10, box.y0 + box.h / 2);
    ctx.rotate(-Math.PI / 2);
    ctx.textBaseline = "top";
    ctx.fillText("y (km, north)", 0, -8);
    ctx.restore();
  }

  function niceStep(raw) {
    const p = Math.pow(10, Math.floor(Math.log10(raw)));
    for (const m of [1, 2, 5, 10]) if (m * p >= raw) return m * p;
    return 10 * p;
  }

  function fmt(v) { return Math.abs(v - Math.round(v)) < 1e-9 ? String(Math.round(v)) : v.toFixed(1); }

  function drawSubareas(box, h, rec) {
    const P = S.partition;
    if (!P) return;
    const sub = h && h.subareas;
    const n = P.n;
    const cellPx = Math.min(
      (P.x_edges_km[1] - P.x_edges_km[0]) * box.scale,
      (P.y_edges_km[1] - P.y_edges_km[0]) * box.scale,
    );
    // the LABELLED lowest priority values (eq. 13: the next picks); every one on hover
    const ranked = sub
      ? sub.priority.map((v, k) => [v, k]).filter(([v]) => v !== null).sort((a, b) => a[0] - b[0])
      : [];
    const labelled = new Set(ranked.slice(0, LABELLED).map(([, k]) => k));
    const best = ranked.length ? ranked[0][1] : -1;
    ctx.lineWidth = 0.5;
    ctx.strokeStyle = "rgba(255,255,255,0.35)";
    for (let c = 0; c <= n; c++) {
      const [px] = toPx(box, P.x_edges_km[c], 0);
      ctx.beginPath(); ctx.moveTo(px, box.y0); ctx.lineTo(px, box.y0 + box.h); ctx.stroke();
    }
    for (let r = 0; r <= n; r++) {
      const [, py] = toPx(box, 0, P.y_edges_km[r]);
      ctx.beginPath(); ctx.moveTo(box.x0, py); ctx.lineTo(box.x0 + box.w, py); ctx.stroke();
    }
    if (!sub) return;
    ctx.font = `${Math.max(8, Math.min(11, cellPx / 3.6))}px sans-serif`;
    ctx.textAlign = "center";
    ctx.textBaseline = "middle";
    for (let r = 0; r < n; r++) {
      for (let c = 0; c < n; c++) {
        const k = r * n + c;
        const [x0, y1] = toPx(box, P.x_edges_km[c], P.y_edges_km[r]);
        const [x1, y0] = toPx(box, P.x_edges_km[c + 1], P.y_edges_km[r + 1]);
        if (sub.cooling_by[k] >= 0) {
          const w = x1 - x0;
          const hh = y1 - y0;
          ctx.save();
          ctx.beginPath();
          ctx.rect(x0, y0, w, hh);
          ctx.clip();
          ctx.fillStyle = "rgba(40,40,40,0.45)";
          ctx.fillRect(x0, y0, w, hh);
          ctx.strokeStyle = "rgba(255,255,255,0.5)";
          ctx.lineWidth = 1;
          ctx.beginPath();
          for (let dd = -hh; dd < w; dd += 6) {
            ctx.moveTo(x0 + dd, y1);
            ctx.lineTo(x0 + dd + hh, y0);
          }
          ctx.stroke();
          ctx.restore();
        }
        if (sub.held_by[k] >= 0) {
          ctx.strokeStyle = colorOf(sub.held_by[k]);
          ctx.lineWidth = 2.5;
          ctx.strokeRect(x0 + 1, y0 + 1, x1 - x0 - 2, y1 - y0 - 2);
        } else if (k === best) {
          ctx.strokeStyle = "#ffffff";
          ctx.lineWidth = 2;
          ctx.setLineDash([4, 3]);
          ctx.strokeRect(x0 + 1, y0 + 1, x1 - x0 - 2, y1 - y0 - 2);
          ctx.setLineDash([]);
        }
        const v = sub.priority[k];
        if (v !== null && labelled.has(k) && cellPx >= 22 && rec.cs_active) {
          ctx.fillStyle = "rgba(255,255,255,0.85)";
          ctx.fillText(v.toFixed(v < 10 ? 2 : 1), (x0 + x1) / 2, (y0 + y1) / 2);
        }
      }
    }
  }

  function drawThreats(box, step) {
    for (const t of S.mission.threats) {
      const known = S.threatKnown.get(t.id);
      const isKnown = known && known.step <= step;
      const c = isKnown ? known : t;
      const [px, py] = toPx(box, c.x_km, c.y_km);
      ctx.beginPath();
      ctx.arc(px, py, c.radius_km * box.scale, 0, 2 * Math.PI);
      if (isKnown) {
        ctx.fillStyle = "rgba(214,39,40,0.30)";
        ctx.fill();
        ctx.setLineDash([]);
        ctx.strokeStyle = "rgba(214,39,40,1)";
        ctx.lineWidth = 2;
      } else {
        ctx.fillStyle = "rgba(214,39,40,0.07)";
        ctx.fill();
        ctx.setLineDash([5, 4]);
        ctx.strokeStyle = "rgba(214,39,40,0.45)";
        ctx.lineWidth = 1;
      }
      ctx.stroke();
      ctx.setLineDash([]);
    }
  }

  function drawPriors(box) {
    ctx.lineWidth = 1.5;
    ctx.strokeStyle = "#ffffff";
    ctx.fillStyle = "#ffffff";
    ctx.font = "10px sans-serif";
    ctx.textAlign = "left";
    ctx.textBaseline = "bottom";
    for (const p of S.mission.priors) {
      const [px, py] = toPx(box, p.x_km, p.y_km);
      ctx.beginPath();
      ctx.moveTo(px, py - 5); ctx.lineTo(px + 5, py); ctx.lineTo(px, py + 5); ctx.lineTo(px - 5, py);
      ctx.closePath();
      ctx.stroke();
      ctx.fillText(`P${p.target_id}`, px + 6, py - 2);
    }
  }

  function star(px, py, r) {
    ctx.beginPath();
    for (let i = 0; i < 10; i++) {
      const a = -Math.PI / 2 + (i * Math.PI) / 5;
      const rr = i % 2 ? r * 0.45 : r;
      ctx.lineTo(px + rr * Math.cos(a), py + rr * Math.sin(a));
    }
    ctx.closePath();
  }

  function drawDetections(box, step) {
    ctx.font = "bold 10px sans-serif";
    ctx.textAlign = "left";
    ctx.textBaseline = "top";
    for (const d of S.detections) {
      if (d.step > step) break;
      const [px, py] = toPx(box, d.x_km, d.y_km);
      star(px, py, 7);
      ctx.fillStyle = "#ffd400";
      ctx.fill();
      ctx.strokeStyle = "#5a4600";
      ctx.lineWidth = 1;
      ctx.stroke();
      ctx.fillStyle = "#ffffff";
      ctx.fillText(`T${d.target_id}`, px + 6, py + 2);
    }
  }

  function drawUavs(box, step) {
    const rec = S.records[step];
    const n = rec.uavs.length;
    let tracks = 0;
    for (let u = 0; u < n; u++) {
      ctx.beginPath();
      let started = false;
      for (let k = 0; k <= step; k++) {
        const v = S.records[k].uavs[u];
        if (!v.alive && k > 0 && !S.records[k - 1].uavs[u].alive) break;
        const [px, py] = toPx(box, v.x_km, v.y_km);
        if (started) ctx.lineTo(px, py); else { ctx.moveTo(px, py); started = true; }
      }
      ctx.strokeStyle = colorOf(u);
      ctx.globalAlpha = 0.85;
      ctx.lineWidth = 1.6;
      ctx.stroke();
      ctx.globalAlpha = 1;
      tracks++;
    }
    let alive = 0;
    for (const v of rec.uavs) {
      const [px, py] = toPx(box, v.x_km, v.y_km);
      const color = colorOf(v.uav);
      if (v.alive && v.goal_km) {
        const [gx, gy] = toPx(box, v.goal_km[0], v.goal_km[1]);
        ctx.setLineDash([6, 4]);
        ctx.strokeStyle = color;
        ctx.lineWidth = 1.5;
        ctx.beginPath(); ctx.moveTo(px, py); ctx.lineTo(gx, gy); ctx.stroke();
        ctx.setLineDash([]);
        ctx.beginPath(); ctx.arc(gx, gy, 4, 0, 2 * Math.PI); ctx.stroke();
      }
      if (v.alive) {
        alive++;
        ctx.beginPath();
        ctx.arc(px, py, S.mission.sensor_radius_km * box.scale, 0, 2 * Math.PI);
        ctx.strokeStyle = "rgba(255,255,255,0.35)";
        ctx.lineWidth = 1;
        ctx.stroke();
        ctx.save();
        ctx.translate(px, py);
        ctx.rotate((v.yaw_deg * Math.PI) / 180);
        ctx.beginPath();
        ctx.moveTo(0, -9); ctx.lineTo(6, 7); ctx.lineTo(0, 3); ctx.lineTo(-6, 7);
        ctx.closePath();
        ctx.fillStyle = color;
        ctx.fill();
        ctx.strokeStyle = v.state === "failsafe" ? "#ff8c00" : "#ffffff";
        ctx.lineWidth = v.state === "failsafe" ? 2.5 : 1.2;
        ctx.stroke();
        ctx.restore();
      } else {
        ctx.strokeStyle = "#ff4d4d";
        ctx.lineWidth = 2.5;
        ctx.beginPath();
        ctx.moveTo(px - 6, py - 6); ctx.lineTo(px + 6, py + 6);
        ctx.moveTo(px + 6, py - 6); ctx.lineTo(px - 6, py + 6);
        ctx.stroke();
      }
      ctx.fillStyle = "#ffffff";
      ctx.font = "bold 11px sans-serif";
      ctx.textAlign = "left";
      ctx.textBaseline = "bottom";
      ctx.fillText(String(keyOf(v.uav)), px + 8, py - 4);
    }
    return { uavs: n, alive, tracks };
  }

  function drawMap() {
    const box = plotBox();
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    ctx.fillStyle = "#ffffff";
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    const step = S.shown;
    const rec = S.records[step];
    const h = heavyFor(step);
    if (h) {
      ctx.imageSmoothingEnabled = false;
      ctx.drawImage(layerCanvas(h), box.x0, box.y0, box.w, box.h);
    } else {
      ctx.fillStyle = "#440154";
      ctx.fillRect(box.x0, box.y0, box.w, box.h);
    }
    drawSubareas(box, h && h.step === step ? h : null, rec);
    drawThreats(box, step);
    drawPriors(box);
    drawDetections(box, step);
    const drawn = drawUavs(box, step);
    drawAxes(box);
    S.drawn = { step, heavyStep: h ? h.step : -1, ...drawn };
  }

  // --- panels ---------------------------------------------------------------------

  function setValue(id, text, value) {
    const el = $(id);
    el.textContent = text;
    el.dataset.value = value === null || value === undefined ? "" : String(value);
  }

  function pct(v) { return `${(100 * v).toFixed(2)} %`; }

  function drawPanels() {
    const m = S.mission;
    const rec = S.records[S.shown];
    const stepEl = $("step");
    stepEl.textContent = `${S.shown} / ${m.steps}`;
    stepEl.dataset.step = String(S.shown);
    const badge = $("status");
    badge.textContent = S.status + (S.reason ? `: ${S.reason}` : "");
    badge.dataset.status = S.status;
    setValue("targets-found", `${rec.targets_found} / ${m.targets_total}`, rec.targets_found);
    setValue("coverage", pct(rec.coverage), rec.coverage);
    setValue("coverage-threats", pct(rec.coverage_with_threats), rec.coverage_with_threats);
    setValue("alive", `${rec.alive} / ${m.uav_count}`, rec.alive);
    setValue("assignments", String(rec.assignments_total), rec.assignments_total);
    let cs = "none (onboard only)";
    if (m.cloud_server) {
      cs = rec.cs_activated_step === null ? "waiting (CS_ACT)" : `active since step ${rec.cs_activated_step}`;
    }
    setValue("cs-state", cs, m.cloud_server ? rec.cs_activated_step : "");
    const slider = $("slider");
    slider.max = String(Math.max(0, S.records.length - 1));
    slider.value = String(S.shown);
    $("live").classList.toggle("following", S.follow && m.kind === "live");
    $("live").hidden = m.kind !== "live";
    $("play").textContent = S.playing ? "❚❚" : "▶";
    drawVehicles(rec);
    drawDetectionList();
    const s = S.summary;
    $("footer").textContent = s
      ? `summary: ${s.targets_found} / ${s.targets_total} targets, coverage ${pct(s.coverage)}, ` +
        `${s.assignments.length} assignments, CS activated at step ${s.cs_activated_step ?? "–"}`
      : "";
  }

  function cell(tr, text, cls) {
    const td = document.createElement("td");
    td.textContent = text;
    if (cls) td.className = cls;
    tr.appendChild(td);
    return td;
  }

  function setText(el, text) {
    if (el.textContent !== text) el.textContent = text;
  }

  // The rows are made once per mission and their cells updated in place, so an update
  // changes a few text nodes rather than the table's layout.
  function vehicleRow(body, u) {
    let tr = body.querySelector(`tr[data-uav='${u}']`);
    if (tr) return tr;
    tr = document.createElement("tr");
    tr.className = "uav-row";
    tr.dataset.uav = String(u);
    const sw = document.createElement("span");
    sw.className = "swatch";
    sw.style.background = colorOf(u);
    const name = cell(tr, ` ${keyOf(u)}`);
    name.prepend(sw);
    name.title = S.mission.vehicle_names[u];
    cell(tr, "", "state");
    for (let i = 0; i < 7; i++) cell(tr, "");
    const b = document.createElement("button");
    b.type = "button";
    b.textContent = "disable";
    b.hidden = true;
    b.addEventListener("click", () =>
      command("disable_vehicle", { sysid: keyOf(u), reason: "from the page" }));
    cell(tr, "", "ctl").appendChild(b);
    body.appendChild(tr);
    return tr;
  }

  function drawVehicles(rec) {
    const body = $("vehicles").querySelector("tbody");
    if (body.children.length !== rec.uavs.length || body.dataset.mission !== S.missionKey) {
      body.replaceChildren();
      body.dataset.mission = S.missionKey;
    }
    const fleet = new Map((S.fleet || []).map((f) => [f.uav, f]));
    const live = S.mission.kind === "live";
    const canControl = live && S.mission.control && S.token && S.status !== "finished";
    for (const v of rec.uavs) {
      const f = fleet.get(v.uav);
      const tr = vehicleRow(body, v.uav);
      if (tr.dataset.state !== v.state) tr.dataset.state = v.state;
      const td = tr.children;
      let a = "–";
      if (v.subarea >= 0) a = `sub-area ${v.subarea}`;
      else if (v.cooldown_until !== null) a = `cool-down to ${v.cooldown_until}`;
      if (f && f.out && f.out.detail) a = f.out.detail;
      const texts = [
        v.state,
        f ? f.link : "–",
        f && f.last_heard_s_ago !== null ? `${f.last_heard_s_ago.toFixed(1)} s` : "–",
        f && f.mode ? f.mode : "–",
        f && f.armed !== null ? (f.armed ? "yes" : "no") : "–",
        `${v.cell[0]},${v.cell[1]}`,
        `${Math.round(v.yaw_deg)}°`,
        a,
      ];
      texts.forEach((t, i) => setText(td[i + 1], t));
      const button = td[9].firstChild;
      const offered = Boolean(canControl && v.alive && !(f && f.out));
      if (button.hidden === offered) button.hidden = !offered;
    }
    const count = $("uav-count");
    setText(count, `(${rec.uavs.length})`);
    count.dataset.value = String(rec.uavs.length);
  }

  function drawDetectionList() {
    const body = $("detections").querySelector("tbody");
    let n = 0;
    while (n < S.detections.length && S.detections[n].step <= S.shown) n++;
    const key = `${S.missionKey}:${n}`;
    if (body.dataset.key === key) return;
    body.dataset.key = key;
    body.replaceChildren();
    for (const d of S.detections.slice(0, n)) {
      const tr = document.createElement("tr");
      tr.className = "detection-row";
      cell(tr, `T${d.target_id}`);
      cell(tr, String(d.step));
      cell(tr, `UAV ${keyOf(d.uav)}`);
      cell(tr, d.x_km.toFixed(2));
      cell(tr, d.y_km.toFixed(2));
      body.appendChild(tr);
    }
    const count = $("detections-count");
    count.textContent = `(${n})`;
    count.dataset.value = String(n);
  }

  function buildLegend() {
    const m = S.mission;
    const items = [
      [m.cloud_server ? "#fde725" : "#fde725",
        m.cloud_server ? "s_map 1 (just searched)" : "searched (eq. 2)"],
      ["#440154", m.cloud_server ? "s_map 0 (never searched)" : "not searched"],
      ["rgba(214,39,40,0.6)", "threat known (solid) / unknown (dashed)"],
      ["#ffd400", "target found"],
      ["#ffffff", "prior (diamond)"],
    ];
    if (m.cloud_server) {
      items.push(["rgba(40,40,40,0.6)", "sub-area cooling down"]);
      items.push(["#ffffff", "dashed box: best priority (eq. 13)"]);
    }
    const el = $("legend");
    el.replaceChildren();
    for (const [color, text] of items) {
      const span = document.createElement("span");
      const sw = document.createElement("span");
      sw.className = "swatch";
      sw.style.background = color;
      span.appendChild(sw);
      span.appendChild(document.createTextNode(text));
      el.appendChild(span);
    }
  }

  // --- charts (uPlot) -------------------------------------------------------------

  const charts = (() => {
    let found = null;
    let coverage = null;
    const d = { x: [], found: [], assign: [], cov: [], covT: [] };

    function markers(u) {
      const c = u.ctx;
      const top = u.bbox.top;
      const h = u.bbox.height;
      const rec = S.records[S.records.length - 1];
      const line = (x, color, dash) => {
        const px = u.valToPos(x, "x", true);
        c.save();
        c.strokeStyle = color;
        c.setLineDash(dash);
        c.lineWidth = 1.5;
        c.beginPath(); c.moveTo(px, top); c.lineTo(px, top + h); c.stroke();
        c.restore();
      };
      if (rec && rec.cs_activated_step !== null) line(rec.cs_activated_step, "#9467bd", [5, 4]);
      if (S.shown >= 0) line(S.shown, "#6b7385", [1, 3]);
    }

    function make(el, series, yLabel) {
      const width = Math.max(300, el.clientWidth || 400);
      return new uPlot(
        {
          width,
          height: 170,
          scales: { x: { time: false, range: () => [0, S.mission.steps] } },
          axes: [{ label: "step" }, { label: yLabel }],
          series: [{ label: "step" }, ...series],
          legend: { live: false },
          cursor: { drag: { x: false, y: false } },
          hooks: { draw: [markers] },
        },
        [[], ...series.map(() => [])],
        el,
      );
    }

    return {
      reset() {
        d.x = []; d.found = []; d.assign = []; d.cov = []; d.covT = [];
        if (found) found.destroy();
        if (coverage) coverage.destroy();
        found = make($("chart-found"), [
          { label: "targets found", stroke: "#d62728", width: 2 },
          { label: "assignments", stroke: "#1f77b4", width: 1.5 },
        ], "count");
        coverage = make($("chart-coverage"), [
          { label: "coverage %", stroke: "#2ca02c", width: 2 },
          { label: "with known threats %", stroke: "#17becf", width: 1.5, dash: [4, 3] },
        ], "%");
      },
      push(rec) {
        d.x.push(rec.step);
        d.found.push(rec.targets_found);
        d.assign.push(rec.assignments_total);
        d.cov.push(100 * rec.coverage);
        d.covT.push(100 * rec.coverage_with_threats);
        this.stale = true;
      },
      draw() {
        if (!found) return;
        const now = performance.now();
        if (now - this.drawnAt < CHART_PERIOD_MS && S.status === "running") {
          if (!this.pending) {
            this.pending = true;
            setTimeout(() => { this.pending = false; this.draw(); }, CHART_PERIOD_MS);
          }
          return;
        }
        this.drawnAt = now;
        if (this.stale) {
          found.setData([d.x, d.found, d.assign]);
          coverage.setData([d.x, d.cov, d.covT]);
          this.stale = false;
        } else {
          found.redraw(false, false);
          coverage.redraw(false, false);
        }
      },
      resize() {
        for (const [c, el] of [[found, $("chart-found")], [coverage, $("chart-coverage")]]) {
          if (c) c.setSize({ width: Math.max(300, el.clientWidth), height: 170 });
        }
      },
      stale: false,
      pending: false,
      drawnAt: -Infinity,
    };
  })();

  // --- render loop, controls ------------------------------------------------------

  function invalidate() {
    if (S.dirty) return;
    S.dirty = true;
    requestAnimationFrame(render);
  }

  function render() {
    const t0 = performance.now();
    try {
      draw();
    } finally {
      S.renderMs += performance.now() - t0;
      S.renders++;
    }
  }

  function draw() {
    S.dirty = false;
    if (!S.mission || S.records.length === 0) {
      if (S.mission) {
        const badge = $("status");
        badge.textContent = S.status;
        badge.dataset.status = S.status;
      }
      return;
    }
    S.shown = Math.max(0, Math.min(S.shown, S.records.length - 1));
    drawMap();
    drawPanels();
    charts.draw();
  }

  function seek(k) {
    S.shown = Math.max(0, Math.min(k, S.records.length - 1));
    S.follow = S.mission.kind === "live" && S.shown === S.records.length - 1;
    invalidate();
  }

  function play() {
    if (S.playing) return;
    if (S.shown >= S.records.length - 1) S.shown = 0;
    S.playing = true;
    S.follow = false;
    const tick = () => {
      if (!S.playing) return;
      if (S.shown >= S.records.length - 1) {
        pause();
        if (S.mission.kind === "live") S.follow = true;
        return;
      }
      S.shown++;
      invalidate();
      S.timer = setTimeout(tick, 1000 / Number($("speed").value));
    };
    tick();
    invalidate();
  }

  function pause() {
    S.playing = false;
    clearTimeout(S.timer);
    invalidate();
  }

  async function command(name, fields) {
    const said = $("control-said");
    said.textContent = `${name}…`;
    try {
      const r = await fetch(`/api/command/${name}`, {
        method: "POST",
        headers: { "Content-Type": "application/json", Authorization: `Bearer ${S.token}` },
        body: JSON.stringify(fields || {}),
      });
      const body = await r.json();
      said.textContent = body.ok ? `${name}: applied after step ${body.applied_at_step}` : `${name}: ${body.error}`;
    } catch (e) {
      said.textContent = `${name}: ${e}`;
    }
  }

  function hover(ev) {
    const tip = $("hover");
    if (!S.mission) return;
    const rect = canvas.getBoundingClientRect();
    const sx = canvas.width / rect.width;
    const px = (ev.clientX - rect.left) * sx;
    const py = (ev.clientY - rect.top) * sx;
    const box = plotBox();
    const [x, y] = toKm(box, px, py);
    const a = S.mission.area;
    if (x < 0 || y < 0 || x > a.size_km_x || y > a.size_km_y) { tip.hidden = true; return; }
    const [lat, lon] = latLon(x, y);
    const cx = Math.min(a.cells_x - 1, Math.floor((x / a.size_km_x) * a.cells_x));
    const cy = Math.min(a.cells_y - 1, Math.floor((y / a.size_km_y) * a.cells_y));
    const lines = [
      `x ${x.toFixed(2)} km, y ${y.toFixed(2)} km`,
      `lat ${lat.toFixed(5)}°, lon ${lon.toFixed(5)}°`,
    ];
    const h = S.heavy.get(S.shown);
    if (h) {
      const v = h.layer[cy * a.cells_x + cx] / 255;
      lines.push(`cell ${cx},${cy}  ${S.mission.cloud_server ? "s_map" : "searched"} ${v.toFixed(2)}`);
      const P = S.partition;
      if (P && h.subareas) {
        const c = Math.max(0, P.x_edges_km.findIndex((e) => e > x) - 1);
        const r = Math.max(0, P.y_edges_km.findIndex((e) => e > y) - 1);
        const k = r * P.n + c;
        const s = h.subareas;
        const pr = s.priority[k] === null ? "–" : s.priority[k].toFixed(3);
        lines.push(`sub-area ${k}: part_value ${s.part_value[k]}  priority ${pr}`);
        if (s.held_by[k] >= 0) lines.push(`held by UAV ${keyOf(s.held_by[k])}`);
        if (s.cooling_by[k] >= 0) {
          lines.push(`cooling down: UAV ${keyOf(s.cooling_by[k])}`);
        }
      }
    }
    tip.textContent = lines.join("\n");
    tip.hidden = false;
    const wrap = canvas.parentElement.getBoundingClientRect();
    tip.style.left = `${ev.clientX - wrap.left + 14}px`;
    tip.style.top = `${ev.clientY - wrap.top + 14}px`;
  }

  $("slider").addEventListener("input", (ev) => { pause(); seek(Number(ev.target.value)); });
  $("play").addEventListener("click", () => (S.playing ? pause() : play()));
  $("live").addEventListener("click", () => { pause(); S.follow = true; seek(S.records.length - 1); });
  $("pause").addEventListener("click", () => command("pause"));
  $("resume").addEventListener("click", () => command("resume"));
  canvas.addEventListener("mousemove", hover);
  canvas.addEventListener("mouseleave", () => { $("hover").hidden = true; });
  document.addEventListener("keydown", (ev) => {
    if (ev.target.tagName === "INPUT" && ev.target.type !== "range") return;
    if (ev.key === " ") { ev.preventDefault(); S.playing ? pause() : play(); }
    if (ev.key === "ArrowRight") { pause(); seek(S.shown + 1); }
    if (ev.key === "ArrowLeft") { pause(); seek(S.shown - 1); }
  });
  window.addEventListener("resize", () => { charts.resize(); invalidate(); });

  window.hlapf = {
    /** What the page shows now: the step, what the map drew, the numbers on the page. */
    shown() {
      const rec = S.records[S.shown] || null;
      return {
        step: S.shown,
        status: S.status,
        kind: S.mission ? S.mission.kind : null,
        steps_received: S.records.length,
        updates: S.updates,
        statuses: [...S.statuses],
        renders: S.renders,
        render_ms: Math.round(S.renderMs),
        drawn: { ...S.drawn },
        targets_found: rec ? rec.targets_found : null,
        coverage: rec ? rec.coverage : null,
        uav_cells: rec ? rec.uavs.map((v) => v.cell) : [],
        uav_states: rec ? rec.uavs.map((v) => v.state) : [],
        summary: S.summary,
      };
    },
    seek,
    play,
    pause,
  };

  connect();
})();
