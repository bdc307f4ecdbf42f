//! `capwalk calibrate`: measures where the robot's centre of mass really is and writes it as the
//! model's torso COM offset (`[model] torso_com_offset`) into a configuration `run` then uses.
//!
//! The robot stands still on both feet in the walking posture. Standing still, the centre of
//! pressure the FSRs measure is the vertical projection of the true COM; the model puts its COM,
//! from the encoders and the IMU's tilt, elsewhere by as much as the model is wrong. The mean
//! difference over the measurement, `Δ = CoP − COM_model` (horizontal, world), is the whole
//! body's COM error; the torso, which holds a third of the mass and the least known part of it
//! (darwin-op.md §2.10), takes all of it: `δ_torso = Δ·M/m_torso`, turned into the torso frame.
//! It adds to the offset the configuration already has (calibrating twice refines).
//!
//! Only x and y are measured. The height would follow from a slow lean (the COM's horizontal
//! shift per radian of lean is its height), but an FSR's scale error of ±10 % shifts that slope
//! by more than a 20 mm height error does (the torso holds a third of the mass: 7 mm of whole-body
//! height, 0.7 mm of CoP over ±0.1 rad), so the height is left as the configuration has it.
//!
//! It refuses, writing nothing, when the measurement cannot be trusted: the feet carry less
//! than half the robot's weight (not standing, or the FSR boards silent), one foot carries less
//! than a fifth of the load (not on both feet), the torso leans more than 0.2 rad, the CoP is
//! within 5 mm of the edge of the feet's FSR polygon (leaning on an edge) or moves (standard
//! deviation above 3 mm: the robot is not still), or the
//! result is beyond what a calibration may state ([`crate::config::MAX_TORSO_COM_OFFSET_M`]).

use std::path::Path;

use super::backends::{self, BackendChoice};
use super::session::stand_still;
use super::summary::RunError;
use crate::Side;
use crate::config::{Config, MAX_TORSO_COM_OFFSET_M};
use crate::controller::{Controller, RunChoices};
use crate::estimation::Estimator;
use crate::model::RobotModel;
use crate::sensors::fsr_positions;
use crate::walking::lipm::GRAVITY;
use crate::walking::polygon::ConvexPolygon;

/// How long the robot settles before the measurement, control periods.
const SETTLE_TICKS: u32 = 200;
/// Share of the robot's weight the feet must carry.
const MIN_LOAD_SHARE: f64 = 0.5;
/// Share of the load each foot must carry.
const MIN_FOOT_SHARE: f64 = 0.2;
/// Largest torso tilt, rad.
const MAX_TILT_RAD: f64 = 0.2;
/// Largest standard deviation of the CoP over the measurement, m.
const MAX_COP_SD_M: f64 = 0.003;
/// How far inside the feet's FSR polygon the CoP must be, m.
const EDGE_MARGIN_M: f64 = 0.005;

/// Why a calibration could not be made.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    #[error(transparent)]
    Run(#[from] RunError),
    #[error("cannot calibrate: {0}; nothing written")]
    Refused(String),
    #[error("{path}: cannot write the calibration: {source}")]
    Write {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: exists (pass --force to replace it)")]
    Exists { path: std::path::PathBuf },
    #[error("{path}: cannot read the configuration to extend: {message}")]
    Base {
        path: std::path::PathBuf,
        message: String,
    },
}

/// What the measurement found.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Calibration {
    /// Mean CoP − model COM, world x and y, m.
    pub com_error_m: [f64; 2],
    /// Standard deviation of the CoP over the measurement, m.
    pub cop_sd_m: f64,
    /// Mean load on the feet, N, and the robot's weight by the model, N.
    pub load_n: f64,
    pub weight_n: f64,
    /// The torso COM offset the configuration had, and the new one, torso frame, m.
    pub previous_offset_m: [f64; 3],
    pub offset_m: [f64; 3],
    /// Control periods measured.
    pub ticks: u32,
}

/// Stands the robot on `backend`, measures for `duration_s` and returns the calibration (see
/// the module doc for the refusals).
///
/// # Errors
/// The backend failed, or the measurement cannot be trusted ([`CalibrateError::Refused`]).
pub fn calibrate(
    config: &Config,
    backend: &BackendChoice,
    duration_s: f64,
) -> Result<Calibration, CalibrateError> {
    let setup = RunChoices::from_config(config);
    let controller = Controller::new(config, &setup).map_err(RunError::from)?;
    let model = controller.model().clone();
    let mut any = backends::open(backend, &model, config)?;
    let backend = any.common_mut();
    backend
        .prepare(&controller.output().joints)
        .map_err(RunError::from)?;
    let params = config.estimation.params(backend.encoders_measured());
    let mut estimator =
        Estimator::new(&model, controller.lipm().tc(), params).map_err(RunError::from)?;
    stand_still(backend, &controller, &mut estimator, SETTLE_TICKS)?;
    let weight_n = model.total_mass() * GRAVITY;
    let ticks = (duration_s / controller.dt_s()).round().max(1.0) as u32;
    let feet = super::session::planned_feet(controller.output());
    let (mut sum, mut sum_sq, mut load) = ([0.0; 2], [0.0; 2], 0.0);
    let mut yaw = 0.0;
    for _ in 0..ticks {
        backend
            .step(&controller.output().joints)
            .map_err(RunError::from)?;
        let e = *estimator.update(&backend.sensors(), &feet, controller.dt_s());
        let refuse = |why: String| Err(CalibrateError::Refused(why));
        if e.total_load_n < MIN_LOAD_SHARE * weight_n {
            return refuse(format!(
                "the FSRs carry {:.1} N of the robot's {weight_n:.1} N: it is not standing on \
                 its feet, or the FSR boards are silent",
                e.total_load_n
            ));
        }
        if e.foot_load_n
            .iter()
            .any(|&f| f < MIN_FOOT_SHARE * e.total_load_n)
        {
            return refuse(format!(
                "it is not standing on both feet (left {:.1} N, right {:.1} N)",
                e.foot_load_n[0], e.foot_load_n[1]
            ));
        }
        if e.torso_tilt_rad > MAX_TILT_RAD {
            return refuse(format!(
                "the torso leans {:.0}°: the robot is not standing upright",
                e.torso_tilt_rad.to_degrees()
            ));
        }
        let Some(cop) = e.zmp else {
            return refuse("the FSRs give no centre of pressure".into());
        };
        if !inside_feet(&model, &e, cop) {
            return refuse(format!(
                "the centre of pressure ({:.1}, {:.1}) cm is at the edge of the feet: the robot \
                 leans on an edge",
                cop[0] * 100.0,
                cop[1] * 100.0
            ));
        }
        for i in 0..2 {
            let d = cop[i] - e.com[i];
            sum[i] += d;
            sum_sq[i] += d * d;
        }
        load += e.total_load_n;
        yaw = e.world_from_torso.rotation.euler_angles().2;
    }
    let n = f64::from(ticks);
    let mean = sum.map(|s| s / n);
    let var = |i: usize| (sum_sq[i] / n - mean[i] * mean[i]).max(0.0);
    let cop_sd_m = (var(0) + var(1)).sqrt();
    if cop_sd_m > MAX_COP_SD_M {
        return Err(CalibrateError::Refused(format!(
            "the centre of pressure moves by {:.1} mm (standard deviation): the robot is not \
             standing still",
            cop_sd_m * 1e3
        )));
    }
    // Whole-body error → torso COM offset, in the torso's frame.
    let torso = model.links().iter().find(|l| l.parent.is_none());
    let torso_mass = torso.map_or(0.0, |l| l.mass);
    if torso_mass <= 0.0 {
        return Err(CalibrateError::Refused(
            "the model's torso has no mass".into(),
        ));
    }
    let scale = model.total_mass() / torso_mass;
    let (s, c) = yaw.sin_cos();
    let world = [mean[0] * scale, mean[1] * scale];
    let local = [c * world[0] + s * world[1], -s * world[0] + c * world[1]];
    let previous = config.model.torso_com_offset;
    let offset = [previous[0] + local[0], previous[1] + local[1], previous[2]];
    if offset.iter().any(|v| v.abs() > MAX_TORSO_COM_OFFSET_M) {
        return Err(CalibrateError::Refused(format!(
            "the torso COM would be offset by ({:.1}, {:.1}, {:.1}) cm, beyond the ±{:.0} cm a \
             calibration may state: another robot, or a model far from this one",
            offset[0] * 100.0,
            offset[1] * 100.0,
            offset[2] * 100.0,
            MAX_TORSO_COM_OFFSET_M * 100.0
        )));
    }
    Ok(Calibration {
        com_error_m: mean,
        cop_sd_m,
        load_n: load / n,
        weight_n,
        previous_offset_m: previous,
        offset_m: offset,
        ticks,
    })
}

/// Whether `cop` (world) lies at least [`EDGE_MARGIN_M`] inside the feet's support polygon:
/// the convex hull of both feet's FSRs where the estimate puts the feet. (A CoP the FSRs measure
/// is inside that hull by construction; one at its edge is a robot leaning on an edge, not one
/// standing with its COM over its feet.)
fn inside_feet(model: &RobotModel, e: &crate::estimation::Estimate, cop: [f64; 2]) -> bool {
    let mut corners = Vec::with_capacity(8);
    for side in Side::BOTH {
        if let Some(fsrs) = fsr_positions(model, side) {
            let foot = e.feet[side.index()];
            corners.extend(fsrs.map(|p| foot.transform_point(p)));
        }
    }
    let support = ConvexPolygon::hull(&corners);
    let m = EDGE_MARGIN_M;
    [[m, 0.0], [-m, 0.0], [0.0, m], [0.0, -m]]
        .iter()
        .all(|d| support.contains([cop[0] + d[0], cop[1] + d[1]]))
}

/// Writes `calibration` as a configuration: the file `base` (the configuration in use, if it was
/// a file) with its `[model] torso_com_offset` replaced, or a preset over the shipped default.
/// An existing `output` is replaced only with `force`.
///
/// # Errors
/// The output exists, the base cannot be read, or the file cannot be written.
pub fn write(
    calibration: &Calibration,
    base: Option<&Path>,
    output: &Path,
    force: bool,
    note: &str,
) -> Result<(), CalibrateError> {
    if output.exists() && !force {
        return Err(CalibrateError::Exists {
            path: output.to_owned(),
        });
    }
    let mut table = match base {
        Some(path) => {
            let err = |message: String| CalibrateError::Base {
                path: path.to_owned(),
                message,
            };
            let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
            toml::from_str::<toml::Table>(&text).map_err(|e| err(e.to_string()))?
        }
        None => {
            let mut t = toml::Table::new();
            t.insert("base".into(), toml::Value::String("default".into()));
            t
        }
    };
    let mut model = toml::Table::new();
    model.insert("robot".into(), toml::Value::String("darwin-op".into()));
    model.insert(
        "torso_com_offset".into(),
        toml::Value::Array(
            calibration
                .offset_m
                .iter()
                .map(|v| toml::Value::Float((v * 1e5).round() / 1e5))
                .collect(),
        ),
    );
    table.insert("model".into(), toml::Value::Table(model));
    let body = toml::to_string(&table).map_err(|e| CalibrateError::Base {
        path: output.to_owned(),
        message: e.to_string(),
    })?;
    let text = format!("{note}{body}");
    // Written whole to a sibling first, then renamed: a failed write leaves the old file.
    let tmp = output.with_extension("toml.partial");
    std::fs::write(&tmp, text)
        .and_then(|()| std::fs::rename(&tmp, output))
        .map_err(|source| CalibrateError::Write {
            path: output.to_owned(),
            source,
        })
}
