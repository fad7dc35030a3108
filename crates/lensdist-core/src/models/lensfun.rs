//! Lensfun's three distortion models (Lensfun's `lfDistortionModel`, the PanoTools/Hugin
//! forms), in Lensfun's normalized coordinates (see `lensdist.formats.lensfun`: r = 1 at
//! half the shorter side of the calibration sensor), in the distortion direction
//! (undistorted → distorted radius, p' = p r_d / r_u):
//!
//! ```text
//! poly3   r_d = r_u (1 − k1 + k1 r_u²)
//! poly5   r_d = r_u (1 + k1 r_u² + k2 r_u⁴)
//! ptlens  r_d = r_u (a r_u³ + b r_u² + c r_u + 1 − a − b − c)
//! ```
//!
//! Sources: lensfun/lensfun `include/lensfun/lensfun.h.in` (`LF_DIST_MODEL_POLY3`,
//! `LF_DIST_MODEL_POLY5`, `LF_DIST_MODEL_PTLENS`) and the 0.3.2 callbacks
//! `libs/lensfun/legacy/legacy-mod-coord.cpp` (`ModifyCoord_Dist_Poly3`, `_Poly5`,
//! `_PTLens`). Lensfun master applies the same database terms after dividing out
//! d = 1 − a − b − c (`rescale_polynomial_coefficients` in `libs/lensfun/mod-coord.cpp`);
//! that rescaling belongs to the camera (`ld.lensfun_camera`), not to these models.
//!
//! Parameters: poly3 k1; poly5 k1, k2; ptlens a, b, c (layout `k = 1, 2, 3`). Units: poly3
//! and ptlens "1" — the constant 1 − k1 (1 − a − b − c) ties the coefficients to the
//! normalization radius, so they do not scale as powers of a length and the models cannot
//! be rescaled exactly; poly5 has no such term: k1 in L⁻², k2 in L⁻⁴.

use super::common::{common_impl, radial_fold_bound, radius, scale};
use crate::model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
use crate::scalar::Real;

/// Half the diagonal of a 3:2 frame in Lensfun's units (r = 1 at the half short side):
/// the corner radius the examples are checked to.
const CORNER_3_2: f64 = 1.802_775_637_731_994_6;
/// The same for 4:3.
const CORNER_4_3: f64 = 1.666_666_666_666_666_7;

macro_rules! lensfun_model {
    ($ty:ident, $names:expr, $units:expr) => {
        #[derive(Clone, Debug, PartialEq)]
        pub struct $ty {
            direction: Direction,
            params: Vec<f64>,
        }

        impl $ty {
            const PARAM_NAMES: &'static [&'static str] = &$names;
            const PARAM_UNITS: &'static [&'static str] = &$units;
        }
    };
}

lensfun_model!(Poly3, ["k1"], ["1"]);
lensfun_model!(Poly5, ["k1", "k2"], ["L^-2", "L^-4"]);
lensfun_model!(PtLens, ["a", "b", "c"], ["1", "1", "1"]);

/// What the three Lensfun models share beyond their formulas: one layout group `k` of
/// their fixed parameters, [`common_impl!`], and the fold bound of their radial profile
/// `profile()`.
macro_rules! lensfun_impl {
    () => {
        const LAYOUT_KEYS: &'static [&'static str] = &["k"];
        const LANE_MAP: bool = true;
        common_impl!(fixed "k");

        fn radially_symmetric(&self) -> bool {
            true
        }
        fn domain_scan_limit(&self) -> f64 {
            // A fold needs d(r f(r))/dr = 0: Fujiwara's bound on the roots of that
            // derivative polynomial (doubled), as for the other radial models.
            radial_fold_bound(&self.profile(), &[1.0])
        }
    };
}

impl Poly3 {
    /// f(r) = (1 − k1) + k1 r², ascending in r.
    fn profile(&self) -> Vec<f64> {
        let k1 = self.params[0];
        vec![1.0 - k1, 0.0, k1]
    }
}

impl Poly5 {
    fn profile(&self) -> Vec<f64> {
        vec![1.0, 0.0, self.params[0], 0.0, self.params[1]]
    }
}

impl PtLens {
    fn profile(&self) -> Vec<f64> {
        let (a, b, c) = (self.params[0], self.params[1], self.params[2]);
        vec![1.0 - a - b - c, c, b, a]
    }
}

impl Model for Poly3 {
    const NAME: &'static str = "poly3";
    const SUMMARY: &'static str = "Lensfun poly3: r_d = r_u (1 − k1 + k1 r_u²)";
    lensfun_impl!();

    fn examples() -> Vec<Example> {
        let example = Example::new::<Self>;
        vec![
            // Lensfun's database (slr-pentax.xml): smc Pentax-DA 50-200mm at 95 mm.
            example("pentax-da-50-200-at-95", Direction::Distortion, &[0.007697], CORNER_3_2),
            // The same lens at 50 mm (barrel), as a correction model.
            example(
                "pentax-da-50-200-at-50-correction",
                Direction::Correction,
                &[-0.004038],
                CORNER_3_2,
            ),
        ]
    }

    #[inline(always)]
    fn map<T: Real>(&self, k: &[T], p: [T; 2]) -> [T; 2] {
        let r2 = p[0] * p[0] + p[1] * p[1];
        scale(p, T::cst(1.0) - k[0] + k[0] * r2)
    }
}

impl Model for Poly5 {
    const NAME: &'static str = "poly5";
    const SUMMARY: &'static str = "Lensfun poly5: r_d = r_u (1 + k1 r_u² + k2 r_u⁴)";
    lensfun_impl!();

    fn examples() -> Vec<Example> {
        let example = Example::new::<Self>;
        vec![
            // Lensfun's database (compact-canon.xml): Canon PowerShot G12 at 6.1 mm.
            example(
                "canon-g12-at-6.1",
                Direction::Distortion,
                &[-0.030571633, 0.004658548],
                CORNER_4_3,
            ),
            example(
                "canon-g12-at-12.074-correction",
                Direction::Correction,
                &[-0.010041248, -0.001118356],
                CORNER_4_3,
            ),
        ]
    }

    #[inline(always)]
    fn map<T: Real>(&self, k: &[T], p: [T; 2]) -> [T; 2] {
        let r2 = p[0] * p[0] + p[1] * p[1];
        scale(p, T::cst(1.0) + r2 * (k[0] + k[1] * r2))
    }
}

impl Model for PtLens {
    const NAME: &'static str = "ptlens";
    const SUMMARY: &'static str = "Lensfun/PanoTools ptlens: r_d = r_u (a r_u³ + b r_u² + c r_u + 1 − a − b − c)";
    lensfun_impl!();

    fn examples() -> Vec<Example> {
        let example = Example::new::<Self>;
        vec![
            // Lensfun's database (slr-pentax.xml): Pentax-F 28-80mm at 36 mm and 28 mm.
            example(
                "pentax-f-28-80-at-36",
                Direction::Distortion,
                &[-0.00951146, 0.0384678, -0.0644029],
                CORNER_3_2,
            ),
            example(
                "pentax-f-28-80-at-28-correction",
                Direction::Correction,
                &[0.00103457, -0.0104385, -0.00251646],
                CORNER_3_2,
            ),
        ]
    }

    #[inline(always)]
    fn map<T: Real>(&self, k: &[T], p: [T; 2]) -> [T; 2] {
        let r = radius(p);
        let d = T::cst(1.0) - k[0] - k[1] - k[2];
        scale(p, d + r * (k[2] + r * (k[1] + r * k[0])))
    }
}
