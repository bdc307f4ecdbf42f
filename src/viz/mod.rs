//! Visualization: Rerun output as an observer of the loop, never a participant in control. It reads
//! the controller's [`TickOutput`], the estimate, the robot's link poses and (simulator) ground
//! truth, and logs them on the entity paths of method.md §6 ([`paths`]), SI units, on the `sim_time`
//! (duration) and `tick` (sequence) timelines.
//!
//! - Static, once: `world` is right-handed Z up; each link's boxes on `world/robot/<link>`.
//! - Per tick, buffered as columns ([`columns`]): points, plots, link transforms (every
//!   [`RecorderParams::robot_every`] ticks).
//! - On change: footprints, support and target foot, allowable region, reference-CP curve.
//! - As they happen: events.
//!
//! Sinks ([`Sinks`]): an `.rrd` file, a viewer spawned locally, a remote viewer; several at once.
//! A viewer that cannot be reached is left out with a one-line hint; a failure while logging
//! stops the recording (see [`Recorder::failure`]), never the loop.

pub mod blueprint;
pub mod columns;
pub mod paths;
pub mod readback;

use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Isometry3;
use rerun::{Color, LineStrips2D, LineStrips3D, RecordingStream, TextLog};

use crate::Side;
use crate::controller::TickOutput;
use crate::estimation::Estimate;
use crate::model::{RobotModel, SoleFootprint};
use crate::walking::command::Command;
use crate::walking::events::WalkEvent;
use crate::walking::geometry::Pose2;
use columns::{ColumnId, Columns, Kind};

/// Why a recording could not be made.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    #[error("cannot record to {path}: {message}")]
    Open { path: String, message: String },
    #[error("recording: {0}")]
    Log(String),
}

pub(crate) fn log_err(e: impl std::fmt::Display) -> VizError {
    VizError::Log(e.to_string())
}

/// Where a recording goes.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Sinks {
    /// Save to this `.rrd` file.
    pub save: Option<PathBuf>,
    /// Start a viewer (`rerun` on PATH) and stream to it.
    pub spawn: bool,
    /// Stream to a running viewer, e.g. `rerun+http://127.0.0.1:9876/proxy`.
    pub connect: Option<String>,
}

impl Sinks {
    /// No sink at all.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.save.is_none() && !self.spawn && self.connect.is_none()
    }
}

/// How a recording is made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecorderParams {
    /// Ticks buffered before they are sent (the live viewer lags this much).
    pub batch_ticks: u32,
    /// The 3D scene (link transforms, points) and the top view every this many ticks (4: 50 Hz
    /// at 200 Hz control); the plots get every tick.
    pub robot_every: u32,
}

impl Default for RecorderParams {
    fn default() -> Self {
        Self {
            batch_ticks: 25,
            robot_every: 4,
        }
    }
}

/// One tick's worth of things to show.
#[derive(Debug, Clone, Copy)]
pub struct Frame<'a> {
    pub out: &'a TickOutput,
    /// The estimate at `out.t_s` (after the period the output commanded).
    pub estimate: &'a Estimate,
    /// The measured CP and ZMP at `out.t_s` (the estimate's, or the simulator's true ones under
    /// `--use-truth`).
    pub measurement: &'a crate::controller::Measurement,
    /// World pose of every link, in model order (simulator: the true ones; robot: FK of the
    /// encoders placed by the estimate).
    pub links: Option<&'a [Isometry3<f64>]>,
    /// Simulator only: the true COM, world, m.
    pub true_com: Option<[f64; 3]>,
    /// How the desired command changed this tick ([`command_change`]), if it did.
    pub command_change: Option<&'a str>,
    /// Live runs: the period of the real-time loop that ended this tick, s.
    pub loop_period_s: Option<f64>,
    /// Real robot: the bus's counts after this tick.
    pub bus: Option<crate::bus::stats::BusStats>,
}

/// What a held tick shows (see [`Recorder::log_held`]).
#[derive(Debug, Clone, Copy)]
pub struct HeldFrame<'a> {
    /// Time and tick of this held period (they go on after the last controller output).
    pub t_s: f64,
    pub tick: u64,
    pub estimate: &'a Estimate,
    pub links: Option<&'a [Isometry3<f64>]>,
    pub bus: Option<crate::bus::stats::BusStats>,
    pub loop_period_s: Option<f64>,
}

fn log_bus(
    c: &mut Columns,
    ids: &[ColumnId; 7],
    t: f64,
    tick: i64,
    b: &crate::bus::stats::BusStats,
) {
    let values = [
        b.tick_bytes as f64,
        b.tick_us,
        b.timeouts as f64,
        b.checksum_errors as f64,
        b.error_reports as f64,
        b.retries as f64,
        b.lost as f64,
    ];
    for (id, v) in ids.iter().zip(values) {
        c.scalar(*id, t, tick, v);
    }
}

fn log_links(c: &mut Columns, ids: &[ColumnId], t: f64, tick: i64, links: &[Isometry3<f64>]) {
    for (id, pose) in ids.iter().zip(links) {
        let p = pose.translation.vector;
        let q = pose.rotation.coords;
        c.transform(*id, t, tick, [p.x, p.y, p.z], [q.x, q.y, q.z, q.w]);
    }
}

/// Per-tick columns.
struct Ids {
    /// In [`POINT_PATHS`] order (the last one is the true COM).
    points: [ColumnId; 10],
    /// In [`SCALAR_PATHS`] order.
    scalars: [ColumnId; 21],
    command: [ColumnId; 10],
    loop_period: ColumnId,
    bus: [ColumnId; 7],
    top: [ColumnId; 5],
    links: Vec<ColumnId>,
}

/// A scalar logged when it changes (its series is drawn `StepAfter`: a staircase, never a ramp
/// between two changes), and once more at the end so that the line reaches it.
#[derive(Debug, Clone, Copy, Default)]
struct Stepped {
    last: Option<(f64, i64, f64)>,
}

impl Stepped {
    fn update(&mut self, c: &mut Columns, id: ColumnId, t: f64, tick: i64, v: f64) {
        if self.last.is_none_or(|(_, _, old)| (old - v).abs() > 1e-12) {
            c.scalar(id, t, tick, v);
        }
        self.last = Some((t, tick, v));
    }

    /// The value at its last time.
    fn close(&mut self, c: &mut Columns, id: ColumnId) {
        if let Some((t, tick, v)) = self.last.take() {
            c.scalar(id, t, tick, v);
        }
    }
}

/// What was last logged of the things logged on change.
#[derive(Default)]
struct Shown {
    region: Option<[[f64; 2]; 4]>,
    robot_region: Option<[[f64; 2]; 4]>,
    support: Option<([bool; 2], [Pose2; 2])>,
    target: Option<Option<Pose2>>,
    /// The commanded and the adjusted landing while a step adjustment is in force.
    adjusted: Option<Option<(Pose2, Pose2)>>,
    curve: Option<([f64; 2], [f64; 2])>,
    footprints: [Vec<Pose2>; 2],
    /// MWPG P, Q, T, Tsw, λ; the command; the phase.
    mwpg: [Stepped; 5],
    command: [Stepped; 10],
    phase: Stepped,
}

/// Footprints kept per foot on `world/footprints/{left,right}` (the last 50 m or so of walking).
pub const MAX_FOOTPRINTS: usize = 100;

/// A Rerun recording (or none).
pub struct Recorder {
    rec: Option<RecordingStream>,
    failure: Option<String>,
    params: RecorderParams,
    columns: Columns,
    ids: Option<Ids>,
    shown: Shown,
    soles: [SoleFootprint; 2],
    pending_ticks: u32,
    /// The thread that sends the columns.
    sender: Option<ColumnSender>,
    /// Wall time spent in [`Recorder::log`], ns per call.
    log_ns: Vec<u32>,
    /// The `.rrd` file written, if any.
    file: Option<PathBuf>,
    /// Stamp everything with the wall time too (robot runs).
    wall_time: bool,
}

const GREY: Color = Color(rerun::datatypes::Rgba32(0x9696_96ff));

fn point_color(path: &str) -> Color {
    match path {
        paths::ZMP_MEASURED => Color::from_rgb(230, 40, 40),
        paths::ZMP_DESIRED => Color::from_rgb(255, 150, 0),
        paths::ZMP_MODIFIABLE => Color::from_rgb(170, 60, 220),
        paths::CP_MEASURED => Color::from_rgb(40, 110, 255),
        paths::CP_REFERENCE => Color::from_rgb(30, 190, 60),
        paths::COM_TARGET => Color::from_rgb(240, 220, 0),
        paths::COM_MEASURED => Color::from_rgb(0, 210, 210),
        paths::COM_TRUE => Color::from_rgb(255, 255, 255),
        _ => GREY,
    }
}

/// The 3D points of a tick, in [`Ids::points`] order.
const POINT_PATHS: [&str; 10] = [
    paths::ZMP_MEASURED,
    paths::ZMP_DESIRED,
    paths::ZMP_MODIFIABLE,
    paths::ZMP_NOMINAL,
    paths::CP_MEASURED,
    paths::CP_REFERENCE,
    paths::COM_NOMINAL,
    paths::COM_TARGET,
    paths::COM_MEASURED,
    paths::COM_TRUE,
];

/// The scalars of a tick, in [`Ids::scalars`] order.
const SCALAR_PATHS: [&str; 21] = [
    paths::CP_X_REFERENCE,
    paths::CP_X_MEASURED,
    paths::CP_Y_REFERENCE,
    paths::CP_Y_MEASURED,
    paths::CP_ERROR,
    paths::ZMP_X_DESIRED,
    paths::ZMP_X_MEASURED,
    paths::ZMP_Y_DESIRED,
    paths::ZMP_Y_MEASURED,
    paths::MWPG_P,
    paths::MWPG_Q,
    paths::MWPG_T,
    paths::MWPG_TSW,
    paths::MWPG_LAMBDA,
    paths::TORSO_HEIGHT,
    paths::TORSO_TILT,
    paths::PHASE,
    paths::SOLE_TILT[0],
    paths::SOLE_TILT[1],
    paths::SOLE_TILT[2],
    paths::SOLE_TILT[3],
];

const TOP_PATHS: [&str; 5] = [
    paths::TOP_ZMP_MEASURED,
    paths::TOP_ZMP_DESIRED,
    paths::TOP_CP_MEASURED,
    paths::TOP_CP_REFERENCE,
    paths::TOP_COM_MEASURED,
];

/// Plane coordinates of the top view: x → right, y (left) → up.
fn top(p: [f64; 2]) -> [f32; 2] {
    [p[0] as f32, -p[1] as f32]
}

fn outline(foot: &Pose2, sole: &SoleFootprint) -> [[f64; 2]; 5] {
    let c = [
        [sole.x_min, sole.y_min],
        [sole.x_max, sole.y_min],
        [sole.x_max, sole.y_max],
        [sole.x_min, sole.y_max],
        [sole.x_min, sole.y_min],
    ];
    c.map(|p| foot.transform_point(p))
}

/// Lines on the ground, logged on `world` (in the 3D scene, at height `z` above the floor so that
/// they are not hidden in it) and on `top_path` (the top view). `style`: colour, radius (m), z (m).
fn log_outlines(
    rec: &RecordingStream,
    world: &str,
    top_path: &str,
    strips: &[Vec<[f64; 2]>],
    (color, radius, z): (Color, f32, f64),
) -> Result<(), VizError> {
    rec.log(
        world,
        &LineStrips3D::new(strips.iter().map(|s| strip3(s, z)))
            .with_colors([color])
            .with_radii([radius]),
    )
    .map_err(log_err)?;
    rec.log(
        top_path,
        &LineStrips2D::new(
            strips
                .iter()
                .map(|s| s.iter().map(|p| top(*p)).collect::<Vec<_>>()),
        )
        .with_colors([color])
        .with_radii([radius]),
    )
    .map_err(log_err)
}

fn strip3(points: &[[f64; 2]], z: f64) -> Vec<[f32; 3]> {
    points
        .iter()
        .map(|p| [p[0] as f32, p[1] as f32, z as f32])
        .collect()
}

fn closed(points: &[[f64; 2]; 4]) -> [[f64; 2]; 5] {
    [points[0], points[1], points[2], points[3], points[0]]
}

/// "F_l 4.0 → 8.0 cm, S_l 7.4 → 6.4 cm" for the fields that differ; `None` if none does.
#[must_use]
pub fn command_change(before: &Command, after: &Command) -> Option<String> {
    const NAMES: [&str; 10] = [
        "T_lss", "T_rss", "T_lds", "T_rds", "F_l", "F_r", "S_l", "S_r", "θ_l", "θ_r",
    ];
    let (b, a) = (before.to_array(), after.to_array());
    let parts: Vec<String> = (0..10)
        .filter(|&i| (b[i] - a[i]).abs() > 1e-9)
        .map(|i| match i {
            0..=3 => format!("{} {:.3} → {:.3} s", NAMES[i], b[i], a[i]),
            4..=7 => format!("{} {:.1} → {:.1} cm", NAMES[i], 100.0 * b[i], 100.0 * a[i]),
            _ => format!(
                "{} {:.1} → {:.1}°",
                NAMES[i],
                b[i].to_degrees(),
                a[i].to_degrees()
            ),
        })
        .collect();
    (!parts.is_empty()).then(|| parts.join(", "))
}

impl Recorder {
    /// Records nothing.
    #[must_use]
    pub fn disabled() -> Self {
        Self {
            rec: None,
            failure: None,
            params: RecorderParams::default(),
            columns: Columns::default(),
            ids: None,
            shown: Shown::default(),
            soles: [SoleFootprint {
                x_min: 0.0,
                x_max: 0.0,
                y_min: 0.0,
                y_max: 0.0,
            }; 2],
            pending_ticks: 0,
            sender: None,
            log_ns: Vec::new(),
            file: None,
            wall_time: false,
        }
    }

    /// From now on every row and event is also stamped on the `wall_time` timeline (UTC):
    /// robot runs (method.md §6).
    pub fn enable_wall_time(&mut self) {
        self.wall_time = true;
    }

    /// Seconds since the Unix epoch, now.
    fn wall_now() -> f64 {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64())
    }

    /// Records to an `.rrd` file only.
    pub fn to_file(path: &Path, name: &str, model: &RobotModel) -> Result<Self, VizError> {
        let sinks = Sinks {
            save: Some(path.to_owned()),
            ..Sinks::default()
        };
        Ok(Self::open(&sinks, name, model, RecorderParams::default())?.0)
    }

    /// Opens the sinks. Returns the recorder and one-line hints for sinks left out (no viewer).
    ///
    /// # Errors
    /// Only if the file cannot be created (a viewer that cannot be reached is a hint, not an
    /// error).
    pub fn open(
        sinks: &Sinks,
        name: &str,
        model: &RobotModel,
        params: RecorderParams,
    ) -> Result<(Self, Vec<String>), VizError> {
        use rerun::sink::LogSink;
        let mut hints = Vec::new();
        let mut out: Vec<Box<dyn LogSink>> = Vec::new();
        if let Some(path) = &sinks.save {
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|e| VizError::Open {
                    path: path.display().to_string(),
                    message: e.to_string(),
                })?;
            }
            let file = rerun::sink::FileSink::new(path).map_err(|e| VizError::Open {
                path: path.display().to_string(),
                message: e.to_string(),
            })?;
            out.push(Box::new(file));
        }
        if sinks.spawn {
            match rerun::spawn(&rerun::SpawnOptions::default()) {
                Ok(info) => {
                    let url = format!("rerun+http://127.0.0.1:{}/proxy", info.port);
                    match grpc_sink(&url) {
                        Ok(sink) => out.push(sink),
                        Err(e) => hints.push(e),
                    }
                }
                Err(e) => hints.push(format!(
                    "no viewer spawned ({}); running headless. Install one with `pip install \
                     rerun-sdk==0.36.3`",
                    first_line(&e.to_string())
                )),
            }
        }
        if let Some(url) = &sinks.connect {
            match grpc_sink(url) {
                Ok(sink) => out.push(sink),
                Err(e) => hints.push(e),
            }
        }
        if out.is_empty() {
            return Ok((Self::disabled(), hints));
        }
        let rec = rerun::RecordingStreamBuilder::new("capwalk")
            .recording_name(name)
            .with_default_blueprint(blueprint::default_blueprint())
            .set_sinks(out)
            .map_err(|e| VizError::Open {
                path: "rerun".into(),
                message: e.to_string(),
            })?;
        rec.set_log_time_enabled(false);
        let mut recorder = Self::disabled();
        recorder.params = RecorderParams {
            batch_ticks: params.batch_ticks.max(1),
            robot_every: params.robot_every.max(1),
        };
        recorder.sender = Some(
            ColumnSender::spawn(rec.clone()).map_err(|e| VizError::Open {
                path: "rerun".into(),
                message: format!("cannot start the logging thread: {e}"),
            })?,
        );
        recorder.rec = Some(rec);
        recorder.file = sinks.save.clone();
        if let Err(e) = recorder.log_static(model) {
            recorder.fail(e);
        }
        Ok((recorder, hints))
    }

    /// The first logging failure, if any (recording stopped there).
    #[must_use]
    pub fn failure(&self) -> Option<&str> {
        self.failure.as_deref()
    }

    /// Whether anything is being recorded.
    #[must_use]
    pub fn is_recording(&self) -> bool {
        self.rec.is_some()
    }

    /// Wall time of every [`Recorder::log`] call so far, ns.
    #[must_use]
    pub fn log_ns(&self) -> &[u32] {
        &self.log_ns
    }

    fn fail(&mut self, e: VizError) {
        if self.failure.is_none() {
            self.failure = Some(e.to_string());
        }
        self.rec = None;
    }

    fn log_static(&mut self, model: &RobotModel) -> Result<(), VizError> {
        let Some(rec) = &self.rec else {
            return Ok(());
        };
        rec.log_static(paths::WORLD, &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())
            .map_err(log_err)?;
        for side in Side::BOTH {
            if let Some(s) = model.sole_footprint(side) {
                self.soles[side.index()] = s;
            }
        }
        let mut ids = Ids {
            points: POINT_PATHS.map(|p| self.columns.add(p, Kind::Point3)),
            scalars: SCALAR_PATHS.map(|p| self.columns.add(p, Kind::Scalar)),
            command: paths::COMMAND.map(|p| self.columns.add(p, Kind::Scalar)),
            loop_period: self.columns.add(paths::LOOP_PERIOD, Kind::Scalar),
            bus: paths::BUS.map(|p| self.columns.add(p, Kind::Scalar)),
            top: TOP_PATHS.map(|p| self.columns.add(p, Kind::Point2)),
            links: Vec::new(),
        };
        for path in POINT_PATHS {
            let radius = if path.starts_with("world/com") {
                0.006
            } else {
                0.005
            };
            rec.log_static(
                path,
                &rerun::Points3D::update_fields()
                    .with_radii([radius])
                    .with_colors([point_color(path)]),
            )
            .map_err(log_err)?;
        }
        for path in TOP_PATHS {
            let world = path.replacen("top/", "world/", 1);
            rec.log_static(
                path,
                &rerun::Points2D::update_fields()
                    .with_radii([0.004])
                    .with_colors([point_color(&world)]),
            )
            .map_err(log_err)?;
        }
        for path in SCALAR_PATHS
            .iter()
            .chain(&paths::COMMAND)
            .chain(&paths::BUS)
        {
            // The last segment names the series; the ankle tilts say which foot.
            let name = match path.strip_prefix("plots/ankle/") {
                Some(rest) => rest.replace('/', " "),
                None => path.rsplit('/').next().unwrap_or(path).to_owned(),
            };
            let mut lines = rerun::SeriesLines::new().with_names([name.as_str()]);
            // Logged on change: drawn as a staircase, never as ramps between changes.
            if path.starts_with("plots/mwpg/")
                || path.starts_with("plots/command/")
                || *path == paths::PHASE
            {
                lines =
                    lines.with_interpolation_mode(rerun::components::InterpolationMode::StepAfter);
            }
            rec.log_static(*path, &lines).map_err(log_err)?;
        }
        for link in model.links() {
            let path = paths::link(&link.name);
            if !link.collision_boxes.is_empty() {
                let boxes = &link.collision_boxes;
                let centers = boxes.iter().map(|b| {
                    let t = b.link_from_box.translation.vector;
                    [t.x as f32, t.y as f32, t.z as f32]
                });
                let halves = boxes.iter().map(|b| b.half_extents.map(|h| h as f32));
                let quats = boxes.iter().map(|b| {
                    let q = b.link_from_box.rotation.coords;
                    rerun::Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32])
                });
                rec.log_static(
                    path.as_str(),
                    &rerun::Boxes3D::from_centers_and_half_sizes(
                        centers,
                        halves.map(|h: nalgebra::Vector3<f32>| [h.x, h.y, h.z]),
                    )
                    .with_quaternions(quats)
                    .with_colors([Color::from_rgb(90, 100, 120)])
                    .with_fill_mode(rerun::FillMode::Solid),
                )
                .map_err(log_err)?;
            }
            ids.links.push(self.columns.add(&path, Kind::Transform));
        }
        self.ids = Some(ids);
        Ok(())
    }

    /// Logs one tick (a failure stops the recording, see [`Recorder::failure`]).
    pub fn log(&mut self, frame: &Frame<'_>) {
        if self.rec.is_none() {
            return;
        }
        let start = Instant::now();
        if let Err(e) = self.try_log(frame) {
            self.fail(e);
        }
        self.log_ns
            .push(start.elapsed().as_nanos().min(u128::from(u32::MAX)) as u32);
    }

    fn try_log(&mut self, frame: &Frame<'_>) -> Result<(), VizError> {
        let Some(ids) = &self.ids else {
            return Ok(());
        };
        let out = frame.out;
        let (t, tick) = (out.t_s, out.tick as i64);
        if self.wall_time {
            self.columns.set_wall_time(Self::wall_now());
        }
        let c = &mut self.columns;
        let est = frame.estimate;
        let n = &out.nominal;
        let (r, m) = (n.reference_cp, frame.measurement.cp);
        let s = &ids.scalars;
        c.scalar(s[0], t, tick, r[0]);
        c.scalar(s[1], t, tick, m[0]);
        c.scalar(s[2], t, tick, r[1]);
        c.scalar(s[3], t, tick, m[1]);
        c.scalar(s[4], t, tick, (r[0] - m[0]).hypot(r[1] - m[1]));
        c.scalar(s[5], t, tick, out.desired_zmp[0]);
        c.scalar(s[7], t, tick, out.desired_zmp[1]);
        if let Some(z) = frame.measurement.zmp {
            c.scalar(s[6], t, tick, z[0]);
            c.scalar(s[8], t, tick, z[1]);
        }
        c.scalar(s[14], t, tick, est.torso_height_m);
        c.scalar(s[15], t, tick, est.torso_tilt_rad);
        for (i, tilt) in out.sole_tilt.iter().enumerate() {
            c.scalar(s[17 + 2 * i], t, tick, tilt.roll);
            c.scalar(s[18 + 2 * i], t, tick, tilt.pitch);
        }
        let shown = &mut self.shown;
        if let Some(plan) = out.plan {
            let values = [plan.p, plan.q, plan.duration_s, plan.switch_s];
            for (i, v) in values.into_iter().enumerate() {
                shown.mwpg[i].update(c, s[9 + i], t, tick, v);
            }
        }
        shown.mwpg[4].update(c, s[13], t, tick, out.lambda);
        shown
            .phase
            .update(c, s[16], t, tick, paths::phase_code(out.phase));
        for (i, v) in out.applied.to_array().into_iter().enumerate() {
            shown.command[i].update(c, ids.command[i], t, tick, v);
        }
        if let Some(p) = frame.loop_period_s {
            c.scalar(ids.loop_period, t, tick, 1e3 * p);
        }
        if let Some(b) = &frame.bus {
            log_bus(c, &ids.bus, t, tick, b);
        }
        if out.tick.is_multiple_of(u64::from(self.params.robot_every)) {
            let ground = |p: [f64; 2]| [p[0], p[1], 0.0];
            let zc = out.target_com[2];
            if let Some(z) = frame.measurement.zmp {
                c.point3(ids.points[0], t, tick, ground(z));
                c.point2(ids.top[0], t, tick, top(z).map(f64::from));
            }
            c.point3(ids.points[1], t, tick, ground(out.desired_zmp));
            c.point3(ids.points[2], t, tick, ground(n.modifiable_zmp));
            c.point3(ids.points[3], t, tick, ground(n.zmp));
            c.point3(ids.points[4], t, tick, ground(frame.measurement.cp));
            c.point3(ids.points[5], t, tick, ground(n.reference_cp));
            c.point3(ids.points[6], t, tick, [n.com[0], n.com[1], zc]);
            c.point3(ids.points[7], t, tick, out.target_com);
            c.point3(ids.points[8], t, tick, est.com);
            if let Some(com) = frame.true_com {
                c.point3(ids.points[9], t, tick, com);
            }
            c.point2(ids.top[1], t, tick, top(out.desired_zmp).map(f64::from));
            c.point2(
                ids.top[2],
                t,
                tick,
                top(frame.measurement.cp).map(f64::from),
            );
            c.point2(ids.top[3], t, tick, top(n.reference_cp).map(f64::from));
            c.point2(
                ids.top[4],
                t,
                tick,
                top([est.com[0], est.com[1]]).map(f64::from),
            );
        }
        if let Some(links) = frame.links
            && out.tick.is_multiple_of(u64::from(self.params.robot_every))
        {
            log_links(c, &ids.links, t, tick, links);
        }
        self.log_changes(frame)?;
        self.pending_ticks += 1;
        if self.pending_ticks >= self.params.batch_ticks {
            self.send_pending()?;
        }
        Ok(())
    }

    /// A tick while the posture is held (e-stop, a fault): the controller no longer runs, so there
    /// is no output to show, but time goes on and the robot, its torso, the loop period and the
    /// bus are still logged, at `t_s` / `tick`.
    pub fn log_held(&mut self, held: &HeldFrame<'_>) {
        if self.rec.is_none() {
            return;
        }
        let start = Instant::now();
        if let Some(ids) = &self.ids {
            let c = &mut self.columns;
            let (t, tick) = (held.t_s, held.tick as i64);
            c.scalar(ids.scalars[14], t, tick, held.estimate.torso_height_m);
            c.scalar(ids.scalars[15], t, tick, held.estimate.torso_tilt_rad);
            if let Some(p) = held.loop_period_s {
                c.scalar(ids.loop_period, t, tick, 1e3 * p);
            }
            if let Some(b) = &held.bus {
                log_bus(c, &ids.bus, t, tick, b);
            }
            if let Some(links) = held.links
                && held.tick.is_multiple_of(u64::from(self.params.robot_every))
            {
                log_links(c, &ids.links, t, tick, links);
            }
            self.pending_ticks += 1;
        }
        if self.pending_ticks >= self.params.batch_ticks
            && let Err(e) = self.send_pending()
        {
            self.fail(e);
        }
        self.log_ns
            .push(start.elapsed().as_nanos().min(u128::from(u32::MAX)) as u32);
    }

    fn send_pending(&mut self) -> Result<(), VizError> {
        self.pending_ticks = 0;
        match &self.sender {
            Some(sender) if self.rec.is_some() => sender.send(self.columns.take(sender.spare())),
            _ => Ok(()),
        }
    }

    /// Footprints, support and target, region, reference curve, command changes and the
    /// method's events: logged when they change.
    fn log_changes(&mut self, frame: &Frame<'_>) -> Result<(), VizError> {
        let Some(rec) = &self.rec else {
            return Ok(());
        };
        let out = frame.out;
        rec.set_duration_secs("sim_time", out.t_s);
        rec.set_time_sequence("tick", out.tick as i64);
        if self.wall_time {
            rec.set_timestamp_secs_since_epoch(paths::WALL_TIME, Self::wall_now());
        }
        let shown = &mut self.shown;
        let soles = self.soles;
        let foot_strip = |side: Side, pose: &Pose2| outline(pose, &soles[side.index()]);
        // Every placed foot so far: the two starting feet, then each landing.
        let mut footprints_changed = shown.footprints[0].is_empty();
        if footprints_changed {
            for side in Side::BOTH {
                shown.footprints[side.index()].push(out.footholds[side.index()]);
            }
        }
        for e in out.events.iter() {
            if let WalkEvent::Landing { foot, pose, .. } = e {
                let list = &mut shown.footprints[foot.index()];
                list.push(*pose);
                // Each landing re-logs the list: bounded, so hours of driving stay cheap.
                if list.len() > MAX_FOOTPRINTS {
                    list.remove(0);
                }
                footprints_changed = true;
            }
        }
        if footprints_changed {
            let mut all_top = Vec::new();
            for (side, path, color) in [
                (
                    Side::Left,
                    paths::FOOTPRINTS_LEFT,
                    Color::from_rgb(80, 160, 255),
                ),
                (
                    Side::Right,
                    paths::FOOTPRINTS_RIGHT,
                    Color::from_rgb(255, 110, 110),
                ),
            ] {
                let strips: Vec<Vec<[f32; 3]>> = shown.footprints[side.index()]
                    .iter()
                    .map(|p| strip3(&foot_strip(side, p), 0.001))
                    .collect();
                all_top.extend(
                    shown.footprints[side.index()]
                        .iter()
                        .map(|p| foot_strip(side, p).map(top).to_vec()),
                );
                rec.log(
                    path,
                    &LineStrips3D::new(strips)
                        .with_colors([color])
                        .with_radii([0.001]),
                )
                .map_err(log_err)?;
            }
            rec.log(
                paths::TOP_FOOTPRINTS,
                &LineStrips2D::new(all_top)
                    .with_colors([GREY])
                    .with_radii([0.001]),
            )
            .map_err(log_err)?;
        }
        let support = (out.contacts, out.footholds);
        if shown.support != Some(support) {
            shown.support = Some(support);
            let strips: Vec<Vec<[f64; 2]>> = Side::BOTH
                .into_iter()
                .filter(|s| out.contacts[s.index()])
                .map(|s| foot_strip(s, &out.footholds[s.index()]).to_vec())
                .collect();
            let style = (Color::from_rgb(255, 255, 255), 0.0015, 0.002);
            log_outlines(
                rec,
                paths::FOOTPRINTS_SUPPORT,
                paths::TOP_SUPPORT,
                &strips,
                style,
            )?;
        }
        if shown.target != Some(out.swing_target) {
            shown.target = Some(out.swing_target);
            let strips: Vec<Vec<[f64; 2]>> = match (out.swing, out.swing_target) {
                (Some(side), Some(pose)) => vec![foot_strip(side, &pose).to_vec()],
                _ => Vec::new(),
            };
            let style = (Color::from_rgb(255, 200, 0), 0.0015, 0.002);
            log_outlines(
                rec,
                paths::FOOTPRINTS_TARGET,
                paths::TOP_TARGET,
                &strips,
                style,
            )?;
        }
        let adjusted = match (out.swing, out.commanded_target, out.swing_target) {
            (Some(_), Some(c), Some(a)) if c != a => Some((c, a)),
            _ => None,
        };
        if shown.adjusted != Some(adjusted) {
            shown.adjusted = Some(adjusted);
            let side = out.swing.unwrap_or(Side::Left);
            for (pose, world, top_path, color) in [
                (
                    adjusted.map(|a| a.0),
                    paths::FOOTSTEPS_COMMANDED,
                    paths::TOP_FOOTSTEPS_COMMANDED,
                    Color::from_rgb(150, 150, 150),
                ),
                (
                    adjusted.map(|a| a.1),
                    paths::FOOTSTEPS_ADJUSTED,
                    paths::TOP_FOOTSTEPS_ADJUSTED,
                    Color::from_rgb(255, 60, 200),
                ),
            ] {
                let strips: Vec<Vec<[f64; 2]>> = pose
                    .map(|p| foot_strip(side, &p).to_vec())
                    .into_iter()
                    .collect();
                log_outlines(rec, world, top_path, &strips, (color, 0.0015, 0.003))?;
            }
        }
        if shown.region != Some(out.region) {
            shown.region = Some(out.region);
            let ring = vec![closed(&out.region).to_vec()];
            let style = (Color::from_rgb(170, 60, 220), 0.001, 0.003);
            log_outlines(rec, paths::ZMP_REGION, paths::TOP_REGION, &ring, style)?;
        }
        if out.robot_region != out.region && shown.robot_region != Some(out.robot_region) {
            shown.robot_region = Some(out.robot_region);
            let ring = vec![closed(&out.robot_region).to_vec()];
            let style = (Color::from_rgb(110, 70, 150), 0.0007, 0.003);
            log_outlines(
                rec,
                paths::ZMP_ROBOT_REGION,
                paths::TOP_ROBOT_REGION,
                &ring,
                style,
            )?;
        }
        let curve = &out.reference_curve;
        let ends = (curve[0], curve[curve.len() - 1]);
        if shown.curve != Some(ends) {
            shown.curve = Some(ends);
            let style = (Color::from_rgb(30, 190, 60), 0.001, 0.004);
            let path3 = paths::CP_REFERENCE_CURVE;
            log_outlines(
                rec,
                path3,
                paths::TOP_REFERENCE_CURVE,
                &[curve.to_vec()],
                style,
            )?;
        }
        if let Some(change) = frame.command_change {
            rec.log(paths::EVENTS, &TextLog::new(format!("command: {change}")))
                .map_err(log_err)?;
        }
        for e in out.events.iter() {
            let level = if e.is_warning() {
                rerun::TextLogLevel::WARN
            } else {
                rerun::TextLogLevel::INFO
            };
            rec.log(
                paths::EVENTS,
                &TextLog::new(e.to_string()).with_level(level),
            )
            .map_err(log_err)?;
        }
        Ok(())
    }

    /// A line in the event log that is not the walking method's (falls, faults, pushes, e-stop).
    pub fn event(&mut self, t_s: f64, message: &str, warning: bool) {
        if let Err(e) = self.try_event(t_s, message, warning) {
            self.fail(e);
        }
    }

    fn try_event(&self, t_s: f64, message: &str, warning: bool) -> Result<(), VizError> {
        let Some(rec) = &self.rec else {
            return Ok(());
        };
        rec.set_duration_secs("sim_time", t_s);
        if self.wall_time {
            rec.set_timestamp_secs_since_epoch(paths::WALL_TIME, Self::wall_now());
        }
        let level = if warning {
            rerun::TextLogLevel::WARN
        } else {
            rerun::TextLogLevel::INFO
        };
        rec.log(paths::EVENTS, &TextLog::new(message).with_level(level))
            .map_err(log_err)
    }

    /// Sends what is buffered and writes everything out (call on every exit path). A recording
    /// is complete (footer written) once the recorder is dropped after this.
    pub fn flush(&mut self) -> Result<(), VizError> {
        if let Some(ids) = &self.ids {
            let shown = &mut self.shown;
            let c = &mut self.columns;
            for (i, st) in shown.mwpg.iter_mut().enumerate() {
                st.close(c, ids.scalars[[9, 10, 11, 12, 13][i]]);
            }
            for (st, id) in shown.command.iter_mut().zip(&ids.command) {
                st.close(c, *id);
            }
            shown.phase.close(c, ids.scalars[16]);
        }
        if let Err(e) = self.send_pending() {
            self.fail(e);
        }
        if let Some(sender) = self.sender.take()
            && let Err(e) = sender.join()
        {
            self.fail(e);
        }
        match &self.rec {
            Some(rec) => rec.flush_blocking().map_err(log_err),
            None => Ok(()),
        }
    }

    /// Flushes and closes every sink (the file gets its footer), then compacts the `.rrd` file
    /// (see [`compact`]).
    pub fn finish(mut self) -> Result<(), VizError> {
        let flushed = self.flush();
        // Dropping the last handle closes the sinks; the file sink writes its footer.
        self.rec = None;
        flushed?;
        match &self.file {
            Some(path) => compact(path),
            None => Ok(()),
        }
    }
}

/// The thread that turns filled [`Columns`] into `send_columns` calls, so that this work is
/// not the control loop's. It hands each emptied batch back, so the loop's buffers are reused
/// rather than allocated anew every batch.
struct ColumnSender {
    tx: std::sync::mpsc::Sender<Columns>,
    back: std::sync::mpsc::Receiver<Columns>,
    handle: std::thread::JoinHandle<Result<(), VizError>>,
}

impl ColumnSender {
    fn spawn(rec: RecordingStream) -> std::io::Result<Self> {
        let (tx, rx) = std::sync::mpsc::channel::<Columns>();
        let (back_tx, back) = std::sync::mpsc::channel::<Columns>();
        let handle = std::thread::Builder::new()
            .name("capwalk-rerun".into())
            .spawn(move || {
                for mut batch in rx {
                    batch.send(&rec)?;
                    // The loop may have stopped taking them back (finishing): nothing to do.
                    let _ = back_tx.send(batch);
                }
                Ok(())
            })?;
        Ok(Self { tx, back, handle })
    }

    /// An emptied batch to fill next, if one has come back.
    fn spare(&self) -> Option<Columns> {
        self.back.try_recv().ok()
    }

    /// Hands a batch over (an error if the thread has stopped on a failure).
    fn send(&self, batch: Columns) -> Result<(), VizError> {
        self.tx
            .send(batch)
            .map_err(|_| VizError::Log("the logging thread stopped".into()))
    }

    /// Waits until everything handed over is sent.
    fn join(self) -> Result<(), VizError> {
        drop(self.tx);
        self.handle
            .join()
            .map_err(|_| VizError::Log("the logging thread panicked".into()))?
    }
}

/// Rewrites a closed `.rrd` file with its chunks merged (rerun's `rrd optimize`, live-viewer
/// profile). The recorder sends a chunk per entity every [`RecorderParams::batch_ticks`] so that a
/// live viewer keeps up; on disk each chunk costs about 1.3 kB of schema, which would make a
/// minute of walking 45 MB. Merged, it is a few MB (README "Speed"). If the rewrite fails the
/// original file stays as it is, complete and readable.
pub fn compact(path: &Path) -> Result<(), VizError> {
    let tmp = path.with_extension("rrd.compacting");
    let fail = |message: String| VizError::Open {
        path: path.display().to_string(),
        message,
    };
    let result = rerun::rrd::optimize_file(path, &tmp, &rerun::rrd::OptimizationProfile::LIVE);
    if let Err(e) = result {
        // Best effort: the partial output is useless.
        let _ = std::fs::remove_file(&tmp);
        return Err(fail(format!("compacting: {e:#}")));
    }
    std::fs::rename(&tmp, path).map_err(|e| fail(format!("replacing with the compacted file: {e}")))
}

fn first_line(s: &str) -> &str {
    s.lines().find(|l| !l.trim().is_empty()).unwrap_or(s).trim()
}

/// A gRPC sink to a viewer at `url`, if something listens there (so that a viewer that is not
/// running gives a hint at once instead of a 5 s flush timeout later).
fn grpc_sink(url: &str) -> Result<Box<dyn rerun::sink::LogSink>, String> {
    use std::str::FromStr as _;
    let uri = rerun::external::re_uri::ProxyUri::from_str(url)
        .map_err(|e| format!("viewer URL {url}: {e}"))?;
    let origin = &uri.origin;
    let address = format!("{}:{}", origin.host, origin.port);
    let reachable = std::net::ToSocketAddrs::to_socket_addrs(&address)
        .ok()
        .and_then(|mut a| a.next())
        .is_some_and(|a| {
            std::net::TcpStream::connect_timeout(&a, std::time::Duration::from_millis(1500)).is_ok()
        });
    if !reachable {
        return Err(format!(
            "no viewer at {url}; running without it (start one with `rerun`)"
        ));
    }
    Ok(Box::new(rerun::sink::GrpcSink::new(uri)))
}
