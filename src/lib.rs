//! capwalk: drive a DARwIn-OP humanoid live while a capture-point walking controller keeps it
//! upright. See `ARCHITECTURE.md` for the layers and the data flow of one control tick.
//!
//! | module | layer |
//! |---|---|
//! | [`walking`] | the walking method, pure math (SPEC §3.1–3.10) |
//! | [`model`] | robot description, FK, closed-form leg IK, whole-body COM (SPEC §3.11) |
//! | [`controller`] | the method for one control period: request + measurement → joint targets |
//! | [`config`], [`scenario`] | the configuration and scenario files |
//! | [`input`] | where commands come from: gamepad, keyboard, scenario script |
//! | [`backend`], [`bus`] | the robot: simulator, serial bus |
//! | [`viz`] | Rerun output, an observer of the loop |
//! | [`app`] | the command-line tools: `run`, `plan`, `inspect`, `bench` |

pub mod app;
pub mod backend;
pub mod bus;
pub mod config;
pub mod input;
pub mod scenario;
pub mod viz;

// The core crate's layers, under the names the app and its users have always used.
pub use capwalk_core::{
    Side, controller, estimation, ideal_lipm, measurement, model, rng, sensors, side, validate,
    walking,
};
