//! `capwalk run`: a session driven by an input, paced to real time (200 Hz with the default
//! `control.dt`) or as fast as it goes (`--fast`, scripted runs in tests and CI). The loop measures
//! its own period (jitter, overruns), shows a status line on a terminal, and ends on the input's
//! end, a quit, a fall or a signal (Ctrl-C, SIGTERM), always flushing and closing the recording.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;

use super::session::{End, Session};
use super::status::{Panel, View};
use super::summary::{RunEnd, RunError, RunSummary};
use crate::config::Config;
use crate::controller::RunChoices;
use crate::input::Input;
use crate::viz::{Recorder, RecorderParams, Sinks};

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
        session.notice(h, true);
        // Said now, once: a viewer that could not be reached is the first thing to know. (The
        // keyboard may hold the terminal in raw mode: return to the line's start.)
        eprint!("capwalk: {h}\r\n");
    }
    let dt = session.dt_s();
    let period = Duration::from_secs_f64(dt);
    let max_ticks = options
        .max_duration_s
        .map_or(u64::MAX, |d| (d / dt).ceil() as u64);
    let mut status = options.status.then(|| {
        Panel::new(
            session.backend_name(),
            input.name(),
            input.help(),
            input.resume_key().as_deref(),
        )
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
            session.notice("max duration: stopping walking before the run ends", true);
            winding = Some((RunEnd::MaxDuration, tick + wind_down_ticks));
        }
        tick += 1;
        if winding.is_none() && stop.load(Ordering::SeqCst) {
            if robot {
                session.notice(
                    "interrupted (signal): stopping walking before the run ends",
                    true,
                );
                winding = Some((RunEnd::Interrupted, tick + wind_down_ticks));
            } else {
                session.notice("interrupted (signal): recording closed", true);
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
                session.notice("quit: stopping walking before the run ends", true);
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
                let how = if standing {
                    "standing"
                } else {
                    "holding the posture"
                };
                session.notice(&format!("{why}: {how}; recording closed"), !standing);
                ended = why;
                break;
            }
        }
        if let Some(panel) = &mut status {
            let now = Instant::now();
            panel.observe(session.output(), now);
            for note in session.take_notes() {
                panel.note(&note.topic, &note.text, note.warning, now);
            }
            let recent = &periods[periods.len().saturating_sub(200)..];
            let last = session.output();
            let (asked, walk) = session
                .last_request()
                .map_or((last.desired, false), |r| (r.command, r.walk));
            panel.draw(&View {
                out: last,
                asked: &asked,
                walk,
                estopped: session.estopped(),
                worst_period_s: recent.iter().copied().fold(0.0, f64::max),
                dt_s: dt,
                bus: session.bus_stats(),
            });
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
    let saving = options.sinks.save.clone();
    if let Some(path) = &saving {
        eprint!("capwalk: saving {} …", path.display());
    }
    let start = Instant::now();
    let run = session.finish(finished);
    if let Some(path) = &saving {
        let mb = std::fs::metadata(path).map_or(0.0, |m| m.len() as f64 / 1e6);
        eprintln!(
            " saved ({mb:.1} MB, {:.1} s)",
            start.elapsed().as_secs_f64()
        );
    }
    Ok(LiveSummary {
        run,
        ended,
        loop_us: options.paced.then(|| LoopStats::of(&periods, dt)),
        hints,
        bus,
    })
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
