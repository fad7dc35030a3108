//! lensdist-core: camera lens distortion models, their exact inverses and batch kernels.
//!
//! A model is written once, generic over [`scalar::Real`] ([`model::Model`]); dual
//! numbers give its Jacobians, [`domain`] finds where it can be inverted and [`invert`]
//! inverts it there, flagging every point it cannot. [`registry::REGISTRY`] lists the models.

// Lane and dual loops index several arrays in lockstep; iterator chains would hide that.
#![allow(clippy::needless_range_loop)]

pub mod batch;
pub mod domain;
pub mod invert;
pub mod maps;
pub mod model;
pub mod models;
pub mod registry;
pub mod remap;
pub mod scalar;
pub mod series;

pub use batch::InfoOut;
pub use invert::{BlockInfo, InverseOptions, PointInfo, Status};
pub use maps::{map_image, MapKind};
pub use model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
pub use registry::{build, DynModel, ModelEntry, REGISTRY};
pub use remap::{remap, remap_fused, Border, Buffers, Image, Interpolation, Resample, Sample};
