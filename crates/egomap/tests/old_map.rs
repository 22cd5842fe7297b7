//! `egomap map` on a map saved by the build before map file version 3 (`fixtures/map-v2`):
//! it continues exactly as that build continued it; the map it saves is this build's version and reads
//! back; revision is refused for it; a map file of a newer version is refused, named.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/map-v2")
        .join(name)
}

fn egomap(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_egomap"))
        .args(args)
        .output()
        .unwrap()
}

/// `egomap map` continuing `map` with the fixture's second video, writing into `dir`.
fn continue_map(map: &Path, dir: &Path, extra: &[&str]) -> Output {
    let mut args: Vec<std::ffi::OsString> = vec![
        "map".into(),
        "--frames".into(),
        fixture("video_1.egq").into(),
        "--gt".into(),
        fixture("video_1.gt.csv").into(),
        "--map".into(),
        map.into(),
        "-o".into(),
        dir.join("continued.egm").into(),
        "--json".into(),
        dir.join("continued.json").into(),
        "--quiet".into(),
    ];
    args.extend(extra.iter().map(Into::into));
    let refs: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
    egomap(&refs)
}

fn file_version(p: &Path) -> u32 {
    let b = std::fs::read(p).unwrap();
    u32::from_le_bytes(b[10..14].try_into().unwrap())
}

fn text(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn an_old_map_continues_as_the_old_build_continued_it() {
    assert_eq!(file_version(&fixture("map.egm")), 2);
    let dir = tempfile::tempdir().unwrap();
    let out = continue_map(&fixture("map.egm"), dir.path(), &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    // The same decisions, posteriors and log odds, to the digit, as the build that saved it
    // (whose CSV had no own-station share: the old map's threshold has none, and its
    // decisions are never close). Its numbers had every digit of the shortest f64 form;
    // CSVs now keep 15 significant digits (`egomap_format::decimal`).
    let old_rows = text(&fixture("continued.visits.csv"))
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                format!("{l},own_share,close\n")
            } else {
                let cells: Vec<String> = l
                    .split(',')
                    .map(|c| match c.parse::<f64>() {
                        Ok(x) => egomap_format::decimal(x),
                        Err(_) => c.to_string(),
                    })
                    .collect();
                format!("{},,false\n", cells.join(","))
            }
        })
        .collect::<String>();
    assert_eq!(text(&dir.path().join("continued.visits.csv")), old_rows);
    // The same map: its JSON is the old build's but for the three new parameters.
    let added = "\"top_k\": 3,\n    \"revise\": \"Off\",\n    \"margin_growth\": 0.0,\n    \"detector\": \"Fixed\"\n";
    let json = text(&dir.path().join("continued.json"));
    assert!(json.contains(added), "{json}");
    assert_eq!(
        json.replace(added, "\"top_k\": 3\n"),
        text(&fixture("continued.json"))
    );
    // Saved by this build: version 4, no final assignment (revision is off).
    let saved = dir.path().join("continued.egm");
    assert_eq!(file_version(&saved), 4);
    assert!(!dir.path().join("continued.final-visits.csv").exists());

    // The version-4 map reads back (inspect) and continues in turn.
    let out = egomap(&["inspect".as_ref(), saved.as_os_str()]);
    let shown = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        shown.contains("version 4") && shown.contains("stations:   2"),
        "{shown}"
    );
    let again = tempfile::tempdir().unwrap();
    let out = continue_map(&saved, again.path(), &["--video-id", "video_1b"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let visits = text(&again.path().join("continued.visits.csv"));
    assert_eq!(visits.lines().count(), 3, "{visits}");
    assert!(
        visits.lines().skip(1).all(|l| l.starts_with("video_1b,")),
        "{visits}"
    );
}

#[test]
fn revising_an_old_map_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    for how in ["visits", "stations"] {
        let out = continue_map(&fixture("map.egm"), dir.path(), &["--revise", how]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success());
        assert!(
            err.contains("map-v2/map.egm")
                && err.contains("cannot be revised")
                && err.contains(&format!("--revise {how}")),
            "{err}"
        );
        assert!(!dir.path().join("continued.egm").exists());
    }
    // Asking for what it has is fine.
    let out = continue_map(&fixture("map.egm"), dir.path(), &["--revise", "off"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_map_of_a_newer_version_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = std::fs::read(fixture("map.egm")).unwrap();
    b[10..14].copy_from_slice(&5u32.to_le_bytes());
    let body_len = u32::from_le_bytes([b[14], b[15], b[16], b[17]]) as usize;
    let crc = crc32fast::hash(&b[..18 + body_len]);
    b[18 + body_len..22 + body_len].copy_from_slice(&crc.to_le_bytes());
    let newer = dir.path().join("newer.egm");
    std::fs::write(&newer, &b).unwrap();
    for out in [
        continue_map(&newer, dir.path(), &[]),
        egomap(&["inspect".as_ref(), newer.as_os_str()]),
    ] {
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success());
        assert!(
            err.contains("newer.egm") && err.contains("map file version 5 is newer"),
            "{err}"
        );
    }
}
