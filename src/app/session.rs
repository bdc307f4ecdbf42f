//! One closed-loop session on a backend (simulator or robot), tick by tick: input → command → controller → joint
//! targets → backend → sensors → estimation → controller. The same for a scripted run at full
//! speed (`run --input script`, tests) and a live one paced to real time (`app::live`): only
//! who calls [`Session::tick`] and how often differs. Ground truth is only logged and measured
//! against, never fed back (unless `use_truth` asks for it, to separate estimation from control).

use nalgebra::Vector2;

use super::metrics::{
    FeetSample, MAX_TIPPING_EPISODES, RunMetrics, TrackingSample, share, zmp_share_on_one_foot,
};
use super::summary::{
    FALL_HEIGHT_SHARE, FALL_TILT_RAD, LandingError, LoggingStats, RunError, RunSummary,
};
use crate::Side;
use crate::backend::{AnyBackend, Backend, GroundTruth, Severity};
use crate::config::Config;
use crate::controller::{Controller, Measurement, RunChoices, TickOutput, WalkRequest};
use crate::estimation::com::ground_pose;
use crate::estimation::{Estimate, Estimator, GyroCalibration};
use crate::input::{Action, Input, Intent, PollContext};
use crate::model::{Joints, LinkPoses, RobotModel};
use crate::viz::records::{EventRecord, HoldReason};
use crate::viz::{Frame, Recorder};
use crate::walking::events::WalkEvent;
use crate::walking::geometry::Pose2;
use crate::walking::polygon::{ConvexPolygon, bounding_box};
use crate::walking::walker::PhaseKind;

/// Why a session ended.
#[derive(Debug, Clone, PartialEq)]
pub enum End {
    /// The input had nothing more to ask (end of a script): standing again.
    Finished,
    /// The robot fell: why.
    Fell(String),
    /// The person quit.
    Quit,
}

/// Lines kept for the status panel until it takes them.
const MAX_NOTES: usize = 16;

/// A line for the status panel: an event of the run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Note {
    /// What it is about (`EventRecord::topic`): a newer note on a topic replaces an older one.
    pub topic: String,
    pub text: String,
    pub warning: bool,
}

/// A resume after an e-stop takes a second press within this time, s (the first only arms it).
pub const RESUME_CONFIRM_S: f64 = 3.0;

/// How long the held joint targets take to blend into the standing posture on a resume, s: the
/// resumed controller stands on both feet (a foot the e-stop caught in the air is put down) with
/// its torso in the walking posture, and a servo goal should not jump by that.
pub const RESUME_BLEND_S: f64 = 1.0;

/// The held joint targets blending into the controller's after a resume.
#[derive(Debug, Clone, Copy)]
struct Blend {
    from: Joints<f64>,
    /// Periods since the resume.
    ticks: u64,
    /// Periods the blend lasts.
    total: u64,
}

impl Blend {
    /// `(1 − s)·from + s·to`, s from 0 to 1 over the blend (smoothstep: no jump in rate either).
    fn apply(&self, to: &Joints<f64>) -> Joints<f64> {
        let r = (self.ticks as f64 / self.total.max(1) as f64).clamp(0.0, 1.0);
        let s = r * r * (3.0 - 2.0 * r);
        Joints::from_fn(|id| self.from[id] + s * (to[id] - self.from[id]))
    }

    /// One period on: the targets to send instead of `to`, and whether the blend is over.
    fn advance(&mut self, to: &Joints<f64>) -> (Joints<f64>, bool) {
        self.ticks += 1;
        (self.apply(to), self.ticks >= self.total)
    }
}

/// What one controlled period measured, for the metrics, the landings and the recording.
struct ControlStep {
    /// The estimate the controller's tick used.
    estimate_before: Estimate,
    /// The desired command before the tick.
    before: crate::walking::command::Command,
    /// The sensors at the end of the period.
    frame: crate::sensors::SensorFrame,
    /// Simulator: the truth the tick started from, in the plan's frame.
    truth: Option<GroundTruth>,
    /// Simulator: the truth at the end of the period, as the simulator has it and in the plan's
    /// frame.
    raw_truth_after: Option<GroundTruth>,
    truth_after: Option<GroundTruth>,
    /// What is measured at the output's time.
    measured: Measurement,
}

/// A closed loop on a backend.
pub struct Session {
    config: Config,
    controller: Controller,
    backend: AnyBackend,
    ticks: u64,
    estimator: Estimator,
    recorder: Recorder,
    poses: LinkPoses,
    model: RobotModel,
    use_truth: bool,
    metrics: RunMetrics,
    landings: Vec<LandingError>,
    pending: Vec<(u32, Side, Pose2, Pose2)>,
    steps: u32,
    fall: Option<(f64, String)>,
    /// Joint targets held since an e-stop or a fault, and why.
    held: Option<(Joints<f64>, HoldReason)>,
    /// The held period at which a resume press armed the resume (a second press within
    /// [`RESUME_CONFIRM_S`] confirms it).
    resume_armed: Option<u64>,
    /// Since a resume: the held targets blending into the controller's.
    blend: Option<Blend>,
    /// Periods since the hold began.
    held_ticks: u64,
    estimate: Estimate,
    name: String,
    wall: std::time::Instant,
    /// The last notice of the backend or the input, for the status line.
    last_notice: Option<String>,
    /// The input's last request (what the person asks for now).
    last_request: Option<WalkRequest>,
    /// Lines for the status panel since it last took them.
    notes: Vec<Note>,
}

/// Holds the controller's posture for `ticks` periods while the estimator settles, then takes
/// the gyro's mean over them as its zero-rate offset (the robot stands still); the last
/// estimate.
///
/// # Errors
/// The backend failed.
pub fn stand_still(
    backend: &mut (dyn Backend + '_),
    controller: &Controller,
    estimator: &mut Estimator,
    ticks: u32,
) -> Result<Estimate, RunError> {
    let dt = controller.dt_s();
    let feet = planned_feet(controller.output());
    let mut estimate = *estimator.update(&backend.sensors(), &feet, dt);
    let mut gyro = GyroCalibration::default();
    for _ in 0..ticks {
        backend.step(&controller.output().joints)?;
        gyro.add(&backend.sensors());
        estimate = *estimator.update(&backend.sensors(), &feet, dt);
    }
    if let Some(bias) = gyro.bias() {
        estimator.set_gyro_bias(bias);
    }
    Ok(estimate)
}

impl Session {
    /// A robot standing in the walking posture, ready to walk: the backend brings the servos
    /// there and the estimator settles (100 periods).
    pub fn new(
        config: &Config,
        setup: &RunChoices,
        use_truth: bool,
        mut backend: AnyBackend,
        recorder: Recorder,
        name: &str,
    ) -> Result<Self, RunError> {
        let controller = Controller::new(config, setup)?;
        let model = controller.model().clone();
        backend.common_mut().prepare(&controller.output().joints)?;
        let params = config
            .estimation
            .params(backend.common().encoders_measured());
        let mut estimator = Estimator::new(&model, controller.lipm().tc(), params)?;
        let estimate = stand_still(backend.common_mut(), &controller, &mut estimator, 100)?;
        Ok(Self {
            config: *config,
            controller,
            backend,
            ticks: 0,
            estimator,
            recorder,
            poses: model.link_poses(),
            model,
            use_truth,
            metrics: RunMetrics::default(),
            landings: Vec::new(),
            pending: Vec::new(),
            steps: 0,
            fall: None,
            held: None,
            resume_armed: None,
            blend: None,
            held_ticks: 0,
            estimate,
            name: name.to_owned(),
            wall: std::time::Instant::now(),
            last_notice: None,
            last_request: None,
            notes: Vec::new(),
        })
    }

    /// The controller's last output.
    #[must_use]
    pub fn output(&self) -> &TickOutput {
        self.controller.output()
    }

    /// Control period, s.
    #[must_use]
    pub fn dt_s(&self) -> f64 {
        self.controller.dt_s()
    }

    /// Whether an e-stop holds the posture.
    #[must_use]
    pub fn estopped(&self) -> bool {
        self.held.is_some()
    }

    /// A line of the app's in the event log and the status panel (a hint, how the run ends), at
    /// the run's time now.
    pub fn notice(&mut self, text: &str, warning: bool) {
        let t_s = self.now_s();
        self.record(&EventRecord::Notice {
            t_s,
            text: text.to_owned(),
            warning,
        });
    }

    /// The recorder (for a line in the event log from the app).
    pub fn recorder(&mut self) -> &mut Recorder {
        &mut self.recorder
    }

    /// The last notice (a bus fault, a retry, a gamepad that came or went), for the status
    /// line.
    #[must_use]
    pub fn last_notice(&self) -> Option<&str> {
        self.last_notice.as_deref()
    }

    /// The input's last request: the command the person asks for now (also in double support,
    /// before the controller applies it); `None` before the first tick.
    #[must_use]
    pub fn last_request(&self) -> Option<&WalkRequest> {
        self.last_request.as_ref()
    }

    /// The run's own events since the last call (pushes, holds, notices, a fall), for the
    /// status panel.
    pub fn take_notes(&mut self) -> Vec<Note> {
        std::mem::take(&mut self.notes)
    }

    /// Records an event of the run and keeps its line for the status panel (the newest
    /// [`MAX_NOTES`]: a run without a panel never takes them, and must not grow for it).
    fn record(&mut self, record: &EventRecord) {
        if self.notes.len() >= MAX_NOTES {
            self.notes.remove(0);
        }
        self.notes.push(Note {
            topic: record.topic(),
            text: record.to_string(),
            warning: record.is_warning(),
        });
        self.recorder.record(record);
    }

    /// The bus's counts (real robot only).
    #[must_use]
    pub fn bus_stats(&self) -> Option<crate::backend::robot::BusStats> {
        self.backend.bus_stats()
    }

    /// The backend's name (`sim`, `robot`).
    #[must_use]
    pub fn backend_name(&self) -> &str {
        self.backend.common().name()
    }

    /// Holds the posture of the last targets sent from now on (e-stop, a persistent fault).
    fn hold(&mut self, t_s: f64, why: HoldReason) {
        if self.held.is_none() {
            let joints = self.sent_joints();
            self.held = Some((joints, why.clone()));
            self.blend = None;
            self.resume_armed = None;
            self.record(&EventRecord::Held { t_s, why });
        }
    }

    /// The joint targets the backend got last (the controller's, or a resume's blend of them).
    fn sent_joints(&self) -> Joints<f64> {
        let out = &self.controller.output().joints;
        self.blend.map_or(*out, |b| b.apply(out))
    }

    /// The run's time now, s: the controller's, and on while the posture is held.
    fn now_s(&self) -> f64 {
        self.controller.output().t_s + self.held_ticks as f64 * self.dt_s()
    }

    /// A resume press. Only an e-stop can be resumed (a fault or torque off needs a new run),
    /// only while a foot carries the robot, and only on a second press within
    /// [`RESUME_CONFIRM_S`]. Then the controller stands again where the robot is
    /// (`Controller::stand_on`: the feet where the plan has them, a swing foot put down below
    /// where it is, the COM at rest where it is estimated) and the held targets blend into its
    /// over [`RESUME_BLEND_S`]. Each refusal says why.
    fn resume(&mut self, t_s: f64) {
        let confirm_ticks = (RESUME_CONFIRM_S / self.dt_s()).round() as u64;
        let refusal = match &self.held {
            None => Some((
                "resume: nothing to resume (no e-stop holds the posture)".into(),
                false,
            )),
            Some((_, HoldReason::EStop)) if !self.estimate.loaded.contains(&true) => Some((
                "resume refused: no foot carries the robot (it is tipping or in the air)".into(),
                true,
            )),
            Some((_, HoldReason::EStop)) => None,
            Some((_, why)) => Some((
                format!("resume refused: only an e-stop can be resumed, this hold is a {why}"),
                true,
            )),
        };
        let confirmed = self
            .resume_armed
            .is_some_and(|armed| self.held_ticks <= armed + confirm_ticks);
        let say = |text: String, warning: bool| EventRecord::Notice { t_s, text, warning };
        if let Some((text, warning)) = refusal {
            return self.record(&say(text, warning));
        }
        if !confirmed {
            self.resume_armed = Some(self.held_ticks);
            let text = format!(
                "resume: press again within {RESUME_CONFIRM_S:.0} s to resume standing control"
            );
            return self.record(&say(text, true));
        }
        let Some((from, _)) = self.held.take() else {
            return;
        };
        let tick = self.controller.output().tick + self.held_ticks;
        let feet = planned_feet(self.controller.output());
        let com = [self.estimate.com[0], self.estimate.com[1]];
        self.controller.stand_on(feet, com, t_s, tick);
        self.held_ticks = 0;
        self.resume_armed = None;
        self.blend = Some(Blend {
            from,
            ticks: 0,
            total: (RESUME_BLEND_S / self.dt_s()).round() as u64,
        });
        self.record(&EventRecord::Resumed { t_s });
    }

    /// One control period, in the steps it performs: the input's intent and actions, the
    /// backend's notices, then either a held period or the controller's tick; the metrics, the
    /// landings, the recording. `loop_period_s`: the measured period of a paced loop, for the
    /// recording.
    pub fn tick(
        &mut self,
        input: &mut dyn Input,
        loop_period_s: Option<f64>,
    ) -> Result<Option<End>, RunError> {
        let intent = input.poll(&PollContext {
            dt_s: self.dt_s(),
            last: self.controller.output(),
            held: self.held.is_some(),
        });
        let t_now = self.now_s();
        self.last_request = Some(intent.request);
        if self.act(&intent, t_now)? {
            return Ok(Some(End::Quit));
        }
        self.take_backend_notices(t_now);
        self.ticks += 1;
        if self.held.is_some() {
            return self.held_tick(loop_period_s);
        }
        // Walking waits for a resume's blend to end.
        let request = WalkRequest {
            walk: intent.request.walk && self.blend.is_none(),
            ..intent.request
        };
        let step = self.control(&request)?;
        let changed = self.observe(&step);
        self.judge_landings(step.raw_truth_after.as_ref());
        self.log(&step, changed, loop_period_s);
        let out_t = self.controller.output().t_s;
        let done = input.observe(self.controller.output());
        if let Some(reason) = self.fallen(out_t, step.raw_truth_after.as_ref()) {
            return Ok(Some(End::Fell(reason)));
        }
        Ok(done.then_some(End::Finished))
    }

    /// The intent's notice and actions (push, e-stop, torque off). `true`: the person quit.
    fn act(&mut self, intent: &Intent, t_now: f64) -> Result<bool, RunError> {
        if let Some(notice) = &intent.notice {
            self.record(&EventRecord::Notice {
                t_s: t_now,
                text: notice.clone(),
                warning: true,
            });
            self.last_notice = Some(notice.clone());
        }
        for action in &intent.actions {
            match *action {
                Action::Push(impulse) => {
                    let applied = match &mut self.backend {
                        AnyBackend::Simulated(sim) => {
                            sim.push(impulse);
                            true
                        }
                        AnyBackend::Real(_) => false,
                    };
                    self.record(&EventRecord::Push {
                        t_s: t_now,
                        impulse_ns: impulse,
                        applied,
                    });
                }
                Action::EStop => self.hold(t_now, HoldReason::EStop),
                Action::Resume => self.resume(t_now),
                Action::TorqueOff => {
                    self.hold(t_now, HoldReason::TorqueOff);
                    let limp = match &mut self.backend {
                        AnyBackend::Simulated(_) => false,
                        AnyBackend::Real(robot) => {
                            robot.torque_off()?;
                            true
                        }
                    };
                    self.record(&EventRecord::TorqueOff { t_s: t_now, limp });
                }
                Action::Quit => return Ok(true),
            }
        }
        Ok(false)
    }

    /// The backend's notices into the event log; one that says walking must stop holds the
    /// posture.
    fn take_backend_notices(&mut self, t_now: f64) {
        for notice in self.backend.common_mut().take_notices() {
            let warn = notice.severity != Severity::Info;
            self.record(&EventRecord::Notice {
                t_s: t_now,
                text: notice.text.clone(),
                warning: warn,
            });
            self.last_notice = Some(notice.text.clone());
            if notice.severity == Severity::Stop {
                self.hold(t_now, HoldReason::Fault(notice.text.clone()));
            }
        }
    }

    /// A period while the posture is held: the controller no longer runs; the servos hold where
    /// they were, and time goes on (the recording and the fall check too).
    fn held_tick(&mut self, loop_period_s: Option<f64>) -> Result<Option<End>, RunError> {
        let Some(held) = self.held.as_ref().map(|(joints, _)| *joints) else {
            return Ok(None);
        };
        let dt = self.dt_s();
        self.held_ticks += 1;
        self.backend.common_mut().step(&held)?;
        let frame = self.backend.common().sensors();
        self.estimate = *self
            .estimator
            .update(&frame, &planned_feet(self.controller.output()), dt);
        let t = self.now_s();
        let tick = self.controller.output().tick + self.held_ticks;
        // The run's span goes on while held.
        self.metrics.last_t = t;
        let truth = self
            .backend
            .truth()
            .map(|t| truth_in_plan(&t, &self.estimate));
        robot_poses(
            &self.model,
            truth.as_ref(),
            &self.estimate,
            &frame,
            &mut self.poses,
        );
        self.recorder.log_held(&crate::viz::HeldFrame {
            t_s: t,
            tick,
            estimate: &self.estimate,
            links: Some(self.poses.as_slice()),
            bus: self.backend.bus_stats(),
            loop_period_s,
        });
        Ok(self.fallen(t, truth.as_ref()).map(End::Fell))
    }

    /// The controller's tick on the last measurement, the period on the backend, and the
    /// estimate at its end.
    fn control(&mut self, request: &WalkRequest) -> Result<ControlStep, RunError> {
        let dt = self.dt_s();
        let tc = self.controller.lipm().tc();
        let estimate = self.estimate;
        let truth = self.backend.truth().map(|t| truth_in_plan(&t, &estimate));
        let mut measurement = match (&truth, self.use_truth) {
            (Some(truth), true) => true_measurement(truth, tc, &estimate),
            _ => estimate.measurement(),
        };
        if !self.backend.common().encoders_measured() {
            // The goals sent are no measurement of where the joints are.
            measurement.body = None;
        }
        let before = self.controller.output().desired;
        let out = self.controller.tick(request, &measurement);
        let joints = match &mut self.blend {
            Some(blend) => {
                let (joints, over) = blend.advance(&out.joints);
                if over {
                    self.blend = None;
                }
                joints
            }
            None => out.joints,
        };
        self.backend.common_mut().step(&joints)?;
        let frame = self.backend.common().sensors();
        self.estimate = *self.estimator.update(&frame, &planned_feet(out), dt);
        let raw_truth_after = self.backend.truth();
        let truth_after = raw_truth_after
            .as_ref()
            .map(|t| truth_in_plan(t, &self.estimate));
        // What is measured at t + ΔT, the time of this output: what the recording shows and the
        // statistics use (and what the controller's next tick will get).
        let measured = match (&truth_after, self.use_truth) {
            (Some(t), true) => true_measurement(t, tc, &self.estimate),
            _ => self.estimate.measurement(),
        };
        Ok(ControlStep {
            estimate_before: estimate,
            before,
            frame,
            truth,
            raw_truth_after,
            truth_after,
            measured,
        })
    }

    /// Counts the tick into the run's metrics (what `inspect` recomputes from the recording:
    /// [`super::metrics`]). Returns whether the desired command changed this tick.
    fn observe(&mut self, step: &ControlStep) -> bool {
        let out = self.controller.output();
        let m = &mut self.metrics;
        // Changes after the first tick (the recording's event log has each of them).
        let changed = m.first_t.is_some() && step.before.differs(&out.desired);
        m.observe_events(out.t_s, changed, out.events.as_slice());
        m.tilt_max = m.tilt_max.max(self.estimate.torso_tilt_rad);
        let e = Vector2::from(out.nominal.reference_cp) - Vector2::from(step.measured.cp);
        let region = ConvexPolygon::hull(&out.region);
        let robot_region = ConvexPolygon::hull(&out.robot_region);
        m.tracking.observe(&TrackingSample {
            t_s: out.t_s,
            phase: out.phase,
            cp_error_m: e.norm(),
            measured_zmp: step.measured.zmp,
            region: Some(&region),
            robot_region: Some(&robot_region),
        });
        // The estimate is anchored on the planned feet, the truth stands on the real ones:
        // `truth_in_plan` compares the COM relative to the loaded feet in each.
        if out.phase != PhaseKind::Standing
            && let Some(truth) = &step.truth
        {
            let est = step.estimate_before.com;
            m.observe_com_error([est[0] - truth.com[0], est[1] - truth.com[1]]);
        }
        match (out.phase, out.swing) {
            (PhaseKind::SingleSupport, Some(swing)) => {
                if region.contains(out.nominal.zmp) {
                    m.nominal_in_region += 1;
                }
                m.other_region |= out.region != out.robot_region;
                let swing_loaded = self.estimate.loaded[swing.index()];
                m.swing_loaded_ticks += u32::from(swing_loaded);
                if !step.measured.zmp.is_some_and(|z| robot_region.contains(z)) {
                    let support = swing.other();
                    let f = out.footholds[support.index()];
                    let local = |p: [f64; 2]| {
                        let q = f.inverse_transform_point(p);
                        [q[0], support.outward() * q[1]]
                    };
                    let bounds = bounding_box(&out.robot_region.map(local));
                    m.zmp_misses
                        .add(step.measured.zmp.map(local), bounds, swing_loaded);
                }
                m.observe_feet(
                    out.t_s,
                    &FeetSample {
                        step: out.step,
                        elapsed_s: out.phase_elapsed_s,
                        remaining_s: out.phase_remaining_s,
                        swing_height_m: out.feet[swing.index()].1,
                        swing_loaded,
                        support_zero: support_zero(&step.frame, step.truth.as_ref(), swing.other()),
                        support_lift_m: step
                            .truth
                            .as_ref()
                            .map(|t| t.sole_lift_m()[swing.other().index()]),
                        dt_s: self.controller.dt_s(),
                    },
                );
            }
            _ => m.not_single_support(),
        }
        for e in out.events.iter() {
            if let WalkEvent::Landing {
                step, foot, pose, ..
            } = *e
            {
                self.steps = step;
                self.pending
                    .push((step, foot, pose, out.footholds[foot.other().index()]));
            }
        }
        changed
    }

    /// Judges the landings waiting to be judged once the feet have settled (at the end of the
    /// next double support): where each foot landed relative to the real support foot, against
    /// where the plan put it.
    fn judge_landings(&mut self, truth_after: Option<&GroundTruth>) {
        let phase = self.controller.output().phase;
        let Some(truth_after) = truth_after else {
            return;
        };
        if phase != PhaseKind::SingleSupport && phase != PhaseKind::Standing {
            return;
        }
        for (step, foot, planned, planned_support) in self.pending.drain(..) {
            let real = ground_pose(&truth_after.soles[foot.index()]);
            let real_support = ground_pose(&truth_after.soles[foot.other().index()]);
            let rel_plan = planned_support.inverse().compose(&planned);
            let rel_real = real_support.inverse().compose(&real);
            self.landings.push(LandingError {
                step,
                foot,
                error_m: (rel_plan.x - rel_real.x).hypot(rel_plan.y - rel_real.y),
                drift_m: (planned.x - real.x).hypot(planned.y - real.y),
            });
        }
    }

    /// Logs the tick: the output, the estimate, what was measured, the robot; `changed`: the
    /// desired command changed this tick.
    fn log(&mut self, step: &ControlStep, changed: bool, loop_period_s: Option<f64>) {
        let out = self.controller.output();
        robot_poses(
            &self.model,
            step.truth_after.as_ref(),
            &self.estimate,
            &step.frame,
            &mut self.poses,
        );
        self.recorder.log(&Frame {
            out,
            estimate: &self.estimate,
            measurement: &step.measured,
            links: Some(self.poses.as_slice()),
            true_com: step.truth_after.map(|t| t.com),
            true_sole_lift: step.truth_after.map(|t| t.sole_lift_m()),
            loop_period_s,
            bus: self.backend.bus_stats(),
            command_change: changed.then_some([step.before, out.desired]),
        });
    }

    /// The fall check on the estimate (what the real robot has) and, on the simulator, on the
    /// truth too (an estimate that has lost track must not hide a fall); records the fall.
    fn fallen(&mut self, t_s: f64, truth: Option<&GroundTruth>) -> Option<String> {
        let est = &self.estimate;
        let height = self.config.posture.torso_height;
        let true_tilt_height = truth.map(|t| {
            let z = t.world_from_torso.rotation * nalgebra::Vector3::z();
            (
                z.z.clamp(-1.0, 1.0).acos(),
                t.world_from_torso.translation.z,
            )
        });
        let reason = if est.torso_tilt_rad > FALL_TILT_RAD {
            format!("torso tilted {:.0}°", est.torso_tilt_rad.to_degrees())
        } else if est.torso_height_m < FALL_HEIGHT_SHARE * height {
            format!("torso down to {:.2} m", est.torso_height_m)
        } else if let Some((tilt, h)) = true_tilt_height
            && (tilt > FALL_TILT_RAD || h < FALL_HEIGHT_SHARE * height)
        {
            format!(
                "torso tilted {:.0}° and {:.2} m high (simulator truth; the estimate says {:.0}°, \
                 {:.2} m)",
                tilt.to_degrees(),
                h,
                est.torso_tilt_rad.to_degrees(),
                est.torso_height_m
            )
        } else {
            return None;
        };
        self.record(&EventRecord::Fall {
            t_s,
            reason: reason.clone(),
        });
        self.fall = Some((t_s, reason.clone()));
        Some(reason)
    }

    /// What the session did so far.
    #[must_use]
    pub fn summary(&self, finished: bool) -> RunSummary {
        let m = &self.metrics;
        let t = &m.tracking;
        let (cp_max, cp_max_t) = t.cp_error_max();
        RunSummary {
            scenario: self.name.clone(),
            duration_s: self.ticks as f64 * self.controller.dt_s(),
            recorded_span_s: m.first_t.map_or(0.0, |f| m.last_t - f),
            steps: self.steps,
            fall: self.fall.clone(),
            finished,
            cp_error_rms_m: t.cp_error_rms_m(),
            cp_error_max_m: cp_max,
            cp_error_max_t_s: cp_max_t,
            zmp_in_region_share: t.zmp_in_region_share(),
            zmp_in_robot_region_share: t.zmp_in_robot_region_share(),
            region_is_the_robots: !m.other_region,
            nominal_zmp_in_region_share: share(m.nominal_in_region, t.single_support_ticks()),
            support_unloaded_ticks: m.unloaded,
            // On the simulator a count even without a counted tick; on a robot none.
            support_lifted_ticks: m
                .lifted
                .or(matches!(self.backend, AnyBackend::Simulated(_)).then_some(0)),
            support_lift_max_m: m.lift_max_m,
            first_lifted_s: m.first_lifted_s,
            tipping_kinds: m.tipping_kinds,
            zmp_misses: m.zmp_misses,
            zmp_in_robot_region_on_one_foot_share: zmp_share_on_one_foot(
                &m.zmp_misses,
                t.single_support_ticks(),
                m.swing_loaded_ticks,
            ),
            tipping: m
                .tipping
                .iter()
                .take(MAX_TIPPING_EPISODES)
                .copied()
                .collect(),
            touchdown_ticks: m.touchdown,
            lift_off_ticks: m.lift_off,
            single_support_ticks: t.single_support_ticks(),
            landings: self.landings.clone(),
            com_estimate_error_rms_m: m.com_error_rms_m(),
            command_changes: m.command_changes,
            modifications: m.modifications.clone(),
            outcomes: m.outcomes,
            ik_clamps: m.ik_clamps,
            adjusted_steps: m.adjusted_steps,
            zmp_clips: m.zmp_clips,
            torso_tilt_max_rad: m.tilt_max,
            real_time_factor: self.ticks as f64 * self.controller.dt_s()
                / self.wall.elapsed().as_secs_f64().max(1e-9),
            logging_us: LoggingStats::of(self.recorder.log_ns()),
            recording_error: self.recorder.failure().map(str::to_owned),
        }
    }

    /// Ends the session: flushes and closes the recording (footer written) and returns the
    /// summary.
    pub fn finish(self, finished: bool) -> RunSummary {
        let mut summary = self.summary(finished);
        let failure = self.recorder.failure().map(str::to_owned);
        let closed = self.recorder.finish();
        summary.recording_error = failure.or_else(|| closed.err().map(|e| e.to_string()));
        summary
    }

    /// Ends a session that failed: says why in the recording, then closes it.
    pub fn abort(mut self, error: &RunError) {
        let t = self.controller.output().t_s;
        self.recorder.notice(t, &format!("aborted: {error}"), true);
        // The run already failed; a recording that cannot be closed changes nothing.
        let _ = self.recorder.finish();
    }
}

/// The viewer's robot: where the simulator has it, or where a real one's encoders and the
/// estimated torso pose put it.
fn robot_poses(
    model: &RobotModel,
    truth: Option<&GroundTruth>,
    estimate: &Estimate,
    frame: &crate::sensors::SensorFrame,
    poses: &mut LinkPoses,
) {
    match truth {
        Some(t) => model.forward_kinematics(&t.world_from_torso, &t.joints, poses),
        None => {
            let joints = Joints::from_fn(|id| crate::sensors::ticks_to_angle(frame.encoders[id]));
            model.forward_kinematics(&estimate.world_from_torso, &joints, poses);
        }
    }
}

/// Which support FSRs read 0 (their corners have lifted): on the simulator by what exact sensors
/// would read (so that a sensor's offset or scale error is not taken for tipping), else by the
/// sensors.
fn support_zero(
    frame: &crate::sensors::SensorFrame,
    truth: Option<&GroundTruth>,
    support: Side,
) -> [bool; 4] {
    match truth {
        Some(t) => t.fsr_exact_n[support.index()].map(|f| f < crate::sensors::FSR_MIN_N),
        None => frame.fsr[support.index()].map(|f| f == 0),
    }
}

/// Where the plan has the feet now (the swing foot on its trajectory): the estimator anchors a
/// loaded foot there, so a swing foot that touches down early is anchored near where it is.
pub(super) fn planned_feet(out: &TickOutput) -> [Pose2; 2] {
    out.feet.map(|(pose, _)| pose)
}

/// The simulator's truth in the controller's frame. The controller, the estimate and everything
/// the viewer shows of the plan live in the plan's frame; the simulated robot slides and yaws a
/// few centimetres over a walk (docs/simulator.md: the world drift), so its world coordinates
/// are not the plan's. A loaded foot is where the plan has it: the truth is moved (x, y, yaw) so
/// that the loaded feet's real ground poses land on their planned ones, blended by the estimate's
/// anchor weights (as the estimate blends its anchors; by the larger load in the air). The drawn
/// robot then stands on its footprints; over a support exchange it shifts smoothly by the
/// landing error (≤ 6 mm). Landing errors and the world drift are measured on the raw truth.
fn truth_in_plan(truth: &GroundTruth, estimate: &Estimate) -> GroundTruth {
    // Per foot: the plan-from-world shift that puts its real ground pose on its planned one.
    let per_foot = Side::BOTH
        .map(|s| estimate.feet[s.index()].compose(&ground_pose(&truth.soles[s.index()]).inverse()));
    let w = estimate.anchor_weight;
    let w1 = if w[0] + w[1] > 0.0 {
        w[1] / (w[0] + w[1])
    } else if estimate.foot_load_n[1] > estimate.foot_load_n[0] {
        1.0
    } else {
        0.0
    };
    let shift = per_foot[0].lerp(&per_foot[1], w1);
    let plan_from_world = nalgebra::Isometry3::new(
        nalgebra::Vector3::new(shift.x, shift.y, 0.0),
        nalgebra::Vector3::new(0.0, 0.0, shift.yaw),
    );
    let com = plan_from_world * nalgebra::Point3::from(truth.com);
    GroundTruth {
        com: com.coords.into(),
        world_from_torso: plan_from_world * truth.world_from_torso,
        zmp: truth.zmp.map(|z| shift.transform_point(z)),
        soles: truth.soles.map(|s| plan_from_world * s),
        ..*truth
    }
}

/// The simulator's true CP (COM from truth, velocity from the estimate's filter, as truth has no
/// filtered velocity) and true ZMP, `truth` in the plan's frame ([`truth_in_plan`]). The ankle
/// damping still gets the feet's CoPs from the FSRs (the simulated FSRs report each foot's true
/// CoP within the FSR rectangle).
fn true_measurement(truth: &GroundTruth, tc: f64, estimate: &Estimate) -> Measurement {
    let v = estimate.com_velocity;
    Measurement {
        cp: [truth.com[0] + tc * v[0], truth.com[1] + tc * v[1]],
        zmp: truth.zmp,
        feet: estimate.measurement().feet,
        body: estimate.measurement().body,
    }
}
