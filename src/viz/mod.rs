//! Visualization: Rerun output as an observer of the loop, never a participant in control. It reads
//! the controller's [`TickOutput`] (and the estimate and, in the simulator, ground truth) and logs
//! them on the entity paths of SPEC §6, SI units, on the `sim_time` (duration) and `tick`
//! (sequence) timelines.
//!
//! This is the minimal recording of the simulator issue (plots and events); the whole entity
//! contract with geometry and a blueprint comes with the teleoperation issue.

use std::path::Path;

use rerun::{RecordingStream, Scalars, TextLog};

use crate::controller::TickOutput;
use crate::estimation::Estimate;

/// Why a recording could not be made.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    #[error("cannot record to {path}: {message}")]
    Open { path: String, message: String },
    #[error("recording: {0}")]
    Log(String),
}

/// One tick's worth of things to show.
#[derive(Debug, Clone, Copy)]
pub struct Frame<'a> {
    pub out: &'a TickOutput,
    pub estimate: &'a Estimate,
    /// Simulator only: the true COM, world, m.
    pub true_com: Option<[f64; 3]>,
}

/// A layout that shows the plots side by side (reference against measured in one view per axis)
/// and the event log, without clicking. The full default layout (3D scene, top view) is the
/// teleoperation issue's.
fn plots_blueprint() -> rerun::blueprint::Blueprint {
    use rerun::blueprint::{Blueprint, Horizontal, TextLogView, TimeSeriesView, Vertical};
    let plot = |name: &str, origin: &str| TimeSeriesView::new(name).with_origin(origin).into();
    Blueprint::new(Horizontal::new([
        Vertical::new([
            plot("CP x (m)", "/plots/cp/x"),
            plot("CP y (m)", "/plots/cp/y"),
            plot("ZMP x (m)", "/plots/zmp/x"),
            plot("ZMP y (m)", "/plots/zmp/y"),
        ])
        .into(),
        Vertical::new([
            plot("MWPG P, Q (m), T, Tsw (s), λ", "/plots/mwpg"),
            plot("CP error (m)", "/plots/cp/error"),
            plot("torso height (m), tilt (rad)", "/plots/robot"),
            TextLogView::new("events").with_origin("/events").into(),
        ])
        .into(),
    ]))
}

/// A Rerun recording (or none). A failure to log (a full disk, say) never stops the loop it
/// observes: the recorder remembers the first failure, stops recording and says so in
/// [`Recorder::failure`].
pub struct Recorder {
    rec: Option<RecordingStream>,
    failure: Option<String>,
}

fn log_err(e: impl std::fmt::Display) -> VizError {
    VizError::Log(e.to_string())
}

impl Recorder {
    /// Records nothing.
    #[must_use]
    pub fn disabled() -> Self {
        Self {
            rec: None,
            failure: None,
        }
    }

    /// The first logging failure, if any (recording stopped there).
    #[must_use]
    pub fn failure(&self) -> Option<&str> {
        self.failure.as_deref()
    }

    fn fail(&mut self, e: VizError) {
        if self.failure.is_none() {
            self.failure = Some(e.to_string());
        }
        self.rec = None;
    }

    /// Records to an `.rrd` file.
    pub fn to_file(path: &Path, name: &str) -> Result<Self, VizError> {
        let rec = rerun::RecordingStreamBuilder::new("capwalk")
            .recording_name(name)
            .with_default_blueprint(plots_blueprint())
            .save(path)
            .map_err(|e| VizError::Open {
                path: path.display().to_string(),
                message: e.to_string(),
            })?;
        rec.set_log_time_enabled(false);
        rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())
            .map_err(log_err)?;
        Ok(Self {
            rec: Some(rec),
            failure: None,
        })
    }

    /// Logs one tick (a failure stops the recording, see [`Recorder::failure`]).
    pub fn log(&mut self, frame: &Frame<'_>) {
        if let Err(e) = self.try_log(frame) {
            self.fail(e);
        }
    }

    fn try_log(&self, frame: &Frame<'_>) -> Result<(), VizError> {
        let Some(rec) = &self.rec else {
            return Ok(());
        };
        let out = frame.out;
        rec.set_duration_secs("sim_time", out.t_s);
        rec.set_time_sequence("tick", out.tick as i64);
        let scalar = |path: &str, v: f64| rec.log(path, &Scalars::single(v)).map_err(log_err);
        let reference = out.nominal.reference_cp;
        let measured = frame.estimate.cp;
        for (i, axis) in ["x", "y"].into_iter().enumerate() {
            scalar(&format!("plots/cp/{axis}/reference"), reference[i])?;
            scalar(&format!("plots/cp/{axis}/measured"), measured[i])?;
            scalar(&format!("plots/zmp/{axis}/desired"), out.desired_zmp[i])?;
            if let Some(z) = frame.estimate.zmp {
                scalar(&format!("plots/zmp/{axis}/measured"), z[i])?;
            }
        }
        let error =
            ((reference[0] - measured[0]).powi(2) + (reference[1] - measured[1]).powi(2)).sqrt();
        scalar("plots/cp/error", error)?;
        if let Some(plan) = out.plan {
            scalar("plots/mwpg/P", plan.p)?;
            scalar("plots/mwpg/Q", plan.q)?;
            scalar("plots/mwpg/T", plan.duration_s)?;
            scalar("plots/mwpg/Tsw", plan.switch_s)?;
        }
        scalar("plots/mwpg/lambda", out.lambda)?;
        scalar("plots/robot/torso_height", frame.estimate.torso_height_m)?;
        scalar("plots/robot/torso_tilt", frame.estimate.torso_tilt_rad)?;
        if let Some(c) = frame.true_com {
            rec.log(
                "world/com/true",
                &rerun::Points3D::new([[c[0] as f32, c[1] as f32, c[2] as f32]]),
            )
            .map_err(log_err)?;
        }
        for e in out.events.iter() {
            let level = if e.is_warning() {
                rerun::TextLogLevel::WARN
            } else {
                rerun::TextLogLevel::INFO
            };
            rec.log("events", &TextLog::new(e.to_string()).with_level(level))
                .map_err(log_err)?;
        }
        Ok(())
    }

    /// A line in the event log that is not the walking method's (falls, faults, pushes).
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
        let level = if warning {
            rerun::TextLogLevel::WARN
        } else {
            rerun::TextLogLevel::INFO
        };
        rec.log("events", &TextLog::new(message).with_level(level))
            .map_err(log_err)
    }

    /// Writes everything out (call on every exit path).
    pub fn flush(&self) -> Result<(), VizError> {
        match &self.rec {
            Some(rec) => rec.flush_blocking().map_err(log_err),
            None => Ok(()),
        }
    }
}
