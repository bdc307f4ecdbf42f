//! capwalk-core: the walking method and everything it needs that does no I/O. The layers, lowest
//! first (a module uses only those above it in this table; `tests/layers.rs` checks it):
//!
//! | module | what it is |
//! |---|---|
//! | [`side`], [`rng`], [`validate`], [`display`] | left/right, a small deterministic random generator, configuration checks, numbers for people (cm, degrees) |
//! | [`walking`] | the walking method, pure math (docs/method.md §3.1–3.10) |
//! | [`model`] | robot description, FK, closed-form leg IK, whole-body COM (docs/method.md §3.11) |
//! | [`sensors`] | the sensor frame every backend fills in, and its unit conversions |
//! | [`measurement`] | what estimation hands the controller |
//! | [`estimation`] | sensor frame → measurement, the same for every backend |
//! | [`config`] | the controller's own settings (the `[control]`, `[posture]`, … sections) |
//! | [`controller`] | the method for one control period: request + measurement → joint targets |
//! | [`ideal_lipm`] | the ideal pendulum as a plant: planning and tests without physics |

pub mod config;
pub mod controller;
pub mod display;
pub mod estimation;
pub mod ideal_lipm;
pub mod leg_reach;
pub mod measurement;
pub mod model;
pub mod rng;
pub mod sensors;
pub mod side;
pub mod validate;
pub mod walking;

pub use side::Side;
