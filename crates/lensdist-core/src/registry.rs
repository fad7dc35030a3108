//! The list of models. Adding a model is one file in `models/` and one line in `REGISTRY`.

use crate::affine::AffinePair;
use crate::batch::{self, InfoOut};
use crate::domain;
use crate::invert::{InverseOptions, PointInfo};
use crate::maps::{self, MapKind};
use crate::model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
use crate::models::brown::Brown;
use crate::models::division::Division;
use crate::models::double_sphere::DoubleSphere;
use crate::models::eucm::Eucm;
use crate::models::fitzgibbon::Fitzgibbon;
use crate::models::fov::Fov;
use crate::models::kannala_brandt::KannalaBrandt;
use crate::models::lensfun::{Poly3, Poly5, PtLens};
use crate::models::ma::Ma;
use crate::models::mallon::Mallon;
use crate::models::polynomial::Polynomial;
use crate::models::rad_tan_thin_prism_fisheye::RadTanThinPrismFisheye;
use crate::models::radial::Radial;
use crate::models::rational::Rational;
use crate::models::thin_prism_fisheye::ThinPrismFisheye;
use crate::models::unified::Unified;
use crate::remap::{self, Buffers, MapSpec, Resample};

/// Every registered model.
pub static REGISTRY: &[ModelEntry] = &[
    ModelEntry::of::<Brown>(),
    ModelEntry::of::<Radial>(),
    ModelEntry::of::<Division>(),
    ModelEntry::of::<Fov>(),
    ModelEntry::of::<Polynomial>(),
    ModelEntry::of::<Rational>(),
    ModelEntry::of::<Ma<0>>(),
    ModelEntry::of::<Ma<1>>(),
    ModelEntry::of::<Ma<2>>(),
    ModelEntry::of::<Ma<3>>(),
    ModelEntry::of::<Ma<4>>(),
    ModelEntry::of::<Ma<5>>(),
    ModelEntry::of::<Ma<6>>(),
    ModelEntry::of::<Ma<7>>(),
    ModelEntry::of::<Ma<8>>(),
    ModelEntry::of::<Ma<9>>(),
    ModelEntry::of::<Mallon<2>>(),
    ModelEntry::of::<Mallon<3>>(),
    ModelEntry::of::<Mallon<4>>(),
    ModelEntry::of::<Mallon<5>>(),
    ModelEntry::of::<Fitzgibbon>(),
    ModelEntry::of::<KannalaBrandt>(),
    ModelEntry::of::<Poly3>(),
    ModelEntry::of::<Poly5>(),
    ModelEntry::of::<PtLens>(),
    ModelEntry::of::<ThinPrismFisheye>(),
    ModelEntry::of::<RadTanThinPrismFisheye>(),
    ModelEntry::of::<Eucm>(),
    ModelEntry::of::<DoubleSphere>(),
    ModelEntry::of::<Unified>(),
];

/// Builds a model from its direction, layout and parameter values.
pub type BuildFn = fn(Direction, &Layout, Vec<f64>) -> Result<Box<dyn DynModel>, ModelError>;

/// One registry line: a model's name, summary, layout groups, constructor and examples.
pub struct ModelEntry {
    pub name: &'static str,
    pub summary: &'static str,
    pub layout_keys: &'static [&'static str],
    pub build: BuildFn,
    pub examples: fn() -> Vec<Example>,
    pub default_direction: Direction,
    pub layout_for_count: fn(usize) -> Result<Layout, ModelError>,
}

impl ModelEntry {
    pub const fn of<M: Model>() -> Self {
        ModelEntry {
            name: M::NAME,
            summary: M::SUMMARY,
            layout_keys: M::LAYOUT_KEYS,
            build: build_erased::<M>,
            examples: M::examples,
            default_direction: M::DEFAULT_DIRECTION,
            layout_for_count: M::layout_for_count,
        }
    }
}

fn build_erased<M: Model>(d: Direction, l: &Layout, p: Vec<f64>) -> Result<Box<dyn DynModel>, ModelError> {
    Ok(Box::new(Erased(M::from_layout(d, l, p)?)))
}

/// Finds a registry entry by name.
pub fn entry(name: &str) -> Result<&'static ModelEntry, ModelError> {
    REGISTRY.iter().find(|e| e.name == name).ok_or_else(|| {
        let names: Vec<&str> = REGISTRY.iter().map(|e| e.name).collect();
        // Quoted as Python's repr quotes it: the same words as `ld.model`'s for one name.
        ModelError(format!("unknown model '{name}'; the registered models are {names:?}"))
    })
}

/// Builds a registered model by name.
pub fn build(
    name: &str,
    direction: Direction,
    layout: &Layout,
    params: Vec<f64>,
) -> Result<Box<dyn DynModel>, ModelError> {
    let entry = entry(name)?;
    // Checked before any model sizes a vector by the layout: a count of 2^63 would
    // otherwise abort on allocation instead of being an error.
    if let Some((key, &n)) = layout.0.iter().find(|(_, &n)| n > MAX_GROUP) {
        return Err(ModelError(format!(
            "{name}: layout group {key:?} has {n} entries; at most {MAX_GROUP} are supported"
        )));
    }
    (entry.build)(direction, layout, params)
}

/// The most parameters one layout group may hold (the order-40 polynomial has 861).
pub const MAX_GROUP: usize = 4096;

/// A model behind a pointer: what the bindings and the registry hand around. Each method
/// runs the model's monomorphized kernel, so dispatch happens once per batch, not per point.
pub trait DynModel: Send + Sync {
    fn name(&self) -> &'static str;
    fn direction(&self) -> Direction;
    fn layout(&self) -> Layout;
    fn param_specs(&self) -> Vec<ParamSpec>;
    fn params(&self) -> &[f64];
    /// The radius of the largest origin-centred disk on which the direct map is locally
    /// invertible (its Jacobian determinant stays positive); `inf` when it never folds.
    fn invertible_radius(&self) -> f64;
    /// [`Model::domain_end`]: where the model's formula ends (`inf` for most).
    fn domain_end(&self) -> f64;
    /// The direct map over a flat `[x0, y0, x1, y1, …]` buffer.
    fn direct(&self, pts: &[f64], out: &mut [f64], threads: usize) {
        self.direct_in(pts, out, &AffinePair::default(), threads)
    }
    /// The direct map between the coordinate changes of `frame`.
    fn direct_in(&self, pts: &[f64], out: &mut [f64], frame: &AffinePair, threads: usize);
    /// The inverse map, with per-point flags.
    fn inverse(&self, pts: &[f64], out: &mut [f64], info: &mut [PointInfo], opts: &InverseOptions, threads: usize) {
        self.inverse_in(pts, out, InfoOut::Records(info), opts, &AffinePair::default(), threads)
    }
    /// The inverse map between the coordinate changes of `frame`, its verdicts in `info`.
    fn inverse_in(
        &self,
        pts: &[f64],
        out: &mut [f64],
        info: InfoOut<'_>,
        opts: &InverseOptions,
        frame: &AffinePair,
        threads: usize,
    );
    /// [`batch::inverse_at_width`]: the block kernel at one of [`batch::BLOCK_WIDTHS`].
    fn inverse_at_width(
        &self,
        width: usize,
        pts: &[f64],
        out: &mut [f64],
        info: &mut [PointInfo],
        opts: &InverseOptions,
    );
    /// The 2×2 point Jacobian of the direct map, row-major, four values per point.
    fn jacobian_point(&self, pts: &[f64], out: &mut [f64], threads: usize);
    /// The point Jacobian by dual numbers even where the model has an analytic override:
    /// the reference the test suite holds the override to.
    fn jacobian_point_dual(&self, pts: &[f64], out: &mut [f64]);
    /// The 2×P parameter Jacobian of the direct map, row-major, 2P values per point.
    fn jacobian_params(&self, pts: &[f64], out: &mut [f64], threads: usize);
    /// [`maps::map_image`]: the map of every pixel of a `width` × `height` image as
    /// interleaved float32, rows in parallel; returns the number of NaN pixels.
    fn map_image(
        &self,
        width: usize,
        height: usize,
        kind: &MapKind,
        frame: &AffinePair,
        out: &mut [f32],
        threads: usize,
    ) -> usize;
    /// [`remap::remap_fused`]: `bufs`' source resampled at this model's map of every
    /// output pixel, computed chunk by chunk; returns the number of pixels with no source.
    fn remap_fused(&self, map: &MapSpec, bufs: Buffers<'_>, how: &Resample, threads: usize) -> usize;
}

struct Erased<M>(M);

impl<M: Model> DynModel for Erased<M> {
    fn name(&self) -> &'static str {
        M::NAME
    }
    fn direction(&self) -> Direction {
        self.0.direction()
    }
    fn layout(&self) -> Layout {
        self.0.layout()
    }
    fn param_specs(&self) -> Vec<ParamSpec> {
        self.0.param_specs()
    }
    fn params(&self) -> &[f64] {
        self.0.params()
    }
    fn invertible_radius(&self) -> f64 {
        domain::invertible_radius(&self.0)
    }
    fn domain_end(&self) -> f64 {
        self.0.domain_end()
    }
    fn direct_in(&self, pts: &[f64], out: &mut [f64], frame: &AffinePair, threads: usize) {
        batch::direct_in(&self.0, pts, out, frame, threads)
    }
    fn inverse_in(
        &self,
        pts: &[f64],
        out: &mut [f64],
        info: InfoOut<'_>,
        opts: &InverseOptions,
        frame: &AffinePair,
        threads: usize,
    ) {
        batch::inverse_in(&self.0, pts, out, info, opts, frame, threads)
    }
    fn inverse_at_width(
        &self,
        width: usize,
        pts: &[f64],
        out: &mut [f64],
        info: &mut [PointInfo],
        opts: &InverseOptions,
    ) {
        batch::inverse_at_width(&self.0, width, pts, out, info, opts)
    }
    fn jacobian_point(&self, pts: &[f64], out: &mut [f64], threads: usize) {
        batch::jacobian_point(&self.0, pts, out, threads)
    }
    fn jacobian_params(&self, pts: &[f64], out: &mut [f64], threads: usize) {
        batch::jacobian_params(&self.0, pts, out, threads)
    }
    fn map_image(
        &self,
        width: usize,
        height: usize,
        kind: &MapKind,
        frame: &AffinePair,
        out: &mut [f32],
        threads: usize,
    ) -> usize {
        maps::map_image(&self.0, width, height, kind, frame, out, threads)
    }
    fn remap_fused(&self, map: &MapSpec, bufs: Buffers<'_>, how: &Resample, threads: usize) -> usize {
        remap::remap_fused_any(&self.0, map, bufs, how, threads)
    }
    fn jacobian_point_dual(&self, pts: &[f64], out: &mut [f64]) {
        let dp = crate::model::lift::<2>(self.0.params());
        for (p, o) in pts.chunks_exact(2).zip(out.chunks_exact_mut(4)) {
            let (_, j) = crate::model::dual_jacobian(&self.0, &dp, [p[0], p[1]]);
            o.copy_from_slice(&[j[0][0], j[0][1], j[1][0], j[1][1]]);
        }
    }
}

/// A layout as `(group, count)` pairs.
pub type Pairs = &'static [(&'static str, usize)];
/// A parameter count and the layout it is read as.
pub type InferredLayout = (usize, Pairs);

/// Counts read as a layout by convention where the model's own `layout_for_count` refuses
/// to guess, per model: Brown's from OpenCV's vector lengths (the same groups in the core's
/// order) and 1 to 3 values as a purely radial model (PhotoModeler's and Drap & Lefèvre's
/// k1..k3). `ld.model("brown", params)` reads these; any other count needs a layout.
pub static INFERRED_LAYOUTS: &[(&str, &[InferredLayout])] = &[(
    "brown",
    &[
        (1, &[("k", 1)]),
        (2, &[("k", 2)]),
        (3, &[("k", 3)]),
        (4, &[("k", 2), ("p", 2)]),
        (5, &[("k", 3), ("p", 2)]),
        (8, &[("k", 3), ("d", 3), ("p", 2)]),
        (12, &[("k", 3), ("d", 3), ("p", 2), ("s", 4)]),
        (14, &[("k", 3), ("d", 3), ("p", 2), ("s", 4), ("tilt", 2)]),
    ],
)];

/// Counts up to which [`count_rules`] looks for the parameter counts a model accepts. The
/// largest fixed set registered is COLMAP's RAD_TAN_THIN_PRISM_FISHEYE with 12; the test
/// `fixed_counts_are_the_only_counts_up_to_max_group` holds every fixed-set model to
/// accepting no other count up to [`MAX_GROUP`], so a larger bound would find nothing more.
pub const COUNT_PROBE: usize = 64;

/// What a model's parameter count says about its layout: the facts the Python family table
/// (`lensdist.model.family`) reads instead of trying counts itself.
#[derive(Clone, Debug)]
pub struct CountRules {
    /// The only count the model accepts, for a model with a fixed set of parameters.
    pub fixed: Option<usize>,
    /// The fewest parameters whose layout follows from the count (the unified model's ξ
    /// alone; a fixed set's count); `None` when no count up to [`COUNT_PROBE`] does.
    pub fewest: Option<usize>,
    /// Parameters beyond the layout's groups (the unified model's ξ), from its examples.
    pub ungrouped: usize,
    /// Counts read as a layout by convention ([`INFERRED_LAYOUTS`]), lowest first.
    pub inferred: Vec<(usize, Layout)>,
}

/// [`CountRules`] of one registry entry.
pub fn count_rules(entry: &ModelEntry) -> CountRules {
    let accepted: Vec<usize> = (1..=COUNT_PROBE)
        .filter(|&n| (entry.layout_for_count)(n).is_ok())
        .collect();
    let fixed = match accepted.as_slice() {
        [n] => Some(*n),
        _ => None,
    };
    let ungrouped = (entry.examples)()
        .first()
        .map_or(0, |e| e.params.len().saturating_sub(e.layout.0.values().sum()));
    let inferred = INFERRED_LAYOUTS
        .iter()
        .filter(|(name, _)| *name == entry.name)
        .flat_map(|(_, rows)| rows.iter().map(|(n, pairs)| (*n, Layout::from_pairs(pairs))))
        .collect();
    CountRules {
        fixed,
        fewest: accepted.first().copied(),
        ungrouped,
        inferred,
    }
}

#[cfg(test)]
mod count_rule_tests {
    use super::*;

    #[test]
    fn fixed_counts_are_the_only_counts_up_to_max_group() {
        for e in REGISTRY {
            if let Some(n) = count_rules(e).fixed {
                let others: Vec<usize> = (0..=MAX_GROUP)
                    .filter(|&m| m != n && (e.layout_for_count)(m).is_ok())
                    .collect();
                assert!(
                    others.is_empty(),
                    "{}: fixed at {n} but also accepts {others:?}",
                    e.name
                );
            }
        }
    }

    #[test]
    fn the_rules_match_the_models() {
        let rules = |name: &str| count_rules(entry(name).unwrap());
        assert_eq!(rules("ma5").fixed, Some(1));
        assert_eq!(rules("mallon5").fixed, Some(6));
        assert_eq!(rules("rad_tan_thin_prism_fisheye").fixed, Some(12));
        assert_eq!(rules("radial").fixed, None);
        assert_eq!(rules("brown").fixed, None);
        assert_eq!(rules("brown").fewest, None);
        assert_eq!((rules("unified").fixed, rules("unified").fewest), (None, Some(1)));
        assert_eq!(rules("polynomial").fewest, Some(2));
        assert_eq!(rules("unified").ungrouped, 1);
        assert_eq!(rules("eucm").ungrouped, 0);
        let brown = rules("brown").inferred;
        assert_eq!(brown.len(), 8);
        assert_eq!(brown[4].0, 5);
        assert_eq!((brown[4].1.get("k"), brown[4].1.get("p")), (3, 2));
        assert!(rules("radial").inferred.is_empty());
        // Every inferred layout holds the count it is read from.
        for e in REGISTRY {
            for (n, l) in count_rules(e).inferred {
                assert_eq!(l.0.values().sum::<usize>(), n, "{}", e.name);
            }
        }
    }
}
