//! The desired walking state: the fixed point of two steps of the nominal model (method.md §3.3, the
//! paper's eq. 4).
//!
//! X = [x, Tc·ẋ, y, Tc·ẏ] at the end of a single support, in that support foot's frame. A step of
//! leg L maps it to the end of the next single support:
//! 1. double support for T_Lds at constant COM velocity, w ← D·w, D = [[1, T_Lds/Tc], [0, 1]];
//! 2. change to the frame of the foot that just landed at (F_L, ±S_L, θ_L): positions minus the
//!    offset, then positions and velocities rotated by −θ_L;
//! 3. the other leg's single support, T_Oss, with the ZMP at the foot origin: w ← A(T_Oss)·w.
//!
//! This is affine, X' = M_L·X + b_L. The desired states are
//! X_l = (I − M_r·M_l)⁻¹(M_r·b_l + b_r) at the end of the left leg's single support and
//! X_r = M_l·X_l + b_l: the periodic gait that the command produces if held.

use nalgebra::{Matrix4, Vector4};

use super::command::Command;
use super::geometry::Pose2;
use super::lipm::{Lipm, PlanarState};
use crate::Side;

/// Double support at constant COM velocity for `duration_s` (method.md §3.7): w ← D·w per axis.
#[must_use]
pub fn double_support(lipm: &Lipm, w: PlanarState, duration_s: f64) -> PlanarState {
    let k = duration_s / lipm.tc();
    let d = |a: super::lipm::AxisState| super::lipm::AxisState::new(a.x + k * a.v, a.v);
    PlanarState {
        x: d(w.x),
        y: d(w.y),
    }
}

/// Expresses a state given in a frame F in the frame of `f_from_new` (a pose in F): positions minus
/// the offset, then positions and velocities rotated by −yaw.
#[must_use]
pub fn change_frame(w: PlanarState, f_from_new: &Pose2) -> PlanarState {
    let [x, y] = f_from_new.inverse_transform_point(w.position());
    let [vx, vy] = f_from_new.inverse_rotate(w.tc_velocity());
    PlanarState::from_array([x, vx, y, vy])
}

/// One step of `leg` of the nominal model (steps 1–3 above): from the end of `leg`'s single
/// support to the end of the other leg's, in the frame of the foot `leg` landed on.
#[must_use]
pub fn step_of_leg(lipm: &Lipm, command: &Command, leg: Side, w: PlanarState) -> PlanarState {
    let w = double_support(lipm, w, command.timing.ds(leg));
    let w = change_frame(w, &command.placement.landing(leg));
    lipm.propagate_planar(w, [0.0, 0.0], command.timing.ss(leg.other()))
}

/// The affine map of a step of `leg`, X' = M·X + b.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepMap {
    pub m: Matrix4<f64>,
    pub b: Vector4<f64>,
}

impl StepMap {
    /// The map of [`step_of_leg`], read off by applying it to the origin and the unit vectors.
    #[must_use]
    pub fn of(lipm: &Lipm, command: &Command, leg: Side) -> StepMap {
        let apply = |x: [f64; 4]| {
            Vector4::from(step_of_leg(lipm, command, leg, PlanarState::from_array(x)).to_array())
        };
        let b = apply([0.0; 4]);
        let mut m = Matrix4::zeros();
        for i in 0..4 {
            let mut e = [0.0; 4];
            e[i] = 1.0;
            m.set_column(i, &(apply(e) - b));
        }
        StepMap { m, b }
    }
}

/// The desired walking states of a command, indexed by the swinging leg: `[X_l, X_r]`.
/// `X_L` is the state at the end of L's single support, in the frame of the supporting foot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesiredStates(pub [PlanarState; 2]);

impl DesiredStates {
    /// The periodic gait of `command`; `None` when `I − M_r·M_l` is singular (no periodic gait).
    #[must_use]
    pub fn of(lipm: &Lipm, command: &Command) -> Option<DesiredStates> {
        let l = StepMap::of(lipm, command, Side::Left);
        let r = StepMap::of(lipm, command, Side::Right);
        let a = Matrix4::identity() - r.m * l.m;
        let x_l = a.lu().solve(&(r.m * l.b + r.b))?;
        let x_r = l.m * x_l + l.b;
        let to_state = |v: Vector4<f64>| PlanarState::from_array([v[0], v[1], v[2], v[3]]);
        let states = [to_state(x_l), to_state(x_r)];
        states
            .iter()
            .all(|s| s.to_array().iter().all(|v| v.is_finite()))
            .then_some(DesiredStates(states))
    }

    /// The desired state at the end of `swing`'s single support.
    #[must_use]
    pub fn end_of_swing(&self, swing: Side) -> PlanarState {
        self.0[swing.index()]
    }

    /// The state at the *start* of `swing`'s single support in the periodic gait: the other leg's
    /// end state after its double support, in the frame of the foot it landed on.
    #[must_use]
    pub fn start_of_swing(&self, lipm: &Lipm, command: &Command, swing: Side) -> PlanarState {
        let landed = swing.other();
        let w = double_support(lipm, self.end_of_swing(landed), command.timing.ds(landed));
        change_frame(w, &command.placement.landing(landed))
    }
}
