//! `capwalk inspect FILE.rrd`: what a recording says, computed from its entities alone (method.md §6,
//! [`crate::viz::paths`]), so it works on any capwalk recording, simulator or robot, complete or
//! cut short.
//!
//! - duration and ticks: the span and rows of `plots/robot/torso_height` (logged every tick,
//!   those held after an e-stop too);
//! - each tick's phase (`plots/robot/phase`, latest-at), CP error, measured ZMP
//!   (`plots/zmp/{x,y}/measured`) and regions (`world/zmp/region`, `world/zmp/robot_region`,
//!   latest-at) go through [`Tracking::observe`], the run's own definition: CP error RMS and max
//!   over the walking ticks, ZMP in the regions over the single-support ticks;
//! - steps, falls, command changes, modifications, pushes, step adjustments: the typed
//!   [`EventRecord`]s beside the `events` log's lines.
//!
//! The figures agree with the run's own summary (a test checks).

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use super::metrics::{Tracking, TrackingSample};
use crate::viz::paths;
use crate::viz::readback::{self, ReadError};
use crate::viz::records::EventRecord;
use crate::walking::command::Placement;
use crate::walking::events::{Outcome, WalkEvent};
use crate::walking::polygon::ConvexPolygon;
use crate::walking::walker::PhaseKind;

/// Why a recording cannot be inspected.
#[derive(Debug, thiserror::Error)]
pub enum InspectError {
    #[error(transparent)]
    Read(#[from] ReadError),
    #[error("{path}: no capwalk data in it (no `plots/cp/error`)")]
    Empty { path: String },
    #[error(
        "{path}: truncated: the file ends before any tick of capwalk data ({why}); was it cut \
         short, or is it still being written?"
    )]
    Truncated { path: String, why: String },
}

/// One modification by Algorithm 1 (method.md §3.6), SI.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Modification {
    pub t_s: f64,
    pub step: u32,
    /// How far along f_pre → f_d the applied placement is (1 = as commanded).
    pub lambda: f64,
    pub outcome: Outcome,
    /// The placement asked for and the one applied (m, m, rad).
    pub commanded: Placement,
    pub applied: Placement,
    /// The event's text, e.g. "step 3 (right swing, command_change): …; infeasible (λ = 0.845):
    /// F_r 8.0 → 6.8 cm".
    pub text: String,
}

/// One event of the log: its time, its text, and its typed record (`None` in recordings made
/// before records were logged).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimedEvent {
    pub t_s: f64,
    pub text: String,
    pub record: Option<EventRecord>,
}

/// A recording's summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InspectReport {
    pub file: String,
    /// Ticks recorded.
    pub ticks: usize,
    /// First to last tick, s.
    pub duration_s: f64,
    pub steps: u32,
    /// Time and reason of each fall.
    pub falls: Vec<(f64, String)>,
    pub cp_error_rms_m: f64,
    pub cp_error_max_m: f64,
    pub walking_ticks: usize,
    pub single_support_ticks: usize,
    pub zmp_in_region_share: f64,
    /// The same in the robot's allowable region (`world/zmp/robot_region`, logged where the
    /// scenario plans in another region; else the scenario's).
    pub zmp_in_robot_region_share: f64,
    /// No `world/zmp/robot_region` was logged: the scenario planned in the robot's own region.
    pub region_is_the_robots: bool,
    pub command_changes: u32,
    pub modifications: Vec<Modification>,
    /// Each step adjustment (the landing moved to catch the CP), as the event log has it.
    pub step_adjustments: Vec<TimedEvent>,
    /// Each push (simulator), as the event log has it.
    pub pushes: Vec<TimedEvent>,
    /// Every event of the log, in time order (`--events` prints them).
    pub events: Vec<TimedEvent>,
    /// Other warnings of the event log (clipping, IK clamps, faults, e-stop, pushes).
    pub warnings_logged: usize,
    /// Problems reading the file (a truncated or damaged end): what was readable is summarised.
    pub warnings: Vec<String>,
}

/// Time (ns of `sim_time`) → value rows of one entity, in time order.
type Series = Vec<(i64, f64)>;

#[derive(Default)]
struct Collected {
    scalars: BTreeMap<String, Series>,
    regions: Vec<(i64, Vec<[f64; 2]>)>,
    robot_regions: Vec<(i64, Vec<[f64; 2]>)>,
    events: Vec<(i64, String, Option<EventRecord>)>,
}

const SCALARS: [&str; 5] = [
    paths::CP_ERROR,
    paths::TORSO_HEIGHT,
    paths::PHASE,
    paths::ZMP_X_MEASURED,
    paths::ZMP_Y_MEASURED,
];

fn collect_chunk(chunk: &rerun::log::Chunk, into: &mut Collected) {
    let path = readback::entity(chunk);
    let path = path.as_str();
    if SCALARS.contains(&path) {
        let rows = readback::scalar_rows(chunk);
        into.scalars
            .entry(path.to_owned())
            .or_default()
            .extend(rows);
    } else if path == paths::ZMP_REGION || path == paths::ZMP_ROBOT_REGION {
        let id = rerun::LineStrips3D::descriptor_strips().component;
        let rows = if path == paths::ZMP_REGION {
            &mut into.regions
        } else {
            &mut into.robot_regions
        };
        for (t, strips) in readback::sim_times_ns(chunk)
            .into_iter()
            .zip(chunk.iter_component::<rerun::components::LineStrip3D>(id))
        {
            if let Some(strip) = strips.first() {
                let pts = strip
                    .0
                    .iter()
                    .map(|p| [f64::from(p.x()), f64::from(p.y())])
                    .collect();
                rows.push((t, pts));
            }
        }
    } else if path == paths::EVENTS {
        into.events.extend(readback::event_rows(chunk));
    }
}

/// The last value at or before `t` (rows sorted by time).
fn latest_at<T>(rows: &[(i64, T)], t: i64) -> Option<&T> {
    let i = rows.partition_point(|(rt, _)| *rt <= t);
    i.checked_sub(1).map(|i| &rows[i].1)
}

/// Reads and summarises a recording.
pub fn inspect(path: &Path) -> Result<InspectReport, InspectError> {
    let name = path.display().to_string();
    let mut collected = Collected::default();
    let status = readback::for_each_chunk(path, |chunk| collect_chunk(chunk, &mut collected))?;
    let mut warnings: Vec<String> = status
        .problems
        .iter()
        .map(|p| format!("{p}; this is what was readable"))
        .collect();
    // A recording that was closed has a footer; one cut short (a killed writer, a copy that
    // stopped) has not, and may have lost its last moments.
    if warnings.is_empty() && !status.closed {
        warnings.push(
            "the recording has no footer: it was not closed (cut short, or its writer was \
             killed), so its end may be missing; this is what was readable"
                .into(),
        );
    }
    let mut c = collected;
    for s in c.scalars.values_mut() {
        s.sort_by_key(|(t, _)| *t);
    }
    c.regions.sort_by_key(|(t, _)| *t);
    c.robot_regions.sort_by_key(|(t, _)| *t);
    c.events.sort_by_key(|(t, _, _)| *t);
    let errors = c.scalars.get(paths::CP_ERROR).cloned().unwrap_or_default();
    if errors.is_empty() {
        return Err(if status.closed && status.problems.is_empty() {
            InspectError::Empty { path: name }
        } else {
            InspectError::Truncated {
                path: name,
                why: status
                    .problems
                    .first()
                    .cloned()
                    .unwrap_or_else(|| "no footer".into()),
            }
        });
    }
    let empty = Series::new();
    let phase = c.scalars.get(paths::PHASE).unwrap_or(&empty);
    let zx: BTreeMap<i64, f64> = c
        .scalars
        .get(paths::ZMP_X_MEASURED)
        .map(|s| s.iter().copied().collect())
        .unwrap_or_default();
    let zy: BTreeMap<i64, f64> = c
        .scalars
        .get(paths::ZMP_Y_MEASURED)
        .map(|s| s.iter().copied().collect())
        .unwrap_or_default();
    let hull = |r: &Vec<[f64; 2]>| {
        let n = r.len().min(4);
        ConvexPolygon::hull(&r[..n])
    };
    let mut tracking = Tracking::default();
    for &(t, e) in &errors {
        let phase = match latest_at(phase, t).copied().unwrap_or(0.0) {
            2.0 => PhaseKind::SingleSupport,
            1.0 => PhaseKind::DoubleSupport,
            _ => PhaseKind::Standing,
        };
        let region = latest_at(&c.regions, t).map(hull);
        // Without a robot region of its own the scenario planned in the robot's.
        let robot_region = if c.robot_regions.is_empty() {
            region
        } else {
            latest_at(&c.robot_regions, t).map(hull)
        };
        tracking.observe(&TrackingSample {
            t_s: t as f64 * 1e-9,
            phase,
            cp_error_m: e,
            measured_zmp: zx.get(&t).zip(zy.get(&t)).map(|(x, y)| [*x, *y]),
            region: region.as_ref(),
            robot_region: robot_region.as_ref(),
        });
    }
    let secs = |t: i64| t as f64 * 1e-9;
    // Every tick logs the torso, held ones (after an e-stop) too: the run's span.
    let torso = c.scalars.get(paths::TORSO_HEIGHT).unwrap_or(&errors);
    let span = match (torso.first(), torso.last()) {
        (Some(a), Some(b)) => secs(b.0 - a.0),
        _ => 0.0,
    };
    let mut report = InspectReport {
        file: name,
        ticks: torso.len(),
        duration_s: span,
        steps: 0,
        falls: Vec::new(),
        cp_error_rms_m: tracking.cp_error_rms_m(),
        cp_error_max_m: tracking.cp_error_max().0,
        walking_ticks: tracking.walking_ticks() as usize,
        single_support_ticks: tracking.single_support_ticks() as usize,
        region_is_the_robots: c.robot_regions.is_empty(),
        zmp_in_robot_region_share: tracking.zmp_in_robot_region_share(),
        zmp_in_region_share: tracking.zmp_in_region_share(),
        command_changes: 0,
        modifications: Vec::new(),
        step_adjustments: Vec::new(),
        pushes: Vec::new(),
        events: Vec::new(),
        warnings_logged: 0,
        warnings,
    };
    let mut untyped = false;
    for (t, text, record) in c.events {
        let timed = TimedEvent {
            t_s: secs(t),
            text,
            record,
        };
        match &timed.record {
            None => untyped = true,
            Some(EventRecord::Walk { event }) => match event {
                WalkEvent::Landing { step, .. } => report.steps = report.steps.max(*step),
                WalkEvent::StepAdjusted(_) => report.step_adjustments.push(timed.clone()),
                WalkEvent::Manipulation(m) if m.outcome != Outcome::AsCommanded => {
                    report.modifications.push(Modification {
                        t_s: m.t_s,
                        step: m.step,
                        lambda: m.lambda,
                        outcome: m.outcome,
                        commanded: m.commanded,
                        applied: m.applied,
                        text: timed.text.clone(),
                    });
                }
                e if e.is_warning() => report.warnings_logged += 1,
                _ => {}
            },
            Some(EventRecord::CommandChange { .. }) => report.command_changes += 1,
            Some(EventRecord::Fall { t_s, reason }) => report.falls.push((*t_s, reason.clone())),
            Some(EventRecord::Push { .. }) => {
                report.pushes.push(timed.clone());
                report.warnings_logged += 1;
            }
            Some(r) if r.is_warning() => report.warnings_logged += 1,
            Some(_) => {}
        }
        report.events.push(timed);
    }
    if untyped {
        report.warnings.push(
            "some events have no typed record (a recording made by an older capwalk): they are \
             listed, not counted"
                .into(),
        );
    }
    Ok(report)
}

impl InspectReport {
    /// Every event, one per line with its time.
    #[must_use]
    pub fn events_text(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        for e in &self.events {
            let _ = writeln!(s, "{:9.3} s  {}", e.t_s, e.text);
        }
        s
    }

    /// The report for people (cm, mm, %).
    #[must_use]
    pub fn to_text(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(s, "{}", self.file);
        let _ = writeln!(
            s,
            "  {:.2} s, {} ticks ({} walking, {} in single support), {} steps",
            self.duration_s, self.ticks, self.walking_ticks, self.single_support_ticks, self.steps
        );
        match self.falls.as_slice() {
            [] => {
                let _ = writeln!(s, "  no fall");
            }
            falls => {
                for (t, r) in falls {
                    let _ = writeln!(s, "  fell at {t:.2} s: {r}");
                }
            }
        }
        let _ = writeln!(
            s,
            "  CP error RMS {:.1} mm, max {:.1} mm; ZMP in the allowable region {:.1} % of single \
             support",
            1e3 * self.cp_error_rms_m,
            1e3 * self.cp_error_max_m,
            100.0 * self.zmp_in_region_share
        );
        if !self.region_is_the_robots {
            let _ = writeln!(
                s,
                "  ZMP in the robot's allowable region {:.1} % of single support",
                100.0 * self.zmp_in_robot_region_share
            );
        }
        let _ = writeln!(
            s,
            "  {} command changes, {} infeasible modifications, {} other warnings",
            self.command_changes,
            self.modifications.len(),
            self.warnings_logged
        );
        for m in &self.modifications {
            let _ = writeln!(s, "    {:.3} s: {}", m.t_s, m.text);
        }
        let _ = writeln!(
            s,
            "  {} pushes, {} step adjustments",
            self.pushes.len(),
            self.step_adjustments.len()
        );
        for e in self.pushes.iter().chain(&self.step_adjustments) {
            let _ = writeln!(s, "    {:.3} s: {}", e.t_s, e.text);
        }
        s
    }
}
