//! Randomized, seedable, gamepad-like drives: what a person with a joystick does in their first
//! minutes, as an [`Input`]. `capwalk stress` runs many of them; tests run a few.
//!
//! Every `change_every` (uniform, s) the drive changes in one of these ways, at once (a stick
//! flicked, not a rate-limited ramp, so it is harder than the gamepad's own rate limits):
//! - a new stick position: forward step, side step and turn drawn within the teleop maxima
//!   (`teleop.max_forward`, `max_side_step`, `max_turn`), with their extremes drawn more often;
//! - a full reversal (±F_max → ∓F_max) or a jump to full forward or backward;
//! - the sticks let go (stepping in place), the walk going on;
//! - a new single-support duration within `[limits]` (the shoulder buttons, all at once);
//! - stand, or walk again (the start/stop button).
//!
//! With [`DriveRange::Limits`] (`capwalk stress --commands limits`) the drive is a script's
//! rather than a gamepad's: every field of the command (both legs' single and double supports,
//! forward steps, lateral distances and turns) is drawn anywhere in `[limits]`, at one of its ends
//! a third of the time, each leg its own value half of the time.
//!
//! Most changes are held back until the middle of a single support (a share `mid_ss_share`, at a
//! drawn fraction of it), since that is where a changed command hurts most (method.md §3.4: the step in
//! progress is re-planned). Pushes of a drawn size and direction come at drawn times.
//!
//! Everything the drive did is kept as a [`Scenario`] with time triggers
//! ([`RandomDrive::scenario_toml`]), so a drive can be replayed with `capwalk run --scenario`;
//! the same seed gives the same drive.

use std::fmt::Write as _;

use super::InputConfig;
use super::{Action, Input, Intent, PollContext, Teleop};
use crate::controller::{TickOutput, WalkRequest};
use crate::rng::XorShift64;
use crate::walking::command::Command;
use crate::walking::walker::PhaseKind;

/// Which commands a drive draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DriveRange {
    /// A gamepad's: forward step, side step and turn within the teleop maxima, T_lss = T_rss,
    /// the double supports the initial command's.
    #[default]
    Teleop,
    /// A script's: every field of the command anywhere in `[limits]`.
    Limits,
}

impl DriveRange {
    /// The name the CLI and the report use.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            DriveRange::Teleop => "teleop",
            DriveRange::Limits => "limits",
        }
    }
}

/// The size of the drives' pushes, N·s: about half the smallest limit of the README's push table
/// (the largest push survived while stepping in place, `scripts/push-table.sh`), as issue 11 asks
/// ("pushes of about half the README's limits"): half of 0.8 N·s towards the swing foot on the
/// realistic simulator when it was set, 44 % of the 0.9 N·s after the kinematic tilt correction,
/// 40 % of the 1.0 N·s since the step adjustment counts on what the sole holds flat (2026-12-22). Until 2026-12-22 it was 0.2–0.6 N·s, half the smallest limit of the ideal
/// simulator's table (1.2 N·s); `capwalk stress --push-impulse 0.2,0.6` still draws those
/// (docs/stress.md "Push sizes").
pub const DEFAULT_PUSH_IMPULSE_NS: [f64; 2] = [0.2, 0.4];

/// What a randomized drive may do. SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveParams {
    /// Length of a drive, s of simulated time.
    pub duration_s: f64,
    /// Time between changes, uniform in `[min, max]`, s.
    pub change_every_s: [f64; 2],
    /// Share of changes held back to the middle of a single support.
    pub mid_ss_share: f64,
    /// Pushes per drive, uniform in `[min, max]`.
    pub pushes: [u32; 2],
    /// Size of a push (horizontal impulse on the torso, any direction), uniform in `[min, max]`,
    /// N·s.
    pub push_impulse_ns: [f64; 2],
    /// Which commands it draws.
    pub range: DriveRange,
}

impl Default for DriveParams {
    /// 30 s drives, a change every 0.3–3 s, 80 % of them in the middle of a single support,
    /// 0–3 pushes of [`DEFAULT_PUSH_IMPULSE_NS`].
    fn default() -> Self {
        Self {
            duration_s: 30.0,
            change_every_s: [0.3, 3.0],
            mid_ss_share: 0.8,
            pushes: [0, 3],
            push_impulse_ns: DEFAULT_PUSH_IMPULSE_NS,
            range: DriveRange::Teleop,
        }
    }
}

impl DriveParams {
    /// A readable reason when the parameters make no drive.
    pub fn validate(&self) -> Result<(), String> {
        let [lo, hi] = self.change_every_s;
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return Err(format!(
                "the drive's duration must be a positive number of seconds, is {}",
                self.duration_s
            ));
        }
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi) {
            return Err(format!(
                "the time between changes must be 0 < min ≤ max, is [{lo}, {hi}]"
            ));
        }
        let [p0, p1] = self.push_impulse_ns;
        if !(p0.is_finite() && p1.is_finite() && 0.0 <= p0 && p0 <= p1 && p1 <= 10.0) {
            return Err(format!(
                "push sizes must be 0 ≤ min ≤ max ≤ 10 N·s, are [{p0}, {p1}]"
            ));
        }
        if self.pushes[0] > self.pushes[1] {
            return Err("the push count's min is above its max".into());
        }
        Ok(())
    }
}

/// What a change did, for the script and the report.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Entry {
    Command(Command),
    Walk(bool),
    Push([f64; 2]),
}

/// A change drawn and waiting for its moment.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pending {
    /// Not before this time, s.
    due_s: f64,
    /// Wait for a single support and fire at this fraction of it (`None`: at `due_s`).
    into_ss: Option<f64>,
}

/// A seeded random drive.
#[derive(Debug, Clone)]
pub struct RandomDrive {
    config: InputConfig,
    params: DriveParams,
    seed: u64,
    name: String,
    rng: XorShift64,
    teleop: Teleop,
    /// The command in force with [`DriveRange::Limits`] (`None`: the teleop's).
    scripted: Option<Command>,
    walk: bool,
    next: Pending,
    /// Push times (s) and impulses (N·s), in time order; the next one first.
    pushes: Vec<(f64, [f64; 2])>,
    /// What the drive did, with the time of the tick it asked on.
    log: Vec<(f64, Entry)>,
}

impl RandomDrive {
    /// The drive of `seed` (the same seed, config and parameters give the same drive).
    #[must_use]
    pub fn new(config: &InputConfig, params: DriveParams, seed: u64) -> Self {
        let mut rng = XorShift64::new(seed);
        let n = params.pushes[0]
            + (rng.next_f64() * f64::from(params.pushes[1] - params.pushes[0] + 1)) as u32;
        let mut pushes: Vec<(f64, [f64; 2])> = (0..n.min(params.pushes[1]))
            .map(|_| {
                // Not in the first 2 s (the start) nor the last one.
                let t = rng.uniform(2.0, (params.duration_s - 1.0).max(2.0));
                let size = rng.uniform(params.push_impulse_ns[0], params.push_impulse_ns[1]);
                let angle = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
                (t, [size * angle.cos(), size * angle.sin()])
            })
            .collect();
        pushes.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut drive = Self {
            config: *config,
            params,
            seed,
            name: format!("drive-{seed}"),
            rng,
            teleop: Teleop::in_place(config),
            scripted: (params.range == DriveRange::Limits)
                .then(|| Teleop::in_place(config).command(config)),
            walk: true,
            next: Pending {
                due_s: 0.0,
                into_ss: None,
            },
            pushes,
            log: Vec::new(),
        };
        drive.next = drive.draw_pending(0.0);
        drive
    }

    /// The command the drive asks for now (method.md §3.2, SI).
    #[must_use]
    pub fn command(&self) -> Command {
        self.scripted
            .unwrap_or_else(|| self.teleop.command(&self.config))
    }

    /// The last change of the command or the walk before `t_s`, as text (cm, degrees), with its
    /// time: what a report shows beside a fall.
    #[must_use]
    pub fn last_change_before(&self, t_s: f64) -> Option<(f64, String)> {
        self.log
            .iter()
            .rev()
            .find(|(t, e)| *t <= t_s && !matches!(e, Entry::Push(_)))
            .map(|&(t, e)| (t, describe(&e)))
    }

    /// The last push given at or before `t_s`: its time (s) and impulse (world x, y, N·s).
    #[must_use]
    pub fn last_push_before(&self, t_s: f64) -> Option<(f64, [f64; 2])> {
        self.log.iter().rev().find_map(|&(t, e)| match e {
            Entry::Push(p) if t <= t_s => Some((t, p)),
            _ => None,
        })
    }

    fn draw_pending(&mut self, now_s: f64) -> Pending {
        let [lo, hi] = self.params.change_every_s;
        let due_s = now_s + self.rng.uniform(lo, hi);
        let into_ss = self
            .rng
            .chance(self.params.mid_ss_share)
            .then(|| self.rng.uniform(0.1, 0.9));
        Pending { due_s, into_ss }
    }

    /// Whether the pending change fires on this tick.
    fn fires(&self, last: &TickOutput) -> bool {
        if last.t_s + 1e-9 < self.next.due_s {
            return false;
        }
        match self.next.into_ss {
            None => true,
            Some(frac) => {
                // Standing or starting: a mid-step change cannot wait for a step that never comes.
                let no_step = matches!(last.phase, PhaseKind::Standing) || !self.walk;
                no_step
                    || (last.phase == PhaseKind::SingleSupport
                        && last.phase_elapsed_s
                            >= frac * (last.phase_elapsed_s + last.phase_remaining_s))
            }
        }
    }

    /// Draws one change of the drive.
    fn change(&mut self) -> Entry {
        if self.params.range == DriveRange::Limits {
            return self.change_in_limits();
        }
        let t = self.config.teleop;
        let l = self.config.limits;
        let max_f = t.max_forward.min(l.max_forward);
        let max_turn = t.max_turn.min(l.max_turn);
        let r = self.rng.next_f64();
        // Sticks at their extremes a third of the time.
        let extreme = |rng: &mut XorShift64, max: f64| {
            if rng.chance(1.0 / 3.0) {
                if rng.chance(0.5) { max } else { -max }
            } else {
                rng.uniform(-max, max)
            }
        };
        if r < 0.35 {
            self.teleop.forward_m = extreme(&mut self.rng, max_f);
            self.teleop.side_m = if self.rng.chance(0.5) {
                extreme(&mut self.rng, t.max_side_step)
            } else {
                0.0
            };
            self.teleop.turn_rad = if self.rng.chance(0.4) {
                extreme(&mut self.rng, max_turn)
            } else {
                0.0
            };
        } else if r < 0.5 {
            // A full reversal.
            let sign = if self.teleop.forward_m > 0.0 {
                -1.0
            } else if self.teleop.forward_m < 0.0 || self.rng.chance(0.5) {
                1.0
            } else {
                -1.0
            };
            self.teleop.forward_m = sign * max_f;
        } else if r < 0.6 {
            // Full forward (or backward), whatever came before.
            self.teleop.forward_m = if self.rng.chance(0.7) { max_f } else { -max_f };
        } else if r < 0.75 {
            // The sticks let go.
            self.teleop.forward_m = 0.0;
            self.teleop.side_m = 0.0;
            self.teleop.turn_rad = 0.0;
        } else if r < 0.9 {
            self.teleop.single_support_s =
                self.rng.uniform(l.min_single_support, l.max_single_support);
        } else {
            self.walk = !self.walk;
            return Entry::Walk(self.walk);
        }
        Entry::Command(self.command())
    }

    /// Draws one change of a script-like drive ([`DriveRange::Limits`]): a new command, a
    /// reversal of the forward steps, stepping in place, new single and double supports, or
    /// stand / walk.
    fn change_in_limits(&mut self) -> Entry {
        let l = self.config.limits;
        let mut c = self.command().to_array();
        // Field i of `Command::to_array` in its range, at one of its ends a third of the time.
        let draw = |rng: &mut XorShift64, i: usize| {
            let (lo, hi) = l.bounds(i);
            if rng.chance(1.0 / 3.0) {
                if rng.chance(0.5) { hi } else { lo }
            } else {
                rng.uniform(lo, hi)
            }
        };
        // The left leg's field i and the right leg's i + 1: the same half of the time.
        let pair = |rng: &mut XorShift64, c: &mut [f64; 10], i: usize| {
            c[i] = draw(rng, i);
            c[i + 1] = if rng.chance(0.5) {
                c[i]
            } else {
                draw(rng, i + 1)
            };
        };
        let r = self.rng.next_f64();
        if r < 0.4 {
            pair(&mut self.rng, &mut c, 4);
            pair(&mut self.rng, &mut c, 6);
            if self.rng.chance(0.4) {
                pair(&mut self.rng, &mut c, 8);
            } else {
                c[8] = 0.0;
                c[9] = 0.0;
            }
        } else if r < 0.55 {
            // A full reversal of the forward steps (from none: to one end).
            let sign = if c[4] + c[5] > 0.0 || (c[4] + c[5] == 0.0 && self.rng.chance(0.5)) {
                -1.0
            } else {
                1.0
            };
            c[4] = sign * l.max_forward;
            c[5] = sign * l.max_forward;
        } else if r < 0.65 {
            // Stepping in place, the timing kept.
            let w = self.config.stance_width_m;
            c[4..10].copy_from_slice(&[0.0, 0.0, w, w, 0.0, 0.0]);
        } else if r < 0.9 {
            pair(&mut self.rng, &mut c, 0);
            pair(&mut self.rng, &mut c, 2);
        } else {
            self.walk = !self.walk;
            return Entry::Walk(self.walk);
        }
        let command = l.clamp(&Command::from_array(c));
        self.scripted = Some(command);
        Entry::Command(command)
    }

    /// The drive as a scenario file (SI units, time triggers): `capwalk run --scenario` replays it
    /// tick for tick.
    #[must_use]
    pub fn scenario_toml(&self) -> String {
        let mut s = String::new();
        let first = self.config.first_swing;
        let r = self.config.region;
        let _ = writeln!(
            s,
            "# A randomized drive of `capwalk stress` (seed {}), replayable with\n# `capwalk run \
             --input script --scenario FILE`. SI units: c = [T_lss T_rss T_lds T_rds F_l F_r S_l \
             S_r theta_l theta_r] in s, m, rad.\nname = \"{}\"\nunits = \"si\"\nfirst_swing = \
             \"{}\"\nregion = {{ p_min = {}, p_max = {}, q_min = {}, q_max = {} }}\ninitial = \
             {}\nmax_duration = {}",
            self.seed,
            self.name,
            first.name(),
            r.p_min,
            r.p_max,
            r.q_min,
            r.q_max,
            array(&Teleop::in_place(&self.config).command(&self.config)),
            self.params.duration_s
        );
        for (t, e) in &self.log {
            let _ = match e {
                Entry::Command(c) => {
                    writeln!(s, "\n[[command]]\ntime = {t:.3}\nc = {}", array(c))
                }
                Entry::Walk(true) => writeln!(s, "\n[[walk]]\ntime = {t:.3}"),
                Entry::Walk(false) => writeln!(s, "\n[[stand]]\ntime = {t:.3}"),
                Entry::Push(p) => {
                    writeln!(
                        s,
                        "\n[[push]]\ntime = {t:.3}\nimpulse = [{}, {}]",
                        p[0], p[1]
                    )
                }
            };
        }
        s
    }
}

/// The ten numbers of a command as a TOML array (shortest exact form).
fn array(c: &Command) -> String {
    let v: Vec<String> = c.to_array().iter().map(|x| format!("{x}")).collect();
    format!("[{}]", v.join(", "))
}

fn describe(e: &Entry) -> String {
    match e {
        Entry::Command(c) => c.drive_text(),
        Entry::Walk(true) => "walk".into(),
        Entry::Walk(false) => "stand".into(),
        Entry::Push(p) => format!("push ({:.2}, {:.2}) N·s", p[0], p[1]),
    }
}

impl Input for RandomDrive {
    fn name(&self) -> &str {
        &self.name
    }

    fn poll(&mut self, ctx: &PollContext<'_>) -> Intent {
        let last = ctx.last;
        let t = last.t_s;
        if self.fires(last) {
            let entry = self.change();
            self.log.push((t, entry));
            self.next = self.draw_pending(t);
        }
        let mut intent = Intent::request(WalkRequest {
            walk: self.walk,
            command: self.command(),
        });
        while let Some(&(at, impulse)) = self.pushes.last() {
            if t + 1e-9 < at {
                break;
            }
            self.pushes.pop();
            self.log.push((t, Entry::Push(impulse)));
            intent.actions.push(Action::Push(impulse));
        }
        intent
    }

    fn observe(&mut self, out: &TickOutput) -> bool {
        out.t_s + 1e-9 >= self.params.duration_s
    }

    fn help(&self) -> String {
        format!("random drive, seed {}", self.seed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> crate::config::Config {
        crate::config::Config::default_config().expect("shipped config")
    }

    #[test]
    fn default_params_are_valid_and_bad_ones_are_refused() {
        assert!(DriveParams::default().validate().is_ok());
        let bad = DriveParams {
            duration_s: -3.0,
            ..DriveParams::default()
        };
        assert!(bad.validate().unwrap_err().contains("duration"));
        let bad = DriveParams {
            change_every_s: [2.0, 1.0],
            ..DriveParams::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn pushes_stay_within_their_sizes_and_times() {
        let p = DriveParams::default();
        for seed in 0..50 {
            let d = RandomDrive::new(&config().input(), p, seed);
            assert!(d.pushes.len() <= p.pushes[1] as usize);
            for (t, i) in &d.pushes {
                let size = i[0].hypot(i[1]);
                assert!((2.0..=p.duration_s - 1.0).contains(t), "push at {t}");
                assert!(
                    size >= p.push_impulse_ns[0] - 1e-12 && size <= p.push_impulse_ns[1] + 1e-12
                );
            }
        }
    }

    #[test]
    fn changes_respect_the_limits_and_cover_every_kind() {
        let c = config();
        let mut d = RandomDrive::new(&c.input(), DriveParams::default(), 7);
        let (mut reversals, mut releases, mut walks, mut periods) = (0, 0, 0, 0);
        for _ in 0..2000 {
            let before = d.teleop;
            match d.change() {
                Entry::Command(cmd) => {
                    c.limits.check(&cmd).expect("within limits");
                    let f = cmd.placement.forward[0];
                    if before.forward_m * f < 0.0
                        && (f.abs() - c.teleop.max_forward.min(c.limits.max_forward)).abs() < 1e-12
                    {
                        reversals += 1;
                    }
                    if f == 0.0 && d.teleop.side_m == 0.0 && d.teleop.turn_rad == 0.0 {
                        releases += 1;
                    }
                    if d.teleop.single_support_s != before.single_support_s {
                        periods += 1;
                    }
                }
                Entry::Walk(_) => walks += 1,
                Entry::Push(_) => unreachable!("changes are never pushes"),
            }
        }
        assert!(reversals > 100 && releases > 100 && walks > 100 && periods > 100);
    }

    /// A script-like drive draws every field of the command over the whole of `[limits]`: each
    /// field reaches both of its ends, the legs differ, the double supports change, and every
    /// command is within the limits.
    #[test]
    fn limits_drives_cover_every_field_of_the_limits() {
        let c = config();
        let params = DriveParams {
            range: DriveRange::Limits,
            ..DriveParams::default()
        };
        let mut d = RandomDrive::new(&c.input(), params, 3);
        let (mut low, mut high) = ([false; 10], [false; 10]);
        let (mut legs_differ, mut in_place, mut walks) = (0, 0, 0);
        for _ in 0..3000 {
            match d.change() {
                Entry::Command(cmd) => {
                    c.limits.check(&cmd).expect("within limits");
                    assert_eq!(d.command(), cmd, "the drive asks for what it drew");
                    let v = cmd.to_array();
                    for (i, x) in v.iter().enumerate() {
                        let (lo, hi) = c.limits.bounds(i);
                        low[i] |= (x - lo).abs() < 1e-12;
                        high[i] |= (x - hi).abs() < 1e-12;
                    }
                    legs_differ += u32::from(v[4] != v[5] || v[6] != v[7] || v[2] != v[3]);
                    in_place += u32::from(v[4] == 0.0 && v[5] == 0.0 && v[8] == 0.0);
                }
                Entry::Walk(_) => walks += 1,
                Entry::Push(_) => unreachable!("changes are never pushes"),
            }
        }
        assert!(low.iter().chain(&high).all(|&b| b), "{low:?} {high:?}");
        assert!(legs_differ > 300 && in_place > 100 && walks > 100);
        // The gamepad-like drive of the same seed never leaves the initial double supports.
        let mut g = RandomDrive::new(&c.input(), DriveParams::default(), 3);
        let ds = c.initial_command().timing.double_support;
        for _ in 0..500 {
            if let Entry::Command(cmd) = g.change() {
                assert_eq!(cmd.timing.double_support, ds);
            }
        }
    }

    /// Drives `input` on the ideal LIPM for `ticks` periods; every tick's request and actions.
    fn play(input: &mut dyn Input, ticks: usize) -> Vec<(WalkRequest, Vec<Action>)> {
        use crate::controller::{Controller, RunChoices};
        use crate::ideal_lipm::IdealLipm;
        let c = config();
        let mut controller = Controller::new(&c, &RunChoices::from_config(&c)).expect("controller");
        let mut plant = IdealLipm::new(&controller);
        let (tc, dt) = (controller.lipm().tc(), controller.dt_s());
        let mut seen = Vec::with_capacity(ticks);
        for _ in 0..ticks {
            let intent = input.poll(&PollContext {
                dt_s: dt,
                last: controller.output(),
                held: false,
            });
            let out = controller.tick(&intent.request, &plant.measurement());
            plant.step(out, tc, dt);
            seen.push((intent.request, intent.actions.to_vec()));
            if input.observe(controller.output()) {
                break;
            }
        }
        seen
    }

    /// The scenario a drive writes replays it: the same request and pushes on every tick.
    #[test]
    fn a_drive_replays_tick_for_tick_from_its_scenario_file() {
        let params = DriveParams {
            duration_s: 12.0,
            pushes: [2, 2],
            ..DriveParams::default()
        };
        let mut drive = RandomDrive::new(&config().input(), params, 5);
        let planned = drive.pushes.clone();
        let live = play(&mut drive, 3000);
        assert!(drive.log.len() > 4, "{} changes", drive.log.len());
        assert!(drive.log.iter().any(|(_, e)| matches!(e, Entry::Push(_))));
        // What a report puts a CP error down to: the last push given by then (the planned
        // ones, given on the first tick at or after their time).
        let (first, second) = (planned[1], planned[0]);
        assert_eq!(drive.last_push_before(first.0 - 0.01), None);
        let given = drive
            .last_push_before(second.0 - 0.01)
            .expect("the first push");
        assert!(given.0 >= first.0 && given.0 < first.0 + 0.01 && given.1 == first.1);
        assert_eq!(drive.last_push_before(1e9).map(|p| p.1), Some(second.1));
        let text = drive.scenario_toml();
        let scenario = crate::scenario::Scenario::from_toml_str(&text, "d.toml".as_ref())
            .unwrap_or_else(|e| panic!("{e}\n{text}"));
        scenario
            .check_limits(&config().limits)
            .expect("a drive stays within the limits");
        let mut replay = super::super::script::ScriptInput::new(scenario);
        let again = play(&mut replay, live.len());
        // A scenario is over once the robot stands at its last `[[stand]]`; the drive stands on
        // to its duration.
        let standing_at_the_end = live.last().is_some_and(|(r, _)| !r.walk);
        assert!(again.len() == live.len() || standing_at_the_end);
        for (i, (a, b)) in live.iter().zip(&again).enumerate() {
            assert_eq!(a, b, "tick {i}");
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_drive() {
        let a = RandomDrive::new(&config().input(), DriveParams::default(), 42);
        let b = RandomDrive::new(&config().input(), DriveParams::default(), 42);
        let c = RandomDrive::new(&config().input(), DriveParams::default(), 43);
        assert_eq!(a.pushes, b.pushes);
        assert_eq!(a.next, b.next);
        assert!(a.pushes != c.pushes || a.next != c.next);
    }
}
