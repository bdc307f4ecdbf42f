//! `capwalk stress`: many randomized, gamepad-like drives ([`RandomDrive`]) on the simulator,
//! headless and unpaced, in parallel threads, and a robustness report: falls (with the seed, the
//! time and the change before it), the distribution of CP error RMS and max, the share of the
//! measured ZMP in the allowable region, support-foot tipping, landing errors, Algorithm 1's
//! outcomes and IK clamps. Drive `i` of a run with `--seed S` has the seed `S + i`, so any drive
//! can be run alone again (`--drives 1 --seed S+i`) and saved as a recording and a scenario file
//! (`--save-failures DIR`).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::mpsc;

use serde::Serialize;

use super::backends::BackendChoice;
use super::live::{LiveOptions, run_live};
use super::metrics::SOLE_LIFTED_M;
use super::summary::{OutcomeCounts, RunError, RunSummary, TippingKinds, ZmpMisses};
use crate::backend::sim::SimParams;
use crate::config::Config;
use crate::controller::RunChoices;
use crate::input::random_drive::{DriveParams, DriveRange, RandomDrive};
use crate::viz::Sinks;

/// How a stress run is made.
#[derive(Debug, Clone)]
pub struct StressOptions {
    /// Number of drives.
    pub drives: u32,
    /// Seed of the first drive; drive `i` has `seed + i`.
    pub seed: u64,
    pub params: DriveParams,
    /// Drives run at once (threads).
    pub jobs: usize,
    /// Reference, stabilizer, region, first swing.
    pub setup: RunChoices,
    pub sim: SimParams,
    /// Run every drive that fell, failed or missed a per-drive target ([`DriveReport::missed`])
    /// again with a recording, and save it and its scenario file here.
    pub save_failures: Option<PathBuf>,
}

/// How one drive ended.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DriveEnd {
    /// Ran its whole duration.
    #[default]
    Finished,
    /// Fell.
    Fell {
        t_s: f64,
        reason: String,
        /// The last change of the command or the walk before the fall (time, what).
        last_change: Option<(f64, String)>,
    },
    /// The run failed (the simulator refused or blew up): why.
    Error(String),
}

/// A drive's largest CP error is put down to a push given at most this long before it, s: a push
/// moves the CP at once (by Tc·J/M) and the error peaks by the next landing or two.
pub const PUSH_WINDOW_S: f64 = 1.0;

/// A push some time before a drive's largest CP error (or its first tipping).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PushBefore {
    /// How long before the largest CP error it came, s.
    pub s_before: f64,
    /// Its size, N·s.
    pub impulse_ns: f64,
}

/// One drive's figures.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct DriveReport {
    pub seed: u64,
    pub end: DriveEnd,
    pub duration_s: f64,
    pub steps: u32,
    pub cp_error_rms_m: f64,
    pub cp_error_max_m: f64,
    /// When it was largest, s.
    pub cp_error_max_t_s: f64,
    /// The push that came within [`PUSH_WINDOW_S`] before the largest CP error, if one did.
    pub push_before_cp_max: Option<PushBefore>,
    /// Share of single-support ticks with the measured ZMP in the allowable region.
    pub zmp_in_region_share: f64,
    /// The same over the single-support ticks with the swing foot unloaded (on one foot).
    pub zmp_on_one_foot_share: f64,
    /// Support-foot FSR at 0 in single support, but for touchdowns (the CoP at the FSR lines).
    pub support_unloaded_ticks: u32,
    /// Single-support ticks, but for touchdowns and lift-offs, with the support sole tipped (a
    /// corner more than [`SOLE_LIFTED_M`] off the ground, simulator truth), the first of them, s,
    /// and the highest corner over those ticks, m.
    pub support_lifted_ticks: u32,
    pub first_lifted_s: Option<f64>,
    /// The push that came within [`PUSH_WINDOW_S`] before the sole first tipped, if one did.
    pub push_before_first_lift: Option<PushBefore>,
    pub support_lift_max_m: f64,
    /// When the support foot first tipped, s.
    pub first_tipping_s: Option<f64>,
    /// The tipping ticks by what lifted.
    pub tipping_kinds: TippingKinds,
    /// The single-support ticks with the ZMP outside the robot's region, by why.
    pub zmp_misses: ZmpMisses,
    /// Worst landing error, m.
    pub landing_error_max_m: f64,
    pub outcomes: OutcomeCounts,
    pub ik_clamps: u32,
    /// Steps whose landing the step adjustment moved (or retimed).
    pub adjusted_steps: u32,
    pub zmp_clips: u32,
    pub torso_tilt_max_rad: f64,
    pub command_changes: u32,
}

impl DriveReport {
    fn new(seed: u64, end: DriveEnd, s: &RunSummary, drive: &RandomDrive) -> Self {
        let push_before = |t: f64| {
            drive
                .last_push_before(t)
                .filter(|&(at, _)| t - at <= PUSH_WINDOW_S)
                .map(|(at, p)| PushBefore {
                    s_before: t - at,
                    impulse_ns: p[0].hypot(p[1]),
                })
        };
        let push_before_cp_max = push_before(s.cp_error_max_t_s);
        let push_before_first_lift = s.first_lifted_s.and_then(push_before);
        Self {
            seed,
            end,
            duration_s: s.duration_s,
            steps: s.steps,
            cp_error_rms_m: s.cp_error_rms_m,
            cp_error_max_m: s.cp_error_max_m,
            cp_error_max_t_s: s.cp_error_max_t_s,
            push_before_cp_max,
            zmp_in_region_share: s.zmp_in_region_share,
            zmp_on_one_foot_share: s.zmp_in_robot_region_on_one_foot_share,
            support_unloaded_ticks: s.support_unloaded_ticks,
            support_lifted_ticks: s.support_lifted_ticks.unwrap_or(0),
            first_lifted_s: s.first_lifted_s,
            push_before_first_lift,
            support_lift_max_m: s.support_lift_max_m.unwrap_or(0.0),
            first_tipping_s: s.tipping.first().map(|e| e.t_s),
            tipping_kinds: s.tipping_kinds,
            zmp_misses: s.zmp_misses,
            landing_error_max_m: s.landings.iter().map(|l| l.error_m).fold(0.0, f64::max),
            outcomes: s.outcomes,
            ik_clamps: s.ik_clamps,
            adjusted_steps: s.adjusted_steps,
            zmp_clips: s.zmp_clips,
            torso_tilt_max_rad: s.torso_tilt_max_rad,
            command_changes: s.command_changes,
        }
    }

    /// Whether the drive fell or failed.
    #[must_use]
    pub fn failed(&self) -> bool {
        self.end != DriveEnd::Finished
    }

    /// The per-drive targets ([`TARGETS`]) this drive missed, for people; empty if it met them.
    #[must_use]
    pub fn missed(&self) -> Vec<String> {
        let mut missed = Vec::new();
        match &self.end {
            DriveEnd::Finished => {}
            DriveEnd::Fell { t_s, .. } => missed.push(format!("fell at {t_s:.2} s")),
            DriveEnd::Error(e) => missed.push(format!("failed: {e}")),
        }
        if self.cp_error_max_m > TARGETS.cp_error_max_m {
            let after = self.push_before_cp_max.map_or(String::new(), |p| {
                format!(", {:.2} s after a push", p.s_before)
            });
            missed.push(format!(
                "CP error max {:.1} mm at {:.2} s{after}",
                1e3 * self.cp_error_max_m,
                self.cp_error_max_t_s
            ));
        }
        if self.support_lifted_ticks > 0 {
            let after = self.push_before_first_lift.map_or(String::new(), |p| {
                format!(", {:.2} s after a push", p.s_before)
            });
            missed.push(format!(
                "sole tipped in {} ticks ({:.1} mm up) from {:.2} s{after}",
                self.support_lifted_ticks,
                1e3 * self.support_lift_max_m,
                self.first_lifted_s.unwrap_or(0.0)
            ));
        }
        missed
    }
}

/// What a stress run must show (issue 11): no fall, CP error RMS median and each drive's CP
/// error max, the median share of single support with the measured ZMP in the region, and no
/// support-foot tipping outside touchdowns.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Targets {
    pub cp_error_rms_median_m: f64,
    pub cp_error_max_m: f64,
    pub zmp_in_region_median: f64,
}

/// The targets of `capwalk stress` (docs/stress.md).
pub const TARGETS: Targets = Targets {
    cp_error_rms_median_m: 0.010,
    cp_error_max_m: 0.040,
    zmp_in_region_median: 0.95,
};

/// Median, 90th percentile and largest of one figure over the drives, and which drive had the
/// largest (smallest, for shares).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Spread {
    pub median: f64,
    pub p90: f64,
    /// The worst value (largest, or smallest for [`Spread::of_share`]).
    pub worst: f64,
    pub worst_seed: u64,
}

impl Spread {
    /// Of a figure where larger is worse.
    fn of(values: &[(u64, f64)]) -> Self {
        Self::with(values, false)
    }

    /// Of a share where smaller is worse (p90 is then the 10th percentile).
    fn of_share(values: &[(u64, f64)]) -> Self {
        Self::with(values, true)
    }

    fn with(values: &[(u64, f64)], smaller_is_worse: bool) -> Self {
        if values.is_empty() {
            return Self::default();
        }
        let mut v: Vec<(u64, f64)> = values.to_vec();
        v.sort_by(|a, b| a.1.total_cmp(&b.1));
        if smaller_is_worse {
            v.reverse();
        }
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        let worst = at(1.0);
        Self {
            median: at(0.5).1,
            p90: at(0.9).1,
            worst: worst.1,
            worst_seed: worst.0,
        }
    }
}

/// What a stress run found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StressReport {
    /// Drives asked for.
    pub drives: u32,
    /// Drives that ran to their end (a fall or an error counts; interrupted ones do not).
    pub completed: u32,
    pub interrupted: bool,
    pub first_seed: u64,
    pub drive_duration_s: f64,
    pub reference: String,
    pub stabilizer: String,
    /// Which commands the drives drew (`teleop` or `limits`).
    pub commands: DriveRange,
    /// The pushes' size range, N·s ([`DriveParams::push_impulse_ns`]).
    pub push_impulse_ns: [f64; 2],
    pub falls: u32,
    pub errors: u32,
    pub cp_error_rms_m: Spread,
    pub cp_error_max_m: Spread,
    /// Drives whose CP error max is over the target, and how many of them had it within
    /// [`PUSH_WINDOW_S`] after a push.
    pub cp_max_over_drives: u32,
    pub cp_max_over_after_push: u32,
    pub zmp_in_region_share: Spread,
    /// The same over the ticks with the swing foot unloaded (not a target: docs/decisions.md).
    pub zmp_on_one_foot_share: Spread,
    /// Drives with a support-foot FSR at 0 outside touchdowns, and those ticks in all (the CoP at
    /// the FSR lines: not the tipping target).
    pub tipping_drives: u32,
    pub tipping_ticks: u32,
    /// Drives in which the support sole tipped (a corner more than [`SOLE_LIFTED_M`] off the
    /// ground outside touchdowns and lift-offs), those ticks in all, and each drive's highest
    /// corner (the target: none tips).
    pub lifted_drives: u32,
    /// Of those, the drives whose sole first tipped within [`PUSH_WINDOW_S`] after a push.
    pub lifted_after_push: u32,
    pub lifted_ticks: u32,
    pub sole_lift_max_m: Spread,
    /// Those ticks by what lifted, over all drives.
    pub tipping_kinds: TippingKinds,
    /// The single-support ticks with the ZMP outside the robot's region, by why, over all drives.
    pub zmp_misses: ZmpMisses,
    pub landing_error_max_m: Spread,
    pub torso_tilt_max_rad: Spread,
    pub outcomes: OutcomeCounts,
    pub ik_clamps: u32,
    pub ik_clamp_drives: u32,
    /// Steps the step adjustment moved or retimed, and in how many drives.
    pub adjusted_steps: u32,
    pub adjusted_drives: u32,
    pub zmp_clips: u32,
    /// Simulated seconds per wall-clock second, all drives together.
    pub real_time_factor: f64,
    /// Whether the run met [`TARGETS`]: every one of them.
    pub targets_met: bool,
    /// Drives that missed a per-drive target (fell, CP max, tipping), by seed.
    pub missed: Vec<(u64, Vec<String>)>,
    /// Every drive, by seed.
    pub per_drive: Vec<DriveReport>,
    /// Where the failing drives were saved (`--save-failures`).
    pub saved: Vec<String>,
}

/// Runs one drive headless, as fast as it goes. `save` records it.
fn run_drive(
    config: &Config,
    options: &StressOptions,
    seed: u64,
    save: Option<PathBuf>,
    stop: &AtomicBool,
) -> Option<(DriveReport, RandomDrive)> {
    let live = LiveOptions {
        backend: BackendChoice::Sim(options.sim),
        use_truth: false,
        setup: options.setup,
        sinks: Sinks {
            save,
            ..Sinks::default()
        },
        paced: false,
        max_duration_s: Some(options.params.duration_s + 1.0),
        status: false,
    };
    let mut drive = RandomDrive::new(&config.input(), options.params, seed);
    let name = format!("drive-{seed}");
    let result = run_live(config, &live, &name, &mut drive, stop);
    let report = match result {
        Ok(l) if l.ended == super::summary::RunEnd::Interrupted => return None,
        Ok(l) => {
            let end = match &l.run.fall {
                Some((t, reason)) => DriveEnd::Fell {
                    t_s: *t,
                    reason: reason.clone(),
                    last_change: drive.last_change_before(*t),
                },
                None => DriveEnd::Finished,
            };
            DriveReport::new(seed, end, &l.run, &drive)
        }
        Err(e) => DriveReport {
            seed,
            end: DriveEnd::Error(e.to_string()),
            ..DriveReport::default()
        },
    };
    Some((report, drive))
}

/// Runs the drives (up to `options.jobs` at once), calling `progress(done, total, falls)` as each
/// ends. `stop` (Ctrl-C) ends the run early: the drives in progress are dropped and the report
/// covers those that finished.
///
/// # Errors
/// If `--save-failures`' folder cannot be written.
pub fn stress(
    config: &Config,
    options: &StressOptions,
    stop: &AtomicBool,
    mut progress: impl FnMut(u32, u32, u32),
) -> Result<StressReport, RunError> {
    let next = AtomicU32::new(0);
    let (tx, rx) = mpsc::channel::<DriveReport>();
    let wall = std::time::Instant::now();
    let mut per_drive = Vec::with_capacity(options.drives as usize);
    std::thread::scope(|scope| {
        for _ in 0..options.jobs.max(1) {
            let tx = tx.clone();
            let next = &next;
            scope.spawn(move || {
                loop {
                    if stop.load(Ordering::SeqCst) {
                        return;
                    }
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    if i >= options.drives {
                        return;
                    }
                    let seed = options.seed.wrapping_add(u64::from(i));
                    match run_drive(config, options, seed, None, stop) {
                        Some((report, _)) => {
                            if tx.send(report).is_err() {
                                return;
                            }
                        }
                        None => return,
                    }
                }
            });
        }
        drop(tx);
        let mut falls = 0;
        for report in rx {
            falls += u32::from(report.failed());
            per_drive.push(report);
            progress(per_drive.len() as u32, options.drives, falls);
        }
    });
    let wall_s = wall.elapsed().as_secs_f64();
    per_drive.sort_by_key(|d| d.seed);
    let mut saved = Vec::new();
    if let Some(dir) = &options.save_failures {
        for d in per_drive.iter().filter(|d| !d.missed().is_empty()) {
            if stop.load(Ordering::SeqCst) {
                break;
            }
            saved.extend(save_failure(config, options, dir, d.seed, stop)?);
        }
    }
    Ok(report(
        options,
        per_drive,
        stop.load(Ordering::SeqCst),
        wall_s,
        saved,
    ))
}

/// Runs drive `seed` again with a recording; writes `drive-SEED.rrd` and `drive-SEED.toml` (the
/// scenario that replays it) into `dir`. Returns the paths written.
fn save_failure(
    config: &Config,
    options: &StressOptions,
    dir: &Path,
    seed: u64,
    stop: &AtomicBool,
) -> Result<Vec<String>, RunError> {
    std::fs::create_dir_all(dir).map_err(|e| crate::viz::VizError::Open {
        path: dir.display().to_string(),
        message: e.to_string(),
    })?;
    let rrd = dir.join(format!("drive-{seed}.rrd"));
    let toml = dir.join(format!("drive-{seed}.toml"));
    let Some((_, drive)) = run_drive(config, options, seed, Some(rrd.clone()), stop) else {
        return Ok(Vec::new());
    };
    std::fs::write(&toml, drive.scenario_toml()).map_err(|e| crate::viz::VizError::Open {
        path: toml.display().to_string(),
        message: e.to_string(),
    })?;
    Ok(vec![rrd.display().to_string(), toml.display().to_string()])
}

fn report(
    options: &StressOptions,
    per_drive: Vec<DriveReport>,
    interrupted: bool,
    wall_s: f64,
    saved: Vec<String>,
) -> StressReport {
    let ran: Vec<&DriveReport> = per_drive
        .iter()
        .filter(|d| !matches!(d.end, DriveEnd::Error(_)))
        .collect();
    let figure = |f: fn(&DriveReport) -> f64| -> Vec<(u64, f64)> {
        ran.iter().map(|d| (d.seed, f(d))).collect()
    };
    let mut outcomes = OutcomeCounts::default();
    let mut tipping_kinds = TippingKinds::default();
    let mut zmp_misses = ZmpMisses::default();
    for d in &ran {
        outcomes.merge(&d.outcomes);
        tipping_kinds.merge(&d.tipping_kinds);
        zmp_misses.merge(&d.zmp_misses);
    }
    let simulated: f64 = ran.iter().map(|d| d.duration_s).sum();
    let missed: Vec<(u64, Vec<String>)> = per_drive
        .iter()
        .map(|d| (d.seed, d.missed()))
        .filter(|(_, m)| !m.is_empty())
        .collect();
    let cp_error_rms_m = Spread::of(&figure(|d| d.cp_error_rms_m));
    let over: Vec<&&DriveReport> = ran
        .iter()
        .filter(|d| d.cp_error_max_m > TARGETS.cp_error_max_m)
        .collect();
    let zmp_in_region_share = Spread::of_share(&figure(|d| d.zmp_in_region_share));
    let targets_met = missed.is_empty()
        && !per_drive.is_empty()
        && cp_error_rms_m.median <= TARGETS.cp_error_rms_median_m
        && zmp_in_region_share.median >= TARGETS.zmp_in_region_median;
    StressReport {
        drives: options.drives,
        completed: per_drive.len() as u32,
        interrupted,
        first_seed: options.seed,
        drive_duration_s: options.params.duration_s,
        reference: format!("{:?}", options.setup.reference).to_lowercase(),
        stabilizer: format!("{:?}", options.setup.stabilizer).to_lowercase(),
        commands: options.params.range,
        push_impulse_ns: options.params.push_impulse_ns,
        falls: per_drive
            .iter()
            .filter(|d| matches!(d.end, DriveEnd::Fell { .. }))
            .count() as u32,
        errors: per_drive
            .iter()
            .filter(|d| matches!(d.end, DriveEnd::Error(_)))
            .count() as u32,
        cp_error_rms_m,
        cp_error_max_m: Spread::of(&figure(|d| d.cp_error_max_m)),
        cp_max_over_drives: over.len() as u32,
        cp_max_over_after_push: over
            .iter()
            .filter(|d| d.push_before_cp_max.is_some())
            .count() as u32,
        zmp_in_region_share,
        zmp_on_one_foot_share: Spread::of_share(&figure(|d| d.zmp_on_one_foot_share)),
        tipping_drives: ran.iter().filter(|d| d.support_unloaded_ticks > 0).count() as u32,
        tipping_ticks: ran.iter().map(|d| d.support_unloaded_ticks).sum(),
        lifted_drives: ran.iter().filter(|d| d.support_lifted_ticks > 0).count() as u32,
        lifted_after_push: ran
            .iter()
            .filter(|d| d.push_before_first_lift.is_some())
            .count() as u32,
        lifted_ticks: ran.iter().map(|d| d.support_lifted_ticks).sum(),
        sole_lift_max_m: Spread::of(&figure(|d| d.support_lift_max_m)),
        tipping_kinds,
        zmp_misses,
        landing_error_max_m: Spread::of(&figure(|d| d.landing_error_max_m)),
        torso_tilt_max_rad: Spread::of(&figure(|d| d.torso_tilt_max_rad)),
        outcomes,
        ik_clamps: ran.iter().map(|d| d.ik_clamps).sum(),
        ik_clamp_drives: ran.iter().filter(|d| d.ik_clamps > 0).count() as u32,
        adjusted_steps: ran.iter().map(|d| d.adjusted_steps).sum(),
        adjusted_drives: ran.iter().filter(|d| d.adjusted_steps > 0).count() as u32,
        zmp_clips: ran.iter().map(|d| d.zmp_clips).sum(),
        real_time_factor: simulated / wall_s.max(1e-9),
        targets_met,
        missed,
        per_drive,
        saved,
    }
}

impl StressReport {
    /// The report for people (mm, %, degrees), at most 80 columns wide.
    #[must_use]
    pub fn to_text(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let last = self.first_seed + u64::from(self.drives.max(1)) - 1;
        let _ = writeln!(
            s,
            "capwalk stress: {} of {} drives of {:.0} s (seeds {}–{}){}",
            self.completed,
            self.drives,
            self.drive_duration_s,
            self.first_seed,
            last,
            if self.interrupted {
                ", interrupted"
            } else {
                ""
            }
        );
        let _ = writeln!(
            s,
            "  reference {}, stabilizer {}, {} commands; {:.1}× real time in all",
            self.reference,
            self.stabilizer,
            self.commands.name(),
            self.real_time_factor
        );
        let _ = writeln!(
            s,
            "  pushes of {:.2}–{:.2} N·s",
            self.push_impulse_ns[0], self.push_impulse_ns[1]
        );
        let _ = writeln!(
            s,
            "  falls: {}{}",
            self.falls,
            if self.errors > 0 {
                format!(", runs that failed: {}", self.errors)
            } else {
                String::new()
            }
        );
        let mm = |x: &Spread| {
            format!(
                "median {:.1}, p90 {:.1}, max {:.1} mm (seed {})",
                1e3 * x.median,
                1e3 * x.p90,
                1e3 * x.worst,
                x.worst_seed
            )
        };
        let _ = writeln!(s, "  CP error RMS  {}", mm(&self.cp_error_rms_m));
        let _ = writeln!(s, "  CP error max  {}", mm(&self.cp_error_max_m));
        let _ = writeln!(
            s,
            "    over {:.0} mm in {} drives, {} of them within {:.0} s after a push",
            1e3 * TARGETS.cp_error_max_m,
            self.cp_max_over_drives,
            self.cp_max_over_after_push,
            PUSH_WINDOW_S
        );
        let z = &self.zmp_in_region_share;
        let _ = writeln!(
            s,
            "  ZMP in the region (single support): median {:.1} %, p10 {:.1} %,\n    min {:.1} % \
             (seed {})",
            100.0 * z.median,
            100.0 * z.p90,
            100.0 * z.worst,
            z.worst_seed
        );
        let _ = writeln!(
            s,
            "    on one foot (the swing foot unloaded; not the target): median {:.1} %",
            100.0 * self.zmp_on_one_foot_share.median
        );
        let l = &self.sole_lift_max_m;
        let _ = writeln!(
            s,
            "  support sole tipped (a corner over {:.0} mm up): {} ticks in {} drives,\n    {} of \
             them first within {:.0} s after a push; the highest corner per drive:\n    median \
             {:.2} mm, p90 {:.2} mm, max {:.1} mm (seed {})",
            1e3 * SOLE_LIFTED_M,
            self.lifted_ticks,
            self.lifted_drives,
            self.lifted_after_push,
            PUSH_WINDOW_S,
            1e3 * l.median,
            1e3 * l.p90,
            1e3 * l.worst,
            l.worst_seed
        );
        let _ = writeln!(
            s,
            "  support FSR at 0 (the CoP at the FSR lines): {} ticks in {} drives",
            self.tipping_ticks, self.tipping_drives
        );
        let k = &self.tipping_kinds;
        let _ = writeln!(
            s,
            "    onto the inner edge {}, outer edge {}, heel {}, toe {};\n    one corner {}, \
             other {}; {} in the swing foot's descent",
            k.onto_inner_edge,
            k.onto_outer_edge,
            k.onto_heel,
            k.onto_toe,
            k.one_corner,
            k.other,
            k.second_half
        );
        let z = &self.zmp_misses;
        let _ = writeln!(
            s,
            "  ZMP outside the region: {} ticks, {} with the swing foot loaded,\n    {} with no \
             ZMP; the others beyond the heel {}, toe {},\n    inner edge {}, outer edge {}",
            z.ticks,
            z.swing_loaded,
            z.no_zmp,
            z.beyond_heel,
            z.beyond_toe,
            z.beyond_inner,
            z.beyond_outer
        );
        let _ = writeln!(
            s,
            "  worst landing error per drive {}",
            mm(&self.landing_error_max_m)
        );
        let t = &self.torso_tilt_max_rad;
        let _ = writeln!(
            s,
            "  torso tilt max per drive: median {:.1}°, max {:.1}° (seed {})",
            t.median.to_degrees(),
            t.worst.to_degrees(),
            t.worst_seed
        );
        let o = &self.outcomes;
        let _ = writeln!(
            s,
            "  Algorithm 1: {} as commanded, {} modified, {} kept previous,\n    {} previous \
             applied (nothing feasible), {} without solution, {} capture plans",
            o.as_commanded,
            o.modified,
            o.kept_previous,
            o.previous_outside_region,
            o.no_solution,
            o.recovering
        );
        let _ = writeln!(
            s,
            "  IK clamps: {} in {} drives; desired ZMP clipped {} times",
            self.ik_clamps, self.ik_clamp_drives, self.zmp_clips
        );
        let _ = writeln!(
            s,
            "  step adjustment: {} steps moved or retimed in {} drives",
            self.adjusted_steps, self.adjusted_drives
        );
        let t = &TARGETS;
        let _ = writeln!(
            s,
            "  targets (no fall, CP RMS median ≤ {:.0} mm, each drive's CP max ≤ {:.0} mm,\n    \
             ZMP in the region median ≥ {:.0} %, no tipping): {}",
            1e3 * t.cp_error_rms_median_m,
            1e3 * t.cp_error_max_m,
            100.0 * t.zmp_in_region_median,
            if self.targets_met { "met" } else { "missed" }
        );
        // One missed target per line, to stay within 80 columns.
        for (seed, missed) in &self.missed {
            let _ = writeln!(s, "    seed {seed}: {}", missed.join(",\n      "));
        }
        for d in self.per_drive.iter().filter(|d| d.failed()) {
            match &d.end {
                DriveEnd::Fell {
                    t_s,
                    reason,
                    last_change,
                } => {
                    let _ = writeln!(s, "  seed {}: fell at {t_s:.2} s: {reason}", d.seed);
                    if let Some((t, what)) = last_change {
                        let _ = writeln!(s, "    after the change at {t:.2} s: {what}");
                    }
                }
                DriveEnd::Error(e) => {
                    let _ = writeln!(s, "  seed {}: the run failed: {e}", d.seed);
                }
                DriveEnd::Finished => {}
            }
        }
        for p in &self.saved {
            let _ = writeln!(s, "  saved {p}");
        }
        if !self.missed.is_empty() && self.saved.is_empty() {
            // The kind of drive is part of what a seed replays (80 columns: on two lines).
            let commands = match self.commands {
                DriveRange::Teleop => String::new(),
                other => format!(" --commands {}\n   ", other.name()),
            };
            let _ = writeln!(
                s,
                "  (run one alone: capwalk stress --drives 1 --seed SEED{commands} \
                 --save-failures DIR)"
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn drive(seed: u64, cp_max_m: f64, tipping: u32) -> DriveReport {
        DriveReport {
            seed,
            end: DriveEnd::Finished,
            duration_s: 30.0,
            steps: 30,
            cp_error_rms_m: 0.008,
            cp_error_max_m: cp_max_m,
            cp_error_max_t_s: 12.345,
            push_before_cp_max: None,
            zmp_in_region_share: 0.97,
            zmp_on_one_foot_share: 0.99,
            support_unloaded_ticks: 3 * tipping,
            first_tipping_s: (tipping > 0).then_some(3.0),
            support_lifted_ticks: tipping,
            first_lifted_s: (tipping > 0).then_some(3.21),
            push_before_first_lift: None,
            support_lift_max_m: if tipping > 0 { 0.0024 } else { 0.0003 },
            tipping_kinds: TippingKinds {
                one_corner: 3 * tipping,
                ..TippingKinds::default()
            },
            zmp_misses: ZmpMisses::default(),
            landing_error_max_m: 0.006,
            outcomes: OutcomeCounts::default(),
            ik_clamps: 0,
            adjusted_steps: 0,
            zmp_clips: 0,
            torso_tilt_max_rad: 0.1,
            command_changes: 20,
        }
    }

    fn options() -> StressOptions {
        let config = Config::default_config().unwrap();
        StressOptions {
            drives: 3,
            seed: 1,
            params: DriveParams::default(),
            jobs: 1,
            setup: RunChoices::from_config(&config),
            sim: SimParams::default(),
            save_failures: None,
        }
    }

    /// The targets are met only when every drive meets its own and the medians theirs; each
    /// drive that misses one is named with what it missed and when, within 80 columns.
    #[test]
    fn the_report_names_each_missed_target_and_fits_80_columns() {
        let good = report(
            &options(),
            vec![drive(1, 0.02, 0), drive(2, 0.03, 0)],
            false,
            1.0,
            vec![],
        );
        assert!(good.targets_met && good.missed.is_empty());
        // FSRs at 0 with the sole flat on the ground (the CoP at the FSR lines) are no tipping.
        let mut at_the_edge = drive(4, 0.02, 0);
        at_the_edge.support_unloaded_ticks = 12;
        assert!(at_the_edge.missed().is_empty());
        let mut fell = drive(3, 0.09, 7);
        fell.push_before_cp_max = Some(PushBefore {
            s_before: 0.42,
            impulse_ns: 0.54,
        });
        fell.push_before_first_lift = Some(PushBefore {
            s_before: 0.3,
            impulse_ns: 0.54,
        });
        fell.end = DriveEnd::Fell {
            t_s: 4.5,
            reason: "torso tilted".into(),
            last_change: Some((4.0, "F -6.0 cm".into())),
        };
        let bad = report(
            &options(),
            vec![drive(1, 0.02, 0), drive(2, 0.045, 0), fell],
            false,
            1.0,
            vec![],
        );
        assert!(!bad.targets_met);
        assert_eq!(bad.falls, 1);
        assert_eq!(bad.missed.len(), 2);
        assert_eq!(bad.missed[0].0, 2);
        assert_eq!(
            bad.missed[0].1,
            vec!["CP error max 45.0 mm at 12.35 s".to_owned()]
        );
        assert_eq!(bad.missed[1].1.len(), 3, "{:?}", bad.missed[1]);
        let text = bad.to_text();
        assert!(text.contains("seed 3: fell at 4.50 s"), "{text}");
        assert!(
            text.contains("CP error max 90.0 mm at 12.35 s, 0.42 s after a push"),
            "{text}"
        );
        assert!(
            text.contains("over 40 mm in 2 drives, 1 of them within 1 s after a push"),
            "{text}"
        );
        assert!(
            text.contains("sole tipped in 7 ticks (2.4 mm up) from 3.21 s, 0.30 s after a push"),
            "{text}"
        );
        assert!(text.contains("--seed SEED --save-failures DIR"), "{text}");
        // A script-like run says so, and its rerun line asks for the same kind of drive.
        let mut o = options();
        o.params.range = DriveRange::Limits;
        let scripted = report(&o, vec![drive(2, 0.045, 0)], false, 1.0, vec![]);
        assert_eq!(scripted.commands, DriveRange::Limits);
        let scripted_text = scripted.to_text();
        assert!(
            scripted_text.contains(", limits commands;"),
            "{scripted_text}"
        );
        assert!(
            scripted_text.contains("--seed SEED --commands limits"),
            "{scripted_text}"
        );
        for line in text.lines().chain(scripted_text.lines()) {
            assert!(
                line.chars().count() <= 80,
                "{} columns: {line}",
                line.chars().count()
            );
        }
    }
}
