//! Torso pose and COM from a foot on the ground, and the COM velocity filter (method.md §3.12).
//!
//! **Anchoring on a foot.** Forward kinematics with the torso at the origin gives
//! `torso_from_sole`. A loaded foot is taken flat on the ground at its foothold `(x, y, yaw)`,
//! its origin at z = 0. The torso orientation is `Rz(ψ)·R_tilt`, `R_tilt = Ry(pitch)·Rx(roll)`
//! from the IMU. ψ is chosen so that the foot's yaw (the heading of its x axis) equals the
//! foothold's: with `v = R_tilt·R_torso_from_sole·x̂` the sole's x axis in the yaw-free torso
//! frame and `φ = atan2(v_y, v_x)` its heading there, `ψ = foothold.yaw − φ` (exact for any
//! tilt; with the torso upright it is `foothold yaw − yaw of the sole in the torso frame`).
//! The position then puts the sole origin on the foothold:
//! `p_torso = (x, y, 0) − R·p_torso_from_sole`. Where the IMU tilt and the kinematic tilt
//! disagree (the foot not flat, or the tilt estimate off) the sole origin is still pinned to the
//! foothold and the sole is not quite flat.
//!
//! **Velocity.** The COM seen from each loaded foot (in that foot's ground frame) is differenced,
//! the per-foot velocities are turned back into the world and blended by the anchor weights
//! ([`VelocityFilter::update_on_feet`]: a shift of the weights between two anchors that disagree
//! by a few mm moves the blended COM but is no velocity). That raw velocity corrects a prediction
//! from the LIPM acceleration (a complementary filter):
//! `v⁻ = v + a·dt`, `v ← v⁻ + k·(v_raw − v⁻)`, `k = dt/(τ + dt)`, with `a = w·(x − p)/Tc²`
//! (method.md §3.1; x the COM and p the measured ZMP of the last update, horizontal) and `w` in
//! [0, 1] the trust in that model (the estimator lowers it while the feet do not carry the robot's
//! weight: landing impacts, bounces). Without the prediction (`w = 0`) a COM accelerating at `a`
//! is seen late by about `τ + dt/2` (the filter plus the half period of the difference): a CP
//! error of `Tc·a·(τ + dt/2)`, 3.1 mm per m/s² with τ = 20 ms, Tc = 0.139 s, dt = 5 ms, and the
//! COM accelerates at 1.5 m/s² at the end of a single support. With it, a COM that moves as the
//! LIPM says is tracked without that lag; where the real ZMP and COM disagree with the LIPM by `e`
//! (angular momentum, a swing leg) the velocity is biased by `w·e·τ/Tc²`: 1.6 cm/s, a CP error of
//! 2.2 mm, per cm of `e` at τ = 30 ms.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::walking::geometry::{Pose2, lerp_angle, wrap_angle};

/// The torso pose in the world for a foot flat on the ground at `foothold`, and the torso yaw ψ
/// (wrapped). See the module doc.
#[must_use]
pub fn world_from_torso_on_foot(
    tilt: &UnitQuaternion<f64>,
    torso_from_sole: &Isometry3<f64>,
    foothold: &Pose2,
) -> (Isometry3<f64>, f64) {
    let v = tilt * (torso_from_sole.rotation * Vector3::x());
    let phi = v.y.atan2(v.x);
    let yaw = wrap_angle(wrap_angle(foothold.yaw) - phi);
    let rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * tilt;
    let sole = Vector3::new(foothold.x, foothold.y, 0.0);
    let position = sole - rotation * torso_from_sole.translation.vector;
    (
        Isometry3::from_parts(Translation3::from(position), rotation),
        yaw,
    )
}

/// Blends torso poses that share the tilt: positions by `weights`, yaws along the short way,
/// orientation `Rz(ψ)·tilt`. `weights` ≥ 0 with a positive sum.
#[must_use]
pub fn blend_torso_poses(
    tilt: &UnitQuaternion<f64>,
    poses: &[(Isometry3<f64>, f64); 2],
    weights: [f64; 2],
) -> (Isometry3<f64>, f64) {
    let sum = weights[0] + weights[1];
    let w1 = weights[1] / sum;
    let w0 = 1.0 - w1;
    let position = poses[0].0.translation.vector * w0 + poses[1].0.translation.vector * w1;
    let yaw = wrap_angle(lerp_angle(poses[0].1, poses[1].1, w1));
    let rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * tilt;
    (
        Isometry3::from_parts(Translation3::from(position), rotation),
        yaw,
    )
}

/// The ground pose `(x, y, heading of the x axis)` of a 3-D pose.
#[must_use]
pub fn ground_pose(world_from_frame: &Isometry3<f64>) -> Pose2 {
    let t = world_from_frame.translation.vector;
    let x = world_from_frame.rotation * Vector3::x();
    Pose2::new(t.x, t.y, x.y.atan2(x.x))
}

/// The COM velocity: low-passed finite difference of the COM seen from the loaded feet.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VelocityFilter {
    /// The COM seen from each loaded foot at the last update, in that foot's ground frame (`None`
    /// for a foot that was not loaded: its first loaded period is not differenced against its
    /// view from the air).
    last_on_foot: [Option<Vector3<f64>>; 2],
    velocity: Vector3<f64>,
}

/// The COM seen from one foot, for [`VelocityFilter::update_on_feet`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootView {
    /// [`com_on_foot`] of the COM anchored on this foot, m.
    pub com: Vector3<f64>,
    /// The foot's yaw in the world, rad.
    pub yaw: f64,
    /// Its anchor weight (≥ 0).
    pub weight: f64,
}

/// The COM seen from a foot: `com` (world) in the ground frame of `foothold` (x along the foot,
/// z up from the ground), m.
#[must_use]
pub fn com_on_foot(com: &Vector3<f64>, foothold: &Pose2) -> Vector3<f64> {
    let [x, y] = foothold.inverse_transform_point([com.x, com.y]);
    Vector3::new(x, y, com.z)
}

impl VelocityFilter {
    /// Feeds the COM seen from each foot (`feet[i]`, see [`FootView`]) and returns the filtered
    /// velocity. Each foot's COM is differenced in that foot's own frame and the world velocities
    /// are blended by the weights: when the weights shift from one foot to the other and the two
    /// anchors disagree by a few millimetres (the real feet are not exactly where the plan put
    /// them), the blended position steps but no velocity appears. The raw velocity is
    /// bounded to `max_speed_mps` (a jump of an anchor is not a velocity); `dt_s = 0` only
    /// replaces the reference points.
    ///
    /// `acceleration` (m/s², world) predicts the velocity over the period before the difference
    /// corrects it (see the module doc; zero for a plain low-pass).
    pub fn update_on_feet(
        &mut self,
        feet: [FootView; 2],
        acceleration: Vector3<f64>,
        dt_s: f64,
        time_constant_s: f64,
        max_speed_mps: f64,
    ) -> Vector3<f64> {
        let mut raw = Vector3::zeros();
        let mut sum = 0.0;
        if dt_s > 0.0 {
            for (foot, last) in feet.iter().zip(self.last_on_foot) {
                if let Some(last) = last
                    && foot.weight > 0.0
                {
                    let d = (foot.com - last) / dt_s;
                    let [x, y] = Pose2::new(0.0, 0.0, foot.yaw).rotate([d.x, d.y]);
                    raw += foot.weight * Vector3::new(x, y, d.z);
                    sum += foot.weight;
                }
            }
        }
        if sum > 0.0 {
            self.velocity += acceleration * dt_s;
            let mut raw = raw / sum;
            let speed = raw.norm();
            if !speed.is_finite() {
                raw = self.velocity;
            } else if speed > max_speed_mps {
                raw *= max_speed_mps / speed;
            }
            let k = dt_s / (time_constant_s + dt_s);
            self.velocity += k * (raw - self.velocity);
        }
        self.last_on_foot = feet.map(|f| (f.weight > 0.0).then_some(f.com));
        self.velocity
    }

    /// Forgets the reference points, keeping the velocity: the next update differentiates from
    /// there (used when the estimate jumps on purpose: touchdown after flight).
    pub fn rebase(&mut self) {
        self.last_on_foot = [None; 2];
    }

    /// The filtered velocity, m/s.
    #[must_use]
    pub fn velocity(&self) -> Vector3<f64> {
        self.velocity
    }

    /// Back to rest, no reference point.
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn anchoring_puts_the_sole_on_its_foothold_with_its_yaw() {
        let tilt = UnitQuaternion::from_euler_angles(0.1, -0.15, 0.0);
        let torso_from_sole = Isometry3::from_parts(
            Translation3::new(0.01, 0.037, -0.3),
            UnitQuaternion::from_euler_angles(-0.1, 0.15, 0.3),
        );
        let foothold = Pose2::new(0.2, -0.1, 2.0);
        let (world_from_torso, yaw) = world_from_torso_on_foot(&tilt, &torso_from_sole, &foothold);
        let sole = world_from_torso * torso_from_sole;
        let g = ground_pose(&sole);
        assert!((g.x - 0.2).abs() < 1e-12 && (g.y + 0.1).abs() < 1e-12);
        assert!(wrap_angle(g.yaw - 2.0).abs() < 1e-12);
        assert!(sole.translation.z.abs() < 1e-12);
        let (r, p, y) = world_from_torso.rotation.euler_angles();
        assert!((r - 0.1).abs() < 1e-12 && (p + 0.15).abs() < 1e-12);
        assert!(wrap_angle(y - yaw).abs() < 1e-12);
    }

    #[test]
    fn blending_yaw_goes_the_short_way() {
        let tilt = UnitQuaternion::identity();
        let a = (Isometry3::translation(0.0, 0.0, 0.3), 3.1);
        let b = (Isometry3::translation(0.1, 0.0, 0.3), -3.1);
        let (pose, yaw) = blend_torso_poses(&tilt, &[a, b], [1.0, 1.0]);
        assert!((pose.translation.x - 0.05).abs() < 1e-12);
        assert!((yaw.abs() - std::f64::consts::PI).abs() < 1e-9);
    }

    #[test]
    fn velocity_on_feet_is_the_com_over_the_planted_feet_and_a_change_of_anchor_is_not_one() {
        let mut f = VelocityFilter::default();
        let dt = 0.005;
        // Foot 0 faces +y (yaw 90°), foot 1 faces +x; the COM moves at 0.1 m/s along world x. Seen
        // from foot 1 it is 4 mm off where foot 0 puts it (the feet are not quite where planned).
        let yaw = [std::f64::consts::FRAC_PI_2, 0.0];
        let feet = [
            Pose2::new(0.0, 0.05, yaw[0]),
            Pose2::new(0.0, -0.05, yaw[1]),
        ];
        let mut peak = 0.0f64;
        for i in 0..200 {
            let x = 0.1 * dt * f64::from(i);
            let com = [Vector3::new(x, 0.0, 0.2), Vector3::new(x + 0.004, 0.0, 0.2)];
            // The weight moves from foot 0 to foot 1 in 5 periods half-way through.
            let w1 = (f64::from(i) - 100.0).clamp(0.0, 5.0) / 5.0;
            let w = [1.0 - w1, w1];
            let views = [0, 1].map(|k| FootView {
                com: com_on_foot(&com[k], &feet[k]),
                yaw: yaw[k],
                weight: w[k],
            });
            let v = f.update_on_feet(views, Vector3::zeros(), dt, 0.02, 2.0);
            if i >= 100 {
                peak = peak.max((v - Vector3::new(0.1, 0.0, 0.0)).norm());
            }
        }
        assert!(peak < 1e-9, "velocity off by {peak} m/s");
        // The blended position steps by the 4 mm over the 5 periods: a plain difference of it
        // would see 0.16 m/s more than the COM's 0.1 m/s.
    }

    /// A foot facing +x that sees the COM at `x` (0.2 m up), with anchor weight `weight`.
    fn foot(x: f64, weight: f64) -> FootView {
        FootView {
            com: Vector3::new(x, 0.0, 0.2),
            yaw: 0.0,
            weight,
        }
    }

    #[test]
    fn velocity_filter_tracks_a_ramp_and_bounds_jumps() {
        let mut f = VelocityFilter::default();
        let dt = 0.005;
        for i in 0..200 {
            let x = 0.1 * dt * f64::from(i);
            f.update_on_feet(
                [foot(x, 1.0), foot(0.0, 0.0)],
                Vector3::zeros(),
                dt,
                0.02,
                2.0,
            );
        }
        assert!((f.velocity().x - 0.1).abs() < 1e-9);
        let v = f.update_on_feet(
            [foot(1.0, 1.0), foot(0.0, 0.0)],
            Vector3::zeros(),
            dt,
            0.02,
            2.0,
        );
        assert!(v.x <= 0.1 + 0.2 * 2.0);
        let v = f.update_on_feet(
            [foot(f64::INFINITY, 1.0), foot(0.0, 0.0)],
            Vector3::zeros(),
            dt,
            0.02,
            2.0,
        );
        assert!(v.iter().all(|c| c.is_finite()));
    }

    #[test]
    fn the_lipm_prediction_removes_the_lag_of_an_accelerating_com() {
        // The COM accelerates at 1.5 m/s² (the end of a single support); the prediction gets that
        // acceleration. Seen late by τ + dt/2 without it, by dt/2 (the difference's) with it.
        let (dt, tau, a) = (0.005, 0.03, 1.5);
        let lag = |predict: bool| {
            let mut f = VelocityFilter::default();
            let mut v = Vector3::zeros();
            for i in 0..100 {
                let t = dt * f64::from(i);
                let x = 0.5 * a * t * t;
                let acceleration = if predict { a } else { 0.0 };
                v = f.update_on_feet(
                    [foot(x, 1.0), foot(0.0, 0.0)],
                    Vector3::new(acceleration, 0.0, 0.0),
                    dt,
                    tau,
                    2.0,
                );
            }
            (a * dt * 99.0 - v.x) / a
        };
        let (plain, predicted) = (lag(false), lag(true));
        assert!(
            (plain - (tau + dt / 2.0)).abs() < 1e-3,
            "plain lag {plain} s"
        );
        assert!(
            (predicted - dt / 2.0).abs() < 1e-6,
            "predicted lag {predicted} s"
        );
    }

    #[test]
    fn a_foot_that_touches_down_is_not_differenced_against_its_view_from_the_air() {
        let mut f = VelocityFilter::default();
        let dt = 0.005;
        let mut x = 0.0;
        for _ in 0..200 {
            x += 0.1 * dt;
            // Foot 1 swings: the COM seen from it moves fast (the foot moves, not the COM).
            f.update_on_feet(
                [foot(x, 1.0), foot(-20.0 * x, 0.0)],
                Vector3::zeros(),
                dt,
                0.02,
                2.0,
            );
        }
        x += 0.1 * dt;
        // Touchdown: foot 1 carries half the weight from this period on.
        let v = f.update_on_feet(
            [foot(x, 1.0), foot(0.3, 1.0)],
            Vector3::zeros(),
            dt,
            0.02,
            2.0,
        );
        assert!((v.x - 0.1).abs() < 1e-9, "{v:?}");
        x += 0.1 * dt;
        let v = f.update_on_feet(
            [foot(x, 1.0), foot(0.3 + 0.1 * dt, 1.0)],
            Vector3::zeros(),
            dt,
            0.02,
            2.0,
        );
        assert!((v.x - 0.1).abs() < 1e-9, "{v:?}");
    }
}
