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
            "top",
            "visits_before",
            "since_last",
            "usual_dwell"
        ]
    );
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    assert_eq!(rows.len(), v.frames.len());
    let mut recalled = 0;
    for row in &rows {
        // Times and posteriors are written without float noise.
        for cell in [&row[2], &row[5]] {
            if let Ok(x) = cell.parse::<f64>() {
                assert_eq!(cell, egomap_format::decimal(x), "{row:?}");
            }
        }
        match &row[3] {
            "transition" => assert_eq!(&row[4], ""),
            "visit" => {
                assert!(row[4] == *"new" || row[4].parse::<u32>().is_ok(), "{row:?}");
                // A known station's recall: its earlier visits, the gap since the last one
                // (in this video, so it is set and positive) and its usual dwell.
                if row[4] != *"new" {
                    let n: usize = row[9].parse().unwrap();
                    assert!(n >= 1, "{row:?}");
                    let gap: f64 = row[10].parse().unwrap();
                    let dwell: f64 = row[11].parse().unwrap();
                    assert!(gap > 0.0 && dwell > 0.0, "{row:?}");
                    recalled += 1;
                } else {
                    assert_eq!((&row[9], &row[10], &row[11]), ("", "", ""));
                }
                let p: f64 = row[5].parse().unwrap();
                assert!((0.0..=1.0).contains(&p));
            }
            k => panic!("kind {k}"),
        }
    }
    assert!(recalled > 0, "the revisit of station 0 recalls it");
    let text = String::from_utf8(visits.finish().unwrap()).unwrap();
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(
        &header[11..],
        [
            "label",
            "runner_up",
            "log_odds",
            "log_odds_new",
            "own_share",
            "close"
        ]
    );
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    // The decision's margins. The first visit had only "new" to choose: no runner-up.
    assert_eq!((&rows[0][12], &rows[0][13], &rows[0][14]), ("", "", ""));
    // The second made station 1 against station 0; nothing to say against "new".
    assert_eq!((&rows[1][12], &rows[1][14]), ("0", ""));
    // The third was recognised as station 0, against station 1 or "new".
    assert!(
        rows[2][12] == *"1" || rows[2][12] == *"new",
        "{:?}",
        rows[2]
    );
    for row in &rows[1..] {
        let odds: f64 = row[13].parse().unwrap();
        let posterior: f64 = row[10].parse().unwrap();
        // The winner against the runner-up alone has probability sigmoid(odds), at least
        // its posterior among all hypotheses.
        assert!(odds > 0.0, "{row:?}");
        assert!(1.0 / (1.0 + (-odds).exp()) >= posterior - 1e-12, "{row:?}");
    }
    let against_new: f64 = rows[2][14].parse().unwrap();
    let odds: f64 = rows[2][13].parse().unwrap();
    assert!(against_new >= odds, "{:?}", rows[2]);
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

/// Everything `run_stream` reports, and the map's bytes after it.
fn events_of(
    map: &mut Map,
    feed: impl FnOnce(&mut Map, &mut dyn FnMut(Event)),
) -> (Vec<Event>, Vec<u8>) {
    let mut events = Vec::new();
    feed(map, &mut |e| events.push(e));
    (events, map.to_bytes().unwrap())
}

#[test]
fn the_incremental_runner_fed_online_equals_the_batch_run() {
    use crate::behaviour::{params, world};
    use crate::gen::{plan, video};
    use egomap_map::StreamRunner;
    let w = world();
    let sched: Vec<_> = [0, 1, 0, 2, 1, 3, 2, 0]
        .iter()
        .map(|&s| plan(s, &[0, 1, 2], 40))
        .collect();
    let v = video(&w, 5, &sched, 15, 12);
    let fresh = || Map::from_marginals(w.marginals.clone(), 1, params()).unwrap();

    let mut batch = fresh();
    let (want, want_bytes) = events_of(&mut batch, |m, sink| {
        run_stream(
            m,
            v.frames
                .iter()
                .cloned()
                .map(Ok::<_, std::convert::Infallible>),
            &v.segments,
            "v",
            sink,
        )
        .unwrap();
    });
    assert!(want.iter().any(|e| matches!(e, Event::Visit(_))));

    // Online: each segment released only when the frames reach its end (the latest a
    // bounded-lag segmenter could release it), frames pushed as soon as they are covered.
    let mut online = fresh();
    let (got, got_bytes) = events_of(&mut online, |m, sink| {
        let mut r = StreamRunner::new(m, "v").unwrap();
        let mut segs = v.segments.iter();
        let mut pending = std::collections::VecDeque::new();
        for f in &v.frames {
            pending.push_back(f.clone());
            while r.covered_until().is_none_or(|c| c < f.frame_index) {
                match segs.next() {
                    Some(s) => r.push_segment(s.clone()).unwrap(),
                    None => break,
                }
            }
            while let Some(p) = pending.front() {
                if r.covered_until().is_some_and(|c| p.frame_index <= c) {
                    r.push_frame(p, sink).unwrap();
                    pending.pop_front();
                } else {
                    break;
                }
            }
        }
        for s in segs {
            r.push_segment(s.clone()).unwrap();
        }
        for p in pending {
            r.push_frame(&p, sink).unwrap();
        }
        r.finish(sink).unwrap();
    });
    assert_eq!(got, want);
    assert_eq!(got_bytes, want_bytes);

    // Interrupted half-way, saved at the last boundary, resumed: the same again.
    let mut first = fresh();
    let cut = v.frames.len() / 2;
    let mut pos = None;
    let (mut events, saved) = events_of(&mut first, |m, sink| {
        let mut r = StreamRunner::new(m, "v").unwrap();
        for s in &v.segments {
            r.push_segment(s.clone()).unwrap();
        }
        for f in &v.frames[..cut] {
            r.push_frame(f, sink).unwrap();
        }
        pos = Some(r.abort());
    });
    let pos = pos.unwrap();
    assert!(pos.next_segment > 0 && pos.summary.visits > 0, "{pos:?}");
    // What the discarded segment reported is dropped, as the driver does.
    let next = pos.next_segment;
    events.retain(|e| match e {
        Event::Frame(r) => r.segment < next,
        Event::Visit(r) => r.segment < next,
        _ => true,
    });
    let mut resumed = Map::from_bytes(&saved).unwrap();
    let start = v.segments[next].start_frame;
    let (rest, resumed_bytes) = events_of(&mut resumed, |m, sink| {
        let mut r = StreamRunner::resume(m, "v", pos.clone()).unwrap();
        for s in &v.segments {
            r.push_segment(s.clone()).unwrap();
        }
        for f in v.frames.iter().filter(|f| f.frame_index >= start) {
            r.push_frame(f, sink).unwrap();
        }
        r.finish(sink).unwrap();
    });
    events.extend(rest);
    assert_eq!(events, want);
    assert_eq!(resumed_bytes, want_bytes);
}

#[test]
fn visit_times_are_written_without_float_noise() {
    let mut visits = VisitCsvWriter::new(Vec::new()).unwrap();
    visits
        .write(&egomap_map::VisitRow {
            video_id: "v".into(),
            visit: 0,
            segment: 0,
            start_frame: 1852,
            end_frame: 2740,
            // What `index × (1/fps)` gives: 74.08 and 109.60000000000001.
            start_time: 1852.0 * 0.04,
            end_time: 2740.0 * 0.04,
            frames: 178,
            station: 1,
            is_new: false,
            posterior: 1.0,
            runner_up: None,
            log_odds: Some(0.1 + 0.2),
            log_odds_new: None,
            label: None,
            own_share: Some(0.7),
            close: false,
        })
        .unwrap();
    let text = String::from_utf8(visits.finish().unwrap()).unwrap();
    let row = text.lines().nth(1).unwrap();
    assert_eq!(
        row,
        "v,0,0,1852,2740,74.08,109.6,178,1,false,1,,,0.3,,0.7,false"
    );
}
