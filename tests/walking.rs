//! The walking method end to end: method.md §3.3–3.10 properties, the paper's scenarios through
//! `capwalk plan`, the shipped files, and no allocation in the control tick.

#![allow(clippy::unwrap_used)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;

use proptest::prelude::*;

use capwalk::Side;
use capwalk::app::ideal_run::run_ideal;
use capwalk::app::plan::{PlanEvent, plan};
use capwalk::config::{Config, ConfigError};
use capwalk::controller::{Controller, RunChoices, WalkRequest};
use capwalk::scenario::{Scenario, ScenarioError};
use capwalk::walking::command::{Command, Placement};
use capwalk::walking::desired_state::{DesiredStates, change_frame};
use capwalk::walking::events::{Events, Outcome, WalkEvent};
use capwalk::walking::feasibility::{
    Decision, Infeasible, LegReach, Limits, Situation, ZmpRegion, blend_timing, check, decide,
    feasible_plan, nearest_landing, plan_for, shorter_step,
};
use capwalk::walking::lipm::{AxisState, Lipm, PlanarState};
use capwalk::walking::manipulation::{ZmpPlan, manipulate};
use capwalk::walking::reference_cp::ReferenceMode;
use capwalk::walking::swing::SwingFoot;
use capwalk::walking::walker::PhaseKind;

// ---------------------------------------------------------------------------------------------
// Allocation counting (per thread, so parallel tests do not disturb each other).

struct CountingAllocator;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

// ---------------------------------------------------------------------------------------------
// Helpers.

fn config() -> Config {
    Config::default_config().expect("the shipped config is valid")
}

fn lipm() -> Lipm {
    Lipm::new(config().posture.zc).unwrap()
}

fn scenario(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/scenarios")
        .join(name);
    Scenario::from_file(&path).expect("shipped scenario parses")
}

/// A shipped scenario and a controller set up as that scenario says.
fn controller_for(name: &str, reference: ReferenceMode) -> (Scenario, Controller) {
    let scenario = scenario(name);
    let setup = RunChoices {
        first_swing: scenario.first_swing,
        region: scenario.region,
        reference,
        stabilizer: capwalk::controller::Stabilizer::Cp,
    };
    let controller = Controller::new(&config(), &setup).unwrap();
    (scenario, controller)
}

/// How many of a tick's events match.
fn count(out: &capwalk::controller::TickOutput, pred: impl Fn(&WalkEvent) -> bool) -> usize {
    out.events.iter().filter(|e| pred(e)).count()
}

fn limits(region: ZmpRegion) -> Limits {
    Limits {
        blend_timing: false,
        max_stretch_s: 0.0,
        // The region's tests: no bound on the swing foot's speed (tested on its own).
        max_swing_speed_mps: 0.0,
        max_swing_acceleration_mps2: 0.0,
        // Nor a holding margin (tested on its own).
        hold_margin_mps: 0.0,
        ..config().feasibility.limits(region, ZmpRegion::PAPER)
    }
}

/// The start of `swing`'s single support in `command`'s periodic gait (the swing foot at the
/// support foot's origin unless the caller says where).
fn at_swing_start(lipm: &Lipm, command: &Command, swing: Side) -> Situation<'static> {
    Situation {
        state: DesiredStates::of(lipm, command)
            .unwrap()
            .start_of_swing(lipm, command, swing),
        swing,
        elapsed_s: 0.0,
        landing_offset: [0.0; 2],
        swing_from: [0.0; 2],
        reach: None,
    }
}

/// The start of `swing`'s single support in `command`'s periodic gait, the swing foot lifting off
/// where it was a step ago: (−F, S) from the support foot.
fn at_lift_off(lipm: &Lipm, command: &Command, swing: Side) -> Situation<'static> {
    let lift_off = command.placement.landing(swing);
    Situation {
        swing_from: [-lift_off.x, lift_off.y],
        ..at_swing_start(lipm, command, swing)
    }
}

/// `feasibility.t_max_of`: "step" bounds the whole single support (0.3 s spent leaves 0.7 s of a
/// 1 s t_max), "remaining" the time left (the paper's); both allow the bound itself (rounding).
#[test]
fn t_max_bounds_the_whole_step_or_the_time_left() {
    let mut l = limits(config().region);
    l.t_max_s = 1.0;
    l.t_max_of = capwalk::walking::feasibility::TimeBound::Step;
    let step = l.t_max_remaining(0.3);
    assert!((0.7..0.7 + 1e-5).contains(&step), "{step}");
    l.t_max_of = capwalk::walking::feasibility::TimeBound::Remaining;
    let remaining = l.t_max_remaining(0.3);
    assert!((1.0..1.0 + 1e-5).contains(&remaining), "{remaining}");
}

/// Integrates ẍ = (x − p)/Tc² with RK4 (independent of the closed forms).
fn rk4_axis(lipm: &Lipm, w: AxisState, zmp: impl Fn(f64) -> f64, tau: f64, n: usize) -> AxisState {
    let tc = lipm.tc();
    let h = tau / n as f64;
    let (mut x, mut xd) = (w.x, w.v / tc);
    let mut t = 0.0;
    for _ in 0..n {
        let f = |t: f64, x: f64, xd: f64| (xd, (x - zmp(t)) / (tc * tc));
        let k1 = f(t, x, xd);
        let k2 = f(t + 0.5 * h, x + 0.5 * h * k1.0, xd + 0.5 * h * k1.1);
        let k3 = f(t + 0.5 * h, x + 0.5 * h * k2.0, xd + 0.5 * h * k2.1);
        let k4 = f(t + h, x + h * k3.0, xd + h * k3.1);
        x += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
        xd += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        t += h;
    }
    AxisState::new(x, xd * tc)
}

/// One step of `leg` simulated independently: constant-velocity DS, frame change, then the other
/// leg's SS with the ZMP at the foot origin by RK4.
fn simulated_step(lipm: &Lipm, c: &Command, leg: Side, w: PlanarState) -> PlanarState {
    let tds = c.timing.ds(leg);
    let ds = |a: AxisState| AxisState::new(a.x + a.v / lipm.tc() * tds, a.v);
    let w = PlanarState {
        x: ds(w.x),
        y: ds(w.y),
    };
    let w = change_frame(w, &c.placement.landing(leg));
    let tss = c.timing.ss(leg.other());
    PlanarState {
        x: rk4_axis(lipm, w.x, |_| 0.0, tss, 4000),
        y: rk4_axis(lipm, w.y, |_| 0.0, tss, 4000),
    }
}

fn command_strategy() -> impl Strategy<Value = Command> {
    (
        (0.2..0.8f64, 0.2..0.8f64, 0.0..0.5f64, 0.0..0.5f64),
        (-0.1..0.1f64, -0.1..0.1f64, 0.05..0.14f64, 0.05..0.14f64),
        (-0.4..0.4f64, -0.4..0.4f64),
    )
        .prop_map(|((a, b, c, d), (e, f, g, h), (i, j))| {
            Command::from_array([a, b, c, d, e, f, g, h, i, j])
        })
}

/// Steps a plan tick by tick (ΔT = 5 ms) with the exact LIPM, splitting at Tsw and at T.
fn integrate_by_ticks(lipm: &Lipm, plan: &ZmpPlan, w0: PlanarState) -> PlanarState {
    let dt = 0.005;
    let mut w = w0;
    let mut t = 0.0;
    while t < plan.duration_s - 1e-15 {
        let mut end = (t + dt).min(plan.duration_s);
        for switch in [plan.switch_s, plan.p_switch_s] {
            if t < switch && end > switch {
                end = switch;
            }
        }
        let zmp = plan.zmp_at(t);
        w = lipm.propagate_planar(w, zmp, end - t);
        t = end;
    }
    w
}

// ---------------------------------------------------------------------------------------------
// method.md §3.3: the desired walking state is a fixed point of two steps.

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn desired_state_is_a_two_step_fixed_point(c in command_strategy()) {
        let lipm = lipm();
        let d = DesiredStates::of(&lipm, &c).expect("a periodic gait exists");
        for first in Side::BOTH {
            let x0 = d.end_of_swing(first);
            let x1 = simulated_step(&lipm, &c, first, x0);
            prop_assert!(x1.distance(&d.end_of_swing(first.other())) < 1e-8, "{x1:?}");
            let x2 = simulated_step(&lipm, &c, first.other(), x1);
            prop_assert!(x2.distance(&x0) < 1e-8, "{x2:?} vs {x0:?}");
        }
    }

    // method.md §3.4: manipulation lands the nominal state on the desired one at T.
    #[test]
    fn manipulation_lands_on_the_desired_state(
        x0 in -0.05..0.05f64, v0 in -0.06..0.06f64, y0 in -0.06..0.06f64, vy0 in -0.06..0.06f64,
        xd in -0.05..0.05f64, vd in -0.06..0.06f64, yd in -0.06..0.06f64, vyd in -0.06..0.06f64,
        remaining in 0.05..0.8f64,
    ) {
        let lipm = lipm();
        let w0 = PlanarState::from_array([x0, v0, y0, vy0]);
        let wd = PlanarState::from_array([xd, vd, yd, vyd]);
        if let Some(plan) = manipulate(&lipm, w0, wd, remaining) {
            for v in [plan.p, plan.q, plan.duration_s, plan.switch_s] {
                prop_assert!(v.is_finite());
            }
            prop_assert!(plan.duration_s > 0.0);
            prop_assert!(plan.switch_s >= 0.0 && plan.switch_s <= plan.duration_s);
            let landed = integrate_by_ticks(&lipm, &plan, w0);
            // 10 nm: the tick-by-tick integration of extreme plans (a 1.7 cm lateral move in
            // 50 ms) rounds off at a few nm.
            prop_assert!(landed.distance(&wd) < 1e-8, "{landed:?} vs {wd:?} ({plan:?})");
        }
    }

    // method.md §3.6: Algorithm 1's guarantees.
    #[test]
    fn algorithm_1_applies_the_last_feasible_blend(
        previous in command_strategy(),
        desired in command_strategy(),
        elapsed in 0.0..0.15f64,
        reduced in any::<bool>(),
    ) {
        let lipm = lipm();
        let region = if reduced { ZmpRegion::REDUCED } else { ZmpRegion::PAPER };
        let limits = limits(region);
        let mut desired = desired;
        desired.timing = previous.timing;
        // A state on the previous command's periodic gait, `elapsed` into the right leg's swing.
        let d = DesiredStates::of(&lipm, &previous).unwrap();
        let start = d.start_of_swing(&lipm, &previous, Side::Right);
        let state = PlanarState {
            x: lipm.propagate(start.x, 0.0, elapsed),
            y: lipm.propagate(start.y, 0.0, elapsed),
        };
        let situation = Situation { state, swing: Side::Right, elapsed_s: elapsed, landing_offset: [0.0; 2], swing_from: [0.0; 2], reach: None };
        let blend = |l: f64| desired.with_placement(Placement::lerp(&previous.placement, &desired.placement, l));
        let n = limits.bisection_iterations;
        match decide(&lipm, &limits, &situation, &previous, &desired) {
            Decision::AsCommanded { plan } => {
                prop_assert!(feasible_plan(&lipm, &limits, &situation, &desired) == Some(plan));
            }
            Decision::Modified { command, lambda, plan, why } => {
                prop_assert_eq!(check(&lipm, &limits, &situation, &desired).err(), Some(why));
                prop_assert!(lambda > 0.0 && lambda < 1.0);
                prop_assert_eq!(command, blend(lambda));
                prop_assert!(limits.region.contains_plan(Side::Left, &plan, limits.rule));
                prop_assert!(feasible_plan(&lipm, &limits, &situation, &command).is_some());
                let further = lambda + 0.5f64.powi(n as i32);
                prop_assert!(feasible_plan(&lipm, &limits, &situation, &blend(further)).is_none());
            }
            Decision::KeepPrevious { why } => {
                prop_assert_eq!(check(&lipm, &limits, &situation, &desired).err(), Some(why));
                for k in 1..=n {
                    let l = 0.5f64.powi(k as i32);
                    prop_assert!(feasible_plan(&lipm, &limits, &situation, &blend(l)).is_none());
                }
            }
        }
    }
}

#[test]
fn infeasible_manipulations_return_none_not_nan() {
    let lipm = lipm();
    let mut none = 0;
    let mut some = 0;
    // A grid of states, including absurd ones.
    for i in 0..9 {
        for j in 0..9 {
            let a = (i as f64 - 4.0) * 0.05;
            let b = (j as f64 - 4.0) * 0.05;
            let w0 = PlanarState::from_array([a, b, b, a]);
            let wd = PlanarState::from_array([b, -a, a, b]);
            match manipulate(&lipm, w0, wd, 0.3) {
                Some(p) => {
                    some += 1;
                    assert!(p.p.is_finite() && p.q.is_finite() && p.duration_s.is_finite());
                }
                None => none += 1,
            }
        }
    }
    assert!(none > 0 && some > 0, "{none} none, {some} some");
    // Degenerate: stepping in place, xd = x0, vd = v0 → P = 0 and T as commanded.
    let w = PlanarState::from_array([0.0, 0.0, 0.0, 0.0]);
    let plan = manipulate(&lipm, w, w, 0.37).unwrap();
    assert_eq!(plan.p, 0.0);
    assert!((plan.duration_s - 0.37).abs() < 1e-15);
    assert_eq!(plan.q, 0.0);
    // Non-finite input.
    let bad = PlanarState::from_array([f64::NAN, 0.0, 0.0, 0.0]);
    assert!(manipulate(&lipm, bad, w, 0.3).is_none());
}

#[test]
fn a_feasible_command_is_applied_unmodified_and_an_impossible_one_keeps_the_previous() {
    let lipm = lipm();
    let reduced = limits(ZmpRegion::REDUCED);
    let limits = limits(ZmpRegion::PAPER);
    let previous = Command::from_paper_units([0.4, 0.4, 0.4, 0.4, 4.0, 4.0, 7.4, 7.4, 0.0, 0.0]);
    let situation = at_swing_start(&lipm, &previous, Side::Left);
    // The same command from its own periodic state: feasible, P = Q = 0.
    match decide(&lipm, &limits, &situation, &previous, &previous) {
        Decision::AsCommanded { plan } => {
            assert!(plan.p.abs() < 1e-9 && plan.q.abs() < 1e-9);
            assert!((plan.duration_s - 0.4).abs() < 1e-9);
        }
        other => panic!("expected as commanded, got {other:?}"),
    }
    // Pushed sideways hard, in the reduced region: no blend is feasible, the previous command stays.
    let mut pushed = situation;
    pushed.state.y.v += 0.05;
    let mut far = previous;
    far.placement.forward = [0.10, 0.10];
    far.placement.side = [0.14, 0.14];
    assert!(feasible_plan(&lipm, &reduced, &pushed, &previous).is_none());
    assert_eq!(
        decide(&lipm, &reduced, &pushed, &previous, &far),
        Decision::KeepPrevious {
            why: Infeasible::Region
        }
    );
}

/// Algorithm 1's reach check (`feasibility.check_reach`): a landing the legs do not reach is
/// infeasible ([`Infeasible::Reach`]), after the paper's checks and before the swing's speed, and
/// the bisection shortens the step to the reach; the check sees the swing foot at the end of its
/// swing, on the ground at the touchdown and lifted before it, with the plan's COM, and the next
/// swing's lift-off.
#[test]
fn a_landing_out_of_reach_is_shortened() {
    let lipm = lipm();
    let limits = limits(ZmpRegion::PAPER);
    let previous = Command::from_paper_units([0.4, 0.4, 0.4, 0.4, 0.0, 0.0, 7.4, 7.4, 0.0, 0.0]);
    let desired = Command::from_paper_units([0.4, 0.4, 0.4, 0.4, -6.0, -6.0, 7.4, 7.4, 0.0, 0.0]);
    let shape = config().controller().swing_shape();
    let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let log = seen.clone();
    // The legs reach 4 cm behind the support foot.
    let reach = LegReach::new(shape, move |_, foot, z, com| {
        log.lock().unwrap().push((foot, z, com));
        foot.x >= -0.04
    });
    let situation = Situation {
        reach: Some(&reach),
        ..at_lift_off(&lipm, &previous, Side::Left)
    };
    assert!(check(&lipm, &limits, &situation, &previous).is_ok());
    assert_eq!(
        check(&lipm, &limits, &situation, &desired).err(),
        Some(Infeasible::Reach)
    );
    let unchecked = Situation {
        reach: None,
        ..situation
    };
    assert!(check(&lipm, &limits, &unchecked, &desired).is_ok());
    {
        let seen = seen.lock().unwrap();
        assert!(
            seen.iter().any(|&(_, z, _)| z == 0.0),
            "never at the touchdown"
        );
        assert!(seen.iter().any(|&(_, z, _)| z > 0.0), "never lifted");
        // The COM moves between the samples of one plan.
        assert!(seen.windows(2).any(|w| w[0].2 != w[1].2));
    }
    match decide(&lipm, &limits, &situation, &previous, &desired) {
        Decision::Modified { command, why, .. } => {
            assert_eq!(why, Infeasible::Reach);
            // To the reach and the check's 5 mm of tolerance (the foot is asked for 5 mm nearer
            // the COM than it lands).
            let f = command.placement.forward[0];
            assert!(f < -0.04 && f > -0.045 - 1e-9, "shortened to {f} m");
        }
        other => panic!("not shortened: {other:?}"),
    }
    // The next swing's lift-off: after a 6 cm backward step the support foot lifts off 6 cm in
    // front of the landed one; legs that reach 4 cm ahead cannot take that step either.
    let ahead = LegReach::new(shape, |_, foot, _, _| foot.x <= 0.04);
    let situation = Situation {
        reach: Some(&ahead),
        ..situation
    };
    assert!(check(&lipm, &limits, &situation, &previous).is_ok());
    assert_eq!(
        check(&lipm, &limits, &situation, &desired).err(),
        Some(Infeasible::Reach)
    );
}

/// The walker's last resort where nothing is feasible (`feasibility::nearest_landing`): of the
/// candidates whose plan fails nothing but the swing's speed, the one landing nearest the swing
/// foot, with its plan; a candidate that fails another check, or none, is not taken.
#[test]
fn with_nothing_feasible_the_nearest_landing_is_taken() {
    let lipm = lipm();
    let bounded = Limits {
        max_swing_speed_mps: 0.5,
        ..limits(ZmpRegion::PAPER)
    };
    let previous =
        Command::from_paper_units([0.15, 0.15, 0.4, 0.4, -3.0, -3.0, 7.4, 7.4, 0.0, 0.0]);
    let situation = at_lift_off(&lipm, &previous, Side::Left);
    let backward = |f: f64| {
        let mut c = previous;
        c.placement.forward = [f, f];
        c
    };
    let (six, eight) = (backward(-0.06), backward(-0.08));
    for c in [&six, &eight] {
        assert_eq!(
            check(&lipm, &bounded, &situation, c).err(),
            Some(Infeasible::SwingSpeed)
        );
    }
    let (taken, plan) =
        nearest_landing(&lipm, &bounded, &situation, &[eight, six]).expect("both only too fast");
    assert_eq!(taken, six);
    assert_eq!(Some(plan), plan_for(&lipm, &situation, &six));
    // The previous command is feasible (the fallback took it before), and an outside-region
    // one fails another check: neither is this one's.
    assert!(check(&lipm, &bounded, &situation, &previous).is_ok());
    let narrow = Limits {
        region: ZmpRegion {
            p_min: -0.0001,
            p_max: 0.0001,
            q_min: -0.0001,
            q_max: 0.0001,
        },
        ..bounded
    };
    let outside = check(&lipm, &narrow, &situation, &six).err();
    assert!(matches!(outside, Some(Infeasible::Region)), "{outside:?}");
    assert!(nearest_landing(&lipm, &bounded, &situation, &[previous]).is_none());
    assert!(nearest_landing(&lipm, &narrow, &situation, &[six]).is_none());
}

/// `feasibility.max_swing_speed`: a step whose swing foot would have to travel faster than the
/// bound on average is infeasible, Algorithm 1 shortens it to what the foot can reach in the time,
/// and a foot already near its landing may land soon; with no bound the same step is applied.
#[test]
fn a_step_the_swing_foot_cannot_travel_in_time_is_shortened() {
    let lipm = lipm();
    let free = limits(ZmpRegion::PAPER);
    let bounded = Limits {
        max_swing_speed_mps: 0.5,
        ..free
    };
    // Walking backwards 3 cm in 0.15 s single supports; the stick goes to full backward, 6 cm.
    let previous =
        Command::from_paper_units([0.15, 0.15, 0.4, 0.4, -3.0, -3.0, 7.4, 7.4, 0.0, 0.0]);
    let mut desired = previous;
    desired.placement.forward = [-0.06, -0.06];
    // The swing foot lifts off where it was a step ago: (−F, S) from the support foot.
    let situation = at_lift_off(&lipm, &previous, Side::Left);
    let travel = |c: &Command, from: [f64; 2]| {
        let l = c.placement.landing(Side::Left);
        (l.x - from[0]).hypot(l.y - from[1])
    };
    // 9 cm in 0.15 s is 0.6 m/s now, and the gait's 12 cm 0.8 m/s: applied without the bound,
    // shortened with it.
    assert!((travel(&desired, situation.swing_from) - 0.09).abs() < 1e-9);
    assert!(matches!(
        decide(&lipm, &free, &situation, &previous, &desired),
        Decision::AsCommanded { .. }
    ));
    match decide(&lipm, &bounded, &situation, &previous, &desired) {
        Decision::Modified {
            command,
            plan,
            lambda,
            why,
        } => {
            assert_eq!(why, Infeasible::SwingSpeed);
            assert!(lambda > 0.0 && lambda < 1.0, "λ = {lambda}");
            let reach = 0.5 * plan.duration_s;
            let t = travel(&command, situation.swing_from);
            assert!(t <= reach + 1e-9, "{t} m in {} s", plan.duration_s);
            // The longest step that the foot can also travel at every step of the command's
            // periodic gait (2·|F| in 0.15 s): at the bound, within the bisection's step.
            let periodic = 2.0 * command.placement.forward[0].abs();
            assert!(periodic <= 0.5 * 0.15 + 1e-9, "{periodic} m");
            assert!(periodic > 0.5 * 0.15 - 1e-3, "{periodic} m");
        }
        other => panic!("expected a shorter step, got {other:?}"),
    }
    // The previous command itself (6 cm of travel in 0.15 s, 0.4 m/s) is within the bound.
    assert!(matches!(
        decide(&lipm, &bounded, &situation, &previous, &previous),
        Decision::AsCommanded { .. }
    ));
    // With the acceleration bound too: a quintic that peaks at 15 m/s² travels √3/10·15·0.15² =
    // 5.85 cm in 0.15 s, less than 0.5 m/s allows (7.5 cm); in 0.4 s it would travel 41.6 cm,
    // and the speed bounds it (20 cm).
    let both = Limits {
        max_swing_acceleration_mps2: 15.0,
        ..bounded
    };
    let by_acceleration = 3.0_f64.sqrt() / 10.0 * 15.0 * 0.15 * 0.15;
    assert!((both.swing_reach_m(0.15) - by_acceleration).abs() < 1e-12);
    assert!((both.swing_reach_m(0.4) - 0.2).abs() < 1e-12);
    // From 2 cm steps (4 cm of swing: 3 cm would need 6 cm, more than 5.85).
    let slower = Command::from_paper_units([0.15, 0.15, 0.4, 0.4, -2.0, -2.0, 7.4, 7.4, 0.0, 0.0]);
    let from_slower = Situation {
        swing_from: [0.02, previous.placement.landing(Side::Left).y],
        ..at_swing_start(&lipm, &slower, Side::Left)
    };
    match decide(&lipm, &both, &from_slower, &slower, &desired) {
        Decision::Modified { command, why, .. } => {
            assert_eq!(why, Infeasible::SwingSpeed);
            let periodic = 2.0 * command.placement.forward[0].abs();
            let reach = both.swing_reach_m(0.15);
            assert!(
                periodic <= reach + 1e-9 && periodic > reach - 1e-3,
                "{periodic} m"
            );
        }
        other => panic!("expected a shorter step, got {other:?}"),
    }
}

/// `feasibility.max_stretch`: a plan that makes the whole single support longer than the command's
/// own by more than the bound is too long, whatever t_max allows.
#[test]
fn a_step_stretched_past_the_command_by_more_than_the_bound_is_too_long() {
    let lipm = lipm();
    let free = limits(ZmpRegion::PAPER);
    let command = Command::from_paper_units([0.4, 0.4, 0.4, 0.4, 4.0, 4.0, 7.4, 7.4, 0.0, 0.0]);
    // At the start of a single support, the COM 1 cm behind the gait's and twice as fast: the
    // plan reaches the gait's end state only by stretching the step.
    let mut situation = at_swing_start(&lipm, &command, Side::Left);
    situation.state.x.x -= 0.01;
    situation.state.x.v *= 2.0;
    let plan = check(&lipm, &free, &situation, &command).expect("feasible with t_max alone");
    let step = situation.elapsed_s + plan.duration_s;
    assert!(
        step > 0.4 + 0.2 && step < free.t_max_s,
        "single support {step} s"
    );
    let bounded = |stretch: f64| Limits {
        max_stretch_s: stretch,
        ..free
    };
    assert_eq!(
        check(&lipm, &bounded(0.2), &situation, &command),
        Err(Infeasible::TooLong)
    );
    assert_eq!(
        check(&lipm, &bounded(step - 0.4 + 1e-3), &situation, &command),
        Ok(plan)
    );
}

/// `feasibility.blend_timing`: from 2 cm steps of 0.6 s no placement at 0.15 s is feasible
/// (Algorithm 1 keeps the previous command); blending the whole command, the period moves part of
/// the way towards 0.15 s.
#[test]
fn a_period_no_placement_can_walk_at_is_blended_towards() {
    let lipm = lipm();
    let limits = Limits {
        max_swing_speed_mps: 0.5,
        max_swing_acceleration_mps2: 15.0,
        ..limits(ZmpRegion::PAPER)
    };
    let slow = Command::from_paper_units([0.6, 0.6, 0.4, 0.4, 2.0, 2.0, 7.4, 7.4, 0.0, 0.0]);
    let fast = Command::from_paper_units([0.15, 0.15, 0.4, 0.4, 6.0, 6.0, 7.4, 7.4, 0.0, 0.0]);
    let lift_off = slow.placement.landing(Side::Right);
    let situation = Situation {
        swing_from: [-lift_off.x, lift_off.y],
        ..at_swing_start(&lipm, &slow, Side::Left)
    };
    assert!(matches!(
        decide(&lipm, &limits, &situation, &slow, &fast),
        Decision::KeepPrevious { .. }
    ));
    let (command, plan, lambda) = blend_timing(&lipm, &limits, &situation, &slow, &fast).unwrap();
    assert!(lambda > 0.0 && lambda < 1.0, "λ = {lambda}");
    let t = command.timing.ss(Side::Left);
    assert!(t < 0.6 && t > 0.15, "T_ss {t} s");
    assert_eq!(check(&lipm, &limits, &situation, &command), Ok(plan));
    // Every command on the line is the same blend of timing and placement.
    assert_eq!(command, Command::lerp(&slow, &fast, lambda));
}

/// The walker's fallback at the start of a single support when nothing on Algorithm 1's line is
/// feasible and the previous command is not either (here: the full backward step was applied
/// before, and the swing cannot make it): the largest feasible step on the line from stepping in
/// place, at the desired timing.
#[test]
fn with_no_feasible_blend_a_shorter_step_from_in_place_is_taken() {
    let lipm = lipm();
    let limits = Limits {
        max_swing_speed_mps: 0.5,
        ..limits(ZmpRegion::PAPER)
    };
    let steady = Command::from_paper_units([0.15, 0.15, 0.4, 0.4, -3.0, -3.0, 7.4, 7.4, 0.0, 0.0]);
    let mut desired = steady;
    desired.placement.forward = [-0.06, -0.06];
    let situation = at_lift_off(&lipm, &steady, Side::Left);
    // Blending from the desired command itself: no line, the previous kept, and not feasible.
    assert_eq!(
        decide(&lipm, &limits, &situation, &desired, &desired),
        Decision::KeepPrevious {
            why: Infeasible::SwingSpeed
        }
    );
    let in_place = desired.with_placement(Placement::in_place(0.074));
    let (command, plan, lambda) =
        shorter_step(&lipm, &limits, &situation, &in_place, &desired).unwrap();
    assert!(lambda > 0.0 && lambda < 1.0, "λ = {lambda}");
    assert_eq!(command.timing, desired.timing);
    // 2·|F| at the bound of 0.5 m/s over 0.15 s, within the bisection's step.
    let f = command.placement.forward[0];
    assert!((2.0 * f.abs() - 0.075).abs() < 1e-3, "F = {f} m");
    assert!(check(&lipm, &limits, &situation, &command) == Ok(plan));
    // With no bound on the swing the desired command itself.
    let free = Limits {
        max_swing_speed_mps: 0.0,
        ..limits
    };
    let (command, _, lambda) = shorter_step(&lipm, &free, &situation, &in_place, &desired).unwrap();
    assert_eq!((command, lambda), (desired, 1.0));
}

// ---------------------------------------------------------------------------------------------
// The walker: every single support lands on the desired state; reference CP continuity.

/// Runs scenario 1's controller step by step and checks the nominal state at every landing.
#[test]
fn every_single_support_ends_on_the_desired_state() {
    let (scenario, mut controller) = controller_for("paper-1.toml", ReferenceMode::Paper);
    let lipm = *controller.lipm();
    let mut checked = 0;
    let mut last_single: Option<(capwalk::walking::walker::Walker, Side)> = None;
    let mut run = capwalk::input::script::ScriptedRun::new(&scenario);
    for _ in 0..20_000 {
        let request = run.request(&scenario, controller.output());
        let m = controller.ideal_measurement();
        let out = controller.tick(&request, &m).clone();
        if let Some((walker, swing)) = last_single.take()
            && (out.phase != PhaseKind::SingleSupport || out.swing != Some(swing))
        {
            {
                // The landing happened in this tick: replay the previous walker to the instant.
                let mut w = walker;
                let mut events = Events::default();
                let remaining = w.phase_remaining_s();
                w.advance(remaining, &mut events);
                assert!(
                    events
                        .iter()
                        .any(|e| matches!(e, WalkEvent::Landing { .. }))
                );
                let desired = DesiredStates::of(&lipm, w.applied())
                    .unwrap()
                    .end_of_swing(swing);
                let end = w.state();
                assert!(
                    end.distance(&desired) < 1e-9,
                    "step {}: {end:?} vs {desired:?}",
                    w.step()
                );
                checked += 1;
            }
        }
        if out.phase == PhaseKind::SingleSupport {
            last_single = Some((controller.walker().clone(), out.swing.unwrap()));
        }
        if run.observe(&out) {
            break;
        }
    }
    assert!(checked >= 12, "checked {checked} landings");
}

#[test]
fn reference_cp_is_continuous_across_phases_and_command_changes() {
    for reference in [ReferenceMode::Paper, ReferenceMode::Exact] {
        let (scenario, mut controller) = controller_for("paper-1.toml", reference);
        let mut previous: Option<[f64; 2]> = None;
        let mut largest = 0.0f64;
        let mut phases = 0;
        let mut last_phase = PhaseKind::Standing;
        run_ideal(&mut controller, &scenario, |out| {
            let r = out.nominal.reference_cp;
            if let Some(p) = previous {
                let jump = ((r[0] - p[0]).powi(2) + (r[1] - p[1]).powi(2)).sqrt();
                largest = largest.max(jump);
            }
            if out.phase != last_phase {
                phases += 1;
                last_phase = out.phase;
            }
            previous = Some(r);
        })
        .expect("scenario ends");
        // A CP moving at under 1 m/s moves under 5 mm per 5 ms tick; a jump would show above it.
        assert!(
            largest < 0.005,
            "{reference:?}: largest change per tick {largest} m"
        );
        assert!(phases > 20);
    }
}

#[test]
fn reference_cp_has_no_jump_at_boundaries_or_mid_step_changes() {
    let config = config();
    let setup = RunChoices::from_config(&config);
    let mut controller = Controller::new(&config, &setup).unwrap();
    let walk = WalkRequest {
        walk: true,
        command: Command::from_paper_units([0.4, 0.4, 0.2, 0.2, 4.0, 4.0, 7.4, 7.4, 0.0, 0.0]),
    };
    // Walk to the middle of step 2.
    while !(controller.output().step == 2 && controller.output().phase_elapsed_s > 0.2) {
        let m = controller.ideal_measurement();
        controller.tick(&walk, &m);
    }
    let mut walker = controller.walker().clone();
    let before = walker.nominal().reference_cp;
    let mut changed = walk.command;
    changed.placement.forward = [0.07, 0.07];
    changed.placement.side = [0.064, 0.084];
    let mut events = Events::default();
    walker.request(true, &changed, &mut events);
    assert!(
        events
            .iter()
            .any(|e| matches!(e, WalkEvent::Manipulation(_)))
    );
    let after = walker.nominal().reference_cp;
    assert!((before[0] - after[0]).abs() < 1e-12 && (before[1] - after[1]).abs() < 1e-12);
    // Across SS → DS and DS → SS: approach each boundary to within 0.1 µs and step over it.
    for boundary in 0..2 {
        let remaining = walker.phase_remaining_s();
        walker.advance(remaining - 1e-7, &mut events);
        let a = walker.nominal().reference_cp;
        let phase = walker.phase();
        walker.advance(2e-7, &mut events);
        assert_ne!(walker.phase(), phase, "boundary {boundary}");
        let b = walker.nominal().reference_cp;
        let jump = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        assert!(jump < 1e-5, "boundary {boundary} ({phase:?}): jump {jump}");
    }
}

// ---------------------------------------------------------------------------------------------
// The paper's scenarios through `capwalk plan`.

fn manipulations(events: &[PlanEvent]) -> Vec<&PlanEvent> {
    events
        .iter()
        .filter(|e| matches!(e, PlanEvent::Manipulation { .. }))
        .collect()
}

#[test]
fn scenario_1_mid_step_change_shortens_the_step() {
    let (report, _) = plan(&config(), &scenario("paper-1.toml"), ReferenceMode::Paper).unwrap();
    assert!(report.finished, "the walk must end standing");
    let change = manipulations(&report.events)
        .into_iter()
        .find_map(|e| match e {
            PlanEvent::Manipulation {
                step: 3,
                reason: "command_change",
                remaining_before,
                T,
                feasible,
                ..
            } => Some((*remaining_before, *T, *feasible)),
            _ => None,
        })
        .expect("a command_change manipulation in step 3");
    let (before, after, _feasible) = change;
    assert!(
        (before - 0.2).abs() < 0.006,
        "change 0.2 s into step 3: remaining before {before}"
    );
    assert!(after < before, "T after ({after}) < T before ({before})");
    // Every landing comes from the plan, and the walk ends standing.
    assert!(report.steps >= 13);
}

#[test]
fn scenario_2_third_footstep_is_modified_and_the_rest_applied_as_given() {
    let (report, _) = plan(&config(), &scenario("paper-2.toml"), ReferenceMode::Paper).unwrap();
    assert!(report.finished, "the walk must end standing");
    let at_start: Vec<_> = manipulations(&report.events)
        .into_iter()
        .filter_map(|e| match e {
            PlanEvent::Manipulation {
                step,
                reason: "ss_start",
                lambda,
                feasible,
                commanded,
                applied,
                ..
            } => Some((*step, *lambda, *feasible, *commanded, *applied)),
            _ => None,
        })
        .collect();
    let third = at_start.iter().find(|m| m.0 == 3).expect("step 3");
    assert!(third.1 > 0.0 && third.1 < 1.0, "λ of step 3 = {}", third.1);
    assert!(!third.2);
    assert_ne!(third.3, third.4);
    for m in at_start.iter().filter(|m| m.0 != 3) {
        assert!(m.2, "step {} not applied as commanded: λ = {}", m.0, m.1);
        assert_eq!(m.3, m.4);
    }
}

/// The paper preset (assets/config/paper.toml, docs/paper-preset.md) is a partial file laid over
/// the default, and gives the paper's own figures: scenario 2's third footstep F 2.9 cm and
/// S_r 9.9 cm (the paper's "S −9.9"), and scenario 1's change at 2.2 s, shortening the step
/// (paper: 0.2 → 0.09 s; here 0.11 s, the shortest Q = 2.5 cm allows).
#[test]
fn the_paper_preset_reproduces_the_papers_figures() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/config/paper.toml");
    let paper = Config::from_file(&path).unwrap();
    let default = config();
    assert_eq!(
        paper.control, default.control,
        "untouched sections are the default's"
    );
    assert_ne!(paper.feasibility, default.feasibility);
    let (report, _) = plan(&paper, &scenario("paper-2.toml"), ReferenceMode::Paper).unwrap();
    assert!(report.finished, "the walk must end standing");
    let third = manipulations(&report.events)
        .into_iter()
        .find_map(|e| match e {
            PlanEvent::Manipulation {
                step: 3, applied, ..
            } => Some(*applied),
            _ => None,
        })
        .unwrap();
    assert!((third.F_r - 0.029).abs() < 0.0005, "F {}", third.F_r);
    assert!((third.S_r - 0.099).abs() < 0.0005, "S {}", third.S_r);
    let (report, _) = plan(&paper, &scenario("paper-1.toml"), ReferenceMode::Paper).unwrap();
    assert!(report.finished, "the walk must end standing");
    let (t, before, after) = manipulations(&report.events)
        .into_iter()
        .find_map(|e| match e {
            PlanEvent::Manipulation {
                t,
                reason: "command_change",
                remaining_before,
                T,
                ..
            } => Some((*t, *remaining_before, *T)),
            _ => None,
        })
        .unwrap();
    assert!((t - 2.2).abs() < 0.003, "the change at {t} s");
    assert!(
        (before - 0.2).abs() < 0.006 && after < 0.12,
        "{before} → {after} s"
    );
}

/// A partial configuration without `base = "default"`, or with a key the default lacks, is an
/// error that names what is wrong.
#[test]
fn a_preset_must_name_its_base_and_only_known_keys() {
    let p = Path::new("preset.toml");
    let missing = Config::from_toml_str("[gait]\nstart_duration = 0.4\n", p).unwrap_err();
    assert!(missing.to_string().contains("missing field"), "{missing}");
    let unknown = Config::from_toml_str("base = \"default\"\n[gait]\nstart_durations = 0.4\n", p)
        .unwrap_err();
    assert!(
        unknown.to_string().contains("gait.start_durations"),
        "{unknown}"
    );
    let base = Config::from_toml_str("base = \"paper\"\n", p).unwrap_err();
    assert!(base.to_string().contains("`base`"), "{base}");
    let bad =
        Config::from_toml_str("base = \"default\"\n[gait]\nstart_duration = -1\n", p).unwrap_err();
    assert!(bad.to_string().contains("start_duration"), "{bad}");
}

// ---------------------------------------------------------------------------------------------
// Swing foot: no jump when the target or T changes mid-swing.

#[test]
fn swing_foot_has_no_jump_when_target_or_time_changes() {
    let dt = 0.005;
    // The shipped swing shape.
    let shape = config().controller().swing_shape();
    let mut foot = SwingFoot::at_rest(capwalk::walking::geometry::Pose2::new(-0.04, -0.074, 0.0));
    let target_a = capwalk::walking::geometry::Pose2::new(0.04, -0.074, 0.0);
    let target_b = capwalk::walking::geometry::Pose2::new(0.09, -0.1, 0.2);
    let mut t = 0.0;
    for _ in 0..30 {
        foot.advance(target_a, t, 0.4 - t, dt, &shape);
        t += dt;
    }
    let before = foot;
    // New target and a shorter step.
    foot.advance(target_b, t, 0.3 - t, dt, &shape);
    let jerk_bound = 5000.0; // m/s³: generous for a 0.15 s re-plan
    for (b, a) in [
        (before.x, foot.x),
        (before.y, foot.y),
        (before.z, foot.z),
        (before.yaw, foot.yaw),
    ] {
        let predicted_p = b.p + b.v * dt + 0.5 * b.a * dt * dt;
        assert!((a.p - predicted_p).abs() <= jerk_bound * dt.powi(3) / 6.0 + 1e-12);
        assert!((a.v - (b.v + b.a * dt)).abs() <= jerk_bound * dt * dt / 2.0 + 1e-12);
    }
    // It still lands on the new target at the new time.
    t += dt;
    while t < 0.3 - 1e-9 {
        foot.advance(target_b, t, 0.3 - t, dt, &shape);
        t += dt;
    }
    assert!(
        (foot.x.p - 0.09).abs() < 1e-9 && (foot.y.p + 0.1).abs() < 1e-9 && foot.z.p.abs() < 1e-9
    );
}

// ---------------------------------------------------------------------------------------------
// Start and stop.

#[test]
fn walks_from_standing_and_stops_to_standing_smoothly() {
    let (scenario, mut controller) = controller_for("paper-1.toml", ReferenceMode::Paper);
    let mut worst_outside = 0.0f64;
    let mut last_com = None;
    let mut largest_com_step = 0.0f64;
    run_ideal(&mut controller, &scenario, |out| {
        // The nominal ZMP never leaves the support polygon.
        let z = out.nominal.zmp;
        let c = out.support_polygon.clip(z);
        worst_outside = worst_outside.max(((c[0] - z[0]).powi(2) + (c[1] - z[1]).powi(2)).sqrt());
        if let Some(p) = last_com {
            let [a, b]: [f64; 2] = p;
            largest_com_step = largest_com_step
                .max(((out.target_com[0] - a).powi(2) + (out.target_com[1] - b).powi(2)).sqrt());
        }
        last_com = Some([out.target_com[0], out.target_com[1]]);
    })
    .expect("ends standing");
    assert!(
        worst_outside < 1e-9,
        "nominal ZMP left the support polygon by {worst_outside} m"
    );
    assert!(
        largest_com_step < 0.003,
        "target COM moved {largest_com_step} m in one tick"
    );
    let out = controller.output();
    assert_eq!(out.phase, PhaseKind::Standing);
    // At rest between the feet.
    let n = out.nominal;
    let mid = [
        (out.footholds[0].x + out.footholds[1].x) / 2.0,
        (out.footholds[0].y + out.footholds[1].y) / 2.0,
    ];
    assert!(n.com_velocity[0].abs() < 1e-9 && n.com_velocity[1].abs() < 1e-9);
    assert!((n.com[0] - mid[0]).abs() < 1e-6 && (n.com[1] - mid[1]).abs() < 1e-6);
}

// ---------------------------------------------------------------------------------------------
// No allocation in the control tick.

#[test]
fn the_control_tick_does_not_allocate() {
    let (scenario, mut controller) = controller_for("paper-2.toml", ReferenceMode::Paper);
    let mut run = capwalk::input::script::ScriptedRun::new(&scenario);
    let mut ticks = 0;
    let mut modified = false;
    loop {
        let request = run.request(&scenario, controller.output());
        // With encoders and an IMU, so that the swing ankle levelling runs too.
        let mut m = controller.ideal_measurement();
        m.body = Some(capwalk::controller::BodyMeasurement {
            joints: controller.output().joints,
            torso_roll_rad: 0.01,
            torso_pitch_rad: -0.02,
        });
        let before = allocations();
        let out = controller.tick(&request, &m);
        let after = allocations();
        assert_eq!(after, before, "tick {} allocated", out.tick);
        modified |= out
            .events
            .iter()
            .any(|e| matches!(e, WalkEvent::Manipulation(x) if x.outcome == Outcome::Modified));
        ticks += 1;
        if run.observe(out) || ticks > 20_000 {
            break;
        }
    }
    assert!(modified, "the run exercised Algorithm 1");
}

// ---------------------------------------------------------------------------------------------
// Shipped files and bad input.

#[test]
fn every_shipped_scenario_parses_and_plans() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios");
    let mut n = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
            config().limits.check(&s.initial).unwrap();
            for c in &s.commands {
                config()
                    .limits
                    .check(&c.command)
                    .unwrap_or_else(|e| panic!("{}:{}: {e}", path.display(), c.line));
            }
            plan(&config(), &s, ReferenceMode::Paper)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            n += 1;
        }
    }
    assert!(n >= 2);
}

#[test]
fn bad_config_values_name_their_key() {
    let text = capwalk::config::DEFAULT_TOML.replace("p_max = 0.03", "p_max = -0.05");
    let err = Config::from_toml_str(&text, Path::new("x.toml")).unwrap_err();
    assert!(
        matches!(err, ConfigError::Invalid { key: "region", .. }),
        "{err}"
    );
    let text = capwalk::config::DEFAULT_TOML.replace("t_min = 0.05", "t_min = -1");
    let err = Config::from_toml_str(&text, Path::new("x.toml")).unwrap_err();
    assert!(err.to_string().contains("feasibility.t_min"), "{err}");
    let text = capwalk::config::DEFAULT_TOML
        .replace("bisection_iterations = 10", "bisection_iterations = 0");
    let err = Config::from_toml_str(&text, Path::new("x.toml")).unwrap_err();
    assert!(err.to_string().contains("bisection_iterations"), "{err}");
    let text = capwalk::config::DEFAULT_TOML.replace("dt = 0.005", "dt = \"fast\"");
    let err = Config::from_toml_str(&text, Path::new("x.toml")).unwrap_err();
    assert!(err.to_string().contains("dt"), "{err}");
    let text = capwalk::config::DEFAULT_TOML.replace("zc = ", "zc_typo = ");
    assert!(Config::from_toml_str(&text, Path::new("x.toml")).is_err());
    // A stated Zc that disagrees with the model is caught when the controller is built.
    let mut c = config();
    c.posture.zc += 0.01;
    let err = Controller::new(&c, &RunChoices::from_config(&c)).unwrap_err();
    assert!(err.to_string().contains("posture.zc"), "{err}");
}

#[test]
fn a_calibration_for_another_robot_or_with_absurd_offsets_is_refused_by_path_and_key() {
    let other = "base = \"default\"\n[model]\nrobot = \"op3\"\n";
    let err = Config::from_toml_str(other, Path::new("cal.toml")).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("cal.toml") && text.contains("robot"),
        "{text}"
    );
    let absurd = "base = \"default\"\n[model]\ntorso_com_offset = [0.3, 0.0, 0.0]\n";
    let err = Config::from_toml_str(absurd, Path::new("cal.toml")).unwrap_err();
    assert!(
        matches!(
            err,
            ConfigError::Invalid {
                key: "model.torso_com_offset",
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("cal.toml"), "{err}");
    let nan = "base = \"default\"\n[model]\ntorso_com_offset = [nan, 0.0, 0.0]\n";
    assert!(Config::from_toml_str(nan, Path::new("cal.toml")).is_err());
    // A sound one moves the controller's model COM by the torso's share of the offset.
    let good = "base = \"default\"\n[model]\ntorso_com_offset = [0.02, 0.0, 0.0]\n";
    let c = Config::from_toml_str(good, Path::new("cal.toml")).unwrap();
    let shifted = c.model.robot_model().unwrap();
    let plain = config().model.robot_model().unwrap();
    let torso = |m: &capwalk::model::RobotModel| m.links()[0].com.x;
    assert!((torso(&shifted) - torso(&plain) - 0.02).abs() < 1e-12);
}

#[test]
fn bad_servo_values_name_their_key() {
    let text = capwalk::config::DEFAULT_TOML.replace(
        "legs = { p = 254, i = 0, d = 0 }",
        "legs = { p = 300, i = 0, d = 0 }",
    );
    let err = Config::from_toml_str(&text, Path::new("x.toml")).unwrap_err();
    assert!(err.to_string().contains("legs"), "{err}");
    let text =
        capwalk::config::DEFAULT_TOML.replace("battery_voltage = 11.1", "battery_voltage = 40");
    let err = Config::from_toml_str(&text, Path::new("x.toml")).unwrap_err();
    assert!(
        matches!(
            err,
            ConfigError::Invalid {
                key: "servo.battery_voltage",
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn malformed_scenarios_fail_with_file_line_and_reason() {
    let good = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/paper-1.toml"),
    )
    .unwrap();
    let cases = [
        (
            good.replace("after_step = 4\n", "after_step = 4\ntime = 3.0\n"),
            "exactly one trigger",
        ),
        (
            good.replace("units = \"paper\"", "units = \"inches\""),
            "units",
        ),
        (
            good.replace("region = \"paper\"", "region = \"huge\""),
            "region",
        ),
        (
            good.replace(
                "c = [0.4, 0.4, 0.4, 0.4, 4, 4, 7.4, 10.4, 0, 0]",
                "c = [0.4, 0.4, 0.4, 0.4, 4, 4, 7.4, 0, 0]",
            ),
            "",
        ),
        (
            good.replace(
                "c = [0.4, 0.4, 0.4, 0.4, 1, 1, 7.4, 8.4, 0, 0]",
                "c = [0.4, -0.4, 0.4, 0.4, 1, 1, 7.4, 8.4, 0, 0]",
            ),
            "single-support",
        ),
        (format!("{good}\n[[push]]\ntime = 1.0\n"), "impulse"),
        (
            format!("{good}\n[[push]]\ntime = 1.0\nimpulse = [0.0, 50.0]\n"),
            "±10 N·s",
        ),
    ];
    for (text, reason) in cases {
        match Scenario::from_toml_str(&text, Path::new("bad.toml")) {
            Err(ScenarioError::Invalid {
                line, reason: r, ..
            }) => {
                assert!(line > 1, "line {line}: {r}");
                assert!(r.contains(reason), "{r}");
                let shown = Scenario::from_toml_str(&text, Path::new("bad.toml"))
                    .unwrap_err()
                    .to_string();
                assert!(shown.starts_with(&format!("bad.toml:{line}: ")), "{shown}");
            }
            other => panic!("expected an error for {reason:?}, got {other:?}"),
        }
    }
}

/// A controller of the shipped configuration and the request to walk its initial command.
/// Walks `controller` on the ideal measurement into its first single support.
fn into_first_single_support(controller: &mut Controller, walk: &WalkRequest) {
    let mut ticks = 0;
    while controller.output().phase != PhaseKind::SingleSupport {
        let m = controller.ideal_measurement();
        controller.tick(walk, &m);
        ticks += 1;
        assert!(ticks < 1000, "no single support");
    }
}

fn walking_controller(config: &Config) -> (Controller, WalkRequest) {
    let controller = Controller::new(config, &RunChoices::from_config(config)).unwrap();
    let walk = WalkRequest {
        walk: true,
        command: config.initial_command(),
    };
    (controller, walk)
}

/// Swing ankle levelling in the controller: with the swing hip and knee lagging their goals (as
/// the encoders say), the swing ankle's goal changes so that the sole, once the ankle gets there,
/// has the slope of the sole the controller would command without the lag.
#[test]
fn a_lagging_swing_hip_moves_the_swing_ankle_to_keep_the_sole_level() {
    let config = config();
    let (mut plain, walk) = walking_controller(&config);
    let (mut lagging, _) = walking_controller(&config);
    // Into a single support, past the levelling's 0.1 s fade-in.
    let swing = loop {
        let m = plain.ideal_measurement();
        let a = plain.tick(&walk, &m).clone();
        let b = lagging.tick(&walk, &m).clone();
        assert_eq!(a.joints, b.joints, "no body measurement, no levelling");
        if let Some(side) = a.swing
            && a.phase_elapsed_s > 0.15
            && a.step >= 2
        {
            break side;
        }
        assert!(a.t_s < 10.0, "no single support");
    };
    let m = plain.ideal_measurement();
    let previous = lagging.output().joints;
    let [_, _, hip, knee, ankle, _] = capwalk::model::JointId::leg(swing);
    let mut measured = previous;
    measured[hip] += 0.2;
    measured[knee] -= 0.1;
    let with_body = capwalk::controller::Measurement {
        body: Some(capwalk::controller::BodyMeasurement {
            joints: measured,
            torso_roll_rad: 0.0,
            torso_pitch_rad: config.posture.torso_pitch,
        }),
        ..m
    };
    let a = plain.tick(&walk, &m).joints;
    let b = lagging.tick(&walk, &with_body).joints;
    assert!((b[ankle] - a[ankle]).abs() > 0.02, "the ankle did not move");
    // The sole's x axis in the torso frame: commanded, and with the lag and the levelled ankle.
    let model = capwalk::model::RobotModel::darwin_op().unwrap();
    let slope = |q: &capwalk::model::Joints<f64>| {
        let mut poses = model.link_poses();
        model.forward_kinematics(&nalgebra::Isometry3::identity(), q, &mut poses);
        (model.sole_pose(swing, &poses).rotation * nalgebra::Vector3::x()).z
    };
    let mut reached = b;
    reached[hip] = a[hip] + 0.2;
    reached[knee] = a[knee] - 0.1;
    assert!(
        (slope(&reached) - slope(&a)).abs() < 1e-9,
        "sole slope {} against {}",
        slope(&reached),
        slope(&a)
    );
    let mut unlevelled = reached;
    unlevelled[ankle] = a[ankle];
    assert!((slope(&unlevelled) - slope(&a)).abs() > 0.02);
}

/// Ten ticks on `m`: every output finite; the `MeasurementRejected` events counted.
fn rejections(
    controller: &mut Controller,
    walk: &WalkRequest,
    m: &capwalk::controller::Measurement,
) -> usize {
    let mut rejected = 0;
    for _ in 0..10 {
        let out = controller.tick(walk, m);
        rejected += count(out, |e| matches!(e, WalkEvent::MeasurementRejected { .. }));
        assert!(out.target_com.iter().all(|v| v.is_finite()));
        assert!(out.joints.0.iter().all(|v| v.is_finite()));
        assert!(
            out.sole_tilt
                .iter()
                .all(|t| t.roll.is_finite() && t.pitch.is_finite())
        );
    }
    rejected
}

#[test]
fn bad_measurements_and_bad_commands_are_rejected_once_and_lose_nothing() {
    let config = config();
    let (mut controller, walk) = walking_controller(&config);
    for _ in 0..300 {
        let m = controller.ideal_measurement();
        controller.tick(&walk, &m);
    }
    let nan = capwalk::controller::Measurement {
        cp: [f64::NAN, 0.0],
        zmp: Some([0.0, f64::INFINITY]),
        feet: [None; 2],
        body: None,
    };
    assert_eq!(rejections(&mut controller, &walk, &nan), 1);
    // A finite CP and ZMP with a non-finite foot CoP is rejected too (a new spell: one event),
    // and the sole targets stay finite.
    let good = controller.ideal_measurement();
    controller.tick(&walk, &good);
    let bad_foot = capwalk::controller::Measurement {
        feet: [
            Some(capwalk::controller::FootPressure {
                cop: [f64::NAN, 0.0],
                load_n: 28.0,
            }),
            Some(capwalk::controller::FootPressure {
                cop: [0.0, 0.0],
                load_n: f64::INFINITY,
            }),
        ],
        ..good
    };
    assert_eq!(rejections(&mut controller, &walk, &bad_foot), 1);
    // A non-finite encoder angle or torso attitude too (they feed the swing ankle levelling).
    controller.tick(&walk, &good);
    let mut joints = capwalk::model::Joints::splat(0.1);
    joints[capwalk::model::JointId::LKnee] = f64::NAN;
    let bad_body = capwalk::controller::Measurement {
        body: Some(capwalk::controller::BodyMeasurement {
            joints,
            torso_roll_rad: 0.0,
            torso_pitch_rad: f64::INFINITY,
        }),
        ..good
    };
    assert_eq!(rejections(&mut controller, &walk, &bad_body), 1);
    // A bad command: reported once; a stop sent with it still stops.
    let mut bad = config.initial_command();
    bad.timing.single_support[0] = f64::NAN;
    let stop = WalkRequest {
        walk: false,
        command: bad,
    };
    let mut reported = 0;
    for _ in 0..2000 {
        let m = controller.ideal_measurement();
        let out = controller.tick(&stop, &m);
        reported += count(out, |e| matches!(e, WalkEvent::CommandRejected { .. }));
        if out.phase == PhaseKind::Standing {
            break;
        }
    }
    assert_eq!(reported, 1);
    assert_eq!(controller.output().phase, PhaseKind::Standing);
}

/// Turning from stepping in place needs the COM to move a fraction of a millimetre sagittally,
/// from rest to rest: no constant P does that, so the sagittal axis falls back to a step function
/// (regression: every turn from standing was "infeasible: previous command kept").
#[test]
fn turning_from_stepping_in_place_is_feasible() {
    let lipm = lipm();
    let limits = limits(ZmpRegion::PAPER);
    let previous = Command::from_paper_units([0.4, 0.4, 0.4, 0.4, 0.0, 0.0, 7.4, 7.4, 0.0, 0.0]);
    let mut turn = previous;
    turn.placement.turn = [0.17, 0.17];
    let d = DesiredStates::of(&lipm, &previous).unwrap();
    let situation = Situation {
        state: d.start_of_swing(&lipm, &previous, Side::Right),
        swing: Side::Right,
        elapsed_s: 0.0,
        landing_offset: [0.0; 2],
        swing_from: [0.0; 2],
        reach: None,
    };
    match decide(&lipm, &limits, &situation, &previous, &turn) {
        Decision::AsCommanded { plan } => {
            assert!(
                plan.p_switch_s < plan.duration_s,
                "a sagittal step function: {plan:?}"
            );
            let desired = DesiredStates::of(&lipm, &turn)
                .unwrap()
                .end_of_swing(Side::Right);
            let landed = integrate_by_ticks(&lipm, &plan, situation.state);
            assert!(landed.distance(&desired) < 1e-9);
        }
        other => panic!("turning in place should be feasible, got {other:?}"),
    }
}

// ---------------------------------------------------------------------------------------------
// Ankle damping, end to end through the controller and the IK.

/// In single support, a support-foot CoP behind and to the left of p_d tilts the commanded
/// support sole toe-down and right-edge-down (which moves the CoP forward and right); the swing
/// foot is not tilted; the joint targets put the sole there.
#[test]
fn a_cop_behind_and_left_of_the_desired_zmp_tilts_the_support_sole_toe_and_right_edge_down() {
    let (mut controller, walk) = walking_controller(&config());
    into_first_single_support(&mut controller, &walk);
    let swing = controller.output().swing.unwrap();
    let support = swing.other();
    let model = controller.model().clone();
    for _ in 0..20 {
        let out = controller.output();
        let p_d = out.desired_zmp;
        let pose = out.footholds[support.index()];
        // 1 cm behind and 1 cm left of p_d, in the support foot's frame.
        let local = pose.inverse_transform_point(p_d);
        let cop = [local[0] - 0.01, local[1] + 0.01];
        let mut m = controller.ideal_measurement();
        m.feet[support.index()] = Some(capwalk::controller::FootPressure { cop, load_n: 28.0 });
        controller.tick(&walk, &m);
    }
    let out = controller.output();
    assert_eq!(out.phase, PhaseKind::SingleSupport);
    let tilt = out.sole_tilt[support.index()];
    // Tilt rate = load · CoP error / damping: 28 N · 1 cm / D over 0.1 s, less the leak and
    // the clipping of p_d inside the FSR rectangle (at D 2.0 this test measures pitch 0.012 and
    // roll 0.0071 rad against 0.014: 0.85 and 0.51 of it).
    let unleaked = 28.0 * 0.01 / config().ankle_damping.damping_nms_per_rad * 0.1;
    assert!(
        tilt.pitch > 0.4 * unleaked && tilt.roll > 0.4 * unleaked,
        "{tilt:?} against {unleaked}"
    );
    assert_eq!(out.sole_tilt[swing.index()].pitch, 0.0);
    assert_eq!(out.sole_tilt[swing.index()].roll, 0.0);
    // The commanded sole: its x axis points down at the toe, its y axis down at the right (−y)
    // edge, i.e. up at the left one.
    let mut poses = model.link_poses();
    model.forward_kinematics(&out.world_from_torso, &out.joints, &mut poses);
    let sole = model.sole_pose(support, &poses);
    let x = sole.rotation * nalgebra::Vector3::x();
    let y = sole.rotation * nalgebra::Vector3::y();
    assert!(x.z < -0.005 && y.z > 0.005, "sole x {x:?}, y {y:?}");
}

/// `zmp_control.clip_margin_m`: with the measured CP far outside the support sole, the desired ZMP
/// is clipped to the sole's edge at 0 (the default and the paper's) and to the sole shrunk by the
/// margin on every side otherwise; the ZMP controller then pushes for the clipped one.
#[test]
fn the_desired_zmp_is_clipped_the_margin_inside_the_sole() {
    // The desired ZMP's farthest forward and outward over 10 ticks, support foot frame, m.
    let outermost = |margin: f64| -> [f64; 2] {
        let mut c = config();
        c.zmp_control.clip_margin_m = margin;
        let (mut controller, walk) = walking_controller(&c);
        into_first_single_support(&mut controller, &walk);
        let support = controller.output().swing.unwrap().other();
        let mut far = [f64::NEG_INFINITY; 2];
        for _ in 0..10 {
            // The CP 10 cm ahead of and 10 cm outward of the support foot: no sole holds it.
            let pose = controller.output().footholds[support.index()];
            let mut m = controller.ideal_measurement();
            m.cp = pose.transform_point([0.1, 0.1 * support.outward()]);
            controller.tick(&walk, &m);
            let out = controller.output();
            assert_eq!(out.phase, PhaseKind::SingleSupport);
            assert!(out.zmp_clipped);
            let local = pose.inverse_transform_point(out.desired_zmp);
            far = [
                far[0].max(local[0]),
                far[1].max(support.outward() * local[1]),
            ];
        }
        far
    };
    let at_edge = outermost(0.0);
    let inside = outermost(0.01);
    // The sole (darwin-op.md §1.6): 105 mm long, its toe 51 mm ahead of the ankle; 66 mm wide,
    // its outer edge 44 mm outboard.
    assert!(
        (0.045..0.06).contains(&at_edge[0]) && (0.035..0.05).contains(&at_edge[1]),
        "{at_edge:?} is not the sole's toe and outer edge"
    );
    for i in 0..2 {
        assert!(
            (inside[i] - (at_edge[i] - 0.01)).abs() < 1e-9,
            "{inside:?} is not 1 cm inside {at_edge:?}"
        );
    }
}

/// What [`pushed_step`] saw: the step adjustments, step 4's commanded and adjusted landing, and
/// where it landed.
type PushedStep = (
    Vec<capwalk::walking::events::StepAdjustment>,
    Option<(
        capwalk::walking::geometry::Pose2,
        capwalk::walking::geometry::Pose2,
    )>,
    Option<capwalk::walking::geometry::Pose2>,
);

/// Steps in place on the ideal measurement; from 0.1 s into step 4's single support to its end
/// the measured CP is `offset` (world, m) off the nominal one (a push the sole cannot hold).
/// Returns the step adjustments, the commanded and adjusted landing of step 4 and where it landed.
fn pushed_step(enabled: bool, offset: [f64; 2]) -> PushedStep {
    pushed_step_measured(enabled, offset, |_, _| {})
}

/// [`pushed_step`] with `measured` also changing the measurement (given the swing side) while
/// the CP is off.
fn pushed_step_measured(
    enabled: bool,
    offset: [f64; 2],
    measured: impl Fn(&mut capwalk::controller::Measurement, Side),
) -> PushedStep {
    let mut c = config();
    c.step_adjustment.enabled = enabled;
    let mut controller = Controller::new(&c, &RunChoices::from_config(&c)).unwrap();
    let request = WalkRequest {
        walk: true,
        command: c.initial_command(),
    };
    let (mut adjustments, mut targets, mut landed) = (Vec::new(), None, None);
    for _ in 0..1200 {
        let mut m = controller.ideal_measurement();
        let out = controller.output();
        if out.step == 4 && out.phase == PhaseKind::SingleSupport && out.phase_elapsed_s >= 0.1 {
            m.cp = [m.cp[0] + offset[0], m.cp[1] + offset[1]];
            if let Some(swing) = out.swing {
                measured(&mut m, swing);
            }
        }
        let out = controller.tick(&request, &m);
        for e in out.events.iter() {
            match e {
                WalkEvent::StepAdjusted(a) => adjustments.push(*a),
                WalkEvent::Landing { step: 4, pose, .. } => landed = Some(*pose),
                _ => {}
            }
        }
        if out.step == 4
            && let (Some(cmd), Some(adj)) = (out.commanded_target, out.swing_target)
        {
            targets = Some((cmd, adj));
        }
        if landed.is_some() {
            break;
        }
    }
    (adjustments, targets, landed)
}

/// No step is adjusted while the robot does not stand on the support foot: the swing foot bearing
/// more of it, or no foot reading a load (no measured ZMP). With the load on the support foot the
/// same CP error moves the landing.
#[test]
fn no_step_is_adjusted_while_the_support_foot_does_not_bear_the_robot() {
    use capwalk::controller::FootPressure;
    let loaded = FootPressure {
        cop: [0.0, 0.0],
        load_n: 28.0,
    };
    let offset = [0.0, 0.06];
    let on_support = pushed_step_measured(true, offset, |m, swing| {
        m.feet[swing.other().index()] = Some(loaded);
    });
    assert!(
        !on_support.0.is_empty(),
        "no adjustment on the support foot"
    );
    let on_swing = pushed_step_measured(true, offset, |m, swing| {
        m.feet[swing.index()] = Some(loaded);
    });
    assert!(on_swing.0.is_empty(), "adjusted on the swing foot");
    let on_nothing = pushed_step_measured(true, offset, |m, _| m.zmp = None);
    assert!(on_nothing.0.is_empty(), "adjusted with no foot loaded");
}

#[test]
fn a_pushed_step_lands_where_the_cp_goes_in_each_direction() {
    let c = config();
    let sa = c.step_adjustment;
    // Step 4 swings the left leg (the right one swings first): +y is towards the swing foot.
    for dir in [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]] {
        // 6 cm: beyond the sole's edge in every direction.
        let offset = [0.06 * dir[0], 0.06 * dir[1]];
        let (adjustments, targets, landed) = pushed_step(true, offset);
        assert!(!adjustments.is_empty(), "{dir:?}: no adjustment");
        assert!(adjustments.iter().all(|a| a.step == 4));
        let (commanded, adjusted) = targets.expect("step 4 had a target");
        let landed = landed.expect("step 4 landed");
        assert!(
            (landed.x - adjusted.x).abs() < 1e-9 && (landed.y - adjusted.y).abs() < 1e-9,
            "{dir:?}: lands where adjusted"
        );
        let moved = [landed.x - commanded.x, landed.y - commanded.y];
        assert!(
            moved[0] * dir[0] + moved[1] * dir[1] > 0.005,
            "{dir:?}: the landing moved {moved:?}"
        );
        // Inside the reach box around the right (support) foot, which stands at y = −3.7 cm.
        let rel = [landed.x, landed.y + 0.5 * c.posture.stance_width];
        assert!(rel[0].abs() <= sa.max_forward + 1e-9, "{dir:?}: {rel:?}");
        assert!(
            rel[1] >= sa.min_side - 1e-9 && rel[1] <= sa.max_side + 1e-9,
            "{dir:?}: the feet cross or part too far: {rel:?}"
        );
    }
    // Towards the support foot the swing foot can go no closer than min_side: the box says so.
    let (adjustments, _, _) = pushed_step(true, [0.0, -0.1]);
    assert!(
        adjustments
            .iter()
            .any(|a| a.limit == Some(capwalk::walking::step_adjustment::AdjustLimit::Reach)),
        "{adjustments:?}"
    );
}

#[test]
fn without_a_push_or_with_adjustment_off_the_commanded_footsteps_stay() {
    let (adjustments, targets, _) = pushed_step(true, [0.0, 0.0]);
    assert!(adjustments.is_empty(), "{adjustments:?}");
    let (commanded, adjusted) = targets.unwrap();
    assert_eq!(commanded, adjusted);
    let (adjustments, targets, landed) = pushed_step(false, [0.0, 0.06]);
    assert!(adjustments.is_empty());
    let (commanded, adjusted) = targets.unwrap();
    assert_eq!(commanded, adjusted);
    assert_eq!(landed.unwrap(), commanded);
}

#[test]
fn an_adjustment_the_ik_cannot_reach_is_refused_for_the_next_best_foothold() {
    let mut c = config();
    c.step_adjustment.enabled = true;
    let controller = Controller::new(&c, &RunChoices::from_config(&c)).unwrap();
    let mut walker = controller.walker().clone();
    let command = c.initial_command();
    let mut events = Events::default();
    while !(walker.phase() == PhaseKind::SingleSupport && walker.phase_elapsed_s() >= 0.1) {
        walker.request(true, &command, &mut events);
        walker.advance(c.control.dt, &mut events);
    }
    events.clear();
    // The CP 10 cm ahead of the nominal one; the "IK" reaches no more than 2 cm ahead of the
    // support foot.
    let cp = walker.nominal().cp;
    let support = walker.frame_pose();
    let mut reachable = |s: capwalk::walking::geometry::Pose2,
                         l: capwalk::walking::geometry::Pose2| {
        s.inverse_transform_point([l.x, l.y])[0] <= 0.02
    };
    walker.adjust_step([cp[0] + 0.1, cp[1]], &mut reachable, &mut events);
    let adjusted: Vec<_> = events
        .iter()
        .filter_map(|e| match e {
            WalkEvent::StepAdjusted(a) => Some(*a),
            _ => None,
        })
        .collect();
    let [a] = adjusted.as_slice() else {
        panic!("one adjustment: {adjusted:?}");
    };
    assert_eq!(
        a.limit,
        Some(capwalk::walking::step_adjustment::AdjustLimit::Ik)
    );
    assert!(a.to_string().contains("refused: next best foothold"), "{a}");
    let ahead = support.inverse_transform_point([a.after.x, a.after.y])[0];
    assert!(
        ahead > 0.0 && ahead <= 0.02,
        "the next best foothold: {ahead} m ahead"
    );
    assert_eq!(walker.swing_target(), Some(a.after));
}

#[test]
fn the_rest_of_a_plan_continues_it_exactly() {
    let lipm = lipm();
    let plan = ZmpPlan {
        p: 0.01,
        p_switch_s: 0.3,
        q: 0.02,
        duration_s: 0.4,
        switch_s: 0.15,
    };
    let w0 = PlanarState::from_array([0.0, 0.01, 0.02, -0.01]);
    let tau0 = 0.2;
    let rest = plan.rest_from(tau0, 0.2);
    let whole = plan.propagate(&lipm, w0, 0.4).to_array();
    let split = rest
        .propagate(&lipm, plan.propagate(&lipm, w0, tau0), 0.2)
        .to_array();
    for (a, b) in whole.iter().zip(split) {
        assert!((a - b).abs() < 1e-12, "{whole:?} vs {split:?}");
    }
    // From 0.2 s on: the sagittal P then −P; the lateral switch is past, only −Q is left.
    assert_eq!(plan.sagittal().range_from(tau0), [-0.01, 0.01]);
    assert_eq!(plan.lateral().range_from(tau0), [-0.02, -0.02]);
}

/// A change in the last `gait.late_change_s` of a single support waits for the next step's
/// start (the step in progress lands as planned); one earlier in the step applies at once; with
/// 0 (the paper preset) the late one applies at once too.
#[test]
fn a_late_change_waits_for_the_next_step_and_an_early_one_applies_at_once() {
    // (late_change_s, late_change_share, single support, single support left when the change
    // comes) → (manipulated at once, applied by the next step's start). `gait.late_change_share`:
    // in a 0.8 s single support 0.25 s left is late at 0.35 (0.28 s), not at 0 (0.15 s alone); a
    // 0.4 s step is as `late_change_s` has it (0.14 s < 0.15 s).
    for (late_s, share, t_ss, remaining_s, expected, case) in [
        (0.2, 0.0, 0.4, 0.3, (true, true), "early: at once"),
        (0.2, 0.0, 0.4, 0.1, (false, true), "late: at the next step"),
        (0.0, 0.0, 0.4, 0.1, (true, true), "0: at once"),
        (0.15, 0.35, 0.8, 0.25, (false, true), "slow step: waits"),
        (0.15, 0.0, 0.8, 0.25, (true, true), "share 0: at once"),
        (0.15, 0.35, 0.4, 0.16, (true, true), "0.4 s step: at once"),
        (0.15, 0.35, 0.4, 0.12, (false, true), "0.4 s step: waits"),
    ] {
        assert_eq!(
            late_change(late_s, share, t_ss, remaining_s),
            expected,
            "{case}"
        );
    }
}

/// Walks the default controller at single supports of `t_ss` s into the first single support,
/// to `remaining_s` before its end, then asks for 4 cm steps: whether the change was manipulated
/// at once, and whether the next step's start applied it.
fn late_change(late_change_s: f64, share: f64, t_ss: f64, remaining_s: f64) -> (bool, bool) {
    {
        let mut config = config();
        config.gait.late_change_s = late_change_s;
        config.gait.late_change_share = share;
        config.gait.initial_command[0] = t_ss;
        config.gait.initial_command[1] = t_ss;
        let (mut c, walk) = walking_controller(&config);
        let mut forward = walk;
        forward.command.placement.forward = [0.04, 0.04];
        // Into the first single support, to `remaining_s` before its end.
        let mut ticks = 0;
        while !(c.output().phase == PhaseKind::SingleSupport
            && c.output().phase_remaining_s <= remaining_s + 1e-9)
        {
            let m = c.ideal_measurement();
            c.tick(&walk, &m);
            ticks += 1;
            assert!(ticks < 2000, "no single support");
        }
        let step = c.output().step;
        let m = c.ideal_measurement();
        c.tick(&forward, &m);
        // Manipulated now (Algorithm 1 may still keep the previous command this late).
        let now = count(c.output(), |e| {
            matches!(e, WalkEvent::Manipulation(m)
                if m.reason == capwalk::walking::events::ManipulationReason::CommandChange)
        }) == 1;
        // On to the next single support.
        while c.output().step == step || c.output().phase != PhaseKind::SingleSupport {
            let m = c.ideal_measurement();
            c.tick(&forward, &m);
        }
        let next = c.output().applied.placement.forward[0] > 1e-6;
        (now, next)
    }
}

/// Step timing in long single supports (`step_adjustment.timing_long_s`): with the CP pushed
/// 7 cm back 0.3 s into a 0.84 s single support (2.5 cm past the heel's hold, the sole less 8 mm),
/// the swing foot lands sooner than planned; with 0 (and `timing` off) it lands when planned, as
/// it does in a 0.4 s single support either way.
#[test]
fn a_push_in_a_long_single_support_lands_sooner() {
    // How long step 4's single support lasted.
    let single_support = |t_ss: f64, timing_long_s: f64| -> f64 {
        let mut c = config();
        c.step_adjustment.enabled = true;
        c.step_adjustment.timing = false;
        c.step_adjustment.timing_long_s = timing_long_s;
        c.gait.initial_command[0] = t_ss;
        c.gait.initial_command[1] = t_ss;
        let mut controller = Controller::new(&c, &RunChoices::from_config(&c)).unwrap();
        let request = WalkRequest {
            walk: true,
            command: c.initial_command(),
        };
        let mut start = None;
        for _ in 0..4000 {
            let mut m = controller.ideal_measurement();
            let out = controller.output();
            if out.step == 4 && out.phase == PhaseKind::SingleSupport {
                start.get_or_insert(out.t_s);
                if out.phase_elapsed_s >= 0.3 {
                    m.cp[0] -= 0.07;
                }
            }
            let out = controller.tick(&request, &m);
            if out.step == 4 && out.phase != PhaseKind::SingleSupport && start.is_some() {
                return out.t_s - start.unwrap_or(out.t_s);
            }
        }
        panic!("step 4 did not land");
    };
    let sooner = single_support(0.84, 0.6);
    let planned = single_support(0.84, 0.0);
    assert!((planned - 0.84).abs() < 0.011, "{planned}");
    assert!(sooner < planned - 0.05, "{sooner} vs {planned}");
    // A 0.4 s single support is not a long one.
    assert!((single_support(0.4, 0.6) - single_support(0.4, 0.0)).abs() < 1e-9);
}

/// The walker's preview of the swings (what the swing legs' momentum feedforward sees ahead) is
/// what then happens on a held command: in single support the swing in progress is the swing
/// foot's path one period later, and the landing a double support previews is where that foot
/// lands.
#[test]
fn the_swing_preview_is_what_the_walker_then_does() {
    let c = config();
    let controller = Controller::new(&c, &RunChoices::from_config(&c)).unwrap();
    let mut walker = controller.walker().clone();
    let command = c.initial_command();
    let dt = c.control.dt;
    let mut events = Events::default();
    let mut previewed_landing: Option<(Side, [f64; 2])> = None;
    let (mut checked_paths, mut checked_landings) = (0, 0);
    for _ in 0..2000 {
        let before = walker.swing_preview();
        let phase = walker.phase();
        walker.request(true, &command, &mut events);
        walker.advance(dt, &mut events);
        if phase == PhaseKind::SingleSupport && walker.phase() == PhaseKind::SingleSupport {
            let seg = before[0].expect("a swing in progress");
            assert_eq!(Some(seg.side), walker.swing());
            let foot = walker.swing_foot().pose();
            let p = seg.at(dt);
            assert!((p[0] - foot.x).abs() < 1e-9 && (p[1] - foot.y).abs() < 1e-9);
            checked_paths += 1;
        }
        if phase == PhaseKind::DoubleSupport && previewed_landing.is_none() {
            let seg = before[0].expect("the next swing");
            previewed_landing = Some((seg.side, seg.at(seg.start_s + seg.duration_s)));
        }
        if let Some((side, at)) = previewed_landing
            && phase == PhaseKind::SingleSupport
            && walker.phase() == PhaseKind::DoubleSupport
        {
            let landed = walker.feet()[side.index()];
            assert!((landed.x - at[0]).abs() < 1e-9 && (landed.y - at[1]).abs() < 1e-9);
            checked_landings += 1;
            previewed_landing = None;
        }
        events.clear();
    }
    assert!(
        checked_paths > 500 && checked_landings >= 5,
        "{checked_paths} {checked_landings}"
    );
}

/// `feasibility.hold_margin` (random drive 176): stepping in place at 0.4 s, 0.225 s into a
/// single support the stick asks for 0.82 s. Algorithm 1 can take it by holding the ZMP 0.86 cm
/// inwards for the 0.6 s left, 0.64 cm inside the region's inner border: feasible in the paper's
/// region, and the support foot rolled onto its inner edge. With a margin of 12 mm per second held
/// (7.2 mm here) it is infeasible, while the same slow command planned from the start of a single
/// support (the ZMP at the foot's centre) stays feasible.
#[test]
fn a_plan_near_the_border_for_long_is_infeasible_with_a_holding_margin() {
    let lipm = lipm();
    let paper = limits(ZmpRegion::PAPER);
    let quick = Command::from_paper_units([0.4, 0.4, 0.4, 0.4, 0.0, 0.0, 7.4, 7.4, 0.0, 0.0]);
    let slow = Command::from_paper_units([0.82, 0.82, 0.4, 0.4, 0.0, 0.0, 7.4, 7.4, 0.0, 0.0]);
    let start = at_swing_start(&lipm, &quick, Side::Right);
    let elapsed = 0.225;
    let situation = Situation {
        state: lipm.propagate_planar(start.state, [0.0, 0.0], elapsed),
        elapsed_s: elapsed,
        ..start
    };
    let plan = check(&lipm, &paper, &situation, &slow).expect("feasible in the paper's region");
    let lateral = plan.lateral();
    // The left foot supports: inward is −y, and the plan holds Q inwards for the time left.
    let q = lateral.centre + lateral.amplitude;
    assert!((-0.015..-0.005).contains(&q), "Q {q} m");
    assert!(plan.duration_s > 0.5, "T {} s", plan.duration_s);
    let margin = 0.015 + q;
    let held = |mps: f64| Limits {
        hold_margin_mps: mps,
        ..paper
    };
    // A margin that stays under the room left is no bound; one over it is.
    assert_eq!(
        check(
            &lipm,
            &held(0.9 * margin / plan.duration_s),
            &situation,
            &slow
        ),
        Ok(plan)
    );
    assert_eq!(
        check(&lipm, &held(0.012), &situation, &slow),
        Err(Infeasible::Region)
    );
    let from_start = at_swing_start(&lipm, &slow, Side::Right);
    assert!(check(&lipm, &held(0.012), &from_start, &slow).is_ok());
    // The region shrinks towards the foot's centre and not past it.
    let r = ZmpRegion::PAPER.shrunk(0.02);
    let near = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(near(r.p_min, -0.01) && near(r.p_max, 0.01), "{r:?}");
    assert!(r.q_min == 0.0 && near(r.q_max, 0.005), "{r:?}");
}
