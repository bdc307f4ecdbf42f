//! The entity paths of a capwalk recording: a public contract (method.md §6). People write their own
//! analysis against these; `capwalk inspect` and the tests read them back. SI units, world frame,
//! Z up.
//!
//! Where this differs from method.md §6: `plots/command/…` has the command's own four durations
//! `T_lss`, `T_rss`, `T_lds`, `T_rds` (method.md §3.2) instead of `T_ss`, `T_ds`, since the legs may
//! differ; `world/footprints/{left,right}` keep the last [`super::MAX_FOOTPRINTS`] of each foot.
//!
//! Beside method.md §6 (all of which is logged):
//! - [`PHASE`] — the walking phase as a number ([`phase_code`]), so that a recording alone tells
//!   single support from double support (`inspect` needs it);
//! - [`SOLE_LIFT`] — simulator only: each sole's highest corner above the ground, the truth
//!   (`plots/feet/{left,right}/lift`, m; a support sole more than 1 mm up has tipped);
//! - [`LOOP_PERIOD`] — the measured period of the real-time loop, ms (live runs only);
//! - [`SOLE_TILT`] — the ankle damping's tilt of each commanded sole
//!   (`plots/ankle/{left,right}/{roll,pitch}`, rad; `src/walking/ankle_damping.rs`);
//! - [`BUS`] — the real robot's bus, each tick (`run --backend robot` only): `plots/bus/bytes`
//!   (bytes written and read this tick), `plots/bus/tick_us` (the tick's exchanges, µs), and the
//!   counts since connect `plots/bus/timeouts`, `…/checksum_errors`, `…/error_reports` (status
//!   packets with an error bit), `…/retries`, `…/lost` (reads still failed after the retries);
//! - the `wall_time` timeline (a timestamp, UTC) beside `sim_time` and `tick` on robot runs,
//!   on every per-tick entity and on `events` (method.md §6: "wall time on the real robot");
//! - `top/…` — a 2D top view of footprints, region, ZMP, CP and COM in plane coordinates
//!   (x forward → right, y left → up, m), because the Rust blueprint API of rerun 0.36 cannot aim a
//!   3D camera straight down.

use crate::walking::walker::PhaseKind;

pub const WORLD: &str = "world";
/// Parent of every link: `world/robot/<link>`.
pub const ROBOT: &str = "world/robot";
pub const FOOTPRINTS_LEFT: &str = "world/footprints/left";
pub const FOOTPRINTS_RIGHT: &str = "world/footprints/right";
pub const FOOTPRINTS_SUPPORT: &str = "world/footprints/support";
pub const FOOTPRINTS_TARGET: &str = "world/footprints/target";
/// Extension (step adjustment): while a step's landing is adjusted, the landing the command asked
/// for and the adjusted one (empty otherwise); `world/footprints/target` is the adjusted one.
pub const FOOTSTEPS_COMMANDED: &str = "world/footsteps/commanded";
pub const FOOTSTEPS_ADJUSTED: &str = "world/footsteps/adjusted";
/// The same in the top view.
pub const TOP_FOOTSTEPS_COMMANDED: &str = "top/footsteps/commanded";
pub const TOP_FOOTSTEPS_ADJUSTED: &str = "top/footsteps/adjusted";
pub const ZMP_REGION: &str = "world/zmp/region";
/// The robot's allowable region (config `[region]`) where the scenario plans in another (the
/// reduced region of scenario 2): the one the sole carries. Not logged when the two are the same.
pub const ZMP_ROBOT_REGION: &str = "world/zmp/robot_region";
pub const ZMP_MEASURED: &str = "world/zmp/measured";
pub const ZMP_DESIRED: &str = "world/zmp/desired";
pub const ZMP_MODIFIABLE: &str = "world/zmp/modifiable";
pub const ZMP_NOMINAL: &str = "world/zmp/nominal";
pub const CP_MEASURED: &str = "world/cp/measured";
pub const CP_REFERENCE: &str = "world/cp/reference";
pub const CP_REFERENCE_CURVE: &str = "world/cp/reference_curve";
pub const COM_NOMINAL: &str = "world/com/nominal";
pub const COM_TARGET: &str = "world/com/target";
pub const COM_MEASURED: &str = "world/com/measured";
pub const COM_TRUE: &str = "world/com/true";

pub const CP_X_REFERENCE: &str = "plots/cp/x/reference";
pub const CP_X_MEASURED: &str = "plots/cp/x/measured";
pub const CP_Y_REFERENCE: &str = "plots/cp/y/reference";
pub const CP_Y_MEASURED: &str = "plots/cp/y/measured";
pub const CP_ERROR: &str = "plots/cp/error";
pub const ZMP_X_DESIRED: &str = "plots/zmp/x/desired";
pub const ZMP_X_MEASURED: &str = "plots/zmp/x/measured";
pub const ZMP_Y_DESIRED: &str = "plots/zmp/y/desired";
pub const ZMP_Y_MEASURED: &str = "plots/zmp/y/measured";
pub const MWPG_P: &str = "plots/mwpg/P";
pub const MWPG_Q: &str = "plots/mwpg/Q";
pub const MWPG_T: &str = "plots/mwpg/T";
pub const MWPG_TSW: &str = "plots/mwpg/Tsw";
pub const MWPG_LAMBDA: &str = "plots/mwpg/lambda";
/// `plots/command/<name>` in the order of method.md §3.2.
pub const COMMAND: [&str; 10] = [
    "plots/command/T_lss",
    "plots/command/T_rss",
    "plots/command/T_lds",
    "plots/command/T_rds",
    "plots/command/F_l",
    "plots/command/F_r",
    "plots/command/S_l",
    "plots/command/S_r",
    "plots/command/theta_l",
    "plots/command/theta_r",
];
pub const TORSO_HEIGHT: &str = "plots/robot/torso_height";
pub const TORSO_TILT: &str = "plots/robot/torso_tilt";
/// Extension: [`phase_code`] of each tick.
pub const PHASE: &str = "plots/robot/phase";
/// Extension: the ankle damping's tilt of each commanded sole, rad: left roll, left pitch, right
/// roll, right pitch.
pub const SOLE_TILT: [&str; 4] = [
    "plots/ankle/left/roll",
    "plots/ankle/left/pitch",
    "plots/ankle/right/roll",
    "plots/ankle/right/pitch",
];
/// Extension (simulator only): how high each sole's highest corner (the lowest point of its
/// highest FSR ball) is above the ground, m, the truth; a support sole more than 1 mm up has
/// tipped (`app::metrics::SOLE_LIFTED_M`). Left, right.
pub const SOLE_LIFT: [&str; 2] = ["plots/feet/left/lift", "plots/feet/right/lift"];
/// Extension: real-time loop period, ms.
pub const LOOP_PERIOD: &str = "plots/loop/period_ms";
pub const EVENTS: &str = "events";
/// Extension: the real robot's bus statistics (module doc), in this order.
pub const BUS: [&str; 7] = [
    "plots/bus/bytes",
    "plots/bus/tick_us",
    "plots/bus/timeouts",
    "plots/bus/checksum_errors",
    "plots/bus/error_reports",
    "plots/bus/retries",
    "plots/bus/lost",
];
/// Extension: the wall-time timeline of robot runs.
pub const WALL_TIME: &str = super::columns::WALL_TIME;

pub const TOP_FOOTPRINTS: &str = "top/footprints";
/// Extension: what the top view's colours mean (a static markdown document).
pub const TOP_LEGEND: &str = "legend/top";
pub const TOP_SUPPORT: &str = "top/support";
pub const TOP_TARGET: &str = "top/target";
pub const TOP_REGION: &str = "top/region";
pub const TOP_ROBOT_REGION: &str = "top/robot_region";
pub const TOP_REFERENCE_CURVE: &str = "top/cp/reference_curve";
pub const TOP_ZMP_MEASURED: &str = "top/zmp/measured";
pub const TOP_ZMP_DESIRED: &str = "top/zmp/desired";
pub const TOP_CP_MEASURED: &str = "top/cp/measured";
pub const TOP_CP_REFERENCE: &str = "top/cp/reference";
pub const TOP_COM_MEASURED: &str = "top/com/measured";

/// Every path of method.md §6 that every capwalk recording of a walk holds (robot links aside, and
/// `world/com/true`, which only the simulator knows).
pub const METHOD_PATHS: [&str; 41] = [
    FOOTPRINTS_LEFT,
    FOOTPRINTS_RIGHT,
    FOOTPRINTS_SUPPORT,
    FOOTPRINTS_TARGET,
    ZMP_REGION,
    ZMP_MEASURED,
    ZMP_DESIRED,
    ZMP_MODIFIABLE,
    ZMP_NOMINAL,
    CP_MEASURED,
    CP_REFERENCE,
    CP_REFERENCE_CURVE,
    COM_NOMINAL,
    COM_TARGET,
    COM_MEASURED,
    CP_X_REFERENCE,
    CP_X_MEASURED,
    CP_Y_REFERENCE,
    CP_Y_MEASURED,
    CP_ERROR,
    ZMP_X_DESIRED,
    ZMP_X_MEASURED,
    ZMP_Y_DESIRED,
    ZMP_Y_MEASURED,
    MWPG_P,
    MWPG_Q,
    MWPG_T,
    MWPG_TSW,
    MWPG_LAMBDA,
    COMMAND[0],
    COMMAND[1],
    COMMAND[2],
    COMMAND[3],
    COMMAND[4],
    COMMAND[5],
    COMMAND[6],
    COMMAND[7],
    COMMAND[8],
    COMMAND[9],
    TORSO_HEIGHT,
    TORSO_TILT,
];

/// The number logged on [`PHASE`]: 0 standing, 1 double support (start, between steps, stop),
/// 2 single support.
#[must_use]
pub fn phase_code(phase: PhaseKind) -> f64 {
    match phase {
        PhaseKind::Standing => 0.0,
        PhaseKind::SingleSupport => 2.0,
        _ => 1.0,
    }
}

/// `world/robot/<link>`.
#[must_use]
pub fn link(name: &str) -> String {
    format!("{ROBOT}/{name}")
}
