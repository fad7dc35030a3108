//! A model's own Newton step and residual check (`Model::newton_lanes`, `residual_lanes`)
//! against the generic ones built from its map and Jacobian, for every Brown example.

use lensdist_core::model::{lift, newton_from_jacobian, Model, BLOCK};
use lensdist_core::models::brown::Brown;
use lensdist_core::scalar::Lanes;
use lensdist_core::Direction;

/// The scaled step and the plain one are the same quantity computed in a different order.
const STEP_REL: f64 = 1e-12;

#[test]
fn rational_newton_step_equals_the_generic_one() {
    for ex in Brown::examples() {
        let m = Brown::from_layout(Direction::Distortion, &ex.layout, ex.params.clone()).unwrap();
        let dp = lift::<2>(m.params());
        let r = 0.8 * ex.radius;
        let mut x = Lanes([0.0; BLOCK]);
        let mut y = Lanes([0.0; BLOCK]);
        let mut qx = Lanes([0.0; BLOCK]);
        let mut qy = Lanes([0.0; BLOCK]);
        for l in 0..BLOCK {
            let t = l as f64 * 0.7;
            x.0[l] = r * t.cos() * (0.3 + 0.1 * l as f64);
            y.0[l] = r * t.sin() * (0.3 + 0.1 * l as f64);
            qx.0[l] = x.0[l] * 1.01 + 0.001;
            qy.0[l] = y.0[l] * 0.99 - 0.002;
        }
        let own = m.newton_lanes(&dp, x, y, qx, qy);
        let (f, j) = m.map_with_jacobian_lanes(&dp, x, y);
        let generic = newton_from_jacobian(f, j, qx, qy);
        for l in 0..BLOCK {
            let close = |a: f64, b: f64| (a - b).abs() <= STEP_REL * (1.0 + b.abs());
            assert!(close(own.dx.0[l], generic.dx.0[l]), "{}: dx", ex.label);
            assert!(close(own.dy.0[l], generic.dy.0[l]), "{}: dy", ex.label);
            let e_own = own.err2.0[l] / own.weight.0[l];
            assert!(
                (e_own - generic.err2.0[l]).abs() <= STEP_REL * generic.err2.0[l].max(1e-30),
                "{}: err2",
                ex.label
            );
            assert_eq!(own.det.0[l] > 0.0, generic.det.0[l] > 0.0, "{}: det sign", ex.label);
        }
        // The value-only residual check agrees with the step's.
        let (err2, weight) = m.residual_lanes(&dp, x, y, qx, qy);
        for l in 0..BLOCK {
            let a = err2.0[l] / weight.0[l];
            let b = generic.err2.0[l];
            assert!((a - b).abs() <= STEP_REL * b.max(1e-30), "{}: residual", ex.label);
        }
    }
}
