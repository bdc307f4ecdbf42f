//! The walking method of method.md §3 as pure math: no I/O, no clock, no allocation per tick.
//! May use std, nalgebra and serde only (plus [`crate::Side`]).
//!
//! | module | method.md | what |
//! |---|---|---|
//! | [`lipm`] | §3.1 | pendulum, walking state w = [x, Tc·ẋ] |
//! | [`command`] | §3.2 | the command state c |
//! | [`desired_state`] | §3.3 | two-step fixed point X_l, X_r |
//! | [`manipulation`] | §3.4 | P, T sagittal; Q, Tsw lateral |
//! | [`feasibility`] | §3.5–3.6 | allowable region, Algorithm 1 |
//! | [`walker`] | §3.7 | phases, nominal trajectory, footsteps, start and stop |
//! | [`reference_cp`] | §3.8 | reference CP |
//! | [`cp_control`] | §3.9 | CP tracking, ZMP controller |
//! | [`ankle_damping`] | §3.9 (extension) | foot CoP control by tilting the support sole |
//! | [`swing`] | §3.10 | re-plannable swing foot |
//! | [`step_adjustment`] | (extension) | capture-point footstep and timing adjustment |

pub mod ankle_damping;
pub mod command;
pub mod cp_control;
pub mod desired_state;
pub mod events;
pub mod feasibility;
pub mod geometry;
pub mod lipm;
pub mod manipulation;
pub mod polygon;
pub mod reference_cp;
pub mod step_adjustment;
pub mod swing;
pub mod swing_momentum;
pub mod walker;
