//! Criterion benchmarks of the core kernels (no Python): `cargo bench -p lensdist-core`.
//! The comparison with OpenCV lives in `benchmarks/points.py`.

use criterion::{criterion_group, criterion_main, Criterion};
use lensdist_core::models::brown::Brown;
use lensdist_core::{batch, Direction, InverseOptions, Model, PointInfo};
use std::hint::black_box;

fn grid(n: usize, half: f64) -> Vec<f64> {
    let side = (n as f64).sqrt() as usize;
    let mut v = Vec::with_capacity(2 * side * side);
    for i in 0..side {
        for j in 0..side {
            v.push(-half + 2.0 * half * i as f64 / (side - 1) as f64);
            v.push(-half * 2.0 / 3.0 + 2.0 * half * 2.0 / 3.0 * j as f64 / (side - 1) as f64);
        }
    }
    v
}

fn bench(c: &mut Criterion) {
    let d = [-0.266373, -0.038589, 0.001783, -0.000281, 0.238392];
    let m = Brown::from_opencv(Direction::Distortion, &d).unwrap();
    let ideal = grid(100_000, 0.6);
    let mut distorted = vec![0.0; ideal.len()];
    batch::direct(&m, &ideal, &mut distorted, 1);
    let mut out = vec![0.0; ideal.len()];
    let mut info = vec![PointInfo::default(); ideal.len() / 2];
    let opts = InverseOptions::default();
    c.bench_function("brown5 distort 100k, 1 thread", |b| {
        b.iter(|| batch::direct(&m, black_box(&ideal), &mut out, 1))
    });
    c.bench_function("brown5 undistort 100k, 1 thread", |b| {
        b.iter(|| batch::inverse(&m, black_box(&distorted), &mut out, &mut info, &opts, 1))
    });
    // The Azure Kinect rational camera of benchmarks/points.py, over its 6000×4000 frame
    // scaled (corner radius 1.26 in normalized units).
    let kinect = Brown::examples()
        .into_iter()
        .find(|e| e.label == "kinect-rational-8")
        .expect("the Kinect example");
    let mk = Brown::from_layout(Direction::Distortion, &kinect.layout, kinect.params).unwrap();
    let ideal_k = grid(100_000, 0.95);
    let mut distorted_k = vec![0.0; ideal_k.len()];
    batch::direct(&mk, &ideal_k, &mut distorted_k, 1);
    let opts_k = InverseOptions {
        domain_radius: lensdist_core::domain::invertible_radius(&mk),
        ..Default::default()
    };
    c.bench_function("kinect8 undistort 100k, 1 thread", |b| {
        b.iter(|| batch::inverse(&mk, black_box(&distorted_k), &mut out, &mut info, &opts_k, 1))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
