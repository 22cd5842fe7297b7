//! Rendering speed (no encoding): frames per second at 640×360 (target: at least
//! 100) and 1920×1080, for visit frames, walking frames and a mixed stretch of hard-8 seed
//! 1 (200 frames of each kind spread over a 10-minute video).
//!
//! `cargo bench -p egomap-synth --bench render` (needs the photos: tools/scripts/fetch-data.sh).
//! Render + encode is measured by the CLI itself (it prints frames/s); see
//! docs/synthetic-data.md.
use std::hint::black_box;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use egomap_format::SegmentKind;
use egomap_synth::{Assets, FrameSource, RenderParams, World};

fn frames_of(src: &FrameSource, kind: Option<SegmentKind>, n: usize) -> Vec<u64> {
    // Spread over the whole video so the sample holds pans, fixations and walks alike.
    let all: Vec<u64> = (0..src.frame_count())
        .filter(|&i| kind.is_none_or(|k| src.truth(i).map(|t| t.kind) == Some(k)))
        .collect();
    let step = (all.len() / n).max(1);
    all.into_iter().step_by(step).take(n).collect()
}

fn bench_render(c: &mut Criterion) {
    let world = World::preset("hard-8", 1).expect("preset");
    let mut group = c.benchmark_group("render");
    group.throughput(Throughput::Elements(1));
    group.sample_size(20);
    for (w, h) in [(640u32, 360u32), (1920, 1080)] {
        let params = RenderParams {
            width: w,
            height: h,
            minutes: 10.0,
            ..RenderParams::default()
        };
        let assets = Arc::new(
            Assets::load(&world, &params).expect("photos missing? run tools/scripts/fetch-data.sh"),
        );
        let src = FrameSource::with_assets(&world, &params, assets).expect("source");
        let kinds: [(&str, Option<SegmentKind>); 3] = [
            ("visit", Some(SegmentKind::Visit)),
            ("walk", Some(SegmentKind::Transition)),
            ("mixed", None),
        ];
        for (name, kind) in kinds {
            let frames = frames_of(&src, kind, 200);
            let mut k = 0;
            group.bench_with_input(
                BenchmarkId::new(name, format!("{w}x{h}")),
                &frames,
                |b, frames| {
                    b.iter(|| {
                        k = (k + 1) % frames.len();
                        black_box(src.render(frames[k]))
                    })
                },
            );
        }
    }
    group.finish();
}

criterion_group!(benches, bench_render);
criterion_main!(benches);
