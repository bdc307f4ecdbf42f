//! The swing foot (method.md §3.10): from lift-off to landing in the current T, towards a target that
//! may change in mid-swing, with no jump in position, velocity or acceleration.
//!
//! Every period the trajectory is re-planned as a quintic from the foot's current position,
//! velocity and acceleration to the target (zero velocity and acceleration) at the remaining time.
//! A quintic is fixed by its six boundary conditions, so re-planning from a point on the previous
//! quintic towards the same target at the same time reproduces it exactly: nothing changes unless
//! the target or T does. Height: a quintic up to the lift height at the middle of the swing
//! (zero vertical velocity and acceleration there), then one down to the ground at landing,
//! arriving with a downward speed (config `gait.landing_speed`; 0 is a landing at rest), and
//! optionally lifting off with an upward one (config `gait.lift_off_speed`, 0 by default: lifting
//! off at rest, the foot stays within 0.2 mm of the ground for its first 15 ms, and the soft legs
//! keep it loaded for two or three periods while the method's single support has the ZMP on the
//! support foot; docs/stress.md "Lifting off" has what an upward speed changed).
//!
//! Why not land at rest: a quintic that ends at rest spends its last ~40 ms within 2 mm of the
//! ground (it approaches as (T − t)³). A real swing leg is a few millimetres off its trajectory
//! (servo lag and compliance, a torso a few degrees off), so a foot planned to land at rest
//! touches down 40–75 ms early, on its heel or edge, and for the rest of the single support the
//! ZMP is shared with it and leaves the support foot's region. Measured in the simulator on
//! scenario 1: landing at rest, the measured ZMP is in the region in 85 % of single support;
//! at 0.5 m/s, 95 % (docs/simulator.md). The ROBOTIS gait's sine height profile lands at
//! π·h/T_swing ≈ 0.24 m/s for the same lift.

use super::geometry::Pose2;

/// A quintic on `[0, duration]` per coordinate: q(τ) = Σ c_k τ^k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quintic {
    c: [f64; 6],
}

/// Position, velocity and acceleration of one coordinate (m, m/s, m/s² or rad, rad/s, rad/s²).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Kinematic {
    pub p: f64,
    pub v: f64,
    pub a: f64,
}

impl Kinematic {
    /// At rest at `p`.
    #[must_use]
    pub const fn rest(p: f64) -> Self {
        Self { p, v: 0.0, a: 0.0 }
    }
}

impl Quintic {
    /// The quintic from `start` to `end` in `duration_s` (> 0).
    #[must_use]
    pub fn new(start: Kinematic, end: Kinematic, duration_s: f64) -> Self {
        let t = duration_s;
        let (t2, t3) = (t * t, t * t * t);
        let (t4, t5) = (t3 * t, t3 * t2);
        let (p0, v0, a0) = (start.p, start.v, start.a);
        let (p1, v1, a1) = (end.p, end.v, end.a);
        let c3 =
            (20.0 * (p1 - p0) - (8.0 * v1 + 12.0 * v0) * t - (3.0 * a0 - a1) * t2) / (2.0 * t3);
        let c4 = (30.0 * (p0 - p1) + (14.0 * v1 + 16.0 * v0) * t + (3.0 * a0 - 2.0 * a1) * t2)
            / (2.0 * t4);
        let c5 = (12.0 * (p1 - p0) - (6.0 * v1 + 6.0 * v0) * t - (a0 - a1) * t2) / (2.0 * t5);
        Self {
            c: [p0, v0, 0.5 * a0, c3, c4, c5],
        }
    }

    /// The state at `tau_s`.
    #[must_use]
    pub fn at(&self, tau_s: f64) -> Kinematic {
        let c = &self.c;
        let t = tau_s;
        Kinematic {
            p: c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5])))),
            v: c[1] + t * (2.0 * c[2] + t * (3.0 * c[3] + t * (4.0 * c[4] + t * 5.0 * c[5]))),
            a: 2.0 * c[2] + t * (6.0 * c[3] + t * (12.0 * c[4] + t * 20.0 * c[5])),
        }
    }
}

/// Shortest remaining time a quintic is planned over, s (avoids dividing by ~0 at landing).
pub(crate) const MIN_PLAN_TIME_S: f64 = 1e-4;

/// The shape of the swing height: lift at mid-swing and the downward speed at landing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingShape {
    /// Height at mid-swing, m.
    pub lift_m: f64,
    /// Downward speed at landing, m/s (≥ 0).
    pub landing_speed_mps: f64,
    /// Upward speed at lift-off, m/s (≥ 0).
    pub lift_off_speed_mps: f64,
}

/// The swing foot's state in the world frame: x, y, z (m) and yaw (rad), each with its rates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SwingFoot {
    pub x: Kinematic,
    pub y: Kinematic,
    pub z: Kinematic,
    pub yaw: Kinematic,
}

impl SwingFoot {
    /// A foot at rest on the ground at `pose`.
    #[must_use]
    pub fn at_rest(pose: Pose2) -> Self {
        Self {
            x: Kinematic::rest(pose.x),
            y: Kinematic::rest(pose.y),
            z: Kinematic::rest(0.0),
            yaw: Kinematic::rest(pose.yaw),
        }
    }

    /// A foot lifting off the ground at `pose` for a swing of `swing_s`: at rest but for its
    /// upward speed, the configured lift-off speed but at most 2.5·lift / (swing_s / 2), below
    /// which the rising quintic (the landing's mirror image, [`landing_speed`]) never overshoots
    /// the lift.
    #[must_use]
    pub fn lifting_off(pose: Pose2, swing_s: f64, shape: &SwingShape) -> Self {
        let rise_s = (0.5 * swing_s).max(MIN_PLAN_TIME_S);
        let mut foot = Self::at_rest(pose);
        foot.z.v = shape
            .lift_off_speed_mps
            .min(MAX_LIFT_OFF_K * shape.lift_m / rise_s)
            .max(0.0);
        foot
    }

    /// The quintics that take the foot's x and y from where it is now to rest at `target` (world)
    /// in `remaining_s` (at least [`MIN_PLAN_TIME_S`]): the path [`Self::advance`] follows, and
    /// the walker's swing preview shows.
    #[must_use]
    pub fn horizontal_path(&self, target: Pose2, remaining_s: f64) -> [Quintic; 2] {
        let tr = remaining_s.max(MIN_PLAN_TIME_S);
        [
            Quintic::new(self.x, Kinematic::rest(target.x), tr),
            Quintic::new(self.y, Kinematic::rest(target.y), tr),
        ]
    }

    /// The foot's pose on the ground plane (its height is `self.z.p`).
    #[must_use]
    pub fn pose(&self) -> Pose2 {
        Pose2::new(self.x.p, self.y.p, self.yaw.p)
    }

    /// Advances the foot by `dt_s` towards `target` (world), to land `remaining_s` from now, after
    /// `elapsed_s` of swing, with the height `shape`. If `remaining_s <= dt_s` the foot lands on
    /// the target exactly.
    pub fn advance(
        &mut self,
        target: Pose2,
        elapsed_s: f64,
        remaining_s: f64,
        dt_s: f64,
        shape: &SwingShape,
    ) {
        if remaining_s <= dt_s {
            *self = Self::at_rest(target);
            return;
        }
        let tr = remaining_s.max(MIN_PLAN_TIME_S);
        let [x, y] = self.horizontal_path(target, remaining_s);
        self.x = x.at(dt_s);
        self.y = y.at(dt_s);
        let yaw_goal = self.yaw.p + super::geometry::wrap_angle(target.yaw - self.yaw.p);
        self.yaw = Quintic::new(self.yaw, Kinematic::rest(yaw_goal), tr).at(dt_s);
        self.z = height_after(self.z, elapsed_s, remaining_s, dt_s, shape);
    }
}

/// The downward speed at landing for a descent of `descent_s` from the lift: the configured one,
/// but at most k·lift/descent with k = 10/3. The descending quintic from rest at the apex to
/// (0, −V, 0) is, in units of the lift and the descent time, a function of k = V·descent/lift
/// alone; above k = 2.5 it first climbs before it comes down, by 4.1 % of the lift at k = 10/3
/// (29 % at k = 5, 122 % at k = 10). So the foot never rises more than 4.1 % above the lift, whatever the
/// single-support time: the shipped 0.5 m/s with the 3 cm lift and the paper's 0.4 s single
/// support is k = 10/3 (31.2 mm at the top); a 1 s single support lands at 0.2 m/s.
fn landing_speed(shape: &SwingShape, descent_s: f64) -> f64 {
    shape
        .landing_speed_mps
        .min(MAX_LANDING_K * shape.lift_m / descent_s.max(MIN_PLAN_TIME_S))
        .max(0.0)
}

/// Largest lift-off speed × rise time / lift ([`SwingFoot::lifting_off`]): a quintic from
/// (0, v, 0) to rest at the lift in the rise time stays at or below the lift for k ≤ 2.5.
const MAX_LIFT_OFF_K: f64 = 2.5;

/// Largest landing speed × descent time / lift ([`landing_speed`]).
const MAX_LANDING_K: f64 = 10.0 / 3.0;

/// How far above the lift the swing foot may go: the overshoot of the quintic at
/// [`MAX_LANDING_K`] (4.1 %), with a little room.
#[cfg(test)]
const MAX_OVERSHOOT: f64 = 0.042;

/// The height `dt_s` later: rise to the lift at mid-swing, then descend to 0 at landing, at the
/// landing speed ([`landing_speed`]): never below the ground, never more than 4.1 % above the lift.
fn height_after(
    z: Kinematic,
    elapsed_s: f64,
    remaining_s: f64,
    dt_s: f64,
    shape: &SwingShape,
) -> Kinematic {
    let to_apex = 0.5 * (elapsed_s + remaining_s) - elapsed_s;
    let apex = apex(shape);
    let ground = touchdown(shape, 0.5 * (elapsed_s + remaining_s));
    if to_apex > dt_s {
        Quintic::new(z, apex, to_apex).at(dt_s)
    } else if to_apex > 0.0 {
        let after_apex = dt_s - to_apex;
        Quintic::new(apex, ground, (remaining_s - to_apex).max(MIN_PLAN_TIME_S)).at(after_apex)
    } else {
        Quintic::new(z, ground, remaining_s.max(MIN_PLAN_TIME_S)).at(dt_s)
    }
}

/// The nominal height of the swing foot `t_s` into a single support of `single_support_s`, m: the
/// rise to the lift at mid-swing from the lift-off speed ([`SwingFoot::lifting_off`]), then the
/// descent at the landing speed ([`height_after`]'s, for a swing that was not re-planned).
#[must_use]
pub fn nominal_height(shape: &SwingShape, single_support_s: f64, t_s: f64) -> f64 {
    let half_s = (0.5 * single_support_s).max(MIN_PLAN_TIME_S);
    let z = if t_s < half_s {
        let lift_off = SwingFoot::lifting_off(Pose2::default(), single_support_s, shape).z;
        Quintic::new(lift_off, apex(shape), half_s).at(t_s.max(0.0))
    } else {
        Quintic::new(apex(shape), touchdown(shape, half_s), half_s).at((t_s - half_s).min(half_s))
    };
    z.p.max(0.0)
}

/// The swing foot's vertical state at mid-swing: at rest at the lift.
fn apex(shape: &SwingShape) -> Kinematic {
    Kinematic {
        p: shape.lift_m,
        v: 0.0,
        a: 0.0,
    }
}

/// The swing foot's vertical state at landing after a descent of `descent_s`: on the ground at
/// the landing speed ([`landing_speed`]).
fn touchdown(shape: &SwingShape, descent_s: f64) -> Kinematic {
    Kinematic {
        p: 0.0,
        v: -landing_speed(shape, descent_s),
        a: 0.0,
    }
}

/// How far along a rest-to-rest quintic a point is at `tau` of its time (0…1): 10τ³ − 15τ⁴ + 6τ⁵,
/// the horizontal path the feasibility check assumes for a swing (its peak acceleration is
/// `feasibility`'s 10/√3 · d/T²).
#[must_use]
pub fn rest_to_rest_share(tau: f64) -> f64 {
    tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHAPE: SwingShape = SwingShape {
        lift_m: 0.03,
        landing_speed_mps: 0.5,
        lift_off_speed_mps: 0.0,
    };

    #[test]
    fn the_height_stays_between_the_ground_and_the_lift_and_lands_at_the_landing_speed() {
        let dt = 0.005;
        for lift_m in [0.01, 0.03, 0.1] {
            for (landing_speed_mps, lift_off_speed_mps) in [
                (0.0, 0.0),
                (0.5, 0.0),
                (1.0, 0.0),
                (0.5, 0.25),
                (0.0, 1.0),
                (1.0, 1.0),
            ] {
                for swing_s in [0.1, 0.15, 0.3, 0.4, 0.6, 1.0, 2.0] {
                    let shape = SwingShape {
                        lift_m,
                        landing_speed_mps,
                        lift_off_speed_mps,
                    };
                    let target = Pose2::new(0.05, 0.0, 0.0);
                    let mut foot =
                        SwingFoot::lifting_off(Pose2::new(-0.05, 0.0, 0.0), swing_s, &shape);
                    // It lifts off at the configured speed, or at the most that does not
                    // overshoot the lift.
                    let v0 = lift_off_speed_mps.min(MAX_LIFT_OFF_K * lift_m / (0.5 * swing_s));
                    assert!((foot.z.v - v0).abs() < 1e-12, "{shape:?} {swing_s} s");
                    assert_eq!((foot.z.p, foot.z.a), (0.0, 0.0));
                    let (mut t, mut highest, mut last_v) = (0.0f64, 0.0f64, 0.0);
                    while swing_s - t > dt + 1e-12 {
                        foot.advance(target, t, swing_s - t, dt, &shape);
                        t += dt;
                        assert!(foot.z.p >= -1e-12, "{shape:?} {swing_s} s: below ground");
                        highest = highest.max(foot.z.p);
                        last_v = foot.z.v;
                    }
                    assert!(
                        highest <= lift_m * (1.0 + MAX_OVERSHOOT),
                        "{shape:?} {swing_s} s: {highest} m"
                    );
                    assert!(
                        highest >= 0.9 * lift_m,
                        "{shape:?} {swing_s} s: {highest} m"
                    );
                    // One period before landing the foot moves down at (more than half) the landing
                    // speed, when there is one.
                    let v = landing_speed(&shape, 0.5 * swing_s);
                    assert!(
                        last_v <= -0.5 * v,
                        "{shape:?} {swing_s} s: {last_v} m/s against {v}"
                    );
                }
            }
        }
        let shape = SwingShape {
            lift_m: 0.03,
            landing_speed_mps: 0.5,
            lift_off_speed_mps: 0.0,
        };
        // The shipped shape at the paper's 0.4 s single support keeps its 0.5 m/s; 1 s does not.
        assert!((landing_speed(&shape, 0.2) - 0.5).abs() < 1e-12);
        assert!((landing_speed(&shape, 0.5) - 0.2).abs() < 1e-12);
    }

    #[test]
    fn quintic_meets_boundary_conditions() {
        let s = Kinematic {
            p: 0.1,
            v: -0.3,
            a: 2.0,
        };
        let e = Kinematic {
            p: -0.05,
            v: 0.2,
            a: -1.0,
        };
        let q = Quintic::new(s, e, 0.37);
        let (a, b) = (q.at(0.0), q.at(0.37));
        for (x, y) in [(a, s), (b, e)] {
            assert!(
                (x.p - y.p).abs() < 1e-12 && (x.v - y.v).abs() < 1e-10 && (x.a - y.a).abs() < 1e-8
            );
        }
    }

    #[test]
    fn replanning_towards_the_same_target_changes_nothing() {
        let target = Pose2::new(0.08, 0.074, 0.1);
        let (dt, total) = (0.005, 0.4);
        let mut foot = SwingFoot::at_rest(Pose2::new(-0.04, 0.074, 0.0));
        let start = foot;
        let mut t = 0.0;
        for _ in 0..20 {
            foot.advance(target, t, total - t, dt, &SHAPE);
            t += dt;
        }
        let direct = Quintic::new(
            start.x,
            Kinematic {
                p: target.x,
                v: 0.0,
                a: 0.0,
            },
            total,
        )
        .at(t);
        assert!((foot.x.p - direct.p).abs() < 1e-12);
        assert!((foot.x.v - direct.v).abs() < 1e-10);
    }
}
