//! The simulated MX-28: one servo truth for the simulator and the robot backend.
//!
//! [`ServoConfig`] (`[servo]` in the configuration) holds the gains the robot backend writes to
//! its servos every tick and the battery voltage; the simulator's servos run the same gains
//! through [`Mx28Model`], a DC-motor model of the MX-28's position loop:
//!
//! - firmware (ROBOTIS e-manual, MX-28 protocol 1.0): `duty = Kp·e + Ki·∫e + Kd·ė` on the
//!   encoder error `e = goal − present` in ticks, with `Kp = P/8`, `Ki = I·1000/2048`,
//!   `Kd = D·4/1000`, the duty saturating at ±100 %. The scale from firmware gain to duty is the
//!   one Rhoban's `bam` identified on Dynamixel MX servos (`bam/actuator.py`: 0.158 duty per rad
//!   per unit of P), which makes P 32 a spring of ≈ 11.7 N·m/rad at 11.1 V; the e-manual's own
//!   figures (PWM = e·P/8 of 1023) would give half of it. We take the identified value, and read
//!   the e-manual's Ki and Kd as per second (it does not say);
//! - motor (MX-28 datasheet, darwin-op.md §1.4, §2.10): `τ = τ_stall(V)·duty − (τ_stall/ω_0)·ω`,
//!   the torque–speed line of a DC motor, with stall torque 2.5 N·m and no-load speed 55 rpm at
//!   12 V, both proportional to the battery voltage (the datasheet's 2.3 N·m / 50 rpm at 11.1 V
//!   agree to 2 %). At full duty the servo cannot pass its no-load speed; at any duty the back-EMF
//!   term damps it with τ_stall/ω_0 = 0.43 N·m·s/rad;
//! - gearbox: Coulomb friction 0.04 N·m (the ≈ 0.1 N·m identified on the MX-64/106 by MuJoCo
//!   Menagerie's `dynamixel_2r`, scaled by stall torque 2.5/6; Webots' DARwIn-OP uses 0.025),
//!   backlash 20 arcmin (datasheet), reflected rotor inertia (armature) 0.003 kg·m² (an estimate:
//!   a ≈ 0.8 g·cm² coreless rotor through 193:1; Menagerie identifies 0.005 on the larger MX);
//! - encoder: 4096 ticks per turn on the output shaft; the firmware sees whole ticks.
//!
//! Named simplifications: backlash is a dead band of ±10 arcmin around the goal in the error the
//! position loop acts on (the output hangs free there), not a two-mass gear; the P and D terms
//! saturate together (one duty, bounded at ±100 %); the integral is bounded so its duty stays
//! within ±100 %.
//! In the simulator the motor term is rapier's implicit joint motor (stiffness, damping, force
//! bound = τ_stall), the back-EMF damping, the friction and the armature are the multibody's
//! per-joint damping, dry friction and armature (all implicit, so the soft springs stay stable at
//! 2.5 ms steps); see [`Mx28Model::drive`].

use serde::{Deserialize, Serialize};

use crate::bus::table::mx28::MAX_GAIN;
use crate::sensors::{TICKS_PER_RAD, angle_to_ticks};

/// The position-loop gains of one group of servos, firmware units (0..=254).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidGains {
    pub p: u8,
    pub i: u8,
    pub d: u8,
}

/// The servos as the robot runs them (`[servo]`): the robot backend writes these gains, the
/// simulator's MX-28 model runs them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoConfig {
    /// Leg servos (IDs 7..=18).
    pub legs: PidGains,
    /// Arm and head servos.
    pub upper_body: PidGains,
    /// Battery voltage, V (the DARwIn-OP's 3-cell LiPo: 11.1 V nominal). Scales the simulated
    /// servos' stall torque and no-load speed.
    pub battery_voltage: f64,
}

impl Default for ServoConfig {
    /// The shipped defaults (the same as `assets/config/default.toml`).
    fn default() -> ServoConfig {
        ServoConfig {
            legs: PidGains { p: 254, i: 0, d: 0 },
            upper_body: PidGains { p: 8, i: 0, d: 0 },
            battery_voltage: 11.1,
        }
    }
}

impl ServoConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        for (key, gain) in [
            ("servo.legs.p", self.legs.p),
            ("servo.legs.i", self.legs.i),
            ("servo.legs.d", self.legs.d),
            ("servo.upper_body.p", self.upper_body.p),
            ("servo.upper_body.i", self.upper_body.i),
            ("servo.upper_body.d", self.upper_body.d),
        ] {
            if gain > MAX_GAIN {
                return Err((key, format!("must be at most {MAX_GAIN}, is {gain}")));
            }
        }
        let v = self.battery_voltage;
        if !(v.is_finite() && (6.0..=16.0).contains(&v)) {
            return Err((
                "servo.battery_voltage",
                format!(
                    "must be between 6 and 16 V (the MX-28's supply range is 10–14.8 V), is {v}"
                ),
            ));
        }
        Ok(())
    }

    /// The gains of `joint`'s servo.
    #[must_use]
    pub fn gains(&self, joint: crate::model::JointId) -> PidGains {
        if joint.is_leg() {
            self.legs
        } else {
            self.upper_body
        }
    }
}

/// The physical MX-28 (module doc for the sources).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mx28Model {
    /// Stall torque at `rated_voltage`, N·m.
    pub stall_torque_nm: f64,
    /// No-load speed at `rated_voltage`, rad/s.
    pub no_load_speed_rad_s: f64,
    /// The voltage of those two figures, V.
    pub rated_voltage: f64,
    /// Duty (fraction of full PWM) per rad of error per unit of P gain.
    pub duty_per_rad_per_p: f64,
    /// Coulomb friction of the gearbox at the output, N·m.
    pub friction_nm: f64,
    /// Total backlash at the output, rad.
    pub backlash_rad: f64,
    /// Reflected rotor inertia at the output, kg·m².
    pub armature_kg_m2: f64,
}

impl Default for Mx28Model {
    fn default() -> Mx28Model {
        Mx28Model {
            stall_torque_nm: crate::bus::table::mx28::STALL_TORQUE_NM,
            no_load_speed_rad_s: 55.0 * std::f64::consts::TAU / 60.0,
            rated_voltage: 12.0,
            duty_per_rad_per_p: 0.158,
            friction_nm: 0.04,
            backlash_rad: (20.0_f64 / 60.0).to_radians(),
            armature_kg_m2: 0.003,
        }
    }
}

/// What rapier's joint motor is set to for one physics step: torque
/// `clamp(stiffness·(target − q) − damping·q̇, ±max_torque)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorSetting {
    pub target_rad: f64,
    pub stiffness: f64,
    pub damping: f64,
    pub max_torque: f64,
}

/// The firmware's state of one servo between physics steps.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoopState {
    /// ∫e dt, rad·s.
    pub integral: f64,
}

impl Mx28Model {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let checks = [
            ("stall_torque_nm", self.stall_torque_nm, true),
            ("no_load_speed_rad_s", self.no_load_speed_rad_s, true),
            ("rated_voltage", self.rated_voltage, true),
            ("duty_per_rad_per_p", self.duty_per_rad_per_p, true),
            ("friction_nm", self.friction_nm, false),
            ("backlash_rad", self.backlash_rad, false),
            ("armature_kg_m2", self.armature_kg_m2, false),
        ];
        for (key, v, positive) in checks {
            let ok = v.is_finite() && if positive { v > 0.0 } else { v >= 0.0 };
            if !ok {
                let what = if positive { "> 0" } else { "≥ 0" };
                return Err((key, format!("must be finite and {what}, is {v}")));
            }
        }
        Ok(())
    }

    /// Stall torque at `voltage`, N·m.
    #[must_use]
    pub fn stall_torque(&self, voltage: f64) -> f64 {
        self.stall_torque_nm * voltage / self.rated_voltage
    }

    /// No-load speed at `voltage`, rad/s.
    #[must_use]
    pub fn no_load_speed(&self, voltage: f64) -> f64 {
        self.no_load_speed_rad_s * voltage / self.rated_voltage
    }

    /// The back-EMF damping τ_stall/ω_0, N·m·s/rad (the same at every voltage).
    #[must_use]
    pub fn back_emf_damping(&self) -> f64 {
        self.stall_torque_nm / self.no_load_speed_rad_s
    }

    /// The position loop's stiffness with P gain `p` at `voltage`, N·m/rad (in the linear
    /// range, outside the backlash dead band).
    #[must_use]
    pub fn stiffness(&self, p: u8, voltage: f64) -> f64 {
        self.duty_per_rad_per_p * f64::from(p) * self.stall_torque(voltage)
    }

    /// The motor setting for the next physics step of `dt` s: the firmware's loop on
    /// `goal_ticks` and the encoder reading of `present_rad`, with the integral in `state`.
    /// The motor's torque then is `clamp(K·(e_db + q₀ − q) + K_i-term − D_fw·q̇, ±τ_stall)` with
    /// `e_db` the error outside the backlash dead band; the back-EMF damping, the friction and
    /// the armature are the joint's own (see the module doc).
    #[must_use]
    pub fn drive(
        &self,
        gains: PidGains,
        voltage: f64,
        goal_ticks: u16,
        present_rad: f64,
        state: &mut LoopState,
        dt: f64,
    ) -> MotorSetting {
        let stall = self.stall_torque(voltage);
        let c = self.duty_per_rad_per_p;
        // Firmware gains per rad of error: Kp = P/8 ↔ c·P duty/rad, so one firmware unit of
        // Kp is 8c duty/rad.
        let kp = c * f64::from(gains.p);
        let ki = 8.0 * c * f64::from(gains.i) * 1000.0 / 2048.0;
        let kd = 8.0 * c * f64::from(gains.d) * 4.0 / 1000.0;
        let error_ticks = i32::from(goal_ticks) - i32::from(angle_to_ticks(present_rad));
        let error = f64::from(error_ticks) / TICKS_PER_RAD;
        let half = self.backlash_rad / 2.0;
        let outside = error - error.clamp(-half, half);
        let mut offset = 0.0;
        if ki > 0.0 && kp > 0.0 {
            let bound = 1.0 / ki;
            state.integral = (state.integral + error * dt).clamp(-bound, bound);
            offset = ki * state.integral / kp;
        } else {
            state.integral = 0.0;
        }
        MotorSetting {
            target_rad: present_rad + outside + offset,
            stiffness: stall * kp,
            damping: stall * kd,
            max_torque: stall,
        }
    }

    /// The torque the motor applies with `setting` at angle `q` and speed `qd` (rad, rad/s):
    /// the duty's torque minus the back-EMF term, N·m (what Present Load reports).
    #[must_use]
    pub fn motor_torque(&self, setting: &MotorSetting, q: f64, qd: f64) -> f64 {
        let duty_torque = setting.stiffness * (setting.target_rad - q) - setting.damping * qd;
        duty_torque.clamp(-setting.max_torque, setting.max_torque) - self.back_emf_damping() * qd
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensors::TICK_CENTRE;

    #[test]
    fn p32_at_the_battery_voltage_is_a_soft_spring() {
        let m = Mx28Model::default();
        assert!((m.stall_torque(11.1) - 2.3125).abs() < 1e-12);
        assert!((m.no_load_speed(11.1) * 60.0 / std::f64::consts::TAU - 50.9).abs() < 0.1);
        let k = m.stiffness(32, 11.1);
        assert!((k - 11.69).abs() < 0.01, "{k}");
        assert!((m.back_emf_damping() - 0.434).abs() < 0.001);
    }

    #[test]
    fn the_loop_acts_on_whole_ticks_outside_the_backlash() {
        let m = Mx28Model::default();
        let gains = PidGains { p: 32, i: 0, d: 0 };
        let mut s = LoopState::default();
        // 1 tick off: inside the ±10 arcmin (±1.9 tick) dead band, no spring.
        let present = 1.0 / TICKS_PER_RAD;
        let set = m.drive(gains, 12.0, TICK_CENTRE as u16, present, &mut s, 0.001);
        assert_eq!(set.target_rad, present);
        // 20 ticks off: the spring acts on 20 ticks less half the backlash.
        let present = -20.0 / TICKS_PER_RAD;
        let set = m.drive(gains, 12.0, TICK_CENTRE as u16, present, &mut s, 0.001);
        let expected = present + 20.0 / TICKS_PER_RAD - m.backlash_rad / 2.0;
        assert!((set.target_rad - expected).abs() < 1e-12);
        assert_eq!(set.max_torque, 2.5);
    }

    #[test]
    fn full_duty_cannot_pass_the_no_load_speed() {
        let m = Mx28Model::default();
        let gains = PidGains { p: 254, i: 0, d: 0 };
        let mut s = LoopState::default();
        let set = m.drive(gains, 12.0, 4000, 0.0, &mut s, 0.001);
        let at = |qd: f64| m.motor_torque(&set, 0.0, qd);
        assert!((at(0.0) - 2.5).abs() < 1e-9);
        assert!(at(m.no_load_speed(12.0)).abs() < 1e-9);
        assert!(at(m.no_load_speed(12.0) * 1.1) < 0.0);
    }

    #[test]
    fn the_integral_pushes_against_a_steady_error_and_stays_bounded() {
        let m = Mx28Model::default();
        let gains = PidGains { p: 32, i: 16, d: 0 };
        let mut s = LoopState::default();
        let present = -10.0 / TICKS_PER_RAD;
        let a = m.drive(gains, 12.0, TICK_CENTRE as u16, present, &mut s, 0.01);
        let b = m.drive(gains, 12.0, TICK_CENTRE as u16, present, &mut s, 0.01);
        assert!(b.target_rad > a.target_rad);
        for _ in 0..100_000 {
            let _ = m.drive(gains, 12.0, TICK_CENTRE as u16, present, &mut s, 0.01);
        }
        let ki = 8.0 * 0.158 * 16.0 * 1000.0 / 2048.0;
        assert!(s.integral * ki <= 1.0 + 1e-12);
    }

    #[test]
    fn the_defaults_are_the_shipped_configuration() {
        let shipped = crate::config::Config::default_config().unwrap().servo;
        assert_eq!(shipped, ServoConfig::default());
    }

    #[test]
    fn bad_values_are_named() {
        let mut c = ServoConfig::default();
        c.legs.p = 255;
        assert_eq!(c.validate().unwrap_err().0, "servo.legs.p");
        let c = ServoConfig {
            battery_voltage: f64::NAN,
            ..ServoConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().0, "servo.battery_voltage");
        let m = Mx28Model {
            friction_nm: -1.0,
            ..Mx28Model::default()
        };
        assert_eq!(m.validate().unwrap_err().0, "friction_nm");
    }
}
