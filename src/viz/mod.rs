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

//!
//! | module | job |
//! |---|---|
//! | [`paths`] | the entity paths, a public contract |
//! | [`sinks`] | file, spawned viewer, remote viewer |
//! | `scene` | the static scene: axes, series styles, link boxes |
//! | `tick` | the per-tick columns and filling them |
//! | `changes` | what is logged when it changes: footprints, regions, curve, events |
//! | [`columns`], `sender` | column buffers; the thread that sends them |
//! | [`merging_sink`] | the `.rrd` file, each entity's chunks merged as it is written |
//! | [`blueprint`] | the default layout |
//! | [`records`] | typed records of the events, beside their text |
//! | [`readback`] | reading a recording back (`inspect`, tests) |

pub mod blueprint;
mod changes;
pub mod columns;
pub mod merging_sink;
pub mod paths;
pub mod readback;
pub mod records;
mod scene;
mod sender;
pub mod sinks;
mod tick;

use std::path::Path;
use std::time::Instant;

use nalgebra::Isometry3;
use rerun::RecordingStream;

use crate::Side;
use crate::controller::TickOutput;
use crate::estimation::Estimate;
use crate::model::{RobotModel, SoleFootprint};
use crate::walking::command::Command;
use changes::LoggedChanges;
use columns::Columns;
use sender::ColumnSender;
use tick::{SteppedState, TickIds};

/// The application id of capwalk's recordings (and of their layouts).
pub const APPLICATION_ID: &str = "capwalk";

pub use changes::{MAX_FOOTPRINTS, command_change};
pub use sinks::{Sinks, WebViewer};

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
    /// Simulator only: each sole's highest corner above the ground, m (left, right; the truth).
    pub true_sole_lift: Option<[f64; 2]>,
    /// The desired command before and after this tick, if it changed ([`command_change`]).
    pub command_change: Option<[Command; 2]>,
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

/// A Rerun recording (or none).
pub struct Recorder {
    rec: Option<RecordingStream>,
    failure: Option<String>,
    params: RecorderParams,
    columns: Columns,
    ids: Option<TickIds>,
    stepped: SteppedState,
    shown: LoggedChanges,
    soles: [SoleFootprint; 2],
    pending_ticks: u32,
    /// The thread that sends the columns.
    sender: Option<ColumnSender>,
    /// Wall time spent in [`Recorder::log`], ns per call.
    log_ns: Vec<u32>,
    /// Stamp everything with the wall time too (robot runs).
    wall_time: bool,
    /// The web viewer served while the recording is open.
    web: Option<sinks::ServedWebViewer>,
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
            stepped: SteppedState::default(),
            shown: LoggedChanges::default(),
            soles: [SoleFootprint {
                x_min: 0.0,
                x_max: 0.0,
                y_min: 0.0,
                y_max: 0.0,
            }; 2],
            pending_ticks: 0,
            sender: None,
            log_ns: Vec::new(),
            wall_time: false,
            web: None,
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
        let (out, hints, web) = sinks::open_sinks(sinks)?;
        if out.is_empty() {
            return Ok((Self::disabled(), hints));
        }
        let builder = rerun::RecordingStreamBuilder::new(APPLICATION_ID).recording_name(name);
        // Each sink gets its layout first: the file the one for review (the whole run), a viewer
        // the live one. A browser may show the data before a default layout arrives and keep its
        // own: there the layout is made active; elsewhere it is the default, so that a person's
        // own layout in the native viewer stays.
        let mut boxed = Vec::with_capacity(out.len());
        for (sink, kind) in out {
            let (layout, make_active) = match kind {
                sinks::SinkKind::File => (blueprint::Layout::Review, false),
                sinks::SinkKind::Viewer => (blueprint::Layout::Live, false),
                sinks::SinkKind::Web => (blueprint::Layout::Live, true),
            };
            let (messages, activation) = blueprint::layout_messages(layout, make_active)?;
            sink.send_blueprint(messages, activation);
            boxed.push(sink);
        }
        let rec = builder.set_sinks(boxed).map_err(|e| VizError::Open {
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
        recorder.web = web;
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

    /// The web viewer's address, while one is served (`Sinks::web`).
    #[must_use]
    pub fn web_url(&self) -> Option<&str> {
        self.web.as_ref().map(|w| w.url.as_str())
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

    /// The static scene, and the per-tick columns.
    fn log_static(&mut self, model: &RobotModel) -> Result<(), VizError> {
        let Some(rec) = &self.rec else {
            return Ok(());
        };
        for side in Side::BOTH {
            if let Some(s) = model.sole_footprint(side) {
                self.soles[side.index()] = s;
            }
        }
        let link_paths = scene::log_static_scene(rec, model)?;
        self.ids = Some(TickIds::new(&mut self.columns, &link_paths));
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
        let (Some(ids), Some(rec)) = (&self.ids, &self.rec) else {
            return Ok(());
        };
        let out = frame.out;
        if self.wall_time {
            self.columns.set_wall_time(Self::wall_now());
        }
        tick::fill(
            &mut self.columns,
            ids,
            &mut self.stepped,
            frame,
            self.params.robot_every,
        );
        rec.set_duration_secs("sim_time", out.t_s);
        rec.set_time_sequence("tick", out.tick as i64);
        if self.wall_time {
            rec.set_timestamp_secs_since_epoch(paths::WALL_TIME, Self::wall_now());
        }
        changes::log_changes(rec, &mut self.shown, self.soles, frame)?;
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
            tick::fill_held(&mut self.columns, ids, held, self.params.robot_every);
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

    /// An event that is not the walking method's (falls, faults, pushes, e-stop, notices), at
    /// its time.
    pub fn record(&mut self, record: &records::EventRecord) {
        if let Err(e) = self.try_record(record) {
            self.fail(e);
        }
    }

    /// A line for people: a [`records::EventRecord::Notice`].
    pub fn notice(&mut self, t_s: f64, text: &str, warning: bool) {
        self.record(&records::EventRecord::Notice {
            t_s,
            text: text.to_owned(),
            warning,
        });
    }

    fn try_record(&self, record: &records::EventRecord) -> Result<(), VizError> {
        let Some(rec) = &self.rec else {
            return Ok(());
        };
        rec.set_duration_secs("sim_time", record.t_s());
        if self.wall_time {
            rec.set_timestamp_secs_since_epoch(paths::WALL_TIME, Self::wall_now());
        }
        records::log_record(rec, record)
    }

    /// Sends what is buffered and writes everything out (call on every exit path). A recording
    /// is complete (footer written) once the recorder is dropped after this.
    pub fn flush(&mut self) -> Result<(), VizError> {
        if let Some(ids) = &self.ids {
            self.stepped.close(&mut self.columns, ids);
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

    /// Flushes and closes every sink: the file gets its last merged span
    /// ([`merging_sink`]) and its footer.
    pub fn finish(mut self) -> Result<(), VizError> {
        let flushed = self.flush();
        // Dropping the last handle closes the sinks; the file sink writes its footer.
        self.rec = None;
        flushed
    }
}
