//! lensdist-core: camera lens distortion models, their exact inverses and batch kernels.
//!
//! A model is written once, generic over [`scalar::Real`] ([`model::Model`]); dual
//! numbers give its Jacobians, [`domain`] finds where it can be inverted and [`invert`]
//! inverts it there, flagging every point it cannot. [`registry::REGISTRY`] lists the models.
//!
//! Where the core's code lives:
//!
//! * a model: one file in [`models`] (its formula, layout and examples; the `Model`
//!   methods every model writes alike come from `models/common.rs`'s `common_impl!`) and
//!   one line in [`registry::REGISTRY`];
//! * what every model gets from its formula: [`model`] (the trait, Jacobians by dual
//!   numbers), [`scalar`] (`f64`, dual numbers, lanes), [`domain`], [`invert`],
//!   [`series`];
//! * the kernels over many points: [`batch`] (direct, inverse, Jacobians of point
//!   buffers), [`maps`] (image maps), [`remap`] (resampling, one file per kernel in
//!   `remap/`), all between the coordinate changes of an [`affine::AffinePair`];
//! * what the kernels share: [`simd`] (the instruction-set levels, their detection and
//!   `LENSDIST_SIMD`, the `dispatch!` macro that compiles a kernel per level, the float32
//!   stores) and [`pool`] (the thread pools).
//!
//! The Python bindings (`crates/lensdist-py`) hold no model code: they convert arrays and
//! errors and call [`registry::DynModel`].

// Lane and dual loops index several arrays in lockstep; iterator chains would hide that.
#![allow(clippy::needless_range_loop)]

pub mod affine;
pub mod batch;
pub mod domain;
pub mod invert;
pub mod maps;
pub mod model;
pub mod models;
pub mod pool;
pub mod registry;
pub mod remap;
pub mod scalar;
pub mod series;
pub mod simd;

pub use affine::{Affine, AffinePair};
pub use batch::InfoOut;
pub use invert::{BlockInfo, InverseOptions, PointInfo, Status};
pub use maps::{map_image, MapKind};
pub use model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
pub use registry::{build, DynModel, ModelEntry, REGISTRY};
pub use remap::{remap, remap_fused, Border, Buffers, Image, Interpolation, MapSpec, Resample, Sample};
