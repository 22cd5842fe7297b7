//! The report as one HTML file: a station gallery, the map graph, a timeline per video and
//! the evaluation. Styles, the graph and the timelines are inline (CSS and SVG); thumbnails
//! are referenced relative to the file (`keyframes/…`), so it opens from disk with no
//! server and no network, and a map of many stations loads its images lazily.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use egomap_map::{Map, StationId};

use crate::inputs::{ReportInputs, VisitLine};
use crate::keyframes::{Keyframe, Role};
use crate::Result;

/// Tables longer than this show their first rows and say how many were left out.
const MAX_TABLE_ROWS: usize = 400;
/// Contingency columns shown; the rest are summed into "other".
const MAX_TABLE_COLS: usize = 60;

/// Escape text for HTML content and attribute values.
fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// A station's colour: hues spread by the golden angle, so neighbours in id differ.
pub fn station_colour(s: StationId) -> String {
    let hue = (f64::from(s) * 137.507_764) % 360.0;
    format!("hsl({hue:.0},62%,52%)")
}

/// `1 h 02 min`, `3 min 05 s`, `12.0 s`.
fn duration(secs: f64) -> String {
    let s = secs.max(0.0);
    if s >= 3600.0 {
        format!(
            "{} h {:02} min",
            (s / 3600.0) as u64,
            ((s % 3600.0) / 60.0) as u64
        )
    } else if s >= 60.0 {
        format!("{} min {:02} s", (s / 60.0) as u64, (s % 60.0) as u64)
    } else {
        format!("{s:.1} s")
    }
}

/// `hh:mm:ss` of a time in a video.
fn clock(secs: f64) -> String {
    let s = secs.max(0.0) as u64;
    format!("{}:{:02}:{:02}", s / 3600, (s / 60) % 60, s % 60)
}

const STYLE: &str = r#"
body{font:14px/1.4 "DejaVu Sans",sans-serif;margin:0;background:#f4f4f2;color:#222}
header{background:#263238;color:#fff;padding:12px 24px}
header h1{margin:0;font-size:22px} header p{margin:4px 0 0;opacity:.8}
nav a{color:#cfe;margin-right:14px}
main{padding:0 24px 40px} h2{margin:28px 0 10px;border-bottom:2px solid #ccc}
.gallery{display:grid;grid-template-columns:repeat(auto-fill,minmax(360px,1fr));gap:14px}
.card{background:#fff;border-radius:6px;box-shadow:0 1px 3px #0003;padding:10px;border-top:6px solid var(--c)}
.card.hl{outline:3px solid var(--c)}
.card h3{margin:0 0 6px;font-size:17px}
.card dl{display:grid;grid-template-columns:auto 1fr;gap:1px 10px;margin:6px 0;font-size:13px}
.card dt{color:#666} .card dd{margin:0}
.thumbs{display:flex;flex-wrap:wrap;gap:4px;margin:4px 0}
.thumbs figure{margin:0;font-size:11px;color:#555;text-align:center}
.thumbs img{display:block;width:96px;height:auto;border-radius:3px;background:#ddd}
.view{border-left:3px solid #ddd;padding-left:6px;margin:6px 0}
.none{color:#888;font-style:italic}
svg text{font:11px "DejaVu Sans",sans-serif}
.timeline{background:#fff;border-radius:6px;padding:8px;margin-bottom:12px;box-shadow:0 1px 3px #0002}
table{border-collapse:collapse;background:#fff;font-size:12px}
td,th{border:1px solid #ddd;padding:2px 6px;text-align:right}
th{background:#eee} td.l,th.l{text-align:left}
.legend span{display:inline-block;margin-right:12px}
.sw{display:inline-block;width:12px;height:12px;vertical-align:middle;margin-right:4px;border-radius:2px}
"#;

/// Highlights a station's card when its node or a visit of it is clicked; nothing else
/// depends on it, so the page reads the same without scripts.
const SCRIPT: &str = r#"
document.addEventListener('click', function (e) {
  var t = e.target.closest('[data-station]');
  if (!t || t.classList.contains('card')) return;
  var s = t.getAttribute('data-station');
  document.querySelectorAll('.card.hl').forEach(function (c) { c.classList.remove('hl'); });
  var card = document.getElementById('station-' + s);
  if (card) { card.classList.add('hl'); card.scrollIntoView({behavior: 'smooth', block: 'center'}); }
});
"#;

/// The report for `map` and what `inputs` hold, titled `title`.
pub fn render(map: &Map, inputs: &ReportInputs, title: &str) -> Result<String> {
    let m = map.num_stations();
    let mut frames_by_station: BTreeMap<StationId, Vec<&Keyframe>> = BTreeMap::new();
    if let Some(idx) = &inputs.keyframes {
        for k in &idx.keyframes {
            frames_by_station.entry(k.station).or_default().push(k);
        }
    }
    // A station's face: the best-fitting frame of its most updated view, else its best.
    let mut face: BTreeMap<StationId, &Keyframe> = BTreeMap::new();
    for s in 0..m as StationId {
        let mut views = map.views(s)?;
        views.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
        let kfs = frames_by_station.get(&s).map(Vec::as_slice).unwrap_or(&[]);
        let pick = views
            .iter()
            .find_map(|v| {
                kfs.iter()
                    .filter(|k| k.view == Some(v.0) && k.roles.contains(&Role::View))
                    .max_by(|a, b| a.fit.total_cmp(&b.fit))
            })
            .or_else(|| kfs.iter().max_by(|a, b| a.fit.total_cmp(&b.fit)));
        if let Some(k) = pick {
            face.insert(s, k);
        }
    }
    let videos = video_order(&inputs.visits);
    let total_time: f64 = videos.iter().map(|v| video_duration(v, inputs)).sum();

    let mut h = String::with_capacity(64 * 1024);
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width,initial-scale=1\">\
         <title>{t}</title><style>{STYLE}</style></head><body>\
         <header><h1>{t}</h1><p>{m} stations, {v} visits over {nv} video(s), {dur} of video. \
         Stations are numbered in the order the map created them.</p>\
         <nav><a href=\"#gallery\">Stations</a><a href=\"#graph\">Map graph</a>\
         <a href=\"#timelines\">Timelines</a>{evalnav}</nav></header><main>",
        t = esc(title),
        v = inputs.visits.len(),
        nv = videos.len(),
        dur = duration(total_time),
        evalnav = if inputs.evaluation.is_some() {
            "<a href=\"#evaluation\">Evaluation</a>"
        } else {
            ""
        },
    );
    gallery(&mut h, map, &frames_by_station, inputs)?;
    graph(&mut h, map, &face)?;
    timelines(&mut h, &videos, inputs);
    if let Some(e) = &inputs.evaluation {
        evaluation(&mut h, e);
    }
    let _ = writeln!(h, "</main><script>{SCRIPT}</script></body></html>");
    Ok(h)
}

fn video_order(visits: &[VisitLine]) -> Vec<String> {
    let mut videos: Vec<String> = Vec::new();
    for v in visits {
        if !videos.contains(&v.video) {
            videos.push(v.video.clone());
        }
    }
    videos
}

fn video_duration(video: &str, inputs: &ReportInputs) -> f64 {
    let last_visit = inputs
        .visits
        .iter()
        .filter(|v| v.video == video)
        .map(|v| v.end_time)
        .fold(0.0, f64::max);
    inputs
        .motion
        .get(video)
        .map_or(last_visit, |c| c.duration.max(last_visit))
}

fn thumb(h: &mut String, k: &Keyframe, caption: &str) {
    let _ = write!(
        h,
        "<figure><img src=\"{f}\" width=\"{w}\" height=\"{ht}\" loading=\"lazy\" \
         alt=\"{alt}\" title=\"{alt}\"><figcaption>{c}</figcaption></figure>",
        f = esc(&k.file),
        w = k.width,
        ht = k.height,
        alt = esc(&format!(
            "station {} view {} — {} frame {} at {} (fit {:.0} nats)",
            k.station,
            k.view.map_or("-".into(), |v| v.to_string()),
            k.video,
            k.frame,
            clock(k.time),
            k.fit
        )),
        c = esc(caption),
    );
}

fn gallery(
    h: &mut String,
    map: &Map,
    frames: &BTreeMap<StationId, Vec<&Keyframe>>,
    inputs: &ReportInputs,
) -> Result<()> {
    let _ = write!(
        h,
        "<h2 id=\"gallery\">Stations</h2><p>Each station with the frames that fit its views \
         best (log-likelihood over the prior view; at most {} per view, for its {} most \
         updated views) and the best frame of each of its last {} visits.</p>\
         <div class=\"gallery\">",
        inputs.keyframes.as_ref().map_or(3, |k| k.bounds.per_view),
        inputs
            .keyframes
            .as_ref()
            .map_or(12, |k| k.bounds.views_per_station),
        inputs
            .keyframes
            .as_ref()
            .map_or(8, |k| k.bounds.visits_per_station),
    );
    for s in 0..map.num_stations() as StationId {
        let ctx = map.station_context(s)?;
        let hist = map.history(s)?;
        let total: f64 = hist.iter().map(|r| r.duration).sum();
        let close = inputs
            .visits
            .iter()
            .filter(|v| v.station == s && v.close)
            .count();
        let _ = write!(
            h,
            "<section class=\"card\" id=\"station-{s}\" data-station=\"{s}\" style=\"--c:{c}\">\
             <h3>Station {s}</h3><dl>\
             <dt>visits</dt><dd>{n}{closed}</dd>\
             <dt>time here</dt><dd>{total}</dd>\
             <dt>usual stay</dt><dd>{usual}</dd>\
             <dt>last visit</dt><dd>{last}</dd>\
             <dt>comes from</dt><dd>{pred}</dd>\
             <dt>goes to</dt><dd>{succ}</dd></dl>",
            c = station_colour(s),
            n = ctx.visits,
            closed = if close > 0 {
                format!(" ({close} low-confidence)")
            } else {
                String::new()
            },
            total = duration(total),
            usual = ctx.median_dwell.map_or("-".into(), |d| format!(
                "{} (median; mean {})",
                duration(d),
                duration(ctx.mean_dwell.unwrap_or(d))
            )),
            last = ctx.last_visit.as_ref().map_or("-".into(), |r| esc(&format!(
                "{} at {}, {}",
                r.video_id,
                clock(r.start_time),
                duration(r.duration)
            ))),
            pred = neighbours(&ctx.predecessors),
            succ = neighbours(&ctx.successors),
        );
        let mine = frames.get(&s).map(Vec::as_slice).unwrap_or(&[]);
        let mut views = map.views(s)?;
        views.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
        let _ = write!(h, "<div>{} view(s)</div>", views.len());
        let mut shown_any = false;
        for (v, updates) in &views {
            let of_view: Vec<&&Keyframe> = mine
                .iter()
                .filter(|k| k.view == Some(*v) && k.roles.contains(&Role::View))
                .collect();
            if of_view.is_empty() {
                continue;
            }
            shown_any = true;
            let _ = write!(
                h,
                "<div class=\"view\">view {v} · {updates} frames learnt<div class=\"thumbs\">"
            );
            for k in of_view {
                thumb(h, k, &format!("{:.0} nats", k.fit));
            }
            h.push_str("</div></div>");
        }
        let visit_frames: Vec<&&Keyframe> = mine
            .iter()
            .filter(|k| k.roles.contains(&Role::Visit))
            .collect();
        if !visit_frames.is_empty() {
            shown_any = true;
            h.push_str("<div class=\"view\">recent visits<div class=\"thumbs\">");
            for k in visit_frames {
                thumb(h, k, &format!("{} {}", k.video, clock(k.time)));
            }
            h.push_str("</div></div>");
        }
        if !shown_any {
            h.push_str(
                "<p class=\"none\">No keyframes (the map was built without pixels, e.g. by \
                 <code>egomap map</code>, or from an earlier map).</p>",
            );
        }
        h.push_str("</section>");
    }
    h.push_str("</div>");
    Ok(())
}

fn neighbours(list: &[(StationId, u64, f64)]) -> String {
    if list.is_empty() {
        return "-".into();
    }
    list.iter()
        .take(3)
        .map(|(s, n, share)| {
            format!(
                "<a href=\"#station-{s}\" data-station=\"{s}\">{s}</a> ({n}×, {:.0} %)",
                share * 100.0
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn graph(h: &mut String, map: &Map, face: &BTreeMap<StationId, &Keyframe>) -> Result<()> {
    let m = map.num_stations();
    let node = 56.0f64;
    let r = if m <= 1 {
        0.0
    } else {
        // Nodes on a circle, a node's width apart at least.
        (m as f64 * (node + 14.0) / std::f64::consts::TAU).max(120.0)
    };
    let size = 2.0 * r + node + 40.0;
    let c = size / 2.0;
    let pos = |s: usize| {
        let a = std::f64::consts::TAU * s as f64 / m.max(1) as f64 - std::f64::consts::FRAC_PI_2;
        (c + r * a.cos(), c + r * a.sin())
    };
    let _ = write!(
        h,
        "<h2 id=\"graph\">Map graph</h2><p>Stations with their most typical frame; an arrow \
         for each move between stations seen, thicker the more often. Click a station to \
         find its card.</p><svg id=\"map-graph\" width=\"{size:.0}\" height=\"{size:.0}\" \
         viewBox=\"0 0 {size:.0} {size:.0}\" xmlns=\"http://www.w3.org/2000/svg\">\
         <defs><marker id=\"arrow\" viewBox=\"0 0 10 10\" refX=\"10\" refY=\"5\" \
         markerWidth=\"9\" markerHeight=\"9\" markerUnits=\"userSpaceOnUse\" orient=\"auto-start-reverse\">\
         <path d=\"M0,0L10,5L0,10z\" fill=\"#555\"/></marker></defs>"
    );
    let mut max_n = 1u64;
    let mut edges = Vec::new();
    for s in 0..m as StationId {
        for (t, n, _) in map.station_context(s)?.successors {
            if t != s {
                max_n = max_n.max(n);
                edges.push((s, t, n));
            }
        }
    }
    for (s, t, n) in edges {
        let (a, b) = (pos(s as usize), pos(t as usize));
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = (dx * dx + dy * dy).sqrt().max(1.0);
        let k = node / 2.0 + 2.0;
        // Bend each direction to its own side, so a→b and b→a do not overlap.
        let (mx, my) = ((a.0 + b.0) / 2.0 - dy * 0.12, (a.1 + b.1) / 2.0 + dx * 0.12);
        let w = 1.0 + 4.0 * (n as f64).ln_1p() / (max_n as f64).ln_1p();
        let _ = write!(
            h,
            "<path d=\"M{:.1},{:.1} Q{mx:.1},{my:.1} {:.1},{:.1}\" fill=\"none\" stroke=\"#555\" \
             stroke-opacity=\"0.55\" stroke-width=\"{w:.1}\" marker-end=\"url(#arrow)\">\
             <title>{s} → {t}: {n}×</title></path>",
            a.0 + dx / len * k,
            a.1 + dy / len * k,
            b.0 - dx / len * k,
            b.1 - dy / len * k,
        );
    }
    for s in 0..m {
        let (x, y) = pos(s);
        let id = s as StationId;
        let _ = write!(
            h,
            "<g class=\"node\" data-station=\"{s}\" style=\"cursor:pointer\">\
             <title>station {s}: {} visit(s)</title>\
             <circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"{r2:.1}\" fill=\"#fff\" stroke=\"{col}\" \
             stroke-width=\"5\"/>",
            map.history(id)?.len(),
            r2 = node / 2.0,
            col = station_colour(id),
        );
        if let Some(k) = face.get(&id) {
            let _ = write!(
                h,
                "<clipPath id=\"clip-{s}\"><circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"{r3:.1}\"/>\
                 </clipPath><image href=\"{f}\" x=\"{ix:.1}\" y=\"{iy:.1}\" width=\"{d:.1}\" \
                 height=\"{d:.1}\" preserveAspectRatio=\"xMidYMid slice\" \
                 clip-path=\"url(#clip-{s})\"/>",
                r3 = node / 2.0 - 2.5,
                f = esc(&k.file),
                ix = x - node / 2.0,
                iy = y - node / 2.0,
                d = node,
            );
        }
        let _ = write!(
            h,
            "<text x=\"{x:.1}\" y=\"{ty:.1}\" text-anchor=\"middle\" font-weight=\"bold\">{s}</text></g>",
            ty = y + node / 2.0 + 13.0
        );
    }
    h.push_str("</svg>");
    Ok(())
}

fn timelines(h: &mut String, videos: &[String], inputs: &ReportInputs) {
    let _ = write!(
        h,
        "<h2 id=\"timelines\">Timelines</h2><p class=\"legend\">Visits coloured by station \
         (click one for its station); grey: between visits (transitions); \
         <span><span class=\"sw\" style=\"background:#fff;border:2px dashed #d00\"></span>\
         low-confidence decision (column <code>close</code> of visits.csv)</span>\
         <span><span class=\"sw\" style=\"background:#000\"></span>β̂, the smoothed zoom, \
         when the motion file was kept (<code>--keep-intermediates</code>); above the dashed \
         line the head moves forward</span></p>"
    );
    let width = 1000.0f64;
    for v in videos {
        let dur = video_duration(v, inputs).max(1e-6);
        let x = |t: f64| (t / dur * width).clamp(0.0, width);
        let curve = inputs.motion.get(v);
        let height = if curve.is_some() { 100.0 } else { 46.0 };
        let _ = write!(
            h,
            "<div class=\"timeline\" data-video=\"{ve}\"><b>{ve}</b> · {d}\
             <svg width=\"100%\" viewBox=\"-4 0 {w:.0} {height:.0}\" preserveAspectRatio=\"none\" \
             height=\"{height:.0}\" xmlns=\"http://www.w3.org/2000/svg\">\
             <rect x=\"0\" y=\"8\" width=\"{width:.0}\" height=\"26\" fill=\"#ddd\"/>",
            ve = esc(v),
            d = duration(dur),
            w = width + 8.0,
        );
        for vl in inputs.visits.iter().filter(|x| &x.video == v) {
            let (a, b) = (x(vl.start_time), x(vl.end_time));
            let _ = write!(
                h,
                "<rect class=\"visit\" data-station=\"{s}\" x=\"{a:.2}\" y=\"8\" \
                 width=\"{wv:.2}\" height=\"26\" fill=\"{c}\"{stroke}>\
                 <title>station {s}{new}: {t0}–{t1} ({d}), posterior {p:.2}{share}{close}</title></rect>",
                s = vl.station,
                wv = (b - a).max(0.8),
                c = station_colour(vl.station),
                stroke = if vl.close {
                    " stroke=\"#d00\" stroke-width=\"2\" stroke-dasharray=\"3 2\""
                } else {
                    ""
                },
                new = if vl.is_new { " (new)" } else { "" },
                t0 = clock(vl.start_time),
                t1 = clock(vl.end_time),
                d = duration(vl.end_time - vl.start_time),
                p = vl.posterior,
                share = vl
                    .own_share
                    .map_or(String::new(), |s| format!(", own share {s:.2}")),
                close = if vl.close { ", low confidence" } else { "" },
            );
            if b - a > 18.0 {
                let _ = write!(
                    h,
                    "<text x=\"{:.1}\" y=\"25\" text-anchor=\"middle\" fill=\"#fff\" \
                     pointer-events=\"none\">{}</text>",
                    (a + b) / 2.0,
                    vl.station
                );
            }
        }
        if let Some(c) = curve {
            let (lo, hi) = c
                .points
                .iter()
                .fold((1.0f64, 1.012f64), |(l, u), p| (l.min(p.1), u.max(p.1)));
            let y = |b: f64| 96.0 - (b - lo) / (hi - lo).max(1e-9) * 54.0;
            let pts: Vec<String> = c
                .points
                .iter()
                .map(|p| format!("{:.1},{:.1}", x(p.0), y(p.1)))
                .collect();
            let _ = write!(
                h,
                "<line x1=\"0\" x2=\"{width:.0}\" y1=\"{ty:.1}\" y2=\"{ty:.1}\" stroke=\"#888\" \
                 stroke-dasharray=\"4 3\"/><polyline class=\"beta\" fill=\"none\" stroke=\"#000\" \
                 stroke-width=\"1\" points=\"{}\"/>",
                pts.join(" "),
                ty = y(1.008),
            );
        }
        h.push_str("</svg>");
        if curve.is_none() {
            if let Some(p) = inputs.beta_plots.get(v) {
                let _ = write!(
                    h,
                    "<details><summary>β̂ plot</summary><img src=\"{}\" alt=\"β̂ of {}\" \
                     style=\"max-width:100%\"></details>",
                    esc(p),
                    esc(v)
                );
            }
        }
        h.push_str("</div>");
    }
}

fn evaluation(h: &mut String, e: &crate::inputs::Evaluation) {
    let r = &e.report;
    let s = &r.scores;
    let m = &r.matching;
    let _ = write!(
        h,
        "<h2 id=\"evaluation\">Evaluation against the ground truth</h2>\
         <p>Scored: {scored}. {deg}</p><table id=\"scores\"><tr><th class=\"l\">score</th>\
         <th>value</th></tr>\
         <tr><td class=\"l\">AMI (max normaliser, the paper's eq 20)</td><td>{ami:.3}</td></tr>\
         <tr><td class=\"l\">learned / true stations</td><td>{ls} / {ts}</td></tr>\
         <tr><td class=\"l\">matched visit pairs</td><td>{pairs}</td></tr>\
         <tr><td class=\"l\">predicted visits matching no true visit</td><td>{up}</td></tr>\
         <tr><td class=\"l\">true visits no predicted visit overlaps</td><td>{mt}</td></tr>\
         </table><details><summary>every score (JSON)</summary><pre>{json}</pre></details>",
        scored = esc(&e.scored),
        deg = r.degenerate().map(|d| esc(&d)).unwrap_or_default(),
        ami = r.ami(),
        ls = r.learned_station_count(),
        ts = r.truth_station_count(),
        pairs = m.pairs.len(),
        up = m.unmatched_predicted,
        mt = m.missed_truth,
        json = esc(&serde_json::to_string_pretty(&s).unwrap_or_default()),
    );
    // Contingency table: rows true stations, columns learned.
    let dense = r.contingency.dense();
    let cols = r.learned_stations.len().min(MAX_TABLE_COLS);
    h.push_str(
        "<h3>Contingency table</h3><p>Rows: true stations; columns: learned stations; \
                cells: matched visit pairs.</p><table id=\"contingency\"><tr><th></th>",
    );
    for l in &r.learned_stations[..cols] {
        let _ = write!(h, "<th data-station=\"{l}\">{}</th>", esc(l));
    }
    if cols < r.learned_stations.len() {
        h.push_str("<th>other</th>");
    }
    h.push_str("</tr>");
    for (i, t) in r.truth_stations.iter().enumerate() {
        let _ = write!(h, "<tr><th class=\"l\">{}</th>", esc(t));
        let row = &dense[i];
        for &c in &row[..cols] {
            if c == 0 {
                h.push_str("<td></td>");
            } else {
                let _ = write!(h, "<td>{c}</td>");
            }
        }
        if cols < row.len() {
            let _ = write!(h, "<td>{}</td>", row[cols..].iter().sum::<u64>());
        }
        h.push_str("</tr>");
    }
    h.push_str("</table>");
    let _ = write!(
        h,
        "<h3>Matched pairs</h3><table id=\"pairs\"><tr><th class=\"l\">video</th>\
         <th>true station</th><th>learned station</th><th>frames shared</th></tr>"
    );
    for p in m.pairs.iter().take(MAX_TABLE_ROWS) {
        let _ = write!(
            h,
            "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(e.videos.get(p.video).map_or("?", String::as_str)),
            esc(&p.truth_station),
            esc(&p.learned_station),
            p.overlap_frames
        );
    }
    h.push_str("</table>");
    if m.pairs.len() > MAX_TABLE_ROWS {
        let _ = write!(
            h,
            "<p>… and {} more pairs (every pair is in <code>egomap eval --json</code>).</p>",
            m.pairs.len() - MAX_TABLE_ROWS
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_escaped_and_times_read_as_people_write_them() {
        assert_eq!(
            esc("<a href=\"x\">&'"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
        assert_eq!(duration(3725.0), "1 h 02 min");
        assert_eq!(duration(185.0), "3 min 05 s");
        assert_eq!(duration(12.04), "12.0 s");
        assert_eq!(clock(3725.9), "1:02:05");
        assert_ne!(station_colour(0), station_colour(1));
    }
}
