//! capwalk: drive a DARwIn-OP humanoid live while a capture-point walking controller keeps it
//! upright. See `docs/architecture.md` for the layers and the data flow of one control tick; the
//! `§` citations in the code are sections of `docs/method.md`.
//!
//! The walking method, the robot model, estimation and the controller are the `capwalk-core`
//! crate (no I/O), re-exported here under their own names. This crate adds, lowest layer first:
//!
//! | module | layer |
//! |---|---|
//! | [`bus`] | the serial bus: Dynamixel packets, control tables, the bus emulator |
//! | [`backend`] | the robot: simulator, real robot |
//! | [`scenario`], [`input`] | where commands come from: scenario files, gamepad, keyboard, random drives |
//! | [`viz`] | Rerun output, an observer of the loop |
//! | [`config`] | the configuration file: every layer's sections |
//! | [`app`] | the command-line tools: `run`, `plan`, `inspect`, `stress`, `calibrate`, `bench`, `emulate` |

pub mod app;
pub mod backend;
pub mod bus;
pub mod config;
pub mod input;
pub mod scenario;
pub mod viz;

// The core crate's layers, under the names the app and its users have always used.
pub use capwalk_core::{
    Side, controller, display, estimation, ideal_lipm, measurement, model, rng, sensors, side,
    validate, walking,
};
