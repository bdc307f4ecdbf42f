//! The command-line tools, as library functions so that tests call exactly what users run.
//! May use everything below it; prints nothing itself (`main.rs` does).

pub mod backends;
pub mod bench;
pub mod calibrate;
pub mod emulate;
pub mod ideal_run;
pub mod inspect;
pub mod launch;
pub mod live;
pub mod metrics;
pub mod plan;
pub mod run;
pub mod session;
pub mod status;
pub mod stress;
pub mod summary;
