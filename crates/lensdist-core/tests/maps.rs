//! Image maps: every model's map equals its batch kernel on the same pixels (rounded to
//! float32), for both directions, whatever the thread count and the row length.

use lensdist_core::affine::{Affine, AffinePair};
use lensdist_core::{InfoOut, InverseOptions, MapKind, REGISTRY};

/// Pixels → normalized coordinates and back of a 500 px focal camera.
fn frame() -> AffinePair {
    AffinePair {
        pre: Affine([1.0 / 500.0, 0.0, -31.5 / 500.0, 0.0, 1.0 / 500.0, -23.5 / 500.0]),
        post: Affine([500.0, 0.0, 31.5, 0.0, 500.0, 23.5]),
    }
}

#[test]
fn map_equals_point_kernels() {
    // 64 columns fill the row kernels' blocks exactly; 61 leave a short last block.
    for (w, h) in [(64usize, 48usize), (61, 5)] {
        map_equals_point_kernels_at(w, h);
    }
}

fn map_equals_point_kernels_at(w: usize, h: usize) {
    let mut pts = Vec::with_capacity(2 * w * h);
    for v in 0..h {
        for u in 0..w {
            pts.extend([u as f64, v as f64]);
        }
    }
    let fr = frame();
    for entry in REGISTRY {
        for ex in (entry.examples)() {
            let m = (entry.build)(ex.direction, &ex.layout, ex.params.clone()).expect("an example builds");
            let opts = InverseOptions {
                max_iterations: 100,
                domain_radius: m.invertible_radius(),
            };
            for kind in [MapKind::Direct, MapKind::Inverse(opts)] {
                let mut want = vec![0.0; pts.len()];
                match kind {
                    MapKind::Direct => m.direct_in(&pts, &mut want, &fr, 1),
                    MapKind::Inverse(o) => m.inverse_in(&pts, &mut want, InfoOut::Skip, &o, &fr, 1),
                }
                let want_nan = want.chunks_exact(2).filter(|p| p[0].is_nan() || p[1].is_nan()).count();
                let mut one = vec![0.0f32; pts.len()];
                let mut two = vec![0.0f32; pts.len()];
                let n1 = m.map_image(w, h, &kind, &fr, &mut one, 1);
                let n2 = m.map_image(w, h, &kind, &fr, &mut two, 2);
                let label = format!("{} {} {kind:?}", entry.name, ex.label);
                assert_eq!(n1, want_nan, "{label}");
                assert_eq!(n2, want_nan, "{label}");
                for (i, (&a, &e)) in one.iter().zip(&want).enumerate() {
                    assert!(
                        a.to_bits() == (e as f32).to_bits() || (a.is_nan() && e.is_nan()),
                        "{label}: value {i} is {a}, expected {e}"
                    );
                }
                assert!(
                    one.iter().zip(&two).all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{label}: threads changed the map"
                );
            }
        }
    }
}

#[test]
fn empty_map() {
    let m = &REGISTRY[0];
    let ex = &(m.examples)()[0];
    let model = (m.build)(ex.direction, &ex.layout, ex.params.clone()).expect("builds");
    assert_eq!(model.map_image(0, 5, &MapKind::Direct, &frame(), &mut [], 0), 0);
}
