//! `run_stream` events and the CSV outputs the `egomap map` command writes.

use std::convert::Infallible;

use egomap_map::{run_stream, Event, FrameCsvWriter, Map, VisitCsvWriter};

use crate::behaviour::{params, world};
use crate::gen::{plan, video};

#[test]
fn run_stream_reports_every_frame_and_visit_and_writes_csv() {
    let w = world();
    let v = video(
        &w,
        51,
        &[plan(0, &[0, 1], 30), plan(1, &[0], 30), plan(0, &[1], 30)],
        8,
        10,
    );
    let mut map = Map::from_marginals(w.marginals.clone(), 1, params()).unwrap();
    let mut frames = FrameCsvWriter::new(Vec::new()).unwrap();
    let mut visits = VisitCsvWriter::new(Vec::new()).unwrap();
    let mut failed = None;
    let summary = run_stream(
        &mut map,
        v.frames.iter().cloned().map(Ok::<_, Infallible>),
        &v.segments,
        "vid",
        &mut |e| {
            let r = match e {
                Event::Frame(f) => frames.write(&f),
                Event::Visit(r) => visits.write(&r),
                _ => Ok(()),
            };
            if let Err(e) = r {
                failed = Some(e);
            }
        },
    )
    .unwrap();
    assert!(failed.is_none());
    assert_eq!(summary.frames, v.frames.len() as u64);
    assert_eq!(summary.visit_frames, 90);
    assert_eq!((summary.visits, summary.new_stations), (3, 2));

    let text = String::from_utf8(frames.finish().unwrap()).unwrap();
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(
        header,
        [
            "video",
            "frame",
            "time",
            "kind",
            "station",
            "posterior",
            "view",
            "unmodelled",
            "top"
        ]
    );
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    assert_eq!(rows.len(), v.frames.len());
    for row in &rows {
        match &row[3] {
            "transition" => assert_eq!(&row[4], ""),
            "visit" => {
                assert!(row[4] == *"new" || row[4].parse::<u32>().is_ok(), "{row:?}");
                let p: f64 = row[5].parse().unwrap();
                assert!((0.0..=1.0).contains(&p));
            }
            k => panic!("kind {k}"),
        }
    }
    let text = String::from_utf8(visits.finish().unwrap()).unwrap();
    let rows: Vec<csv::StringRecord> = csv::Reader::from_reader(text.as_bytes())
        .records()
        .map(|x| x.unwrap())
        .collect();
    let got: Vec<(String, String, String)> = rows
        .iter()
        .map(|r| (r[8].to_string(), r[9].to_string(), r[11].to_string()))
        .collect();
    let want = [
        ("0", "true", "S0"),
        ("1", "true", "S1"),
        ("0", "false", "S0"),
    ];
    assert_eq!(got, want.map(|(a, b, c)| (a.into(), b.into(), c.into())));
    assert_eq!(
        rows[1][3].parse::<u64>().unwrap(),
        v.segments[3].start_frame
    );
}

#[test]
fn everything_sent_between_stages_is_send() {
    fn send<T: Send + 'static>() {}
    send::<Map>();
    send::<Event>();
    send::<egomap_map::FrameLocalisation>();
    send::<egomap_map::VisitDecision>();
    send::<egomap_map::Error>();
}
