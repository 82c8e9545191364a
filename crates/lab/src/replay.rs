//! The replay page: one self-contained HTML file (inline CSS, JS and data; no
//! network access, no external scripts or fonts) that animates a
//! [`Recording`]'s clips as a grid of the recorded envs, drawing each geom of
//! the model ([`crate::recording::Scene`]) at its body's recorded pose.
//!
//! What the page shows:
//! * a canvas grid with one view per env of the selected clip (up to 64):
//!   planes as a striped ground band (seen edge on) or a checkerboard,
//!   spheres, capsules, boxes, cylinders and ellipsoids shaded in their
//!   `rgba`, painted far to near. The camera is the scene's: orthographic
//!   along the normal of the plane of motion (a side view of the planar
//!   walkers and pendulums, a top view of Reacher) or a perspective view
//!   from above and behind (Ant). It follows the tracked body (the root of
//!   the tree) when the clip carries it further than 8 times the model's
//!   size, and otherwise frames the whole range the body covers. Envs whose
//!   episode just terminated flash red; play/pause, a clip slider
//!   (iterations) and a frame slider, speed, keyboard shortcuts;
//! * the learning curve (inline SVG from [`crate::svg`]) with the current
//!   clip's iteration marked; clicking the curve jumps to the nearest clip;
//! * the selected iteration's statistics, the final eval, the config;
//! * the throughput sweep chart when the recording carries a sweep.
//!
//! # Self-check (for headless tests)
//!
//! A first script installs `window.onerror` / `unhandledrejection` hooks that
//! record every error in `window.__hordeErrors` and set
//! `document.body.dataset.status = "error"`. After loading, the page draws the
//! first frame of the first clip and a later frame of the last clip, counts
//! the canvas pixels that differ from the background, and publishes:
//! `body[data-status]` = `ok` / `fail` / `error`, and a hidden
//! `<pre id="selfcheck">` whose text is JSON: `{"status", "errors",
//! "nonblank_first", "nonblank_later", "frames_differ", "canvas_pixels",
//! "clips", "envs_shown", "camera", "learning_curve", "sweep"}`, with the same values as
//! `data-*` attributes. `ok` requires no errors, both frames at least 0.5 %
//! non-background pixels and the two frames differing.
//!
//! The URL fragment `#clip=K&frame=F&paused` opens a given clip and frame
//! (used for reproducible screenshots).

use crate::recording::{ClipKind, Recording};
use crate::svg::{self, esc};
use crate::sweep_analysis::{analyse, fmt_thousands};
use std::fmt::Write as _;

/// Renders the replay page for `rec`. The recording should be valid (as
/// [`Recording::read`] and [`crate::recording::Recorder::finish`] give it);
/// charts without data are left out. A config with `"synthetic": true` is
/// labelled as synthetic test data on the page.
pub fn render_page(rec: &Recording) -> String {
    let num_envs = rec
        .config
        .get("num_envs")
        .and_then(serde_json::Value::as_u64)
        .map(|n| n as usize)
        .or_else(|| rec.clips.first().map(|c| c.num_envs));
    let seed = rec.config.get("seed").map(|s| s.to_string());
    let total_steps = rec.iterations.last().map(|s| s.env_steps);

    let mut o =
        String::with_capacity(64 * 1024 + rec.clips.iter().map(|c| c.data.len()).sum::<usize>());
    o.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    o.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n");
    let _ = writeln!(o, "<title>horde replay · {}</title>", esc(&rec.task));
    o.push_str("<script>\n");
    o.push_str(ERROR_HOOK_JS);
    o.push_str("</script>\n<style>\n");
    o.push_str(CSS);
    o.push_str(
        "</style>\n</head>\n<body data-status=\"loading\">\n<div class=\"page\">\n<header>\n",
    );
    let synthetic = rec.config.get("synthetic") == Some(&serde_json::Value::Bool(true));
    let _ = writeln!(
        o,
        "<div class=\"eyebrow\">horde · {}{} · replayed, not live</div>",
        if synthetic {
            "<span class=\"synthetic\">synthetic test recording, not a training run</span>"
        } else {
            "recorded run"
        },
        seed.as_deref()
            .map(|s| format!(" · seed {}", esc(s)))
            .unwrap_or_default()
    );
    let _ = writeln!(
        o,
        "<h1>{}{}</h1>",
        esc(&rec.task),
        num_envs
            .map(|n| format!(" · {n} envs learning at once"))
            .unwrap_or_default()
    );
    let mut facts = Vec::new();
    if !rec.iterations.is_empty() {
        facts.push(format!("{} iterations", rec.iterations.len()));
    }
    if let Some(t) = total_steps {
        facts.push(format!("{} env-steps", fmt_thousands(t)));
    }
    if let Some(e) = &rec.eval {
        let solved = match rec.solve_threshold {
            Some(t) if e.mean_return >= t => format!(" — solves (≥ {t})"),
            Some(t) => format!(" — below the solve line ({t})"),
            None => String::new(),
        };
        facts.push(format!(
            "deterministic eval <strong>{}</strong> over {} episodes{}",
            svg::fmt_value(e.mean_return),
            e.num_episodes,
            solved
        ));
    }
    facts.push(format!(
        "control step {} ms",
        (rec.control_dt * 1000.0 * 100.0).round() / 100.0
    ));
    let _ = writeln!(o, "<p class=\"facts\">{}</p>\n</header>", facts.join(" · "));

    // Replay card.
    o.push_str("<main>\n<section class=\"card replay\" aria-label=\"replay\">\n");
    o.push_str("<div class=\"card-head\"><h2><span id=\"clip-title\">–</span></h2><span class=\"badge\" id=\"clip-kind\">–</span></div>\n");
    if rec.clips.is_empty() {
        o.push_str("<p class=\"empty\">This recording has no clips.</p>\n");
    }
    o.push_str("<div class=\"viewport\"><canvas id=\"envs\" width=\"720\" height=\"480\" aria-label=\"recorded environments\"></canvas></div>\n");
    o.push_str(concat!(
        "<div class=\"controls\">\n",
        "<button id=\"play\" type=\"button\" title=\"play / pause (space)\">Pause</button>\n",
        "<label class=\"slider\"><span>clip</span><input id=\"clip\" type=\"range\" min=\"0\" max=\"0\" value=\"0\" step=\"1\"><output id=\"clip-out\">–</output></label>\n",
        "<label class=\"slider\"><span>frame</span><input id=\"frame\" type=\"range\" min=\"0\" max=\"0\" value=\"0\" step=\"1\"><output id=\"frame-out\">–</output></label>\n",
        "<label class=\"speed\"><span>speed</span><select id=\"speed\"><option value=\"0.25\">¼×</option><option value=\"0.5\">½×</option><option value=\"1\" selected>1×</option><option value=\"2\">2×</option><option value=\"4\">4×</option></select></label>\n",
        "<label class=\"advance\"><input id=\"advance\" type=\"checkbox\" checked> next clip at end</label>\n",
        "</div>\n",
        "<p class=\"status-line\" id=\"status-line\">–</p>\n",
        "<p class=\"hint\">space: play/pause · ←/→: frame · [ / ]: previous/next clip · click the learning curve to jump to an iteration</p>\n",
        "<table class=\"stats\" id=\"iter-stats\"><tbody></tbody></table>\n",
        "</section>\n"
    ));

    // Side column: learning curve, stats, sweep.
    o.push_str(
        "<div class=\"side\">\n<section class=\"card curve\" aria-label=\"learning curve\">\n",
    );
    match svg::learning_curve_chart(
        &rec.iterations,
        rec.eval.map(|e| e.mean_return),
        rec.solve_threshold,
    ) {
        Ok(s) => {
            o.push_str("<div id=\"curve\" class=\"chart\">");
            o.push_str(&s);
            o.push_str("</div>\n");
        }
        Err(_) => o.push_str("<p class=\"empty\">No iteration statistics recorded.</p>\n"),
    }
    o.push_str("</section>\n");
    if let Some(points) = &rec.sweep {
        if let Ok(a) = analyse(points) {
            let mut sub = format!(
                "peak {} env-steps/sec at num_envs {}",
                fmt_thousands(a.peak.env_steps_per_sec.round() as u64),
                a.peak.num_envs
            );
            if let Some(c) = &a.cliff {
                let _ = write!(
                    sub,
                    " · falls {:.0}% by {}",
                    c.drop_from_peak * 100.0,
                    c.num_envs
                );
            } else if a.peak_is_last {
                sub.push_str(" · still growing at the largest num_envs");
            }
            if let Ok(s) = svg::throughput_chart(points, &a, Some(&sub)) {
                o.push_str("<section class=\"card sweep\" aria-label=\"throughput sweep\">\n<div id=\"sweep\" class=\"chart\">");
                o.push_str(&s);
                o.push_str("</div>\n</section>\n");
            }
        }
    }
    o.push_str("<details class=\"card config\"><summary>training config</summary><pre id=\"config\"></pre></details>\n");
    o.push_str("</div>\n</main>\n");
    let _ = writeln!(
        o,
        "<footer>{} clips ({} train, {} eval) · made by <code>horde replay</code> {} · this file is self-contained: no network access</footer>\n</div>",
        rec.clips.len(),
        rec.clips.iter().filter(|c| c.kind == ClipKind::Train).count(),
        rec.clips.iter().filter(|c| c.kind == ClipKind::Eval).count(),
        esc(&rec.horde_version)
    );
    o.push_str("<pre id=\"selfcheck\" hidden></pre>\n");
    o.push_str("<script type=\"application/json\" id=\"horde-data\">");
    // `<` only occurs inside JSON strings, where \u003c means the same thing;
    // this keeps `</script>` out of the data.
    o.push_str(&rec.to_json().replace('<', "\\u003c"));
    o.push_str("</script>\n<script>\n");
    o.push_str(MAIN_JS);
    o.push_str("</script>\n</body>\n</html>\n");
    o
}

const ERROR_HOOK_JS: &str = r###"window.__hordeErrors = [];
(function () {
  function record(msg) {
    window.__hordeErrors.push(String(msg));
    var b = document.body;
    if (b) { b.dataset.status = "error"; b.dataset.errors = String(window.__hordeErrors.length); }
    var sc = document.getElementById("selfcheck");
    if (sc) {
      var s = {};
      try { s = JSON.parse(sc.textContent || "{}"); } catch (e) { s = {}; }
      s.status = "error"; s.errors = window.__hordeErrors.slice();
      sc.textContent = JSON.stringify(s);
    }
  }
  window.__hordeRecordError = record;
  window.addEventListener("error", function (e) {
    record("error: " + (e.message || e) + (e.lineno ? " (line " + e.lineno + ")" : ""));
  });
  window.addEventListener("unhandledrejection", function (e) {
    record("unhandled rejection: " + (e.reason && e.reason.message ? e.reason.message : e.reason));
  });
})();
"###;

const CSS: &str = r###":root {
  --bg: #f4f5f7; --card: #ffffff; --ink: #111827; --muted: #6b7280; --line: #e5e7eb;
  --accent: #2563eb; --ok: #16a34a; --warn: #d97706; --bad: #dc2626; --view: #0b1220;
}
* { box-sizing: border-box; }
html { background: var(--bg); }
body { margin: 0; color: var(--ink); font: 14px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, Helvetica, Arial, sans-serif; }
.page { max-width: 1480px; margin: 0 auto; padding: 22px 26px 18px; }
header { margin-bottom: 16px; }
.eyebrow { text-transform: uppercase; letter-spacing: .08em; font-size: 11.5px; color: var(--muted); font-weight: 600; }
h1 { margin: 4px 0 4px; font-size: 25px; letter-spacing: -.01em; }
.facts { margin: 0; color: #374151; }
.synthetic { color: #b45309; }
.facts strong { color: var(--ink); }
main { display: grid; grid-template-columns: minmax(0, 1.25fr) minmax(0, 1fr); gap: 18px; align-items: start; }
@media (max-width: 1000px) { main { grid-template-columns: 1fr; } }
.side { display: grid; gap: 18px; }
.card { background: var(--card); border: 1px solid var(--line); border-radius: 12px; padding: 14px 16px; box-shadow: 0 1px 2px rgba(17,24,39,.05); }
.card-head { display: flex; align-items: center; justify-content: space-between; gap: 10px; margin-bottom: 10px; }
h2 { margin: 0; font-size: 16px; }
.badge { font-size: 11.5px; font-weight: 600; text-transform: uppercase; letter-spacing: .06em; padding: 3px 9px; border-radius: 999px; background: #e0e7ff; color: #3730a3; }
.badge.eval { background: #dcfce7; color: #166534; }
.viewport { background: var(--view); border-radius: 9px; overflow: hidden; line-height: 0; }
canvas { display: block; width: 100%; height: auto; }
.controls { display: flex; flex-wrap: wrap; align-items: center; gap: 10px 16px; margin-top: 12px; }
button { font: inherit; font-weight: 600; min-width: 76px; padding: 6px 14px; border-radius: 8px; border: 1px solid #1d4ed8; background: var(--accent); color: #fff; cursor: pointer; }
button:hover { background: #1d4ed8; }
label { display: inline-flex; align-items: center; gap: 7px; color: #374151; }
label.slider { flex: 1 1 200px; }
label.slider input { flex: 1; accent-color: var(--accent); }
output { font-variant-numeric: tabular-nums; color: var(--ink); min-width: 8.5em; font-size: 12.5px; }
select { font: inherit; padding: 3px 6px; border-radius: 6px; border: 1px solid var(--line); }
.status-line { margin: 10px 0 0; font-weight: 600; }
.status-line .ok { color: var(--ok); } .status-line .bad { color: var(--bad); }
.hint { margin: 4px 0 0; color: var(--muted); font-size: 12px; }
.chart svg { width: 100%; height: auto; display: block; }
#curve svg { cursor: pointer; }
table.stats { width: 100%; margin-top: 12px; font-variant-numeric: tabular-nums; border-top: 1px solid var(--line); padding-top: 6px; }
table.stats tbody { display: grid; grid-template-columns: 1fr 1fr; column-gap: 28px; }
table.stats tr { display: flex; justify-content: space-between; gap: 10px; border-bottom: 1px solid #f3f4f6; padding: 4px 0; }
table.stats th { text-align: left; font-weight: 500; color: var(--muted); }
table.stats td { text-align: right; }
details summary { cursor: pointer; font-weight: 600; }
details pre { max-height: 260px; overflow: auto; background: #f9fafb; padding: 8px; border-radius: 6px; font-size: 12px; }
.empty { color: var(--muted); }
footer { margin-top: 14px; color: var(--muted); font-size: 12px; }
code { font-size: 12px; }
"###;

const MAIN_JS: &str = r###"(function () {
"use strict";
var D = JSON.parse(document.getElementById("horde-data").textContent);
var S = D.scene, NB = S.bodies.length, W = 7 * NB, dt = D.control_dt;
var cfg = D.config || {};
var MAX_SHOWN = 64, FLASH = 14, BG = [11, 18, 32];
var clips = D.clips || [];
var $ = function (id) { return document.getElementById(id); };
var canvas = $("envs"), ctx = canvas.getContext("2d");
var state = { clip: 0, frame: 0, playing: true, speed: 1, acc: 0, last: null };
var fmt = function (x, d) { return (x === null || x === undefined || !isFinite(x)) ? "–" : Number(x).toLocaleString("en-US", { minimumFractionDigits: d, maximumFractionDigits: d }); };

function bytes(b64) {
  var bin = atob(b64), n = bin.length, u = new Uint8Array(n);
  for (var i = 0; i < n; i++) u[i] = bin.charCodeAt(i);
  return u;
}
// Decoded clip: body poses per (frame, env, body), frames since the env last terminated.
function decoded(c) {
  if (c._q) return c;
  var ne = c.num_envs, nf = c.num_frames, n = nf * ne * W;
  var u = bytes(c.data), dv = new DataView(u.buffer), q = new Float32Array(n), i;
  if (c.encoding === "f32") {
    for (i = 0; i < n; i++) q[i] = dv.getFloat32(4 * i, true);
  } else {
    // constant channels (scale 0) are not stored: they are their offset
    var k = 0;
    for (i = 0; i < n; i++) {
      var d = i % W, sc = c.scale[d];
      if (sc === 0) { q[i] = c.offset[d]; continue; }
      var v = dv.getInt16(2 * k++, true);
      q[i] = v === -32768 ? NaN : c.offset[d] + sc * v;
    }
  }
  var since = null, fallsUpTo = null, everFell = null;
  if (c.terminated) {
    var b = bytes(c.terminated);
    since = new Uint16Array(nf * ne); fallsUpTo = new Uint32Array(nf); everFell = new Uint16Array(nf);
    var last = new Int32Array(ne).fill(-1), fell = new Uint8Array(ne), total = 0, ever = 0;
    for (var f = 0; f < nf; f++) {
      for (var e = 0; e < ne; e++) {
        var k = f * ne + e;
        if ((b[k >> 3] >> (k & 7)) & 1) { last[e] = f; total++; if (!fell[e]) { fell[e] = 1; ever++; } }
        since[k] = last[e] < 0 ? 65535 : Math.min(65534, f - last[e]);
      }
      fallsUpTo[f] = total; everFell[f] = ever;
    }
  }
  c._q = q; c._since = since; c._falls = fallsUpTo; c._ever = everFell;
  return c;
}

// ---- vectors and quaternions (w x y z, MuJoCo's order) ----
function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
function add(a, b, k) { return [a[0] + k * b[0], a[1] + k * b[1], a[2] + k * b[2]]; }
function unit(a) { var n = Math.sqrt(dot(a, a)) || 1; return [a[0] / n, a[1] / n, a[2] / n]; }
function qrot(q, v) {
  var w = q[0], x = q[1], y = q[2], z = q[3];
  var tx = 2 * (y * v[2] - z * v[1]), ty = 2 * (z * v[0] - x * v[2]), tz = 2 * (x * v[1] - y * v[0]);
  return [v[0] + w * tx + y * tz - z * ty, v[1] + w * ty + z * tx - x * tz, v[2] + w * tz + x * ty - y * tx];
}
function qmul(a, b) {
  return [a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
          a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
          a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]];
}
function qunit(q) { var n = Math.hypot(q[0], q[1], q[2], q[3]) || 1; return [q[0] / n, q[1] / n, q[2] / n, q[3] / n]; }

// World pose of geom g of env e at frame f of clip c: {p, ex, ey, ez}, or null if not finite.
function geomPose(c, f, e, g) {
  var p = g.pos, q = g.quat;
  if (g.body !== null && g.body !== undefined) {
    var i = ((f * c.num_envs + e) * NB + g.body) * 7, a = c._q;
    var bq = qunit([a[i + 3], a[i + 4], a[i + 5], a[i + 6]]);
    p = add([a[i], a[i + 1], a[i + 2]], qrot(bq, g.pos), 1);
    q = qmul(bq, g.quat);
  }
  if (!isFinite(p[0] + p[1] + p[2] + q[0] + q[1] + q[2] + q[3])) return null;
  q = qunit(q);
  return { p: p, ex: qrot(q, [1, 0, 0]), ey: qrot(q, [0, 1, 0]), ez: qrot(q, [0, 0, 1]) };
}
function boundRadius(g) {
  var s = g.size;
  switch (g.type) {
    case "sphere": return s[0];
    case "capsule": return s[0] + s[1];
    case "cylinder": return Math.hypot(s[0], s[1]);
    case "ellipsoid": return Math.max(s[0], s[1], s[2]);
    case "box": return Math.hypot(s[0], s[1], s[2]);
  }
  return 0;
}
// Points with radii whose spheres bound a geom tightly (a capsule's two ends,
// a box's corners), for framing the view.
function extentPoints(g, gp) {
  var s = g.size;
  switch (g.type) {
    case "capsule": case "cylinder":
      return [[add(gp.p, gp.ez, s[1]), s[0]], [add(gp.p, gp.ez, -s[1]), s[0]]];
    case "box":
      var o = [];
      for (var i = 0; i < 8; i++) o.push([add(add(add(gp.p, gp.ex, (i & 1 ? 1 : -1) * s[0]), gp.ey, (i & 2 ? 1 : -1) * s[1]), gp.ez, (i & 4 ? 1 : -1) * s[2]), 0]);
      return o;
  }
  return [[gp.p, boundRadius(g)]];
}
function bodyPos(c, f, e, b) { var i = ((f * c.num_envs + e) * NB + b) * 7; return [c._q[i], c._q[i + 1], c._q[i + 2]]; }

// ---- the camera: basis from the scene, extent from the first frame ----
var CAM = (function () {
  var m = S.camera.mode, f, up;
  if (m === "planar") {
    f = unit(S.camera.normal);
    if (Math.abs(f[2]) > 0.9) { if (f[2] > 0) f = [-f[0], -f[1], -f[2]]; up = [0, 1, 0]; }
    else { if (f[1] < -1e-9 || (Math.abs(f[1]) <= 1e-9 && f[0] < 0)) f = [-f[0], -f[1], -f[2]]; up = [0, 0, 1]; }
  } else {
    var az = 75 * Math.PI / 180, el = -24 * Math.PI / 180;
    f = [Math.cos(el) * Math.cos(az), Math.cos(el) * Math.sin(az), Math.sin(el)];
    up = [0, 0, 1];
  }
  up = unit(add(up, f, -dot(up, f)));
  var r = unit(cross(f, up));
  // bounding box of the non-plane geoms at the first frame of env 0
  var lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  var c = clips.length ? decoded(clips[0]) : null;
  S.geoms.forEach(function (g) {
    if (g.type === "plane" || g.rgba[3] <= 0) return;
    // A body's geoms need the first frame; the world's are where they are.
    if (g.body !== null && g.body !== undefined && !c) return;
    var gp = geomPose(c, 0, 0, g);
    if (!gp) return;
    extentPoints(g, gp).forEach(function (e) {
      for (var k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], e[0][k] - e[1]); hi[k] = Math.max(hi[k], e[0][k] + e[1]); }
    });
  });
  if (!(lo[0] <= hi[0])) { lo = [-1, -1, -1]; hi = [1, 1, 1]; }
  var c0 = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2];
  var ext = [(hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2, (hi[2] - lo[2]) / 2];
  var span = function (v) { return Math.abs(v[0]) * ext[0] + Math.abs(v[1]) * ext[1] + Math.abs(v[2]) * ext[2]; };
  return { mode: m, f: f, u: up, r: r, c0: c0, hr: Math.max(0.05, span(r)), hu: Math.max(0.05, span(up)),
           R: Math.max(0.05, Math.sqrt(dot(ext, ext))), fov: 45 * Math.PI / 180,
           L: unit(add(add(up, f, -0.6), r, -0.35)) };
})();

// Per clip: whether the camera follows the tracked body, and where it looks otherwise.
function viewOf(c) {
  if (c._view) return c._view;
  var tb = S.camera.track, ne = c.num_envs, nf = c.num_frames;
  var lo = [Infinity, Infinity], hi = [-Infinity, -Infinity];
  var axes = CAM.mode === "planar" ? [CAM.r] : [[1, 0, 0], [0, 1, 0]];
  for (var f = 0; f < nf; f++) for (var e = 0; e < ne; e++) {
    var p = bodyPos(c, f, e, tb);
    for (var k = 0; k < axes.length; k++) {
      var v = dot(p, axes[k]);
      if (isFinite(v)) { lo[k] = Math.min(lo[k], v); hi[k] = Math.max(hi[k], v); }
    }
  }
  var spanR = 0, mid = [0, 0];
  for (var k = 0; k < axes.length; k++) {
    if (!(lo[k] <= hi[k])) { lo[k] = hi[k] = 0; }
    spanR = Math.max(spanR, hi[k] - lo[k]); mid[k] = (lo[k] + hi[k]) / 2;
  }
  var follow = spanR > 8 * (CAM.mode === "planar" ? CAM.hr : CAM.R);
  c._view = { follow: follow, mid: mid, half: follow ? 0 : spanR / 2 };
  return c._view;
}

// A projector for one cell: world point -> [x, y, depth, pixels per metre] (null behind the camera).
function projector(c, f, e, x0, y0, w, h) {
  var v = viewOf(c), cx = x0 + w / 2, cy = y0 + h / 2, tb = S.camera.track;
  var root = bodyPos(c, f, e, tb);
  if (!isFinite(root[0] + root[1] + root[2])) root = CAM.c0;
  if (CAM.mode === "planar") {
    var s = Math.min(w / (2 * (1.7 * CAM.hr + v.half)), h / (2 * 1.7 * CAM.hu));
    var tr = v.follow ? dot(root, CAM.r) : v.mid[0], tu = dot(CAM.c0, CAM.u);
    return { s: s, target: add(add([0, 0, 0], CAM.r, tr), CAM.u, tu), cam: null, proj: function (p) {
      return [cx + s * (dot(p, CAM.r) - tr), cy - s * (dot(p, CAM.u) - tu), dot(p, CAM.f), s];
    } };
  }
  var T = v.follow ? [root[0], root[1], CAM.c0[2]] : [v.mid[0], v.mid[1], CAM.c0[2]];
  var dist = (CAM.R + v.half) / (0.6 * Math.tan(CAM.fov / 2));
  var C = add(T, CAM.f, -dist), F = (h / 2) / Math.tan(CAM.fov / 2);
  return { s: F / dist, target: T, cam: C, dist: dist, proj: function (p) {
    var d = [p[0] - C[0], p[1] - C[1], p[2] - C[2]], z = dot(d, CAM.f);
    if (z < 0.05) return null;
    return [cx + F * dot(d, CAM.r) / z, cy - F * dot(d, CAM.u) / z, z, F / z];
  } };
}

function rgb(g, k) {
  var c = g.rgba, cl = function (v) { return Math.max(0, Math.min(255, Math.round(255 * v))); };
  if (k <= 1) return "rgb(" + cl(c[0] * k) + "," + cl(c[1] * k) + "," + cl(c[2] * k) + ")";
  var t = k - 1;
  return "rgb(" + cl(c[0] + (1 - c[0]) * t) + "," + cl(c[1] + (1 - c[1]) * t) + "," + cl(c[2] + (1 - c[2]) * t) + ")";
}
// Direction on screen towards the light (up and to the left).
function lightDir2() { var x = dot(CAM.L, CAM.r), y = -dot(CAM.L, CAM.u), n = Math.hypot(x, y) || 1; return [x / n, y / n]; }
function roundFill(g, cx, cy, r) {
  var l = lightDir2(), gr = ctx.createRadialGradient(cx + 0.4 * r * l[0], cy + 0.4 * r * l[1], 0.05 * r, cx, cy, r);
  gr.addColorStop(0, rgb(g, 1.35)); gr.addColorStop(0.55, rgb(g, 1)); gr.addColorStop(1, rgb(g, 0.55));
  return gr;
}
function bandFill(g, mx, my, nx, ny, r) {
  var l = lightDir2();
  if (nx * l[0] + ny * l[1] < 0) { nx = -nx; ny = -ny; }
  var gr = ctx.createLinearGradient(mx + nx * r, my + ny * r, mx - nx * r, my - ny * r);
  gr.addColorStop(0, rgb(g, 1.3)); gr.addColorStop(0.35, rgb(g, 1)); gr.addColorStop(1, rgb(g, 0.5));
  return gr;
}
// Convex hull of 2-D points (monotone chain).
function hull(pts) {
  pts.sort(function (a, b) { return a[0] - b[0] || a[1] - b[1]; });
  var cr = function (o, a, b) { return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]); };
  var lower = [], upper = [], i;
  for (i = 0; i < pts.length; i++) { while (lower.length >= 2 && cr(lower[lower.length - 2], lower[lower.length - 1], pts[i]) <= 0) lower.pop(); lower.push(pts[i]); }
  for (i = pts.length - 1; i >= 0; i--) { while (upper.length >= 2 && cr(upper[upper.length - 2], upper[upper.length - 1], pts[i]) <= 0) upper.pop(); upper.push(pts[i]); }
  return lower.slice(0, -1).concat(upper.slice(0, -1));
}
function poly(pts) { ctx.beginPath(); ctx.moveTo(pts[0][0], pts[0][1]); for (var i = 1; i < pts.length; i++) ctx.lineTo(pts[i][0], pts[i][1]); ctx.closePath(); }
function projAll(P, pts) { var o = []; for (var i = 0; i < pts.length; i++) { var q = P.proj(pts[i]); if (!q) return null; o.push(q); } return o; }
// Whether a surface with outward normal n at point p faces the camera.
function facing(P, n, p) { return P.cam ? dot(n, add(P.cam, p, -1)) > 0 : dot(n, CAM.f) < -1e-9; }

function drawCapsule(P, g, gp) {
  var a = P.proj(add(gp.p, gp.ez, g.size[1])), b = P.proj(add(gp.p, gp.ez, -g.size[1]));
  if (!a || !b) return;
  var r1 = g.size[0] * a[3], r2 = g.size[0] * b[3], dx = b[0] - a[0], dy = b[1] - a[1], L = Math.hypot(dx, dy);
  ctx.beginPath();
  if (L <= Math.abs(r1 - r2) + 1e-6) {
    var big = r1 >= r2 ? a : b, rb = Math.max(r1, r2);
    ctx.arc(big[0], big[1], rb, 0, 2 * Math.PI);
    ctx.fillStyle = roundFill(g, big[0], big[1], rb); ctx.fill(); return;
  }
  var phi = Math.atan2(dy, dx), al = Math.acos(Math.max(-1, Math.min(1, (r1 - r2) / L)));
  ctx.arc(a[0], a[1], r1, phi + al, phi + 2 * Math.PI - al);
  ctx.arc(b[0], b[1], r2, phi - al, phi + al);
  ctx.closePath();
  ctx.fillStyle = bandFill(g, (a[0] + b[0]) / 2, (a[1] + b[1]) / 2, -dy / L, dx / L, Math.max(r1, r2));
  ctx.fill();
  ctx.strokeStyle = rgb(g, 0.45); ctx.lineWidth = 0.7; ctx.stroke();
}
function drawSphere(P, g, gp) {
  var c = P.proj(gp.p); if (!c) return;
  var r = g.size[0] * c[3];
  ctx.beginPath(); ctx.arc(c[0], c[1], r, 0, 2 * Math.PI);
  ctx.fillStyle = roundFill(g, c[0], c[1], r); ctx.fill();
}
function drawEllipsoid(P, g, gp) {
  var pts = [], s = g.size;
  for (var i = 0; i <= 8; i++) for (var j = 0; j < 16; j++) {
    var th = Math.PI * i / 8, ph = 2 * Math.PI * j / 16;
    var l = [s[0] * Math.sin(th) * Math.cos(ph), s[1] * Math.sin(th) * Math.sin(ph), s[2] * Math.cos(th)];
    pts.push(add(add(add(gp.p, gp.ex, l[0]), gp.ey, l[1]), gp.ez, l[2]));
  }
  var q = projAll(P, pts); if (!q) return;
  var c = P.proj(gp.p), h = hull(q), r = 0;
  h.forEach(function (v) { r = Math.max(r, Math.hypot(v[0] - c[0], v[1] - c[1])); });
  poly(h); ctx.fillStyle = roundFill(g, c[0], c[1], r); ctx.fill();
}
function drawCylinder(P, g, gp) {
  var ends = [[], []], N = 20;
  for (var k = 0; k < 2; k++) {
    var cc = add(gp.p, gp.ez, k ? -g.size[1] : g.size[1]);
    for (var j = 0; j < N; j++) {
      var t = 2 * Math.PI * j / N;
      ends[k].push(add(add(cc, gp.ex, g.size[0] * Math.cos(t)), gp.ey, g.size[0] * Math.sin(t)));
    }
  }
  var q0 = projAll(P, ends[0]), q1 = projAll(P, ends[1]); if (!q0 || !q1) return;
  var a = P.proj(add(gp.p, gp.ez, g.size[1])), b = P.proj(add(gp.p, gp.ez, -g.size[1]));
  var dx = b[0] - a[0], dy = b[1] - a[1], L = Math.hypot(dx, dy) || 1;
  poly(hull(q0.concat(q1)));
  ctx.fillStyle = bandFill(g, (a[0] + b[0]) / 2, (a[1] + b[1]) / 2, -dy / L, dx / L, g.size[0] * a[3]); ctx.fill();
  var top = add(gp.p, gp.ez, g.size[1]), bot = add(gp.p, gp.ez, -g.size[1]);
  var cap = facing(P, gp.ez, top) ? q0 : (facing(P, [-gp.ez[0], -gp.ez[1], -gp.ez[2]], bot) ? q1 : null);
  if (cap) { poly(cap); ctx.fillStyle = rgb(g, 1.15); ctx.fill(); ctx.strokeStyle = rgb(g, 0.5); ctx.lineWidth = 0.7; ctx.stroke(); }
}
function drawBox(P, g, gp) {
  var s = g.size, ax = [gp.ex, gp.ey, gp.ez];
  for (var k = 0; k < 3; k++) for (var sg = -1; sg <= 1; sg += 2) {
    var n = [ax[k][0] * sg, ax[k][1] * sg, ax[k][2] * sg], fc = add(gp.p, n, s[k]);
    if (!facing(P, n, fc)) continue;
    var i1 = (k + 1) % 3, i2 = (k + 2) % 3, corners = [];
    [[-1, -1], [1, -1], [1, 1], [-1, 1]].forEach(function (uv) {
      corners.push(add(add(fc, ax[i1], uv[0] * s[i1]), ax[i2], uv[1] * s[i2]));
    });
    var q = projAll(P, corners); if (!q) continue;
    poly(q); ctx.fillStyle = rgb(g, 0.55 + 0.6 * Math.max(0, dot(n, CAM.L))); ctx.fill();
    ctx.strokeStyle = rgb(g, 0.4); ctx.lineWidth = 0.7; ctx.stroke();
  }
}
// A nice grid step (1, 2 or 5 x 10^k) near x.
function niceStep(x) { var p = Math.pow(10, Math.floor(Math.log10(x))), m = x / p; return p * (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10); }
function drawPlane(P, g, gp, x0, y0, w, h) {
  var n = gp.ez;
  if (!P.cam && Math.abs(dot(n, CAM.f)) < 0.3) {
    // seen edge on: the ground as a band below its line, striped so motion shows
    var d = unit(cross(n, CAM.f)); if (dot(d, CAM.r) < 0) d = [-d[0], -d[1], -d[2]];
    var o = P.proj(gp.p), sd = [dot(d, CAM.r), -dot(d, CAM.u)], sb = [-dot(n, CAM.r), dot(n, CAM.u)];
    var big = 4 * (w + h), tc = dot(add(P.target, gp.p, -1), d), half = (w / 2) / P.s / Math.max(0.2, Math.abs(sd[0]));
    poly([[o[0] - sd[0] * big, o[1] - sd[1] * big], [o[0] + sd[0] * big, o[1] + sd[1] * big],
          [o[0] + sd[0] * big + sb[0] * big, o[1] + sd[1] * big + sb[1] * big], [o[0] - sd[0] * big + sb[0] * big, o[1] - sd[1] * big + sb[1] * big]]);
    ctx.fillStyle = rgb(g, 0.32); ctx.fill();
    var sp = niceStep(Math.max(0.05, CAM.hu * 0.7)), band = Math.max(3, 0.05 * CAM.hu * P.s);
    for (var k = Math.floor((tc - half) / sp) - 1; k <= Math.ceil((tc + half) / sp) + 1; k++) {
      var a = P.proj(add(gp.p, d, k * sp)), b = P.proj(add(gp.p, d, (k + 1) * sp));
      poly([a, b, [b[0] + sb[0] * band, b[1] + sb[1] * band], [a[0] + sb[0] * band, a[1] + sb[1] * band]]);
      ctx.fillStyle = rgb(g, (k & 1) ? 0.55 : 0.85); ctx.fill();
    }
    return;
  }
  // a checkerboard around the camera's target
  var rel = add(P.target, gp.p, -1), ca = dot(rel, gp.ex), cb = dot(rel, gp.ey);
  var rad = P.cam ? 2.2 * P.dist : Math.hypot(w, h) / 2 / P.s;
  var sp2 = niceStep(2 * rad / (P.cam ? 18 : 12)), lim = [g.size[0] > 0 ? g.size[0] : Infinity, g.size[1] > 0 ? g.size[1] : Infinity];
  var i0 = Math.floor(Math.max(-lim[0], ca - rad) / sp2), i1 = Math.ceil(Math.min(lim[0], ca + rad) / sp2);
  var j0 = Math.floor(Math.max(-lim[1], cb - rad) / sp2), j1 = Math.ceil(Math.min(lim[1], cb + rad) / sp2);
  for (var i = i0; i < i1; i++) for (var j = j0; j < j1; j++) {
    var a0 = Math.max(-lim[0], i * sp2), a1 = Math.min(lim[0], (i + 1) * sp2), b0 = Math.max(-lim[1], j * sp2), b1 = Math.min(lim[1], (j + 1) * sp2);
    var q = projAll(P, [[a0, b0], [a1, b0], [a1, b1], [a0, b1]].map(function (ab) { return add(add(gp.p, gp.ex, ab[0]), gp.ey, ab[1]); }));
    if (!q) continue;
    poly(q); ctx.fillStyle = rgb(g, ((i + j) & 1) ? 0.42 : 0.62); ctx.fill();
  }
}

function drawEnv(c, f, e, x0, y0, w, h, since) {
  ctx.save();
  ctx.beginPath(); ctx.rect(x0, y0, w, h); ctx.clip();
  var P = projector(c, f, e, x0, y0, w, h), items = [], broken = false;
  S.geoms.forEach(function (g) {
    if (g.rgba[3] <= 0) return;
    var gp = geomPose(c, f, e, g);
    if (!gp) { broken = true; return; }
    if (g.type === "plane") { drawPlane(P, g, gp, x0, y0, w, h); return; }
    var pc = P.proj(gp.p);
    if (pc) items.push({ g: g, gp: gp, z: pc[2] });
  });
  items.sort(function (a, b) { return b.z - a.z; });
  items.forEach(function (it) {
    ctx.globalAlpha = Math.max(0, Math.min(1, it.g.rgba[3]));
    switch (it.g.type) {
      case "capsule": drawCapsule(P, it.g, it.gp); break;
      case "sphere": drawSphere(P, it.g, it.gp); break;
      case "ellipsoid": drawEllipsoid(P, it.g, it.gp); break;
      case "cylinder": drawCylinder(P, it.g, it.gp); break;
      case "box": drawBox(P, it.g, it.gp); break;
    }
  });
  ctx.globalAlpha = 1;
  if (broken) {
    ctx.fillStyle = "#94a3b8"; ctx.font = Math.round(h * 0.25) + "px system-ui, sans-serif";
    ctx.textAlign = "center"; ctx.fillText("×", x0 + w / 2, y0 + h * 0.6);
  }
  if (since < FLASH) {
    ctx.fillStyle = "rgba(239,68,68," + (0.42 * (1 - since / FLASH)).toFixed(3) + ")";
    ctx.fillRect(x0, y0, w, h);
  }
  ctx.restore();
}

// Columns: few empty cells, grid roughly 1.5:1 wide.
function gridFor(ne) {
  var shown = Math.min(ne, MAX_SHOWN), best = null;
  var lo = Math.max(1, Math.floor(Math.sqrt(shown))), hi = Math.max(lo, Math.ceil(Math.sqrt(shown * 2.5)));
  for (var c = lo; c <= hi; c++) {
    var r = Math.ceil(shown / c), score = (r * c - shown) + 2 * Math.abs(c / r - 1.5);
    if (!best || score < best.score) best = { shown: shown, cols: c, rows: r, score: score };
  }
  return best;
}
function sizeCanvas(c) {
  var g = gridFor(c.num_envs);
  var cssW = Math.max(320, (canvas.parentElement && canvas.parentElement.clientWidth) || 720);
  var cellW = cssW / g.cols, cellH = Math.round(cellW * 0.68);
  var cssH = Math.max(120, cellH * g.rows);
  var dpr = window.devicePixelRatio || 1;
  var w = Math.round(cssW * dpr), h = Math.round(cssH * dpr);
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  canvas.style.height = cssH + "px";
  g.cellW = cellW; g.cellH = cssH / g.rows; g.dpr = dpr; g.cssW = cssW; g.cssH = cssH;
  return g;
}

function draw(ci, f) {
  var c = clips[ci];
  if (!c) { ctx.fillStyle = "rgb(" + BG + ")"; ctx.fillRect(0, 0, canvas.width, canvas.height); return; }
  decoded(c);
  var g = sizeCanvas(c), ne = c.num_envs;
  ctx.setTransform(g.dpr, 0, 0, g.dpr, 0, 0);
  ctx.fillStyle = "rgb(" + BG + ")"; ctx.fillRect(0, 0, g.cssW, g.cssH);
  var base = f * ne;
  for (var e = 0; e < g.shown; e++) {
    var since = c._since ? c._since[base + e] : 65535;
    drawEnv(c, f, e, (e % g.cols) * g.cellW, Math.floor(e / g.cols) * g.cellH, g.cellW, g.cellH, since);
  }
  ctx.strokeStyle = "#1e293b"; ctx.lineWidth = 1;
  for (var r = 1; r < g.rows; r++) { ctx.beginPath(); ctx.moveTo(0, r * g.cellH); ctx.lineTo(g.cssW, r * g.cellH); ctx.stroke(); }
  for (var k = 1; k < g.cols; k++) { ctx.beginPath(); ctx.moveTo(k * g.cellW, 0); ctx.lineTo(k * g.cellW, g.cssH); ctx.stroke(); }
  ctx.setTransform(1, 0, 0, 1, 0, 0);
}

function statsFor(it) {
  var s = D.iterations || [];
  for (var i = 0; i < s.length; i++) if (s[i].iteration === it) return s[i];
  return null;
}
function setText(id, t) { var el = $(id); if (el) el.textContent = t; }

function updateUi() {
  var c = clips[state.clip];
  if (!c) return;
  var ne = c.num_envs, f = state.frame, g = gridFor(ne);
  var of = c.kind === "eval" ? cfg.eval_envs : cfg.num_envs;
  setText("clip-title", (c.kind === "eval" ? "Deterministic eval · policy of iteration " + c.iteration : "Parallel training · " + c.label) +
    " · " + (typeof of === "number" && of > g.shown ? g.shown + " of " + of + " envs" : g.shown + " envs"));
  var badge = $("clip-kind"); badge.textContent = c.kind === "eval" ? "eval" : "train rollout";
  badge.className = "badge " + (c.kind === "eval" ? "eval" : "");
  $("clip").value = state.clip; $("frame").max = c.num_frames - 1; $("frame").value = f;
  setText("clip-out", (state.clip + 1) + "/" + clips.length + " · iter " + c.iteration);
  setText("frame-out", (f + 1) + "/" + c.num_frames + " · t = " + (f * dt).toFixed(2) + " s");
  var line = $("status-line");
  if (c._falls) {
    var never = ne - c._ever[f];
    line.innerHTML = "<span class='" + (never * 2 >= ne ? "ok" : "bad") + "'>" + never + " of " + ne +
      " envs have not terminated</span> since the clip began · " + c._falls[f] + " terminations so far (red flash = terminated and reset)";
  } else {
    line.textContent = ne + " envs" + (viewOf(c).follow ? " · the camera follows " + S.bodies[S.camera.track] : "");
  }
  var s = statsFor(c.iteration), rows = [];
  rows.push(["iteration", c.iteration + (D.iterations && D.iterations.length ? " of " + D.iterations[D.iterations.length - 1].iteration : "")]);
  if (s) {
    rows.push(["env-steps so far", fmt(s.env_steps, 0)]);
    rows.push(["train return (mean)", fmt(s.episode_return_mean, 1)]);
    if (s.eval_return !== null && s.eval_return !== undefined) rows.push(["eval return", fmt(s.eval_return, 1)]);
    rows.push(["env-steps / sec", fmt(s.env_steps_per_sec, 0)]);
    if (s.policy_loss != null) rows.push(["policy loss", fmt(s.policy_loss, 4)]);
    if (s.value_loss != null) rows.push(["value loss", fmt(s.value_loss, 3)]);
    if (s.entropy != null) rows.push(["entropy", fmt(s.entropy, 3)]);
    if (s.approx_kl != null) rows.push(["approx KL", fmt(s.approx_kl, 4)]);
  }
  if (D.eval) rows.push(["final deterministic eval", fmt(D.eval.mean_return, 1) + " (" + D.eval.num_episodes + " episodes)"]);
  var tb = document.querySelector("#iter-stats tbody");
  if (tb) {
    tb.textContent = "";
    rows.forEach(function (r) {
      var tr = document.createElement("tr"), th = document.createElement("th"), td = document.createElement("td");
      th.textContent = r[0]; td.textContent = r[1]; tr.appendChild(th); tr.appendChild(td); tb.appendChild(tr);
    });
  }
  moveCursor(c.iteration);
  $("play").textContent = state.playing ? "Pause" : "Play";
}

// Learning-curve cursor, positioned from the plot area's data-* mapping.
var area = document.querySelector("#curve .plot-area");
function xToPx(x) {
  var a = area.dataset, x0 = +a.xMin, x1 = +a.xMax, t = a.xScale === "log2" ? (Math.log2(x) - Math.log2(x0)) / (Math.log2(x1) - Math.log2(x0)) : (x - x0) / (x1 - x0);
  return +a.left + t * +a.width;
}
function moveCursor(it) {
  if (!area) return;
  var cur = area.querySelector(".cursor");
  if (!cur) return;
  var px = xToPx(it);
  cur.setAttribute("x1", px); cur.setAttribute("x2", px); cur.setAttribute("visibility", "visible");
}
if (area) {
  var svgEl = area.ownerSVGElement;
  svgEl.addEventListener("click", function (ev) {
    if (!clips.length) return;
    var r = svgEl.getBoundingClientRect(), vb = svgEl.viewBox.baseVal;
    var px = (ev.clientX - r.left) * vb.width / r.width;
    var best = 0, bd = Infinity;
    clips.forEach(function (c, i) { var d = Math.abs(xToPx(c.iteration) - px); if (d < bd) { bd = d; best = i; } });
    select(best, 0);
  });
}

function select(ci, f) {
  state.clip = Math.max(0, Math.min(clips.length - 1, ci));
  var c = clips[state.clip];
  state.frame = c ? Math.max(0, Math.min(c.num_frames - 1, f)) : 0;
  state.acc = 0;
  draw(state.clip, state.frame); updateUi();
}

function tick(ts) {
  if (state.playing && clips.length) {
    if (state.last !== null) state.acc += Math.min(0.25, (ts - state.last) / 1000) * state.speed;
    var steps = Math.floor(state.acc / dt);
    if (steps > 0) {
      state.acc -= steps * dt;
      var c = clips[state.clip], f = state.frame + steps;
      if (f >= c.num_frames) {
        if ($("advance").checked) select((state.clip + 1) % clips.length, 0); else select(state.clip, 0);
      } else select(state.clip, f);
    }
  }
  state.last = ts;
  window.requestAnimationFrame(tick);
}

$("play").addEventListener("click", function () { state.playing = !state.playing; state.last = null; updateUi(); });
$("clip").addEventListener("input", function () { select(+this.value, 0); });
$("frame").addEventListener("input", function () { state.playing = false; select(state.clip, +this.value); });
$("speed").addEventListener("change", function () { state.speed = +this.value; });
document.addEventListener("keydown", function (ev) {
  if (ev.target && ev.target.tagName === "SELECT") return;
  if (ev.key === " ") { ev.preventDefault(); $("play").click(); }
  else if (ev.key === "ArrowRight") { state.playing = false; select(state.clip, state.frame + 1); }
  else if (ev.key === "ArrowLeft") { state.playing = false; select(state.clip, state.frame - 1); }
  else if (ev.key === "]") select(state.clip + 1, 0);
  else if (ev.key === "[") select(state.clip - 1, 0);
});
window.addEventListener("resize", function () { draw(state.clip, state.frame); });
$("clip").max = Math.max(0, clips.length - 1);
setText("config", JSON.stringify(cfg, null, 2));

// ---- self-check: draw two frames, count non-background pixels ----
var probe = document.createElement("canvas"), pctx = probe.getContext("2d", { willReadFrequently: true });
function nonBlank() {
  var w = canvas.width, h = canvas.height;
  probe.width = w; probe.height = h; pctx.drawImage(canvas, 0, 0);
  var px = pctx.getImageData(0, 0, w, h).data, n = 0, hash = 0;
  for (var i = 0; i < px.length; i += 4) {
    if (Math.abs(px[i] - BG[0]) + Math.abs(px[i + 1] - BG[1]) + Math.abs(px[i + 2] - BG[2]) > 24) { n++; hash = (hash * 31 + i) | 0; }
  }
  return { n: n, hash: hash, total: w * h };
}
var check = { status: "fail", errors: [], clips: clips.length };
try {
  if (!clips.length) throw new Error("the recording has no clips to draw");
  draw(0, 0);
  var a = nonBlank();
  var lc = clips.length - 1, lf = Math.floor((clips[lc].num_frames - 1) * 0.6);
  if (lc === 0 && lf === 0) lf = clips[0].num_frames - 1;
  draw(lc, lf);
  var b = nonBlank();
  check.nonblank_first = a.n; check.nonblank_later = b.n; check.canvas_pixels = a.total;
  check.frames_differ = a.hash !== b.hash;
  check.envs_shown = gridFor(clips[0].num_envs).shown; check.camera = S.camera.mode;
  check.learning_curve = !!area; check.sweep = !!document.querySelector("#sweep svg");
  var okPixels = a.n >= 0.005 * a.total && b.n >= 0.005 * b.total;
  check.status = okPixels && (check.frames_differ || clips[lc].num_frames === 1) ? "ok" : "fail";
  if (!okPixels) check.reason = "canvas looks blank";
  else if (check.status !== "ok") check.reason = "frames do not change";
} catch (e) {
  check.status = "fail"; check.reason = String(e && e.message || e);
}
check.errors = window.__hordeErrors.slice();
if (check.errors.length) check.status = "error";
var sc = $("selfcheck");
sc.textContent = JSON.stringify(check);
Object.keys(check).forEach(function (k) { if (typeof check[k] !== "object") sc.dataset[k.replace(/_([a-z])/g, function (m, l) { return l.toUpperCase(); })] = String(check[k]); });
document.body.dataset.nonblank = String(check.nonblank_first);
document.body.dataset.status = check.status;

// Start where the URL fragment says (e.g. #clip=3&frame=40&paused), else at the start.
var h = {};
(location.hash || "").replace(/^#/, "").split("&").forEach(function (kv) { if (kv) { var p = kv.split("="); h[p[0]] = p.length > 1 ? p[1] : true; } });
if (h.paused) state.playing = false;
if (clips.length) select(parseInt(h.clip || "0", 10) || 0, parseInt(h.frame || "0", 10) || 0);
window.requestAnimationFrame(tick);
})();
"###;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::{IterationStats, Recorder};
    use crate::sweep_analysis::SweepPoint;

    fn recording(with_sweep: bool) -> Recording {
        let mut r = Recorder::new(
            "cartpole",
            crate::recording::tests::scene(1),
            0.02,
            serde_json::json!({"seed": 0, "num_envs": 4, "note": "</script><script>alert(1)</script>"}),
        )
        .unwrap();
        r.set_solve_threshold(Some(350.0));
        for it in 0..3u32 {
            r.begin_clip(&format!("iteration {it}"), it, 4).unwrap();
            for f in 0..10 {
                let q: Vec<f32> = (0..4)
                    .flat_map(|e| {
                        let a = 0.01 * (f as f32 + e as f32).sin();
                        [0.1 * e as f32, 0.0, 1.0, a.cos(), 0.0, a.sin(), 0.0]
                    })
                    .collect();
                r.push_frame_with_terminated(&q, &[f == 5, false, false, false])
                    .unwrap();
            }
            r.end_clip().unwrap();
            r.push_iteration(IterationStats {
                iteration: it,
                env_steps: u64::from(it + 1) * 40,
                episode_return_mean: Some(10.0 * f64::from(it + 1)),
                eval_return: None,
                env_steps_per_sec: 1000.0,
                policy_loss: Some(0.1),
                value_loss: None,
                entropy: None,
                approx_kl: None,
            })
            .unwrap();
        }
        r.set_eval(400.0, 4).unwrap();
        if with_sweep {
            r.set_sweep(vec![
                SweepPoint {
                    num_envs: 16,
                    env_steps_per_sec: 1e4,
                },
                SweepPoint {
                    num_envs: 64,
                    env_steps_per_sec: 3e4,
                },
            ])
            .unwrap();
        }
        r.finish()
    }

    #[test]
    fn page_is_self_contained_and_embeds_the_data() {
        let rec = recording(true);
        let page = render_page(&rec);
        assert!(page.starts_with("<!DOCTYPE html>"));
        // No external resources of any kind.
        for bad in [
            "src=",
            "<link",
            "@import",
            "url(",
            "fetch(",
            "XMLHttpRequest",
            "https://",
        ] {
            assert!(!page.contains(bad), "page contains {bad:?}");
        }
        for (i, _) in page.match_indices("http://") {
            assert!(
                page[i..].starts_with("http://www.w3.org/2000/svg"),
                "{}",
                &page[i..i + 40]
            );
        }
        // The data block parses back to the same recording.
        let start = page
            .find("<script type=\"application/json\" id=\"horde-data\">")
            .unwrap();
        let body = &page[start..];
        let json = &body[body.find('>').unwrap() + 1..body.find("</script>").unwrap()];
        let back = Recording::from_json(json).unwrap();
        assert_eq!(back, rec);
        // The hostile config string cannot close the script element.
        assert_eq!(page.matches("</script>").count(), 3);
        assert!(page.contains("data-series=\"episode_return\""));
        assert!(page.contains("id=\"sweep\""));
        assert!(page.contains("deterministic eval <strong>400.0</strong> over 4 episodes — solves"));
        assert!(page.contains("cartpole · 4 envs learning at once"));
        assert!(page.contains("id=\"selfcheck\""));
        assert!(page.contains("horde · recorded run · seed 0"));
        let mut synth = rec.clone();
        synth.config["synthetic"] = true.into();
        assert!(render_page(&synth).contains("synthetic test recording, not a training run"));
    }

    /// `horde replay` panicked on a recording whose eval return was +-1e300
    /// (a label wider than the chart reached `f64::clamp` with min > max).
    #[test]
    fn extreme_and_non_finite_values_render() {
        let extremes = [
            1e300,
            -1e300,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for &v in &extremes {
            for &w in &extremes {
                let mut rec = recording(false);
                if let Some(e) = &mut rec.eval {
                    e.mean_return = v;
                }
                rec.iterations[1].episode_return_mean = Some(w);
                rec.iterations[2].env_steps_per_sec = w;
                let page = render_page(&rec);
                let start = page.find("<div id=\"curve\"").unwrap_or(0);
                let chart = &page[start..start + page[start..].find("</div>").unwrap_or(0)];
                for bad in ["NaN", "inf"] {
                    assert!(
                        !chart.contains(bad),
                        "eval {v}, return {w}: {bad} in the chart"
                    );
                }
            }
        }
        let mut rec = recording(false);
        rec.eval.as_mut().unwrap().mean_return = 1e300;
        assert!(render_page(&rec).contains("<strong>1.00e300</strong>"));
    }

    #[test]
    fn optional_parts_are_left_out() {
        let page = render_page(&recording(false));
        assert!(!page.contains("id=\"sweep\""));
        let mut empty = recording(false);
        empty.clips.clear();
        empty.iterations.clear();
        empty.eval = None;
        let page = render_page(&empty);
        assert!(page.contains("has no clips"));
        assert!(page.contains("No iteration statistics recorded"));
    }
}
