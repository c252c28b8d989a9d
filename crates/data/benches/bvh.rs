//! BVH read/write throughput on a BEAT-sized clip: 75 joints (6 + 74 * 3 = 228 channels),
//! one minute at 120 fps (7,200 frames, 1.6 M values, about 15 MB of text).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use dyad_data::bvh::{self, Bvh, BvhJoint, Channel};
use std::hint::black_box;

fn beat_sized_clip() -> Bvh {
    let zxy = vec![Channel::Zrotation, Channel::Xrotation, Channel::Yrotation];
    let mut root_channels = vec![Channel::Xposition, Channel::Yposition, Channel::Zposition];
    root_channels.extend(&zxy);
    let joints: Vec<BvhJoint> = (0..75)
        .map(|i| BvhJoint {
            name: format!("Joint{i}"),
            // Five chains of 15 joints hanging off the root.
            parent: if i == 0 {
                None
            } else if i % 15 == 1 {
                Some(0)
            } else {
                Some(i - 1)
            },
            offset: [1.5, 10.25, -0.75],
            channels: if i == 0 {
                root_channels.clone()
            } else {
                zxy.clone()
            },
            end_site: (i % 15 == 0 && i > 0).then_some([0.0, 5.0, 0.0]),
        })
        .collect();
    let num_frames = 7200;
    let width: usize = joints.iter().map(|j| j.channels.len()).sum();
    let motion = (0..num_frames * width)
        .map(|k| ((k % 7919) as f64 * 0.0173).sin() * 90.0)
        .collect();
    Bvh {
        joints,
        frame_time: 1.0 / 120.0,
        num_frames,
        motion,
    }
}

fn bench(c: &mut Criterion) {
    let clip = beat_sized_clip();
    let text = bvh::to_string(&clip);
    let mut group = c.benchmark_group("bvh_75_joints_7200_frames");
    group.sample_size(10);
    group.throughput(Throughput::Bytes(text.len() as u64));
    group.bench_function("parse", |b| {
        b.iter(|| bvh::parse(black_box(&text)).unwrap())
    });
    group.bench_function("to_string", |b| b.iter(|| bvh::to_string(black_box(&clip))));
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
