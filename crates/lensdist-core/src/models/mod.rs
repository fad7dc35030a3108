//! One file per model family; each is listed once in [`crate::registry::REGISTRY`].

pub mod brown;
