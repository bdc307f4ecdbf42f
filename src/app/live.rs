//! `capwalk run`: a session driven by an input, paced to real time (200 Hz with the default
//! `control.dt`) or as fast as it goes (`--fast`, scripted runs in tests and CI). The loop measures
//! its own period (jitter, overruns), shows a status line on a terminal, and ends on the input's
//! end, a quit, a fall or a signal (Ctrl-C, SIGTERM), always flushing and closing the recording.

use std::io::Write as _;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;

use super::session::{End, Session};
use super::summary::{RunEnd, RunError, RunSummary};
use crate::config::Config;
use crate::controller::{RunChoices, TickOutput};
use crate::input::Input;
use crate::viz::{Recorder, RecorderParams, Sinks};
use crate::walking::events::{Outcome, WalkEvent};

/// How a live run is made.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// The robot.
    pub backend: super::backends::BackendChoice,
    /// Feed the controller the simulator's true CP and ZMP instead of the estimate.
    pub use_truth: bool,
    pub setup: RunChoices,
    /// Where the recording goes.
    pub sinks: Sinks,
    /// Pace to real time (`false`: as fast as it goes).
    pub paced: bool,
    /// Longest run, s of simulated time (`None`: until the input ends or quits).
    pub max_duration_s: Option<f64>,
    /// Show a status line on stderr.
    pub status: bool,
}

/// The real-time loop's period statistics, µs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct LoopStats {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
    /// Periods longer than 1.5 control periods.
    pub overruns: u32,
    pub ticks: u32,
}

impl LoopStats {
    /// From measured periods, s, against the control period `dt_s`.
    #[must_use]
    pub fn of(periods_s: &[f64], dt_s: f64) -> Self {
        if periods_s.is_empty() {
            return Self::default();
        }
        let mut v = periods_s.to_vec();
        v.sort_by(f64::total_cmp);
        let at = |q: f64| 1e6 * super::summary::quantile(&v, q).unwrap_or(0.0);
        Self {
            p50: at(0.5),
            p99: at(0.99),
            max: at(1.0),
            overruns: periods_s.iter().filter(|&&p| p > 1.5 * dt_s).count() as u32,
            ticks: periods_s.len() as u32,
        }
    }
}

/// What a live run did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LiveSummary {
    pub run: RunSummary,
    /// How it ended.
    pub ended: RunEnd,
    /// Paced runs: the loop period.
    pub loop_us: Option<LoopStats>,
    /// Sinks left out (no viewer) and other hints.
    pub hints: Vec<String>,
    /// The real robot's bus counts at the end.
    pub bus: Option<crate::backend::robot::BusStats>,
}

/// A flag set by Ctrl-C / SIGTERM (installed once per process).
///
/// # Errors
/// If the handler cannot be installed (another one is).
pub fn interrupt_flag() -> Result<Arc<AtomicBool>, ctrlc::Error> {
    static FLAG: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    if let Some(f) = FLAG.get() {
        return Ok(f.clone());
    }
    let flag = Arc::new(AtomicBool::new(false));
    let handler_flag = flag.clone();
    ctrlc::set_handler(move || handler_flag.store(true, Ordering::SeqCst))?;
    Ok(FLAG.get_or_init(|| flag).clone())
}

/// Longest a real robot is given to finish its step and stand before a quit or a signal ends
/// the run, s (a step, the stop double support, and one deferred step in place).
pub const WIND_DOWN_S: f64 = 4.0;

/// The person's input while a real robot winds down: it asks to stand with the command in force
/// (the step in progress is finished, the stop double support brings the COM to rest between the
/// feet), and only the person's e-stop and torque off still count.
struct WindDown<'a>(&'a mut dyn Input);

impl Input for WindDown<'_> {
    fn name(&self) -> &str {
        "stand"
    }

    fn poll(&mut self, ctx: &crate::input::PollContext<'_>) -> crate::input::Intent {
        let person = self.0.poll(ctx);
        let mut intent = crate::input::Intent::request(crate::controller::WalkRequest {
            walk: false,
            command: ctx.last.desired,
        });
        intent.notice = person.notice;
        for a in person.actions {
            if matches!(
                a,
                crate::input::Action::EStop | crate::input::Action::TorqueOff
            ) {
                intent.actions.push(a);
            }
        }
        intent
    }
}

/// Runs a session until it ends. `stop` is polled every tick.
///
/// On the simulator a quit, a signal or the end of `max_duration_s` ends the run at once. On the
/// real robot each of them first stops walking: the loop goes on with a stand request until the robot stands (or [`WIND_DOWN_S`]
/// passes, or the posture is already held), so that no exit leaves it mid-stride; the servos then
/// keep holding the last goal.
pub fn run_live(
    config: &Config,
    options: &LiveOptions,
    name: &str,
    input: &mut dyn Input,
    stop: &AtomicBool,
) -> Result<LiveSummary, RunError> {
    let model = config.model.robot_model()?;
    let (mut recorder, hints) =
        Recorder::open(&options.sinks, name, &model, RecorderParams::default())?;
    if matches!(options.backend, super::backends::BackendChoice::Robot(_)) {
        recorder.enable_wall_time();
    }
    let backend = match super::backends::open(&options.backend, &model, config) {
        Ok(b) => b,
        Err(e) => {
            // Nothing ran: the recording says why and is closed.
            recorder.notice(0.0, &format!("aborted: {e}"), true);
            let _ = recorder.finish();
            return Err(e);
        }
    };
    let mut session = Session::new(
        config,
        &options.setup,
        options.use_truth,
        backend,
        recorder,
        name,
    )?;
    for h in &hints {
        session.recorder().notice(0.0, h, true);
    }
    let dt = session.dt_s();
    let period = Duration::from_secs_f64(dt);
    let max_ticks = options
        .max_duration_s
        .map_or(u64::MAX, |d| (d / dt).ceil() as u64);
    let mut status = options.status.then(|| {
        let mut line = StatusLine::new(input.help());
        // A viewer that could not be reached is the first thing to say.
        line.notice = hints.first().cloned();
        line
    });
    let mut periods = Vec::new();
    let mut next = Instant::now() + period;
    let mut last_start: Option<Instant> = None;
    let mut ended = RunEnd::MaxDuration;
    let mut tick = 0u64;
    let robot = matches!(options.backend, super::backends::BackendChoice::Robot(_));
    // Why the run ends and by which tick, once a real robot is winding down.
    let mut winding: Option<(RunEnd, u64)> = None;
    let wind_down_ticks = (WIND_DOWN_S / dt).ceil() as u64;
    loop {
        if tick >= max_ticks && winding.is_none() {
            if !robot {
                break;
            }
            // The time is up, but a real robot is not left mid-stride.
            let t = session.output().t_s;
            session.recorder().notice(
                t,
                "max duration: stopping walking before the run ends",
                true,
            );
            winding = Some((RunEnd::MaxDuration, tick + wind_down_ticks));
        }
        tick += 1;
        if winding.is_none() && stop.load(Ordering::SeqCst) {
            let t = session.output().t_s;
            if robot {
                session.recorder().notice(
                    t,
                    "interrupted (signal): stopping walking before the run ends",
                    true,
                );
                winding = Some((RunEnd::Interrupted, tick + wind_down_ticks));
            } else {
                session
                    .recorder()
                    .notice(t, "interrupted (signal): recording closed", true);
                ended = RunEnd::Interrupted;
                break;
            }
        }
        let start = Instant::now();
        let measured = last_start.map(|l| (start - l).as_secs_f64());
        last_start = Some(start);
        if options.paced
            && let Some(p) = measured
        {
            periods.push(p);
        }
        let period_seen = if options.paced { measured } else { None };
        let result = match winding {
            Some(_) => session.tick(&mut WindDown(&mut *input), period_seen),
            None => session.tick(input, period_seen),
        };
        match result {
            Ok(None) => {}
            Ok(Some(End::Quit)) if robot && winding.is_none() => {
                let t = session.output().t_s;
                session
                    .recorder()
                    .notice(t, "quit: stopping walking before the run ends", true);
                winding = Some((RunEnd::Quit, tick + wind_down_ticks));
            }
            Ok(Some(end)) => {
                ended = match end {
                    End::Finished => RunEnd::Finished,
                    End::Fell(_) => RunEnd::Fell,
                    End::Quit => RunEnd::Quit,
                };
                break;
            }
            Err(e) => {
                drop(status.take());
                session.abort(&e);
                return Err(e);
            }
        }
        if let Some((why, by)) = winding {
            let standing = session.output().phase == crate::walking::walker::PhaseKind::Standing;
            if standing || session.estopped() || tick >= by {
                let t = session.output().t_s;
                let how = if standing {
                    "standing"
                } else {
                    "holding the posture"
                };
                session
                    .recorder()
                    .notice(t, &format!("{why}: {how}; recording closed"), !standing);
                ended = why;
                break;
            }
        }
        if let Some(s) = &mut status {
            let bus = session.bus_stats();
            s.show(
                session.output(),
                session.estopped(),
                &periods,
                dt,
                bus,
                session.last_notice(),
            );
        }
        if options.paced {
            let now = Instant::now();
            if now < next {
                std::thread::sleep(next - now);
                next += period;
            } else {
                // Behind: start again from now rather than rushing to catch up.
                next = now + period;
            }
        }
    }
    drop(status);
    let finished = ended == RunEnd::Finished;
    let bus = session.bus_stats();
    Ok(LiveSummary {
        run: session.finish(finished),
        ended,
        loop_us: options.paced.then(|| LoopStats::of(&periods, dt)),
        hints,
        bus,
    })
}

/// One line on stderr, redrawn at 10 Hz: the command in force, what the controller did with it,
/// the phase, the loop period, and the keys.
pub struct StatusLine {
    help: String,
    last_draw: Option<Instant>,
    last_decision: String,
    notice: Option<String>,
}

impl StatusLine {
    fn new(help: String) -> Self {
        Self {
            help,
            last_draw: None,
            last_decision: "as commanded".into(),
            notice: None,
        }
    }

    fn show(
        &mut self,
        out: &TickOutput,
        estopped: bool,
        periods: &[f64],
        dt: f64,
        bus: Option<crate::backend::robot::BusStats>,
        backend_notice: Option<&str>,
    ) {
        for e in out.events.iter() {
            match e {
                WalkEvent::Manipulation(m) => {
                    self.last_decision = match m.outcome {
                        Outcome::AsCommanded => "as commanded".into(),
                        Outcome::Modified => format!("modified (λ {:.2})", m.lambda),
                        Outcome::KeptPrevious => "infeasible: previous kept".into(),
                        Outcome::PreviousOutsideRegion => "infeasible: outside region".into(),
                        Outcome::NoSolution => "no solution".into(),
                        Outcome::Recovering => "recovering: the landing follows the CP".into(),
                    };
                }
                e if e.is_warning() => self.notice = Some(e.to_string()),
                _ => {}
            }
        }
        if self
            .last_draw
            .is_some_and(|t| t.elapsed() < Duration::from_millis(100))
        {
            return;
        }
        self.last_draw = Some(Instant::now());
        let a = &out.applied;
        let recent = &periods[periods.len().saturating_sub(200)..];
        let worst = recent.iter().copied().fold(0.0, f64::max);
        let state = if estopped {
            "E-STOP".to_owned()
        } else {
            format!("{} step {}", out.phase.name(), out.step)
        };
        let bus = bus.map_or(String::new(), |b| {
            format!(
                "bus {:.1} ms, {} timeouts, {} checksum, {} error bits, {} lost | ",
                1e-3 * b.tick_us,
                b.timeouts,
                b.checksum_errors,
                b.error_reports,
                b.lost
            )
        });
        let notice = backend_notice.or(self.notice.as_deref());
        let line = format!(
            "{state} | F {:+.1} cm  S {:.1}/{:.1} cm  θ {:+.0}°  T {:.2} s | {} | loop max {:.1} ms \
             (ΔT {:.0} ms) | {bus}{}",
            100.0 * a.placement.forward[0],
            100.0 * a.placement.side[0],
            100.0 * a.placement.side[1],
            a.placement.turn[0].to_degrees(),
            a.timing.single_support[0],
            self.last_decision,
            1e3 * worst,
            1e3 * dt,
            notice.unwrap_or(&self.help),
        );
        // A pseudo-terminal may report no size at all.
        let width = crossterm::terminal::size()
            .ok()
            .map(|(w, _)| usize::from(w))
            .filter(|&w| w >= 40)
            .unwrap_or(200);
        let line: String = line.chars().take(width.saturating_sub(1)).collect();
        let mut err = std::io::stderr();
        // The status line is best effort: a closed stderr does not stop the robot.
        let _ = write!(err, "\r\x1b[2K{line}");
        let _ = err.flush();
    }
}

impl Drop for StatusLine {
    fn drop(&mut self) {
        let _ = write!(std::io::stderr(), "\r\n");
    }
}

/// `recordings/<UTC date-time>-<name>.rrd`, the default recording of a live run.
#[must_use]
pub fn default_recording_path(name: &str) -> std::path::PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    let safe: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    std::path::PathBuf::from(format!(
        "recordings/{y:04}-{m:02}-{d:02}T{:02}{:02}{:02}-{safe}.rrd",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    ))
}

/// Days since 1970-01-01 → (year, month, day), proleptic Gregorian (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_from_days() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(20_434), (2025, 12, 12));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
    }

    #[test]
    fn loop_stats_count_overruns() {
        let s = LoopStats::of(&[0.005, 0.005, 0.009, 0.005], 0.005);
        assert_eq!(s.overruns, 1);
        assert!((s.p50 - 5000.0).abs() < 1e-9);
        assert!((s.max - 9000.0).abs() < 1e-9);
    }
}
