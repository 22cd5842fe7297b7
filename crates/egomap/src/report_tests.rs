//! The report in a real browser: `egomap run` on the driver tests' synthetic video, then
//! `report.html` loaded by headless Chromium (`--dump-dom` after a checking script ran, and
//! `--screenshot`). The page must load without script errors, every image must resolve, the
//! gallery must have one card per station of the map, and the screenshot must not be blank.
//!
//! Chromium comes from `tools/scripts/setup.sh` (Debian's `chromium`). Without it the test
//! fails saying so; `EGOMAP_SKIP_BROWSER=1` skips it, printing that it did.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::cmd_run::run_with;
use crate::tests::{cmd, fixture, out_dir, quiet};

fn chromium() -> Option<PathBuf> {
    ["chromium", "chromium-browser", "google-chrome"]
        .iter()
        .find_map(|name| {
            std::env::var_os("PATH").and_then(|paths| {
                std::env::split_paths(&paths)
                    .map(|d| d.join(name))
                    .find(|p| p.is_file())
            })
        })
}

/// Records script errors and failed loads from the first moment, then, at `load`, every
/// image that did not resolve and the gallery's cards, into `<body data-check=…>`.
const CHECK_SCRIPT: &str = r#"<script>
window.__errors = [];
window.addEventListener('error', function (e) {
  var t = e.target;
  if (t && t !== window && (t.src || t.href)) {
    window.__errors.push('load failed: ' + (t.src || (t.href && t.href.baseVal) || t.href));
  } else {
    window.__errors.push('script error: ' + e.message);
  }
}, true);
window.addEventListener('load', function () {
  var bad = [];
  document.querySelectorAll('img').forEach(function (i) {
    if (!i.complete || i.naturalWidth === 0) bad.push(i.getAttribute('src'));
  });
  var check = {
    errors: window.__errors,
    bad_images: bad,
    images: document.querySelectorAll('img').length,
    svg_images: document.querySelectorAll('svg image').length,
    cards: document.querySelectorAll('#gallery ~ .gallery > .card').length,
    card_thumbs: document.querySelectorAll('.card img').length,
    nodes: document.querySelectorAll('#map-graph .node').length,
    timelines: document.querySelectorAll('.timeline').length,
    visits: document.querySelectorAll('.timeline rect.visit').length,
    evaluation: !!document.getElementById('contingency')
  };
  document.body.setAttribute('data-check', JSON.stringify(check));
});
</script>"#;

fn browser(chrome: &Path, args: &[&str], page: &Path) -> std::process::Output {
    let url = format!("file://{}", page.display());
    Command::new(chrome)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--hide-scrollbars",
            // Nothing outside the folder: a page that needs the network fails here.
            "--proxy-server=127.0.0.1:9",
            "--virtual-time-budget=10000",
        ])
        .args(args)
        .arg(url)
        .output()
        .expect("chromium starts")
}

/// The JSON the check script left in the dumped DOM.
fn check_result(dom: &str) -> serde_json::Value {
    let start = dom.find("data-check=\"").unwrap_or_else(|| {
        panic!(
            "the check script did not run: {}",
            &dom[..dom.len().min(500)]
        )
    }) + "data-check=\"".len();
    let end = start + dom[start..].find('"').expect("attribute ends");
    let raw = dom[start..end]
        .replace("&quot;", "\"")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&");
    serde_json::from_str(&raw).expect("check JSON")
}

#[test]
fn the_report_loads_in_a_browser_with_every_image_and_a_card_per_station() {
    let Some(chrome) = chromium() else {
        if std::env::var_os("EGOMAP_SKIP_BROWSER").is_some() {
            eprintln!("SKIPPED: no chromium on PATH (EGOMAP_SKIP_BROWSER is set)");
            return;
        }
        panic!(
            "no chromium on PATH: tools/scripts/setup.sh installs Debian's chromium \
             (or set EGOMAP_SKIP_BROWSER=1 to skip this test)"
        );
    };
    let f = fixture();
    let out = out_dir("report-browser");
    let mut c = cmd(vec![f.video.clone()], &out);
    c.gt = vec![f.gt.clone()];
    let s = run_with(&c, &egomap_pipeline::faults::Faults::none(), &quiet()).unwrap();
    let report = out.join("report.html");
    let html = std::fs::read_to_string(&report).expect("egomap run writes report.html");
    assert!(
        !html.contains("http://") || !html.contains("src=\"http"),
        "no remote images"
    );
    let map = egomap_pipeline::files::load_map(&out.join("map.egm")).unwrap();
    assert_eq!(map.num_stations(), s.stations);

    // The page as written, plus the check script first thing in <head>, beside it (so the
    // thumbnails resolve the same way); lazy loading off, so every image loads headless.
    let checked = out.join("report-check.html");
    let page = html
        .replacen("<head>", &format!("<head>{CHECK_SCRIPT}"), 1)
        .replace(" loading=\"lazy\"", "");
    std::fs::write(&checked, page).unwrap();
    let dom = browser(&chrome, &["--dump-dom"], &checked);
    let dom_text = String::from_utf8_lossy(&dom.stdout);
    let r = check_result(&dom_text);
    assert_eq!(r["errors"], serde_json::json!([]), "{r}");
    assert_eq!(r["bad_images"], serde_json::json!([]), "{r}");
    assert_eq!(r["cards"], serde_json::json!(map.num_stations()), "{r}");
    assert_eq!(r["nodes"], serde_json::json!(map.num_stations()), "{r}");
    assert_eq!(r["timelines"], serde_json::json!(1), "{r}");
    assert_eq!(r["visits"], serde_json::json!(s.visits), "{r}");
    assert_eq!(r["evaluation"], serde_json::json!(true), "{r}");
    let index = egomap_report::KeyframeIndex::read(out.join("keyframes.json")).unwrap();
    assert!(!index.keyframes.is_empty());
    // Every keyframe of the index is shown on its card (a frame with both roles twice).
    let shown: usize = index.keyframes.iter().map(|k| k.roles.len()).sum();
    assert_eq!(r["card_thumbs"], serde_json::json!(shown), "{r}");
    assert!(r["svg_images"].as_u64().unwrap() >= 1, "{r}");

    // The screenshot of the page itself is not blank: many distinct grey levels (the
    // thumbnails) and the stations' colours.
    let shot = out.join("report.png");
    let _ = std::fs::remove_file(&shot);
    let o = browser(
        &chrome,
        &[
            &format!("--screenshot={}", shot.display()),
            "--window-size=1280,1600",
        ],
        &report,
    );
    assert!(shot.exists(), "{}", String::from_utf8_lossy(&o.stderr));
    let img = egomap_opencv::images::read_gray(&shot, None).unwrap();
    let mut hist = [0u64; 256];
    for &p in &img.data {
        hist[p as usize] += 1;
    }
    let levels = hist.iter().filter(|&&n| n > 20).count();
    let background = *hist.iter().max().unwrap() as f64 / img.data.len() as f64;
    assert!(
        levels > 60 && background < 0.8,
        "screenshot looks blank: {levels} grey levels, background {:.0} %",
        background * 100.0
    );
}
