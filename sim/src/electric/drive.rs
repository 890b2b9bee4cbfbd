//! Single-leg test harness: stepper + vector controller + screw-nut + friction + load mass.
//!
//! Mechanics of the leg axis (extension `x` from the zero pose, m; `theta = K_w x`):
//!
//! ```text
//! (J K_w^2 + m_load) x'' = K_w T_e(I, theta) - F_fr + F_ext
//! ```
//!
//! with `T_e` from seed 000 eq. 3 (detent included), `F_fr` the elasto-plastic friction
//! (eqs. 5-7) and `F_ext` the external axial force (positive = extending the leg; include the
//! load's weight there if the leg carries it).
//!
//! # Integration scheme
//!
//! Fixed step `dt` (recommended 1e-5 s; must be `<=` the controller period, 1e-4 s):
//! * the controller runs at its own sample instants (every `control.sample_time_s`, ZOH of the
//!   phase voltages between samples, like a real PWM drive with average-value PWM);
//! * the friction force is advanced first by its implicit bristle update with the velocity at
//!   the start of the step and held over the step (operator splitting; the friction force is
//!   <= 30 N against an effective mass of 6.9e5 kg, so the splitting error is negligible);
//! * currents, position, velocity and three energy integrals are advanced by classical RK4 with
//!   voltages, friction and external force held. Fastest dynamics: `R/L` = 720 1/s, electrical
//!   rotation `p omega` <= 3000 rad/s, detent oscillation ~420 rad/s, so `dt = 1e-5` gives
//!   `|lambda| dt <= 0.03` (the tests use 1e-5; larger steps up to the controller period are
//!   allowed but not validated).
//!
//! # For the hexapod integrator
//!
//! When the hexapod mechanics owns the leg motion, call [`LinearDrive::step_kinematic`] with the
//! leg's extension and axial velocity; it returns [`DriveOutput::axial_force_n`]
//! `= K_w T_e - F_fr`, the force the drive applies along the leg (pushing the platform away
//! from the base when positive). The rotor's inertia is *not* inside that force: add
//! [`LinearDrive::reflected_inertia_kg`] `= J K_w^2` (6.9e5 kg by default) as an effective mass
//! on the leg's axial coordinate in the mass matrix.

use serde::{Deserialize, Serialize};

use super::control::{ControlOutput, VectorController};
use super::error::ElectricError;
use super::friction::FrictionState;
use super::params::DriveParams;
use super::park::{AbFrame, DqFrame, park};
use super::stepper::{copper_loss_w, current_derivatives, electrical_power_w, electromagnetic_torque};

/// Continuous state of a drive.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct DriveState {
    /// Winding currents `(I_a, I_b)`, A.
    pub current_a: AbFrame,
    /// Leg extension from the zero pose `x`, m (`theta = K_w x`).
    pub leg_extension_m: f64,
    /// Leg extension velocity `x'`, m/s.
    pub leg_velocity_m_s: f64,
}

/// Energy integrals accumulated since construction (integrated with the RK4 state).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EnergyLedger {
    /// `integral (U_a I_a + U_b I_b) dt`, J.
    pub electrical_in_j: f64,
    /// `integral R (I_a^2 + I_b^2) dt`, J.
    pub copper_loss_j: f64,
    /// `integral T_e omega dt` with `T_e` including detent, J.
    pub mechanical_work_j: f64,
}

/// What one step produced.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct DriveOutput {
    /// Simulated time at the end of the step, s.
    pub time_s: f64,
    /// Leg extension at the end of the step, m.
    pub leg_extension_m: f64,
    /// Leg velocity at the end of the step, m/s.
    pub leg_velocity_m_s: f64,
    /// Electromagnetic torque at the end of the step (detent included), N m.
    pub torque_n_m: f64,
    /// Screw force `K_w T_e`, N.
    pub drive_force_n: f64,
    /// Friction force used over the step (opposes positive velocity when positive), N.
    pub friction_force_n: f64,
    /// Net axial force on the leg/platform from the drive, `K_w T_e - F_fr`, N.
    pub axial_force_n: f64,
    /// Winding currents at the end of the step, A.
    pub current_ab_a: AbFrame,
    /// Rotor-frame currents at the end of the step, A.
    pub current_dq_a: DqFrame,
    /// Latest controller output (references, applied voltages).
    pub control: ControlOutput,
}

/// One linear drive: FL57STH56-type stepper under vector control, screw-nut, friction, and a
/// load mass on the leg.
#[derive(Debug, Clone)]
pub struct LinearDrive {
    params: DriveParams,
    load_mass_kg: f64,
    state: DriveState,
    controller: VectorController,
    friction: FrictionState,
    control: ControlOutput,
    energy: EnergyLedger,
    feedforward_current_a: f64,
    time_s: f64,
    next_control_time_s: f64,
}

/// RK4 state: [I_a, I_b, x, v, E_in, E_cu, E_mech].
type Y = [f64; 7];

impl LinearDrive {
    /// A drive at rest at zero extension with zero currents (a stable detent equilibrium).
    pub fn new(params: DriveParams, load_mass_kg: f64) -> Result<Self, ElectricError> {
        params.validate()?;
        if !(load_mass_kg.is_finite() && load_mass_kg >= 0.0) {
            return Err(ElectricError::InvalidParameter { name: "load_mass_kg", value: load_mass_kg });
        }
        Ok(Self {
            params,
            load_mass_kg,
            state: DriveState::default(),
            controller: VectorController::default(),
            friction: FrictionState::new(params.friction),
            control: ControlOutput::default(),
            energy: EnergyLedger::default(),
            feedforward_current_a: 0.0,
            time_s: 0.0,
            next_control_time_s: 0.0,
        })
    }

    /// Parameters.
    pub fn params(&self) -> &DriveParams {
        &self.params
    }

    /// Current continuous state.
    pub fn state(&self) -> DriveState {
        self.state
    }

    /// Overwrites the continuous state (e.g. initial currents); controller and friction states
    /// are kept.
    pub fn set_state(&mut self, state: DriveState) {
        self.state = state;
    }

    /// Friction bristle state.
    pub fn friction(&self) -> &FrictionState {
        &self.friction
    }

    /// Energy integrals since construction.
    pub fn energy(&self) -> EnergyLedger {
        self.energy
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Feed-forward current added to `I_q,ref` (e.g. gravity compensation), A. Default 0.
    pub fn set_feedforward_current_a(&mut self, current_a: f64) {
        self.feedforward_current_a = current_a;
    }

    /// Reflected rotor inertia `J K_w^2`, kg: the effective axial leg mass of the drive.
    pub fn reflected_inertia_kg(&self) -> f64 {
        self.params.reflected_inertia_kg()
    }

    /// Effective mass of the single-leg harness `J K_w^2 + m_load`, kg.
    pub fn effective_mass_kg(&self) -> f64 {
        self.reflected_inertia_kg() + self.load_mass_kg
    }

    /// Net axial force the drive applies along the leg in the present state,
    /// `K_w T_e(I, theta) - F_fr` (friction from the last step), N.
    pub fn axial_force_n(&self) -> f64 {
        self.drive_force_n() - self.friction.force_n
    }

    fn drive_force_n(&self) -> f64 {
        let tr = &self.params.transmission;
        tr.force_n(electromagnetic_torque(
            &self.params.motor,
            self.state.current_a.to_array(),
            tr.shaft_angle_rad(self.state.leg_extension_m),
        ))
    }

    fn run_controller_if_due(&mut self, leg_ref_m: f64, dt_s: f64) {
        let period = self.params.control.sample_time_s;
        if self.time_s + 0.5 * dt_s.min(period) >= self.next_control_time_s {
            let tr = self.params.transmission;
            self.control = self.controller.update(
                &self.params.control,
                &self.params.motor,
                tr.shaft_angle_rad(leg_ref_m),
                tr.shaft_angle_rad(self.state.leg_extension_m),
                tr.shaft_speed_rad_s(self.state.leg_velocity_m_s),
                self.state.current_a,
                self.feedforward_current_a,
            );
            self.next_control_time_s += period;
            if self.next_control_time_s <= self.time_s {
                self.next_control_time_s = self.time_s + period;
            }
        }
    }

    /// Right-hand side; `kinematic = Some(v)` imposes the leg velocity (no mechanics).
    fn rhs(&self, y: &Y, u: [f64; 2], force_n: f64, kinematic: Option<f64>) -> Y {
        let m = &self.params.motor;
        let tr = &self.params.transmission;
        let i = [y[0], y[1]];
        let theta = tr.shaft_angle_rad(y[2]);
        let v = kinematic.unwrap_or(y[3]);
        let omega = tr.shaft_speed_rad_s(v);
        let di = current_derivatives(m, i, u, theta, omega);
        let t_e = electromagnetic_torque(m, i, theta);
        let a = match kinematic {
            Some(_) => 0.0,
            None => (tr.force_n(t_e) + force_n) / self.effective_mass_kg(),
        };
        [di[0], di[1], v, a, electrical_power_w(u, i), copper_loss_w(m, i), t_e * omega]
    }

    fn rk4(&mut self, dt_s: f64, force_n: f64, kinematic: Option<f64>) {
        let u = self.control.voltage_ab_v.to_array();
        let y0: Y = [
            self.state.current_a.a,
            self.state.current_a.b,
            self.state.leg_extension_m,
            kinematic.unwrap_or(self.state.leg_velocity_m_s),
            self.energy.electrical_in_j,
            self.energy.copper_loss_j,
            self.energy.mechanical_work_j,
        ];
        let add = |a: &Y, k: &Y, h: f64| -> Y {
            let mut r = *a;
            for (r, k) in r.iter_mut().zip(k) {
                *r += h * k;
            }
            r
        };
        let k1 = self.rhs(&y0, u, force_n, kinematic);
        let k2 = self.rhs(&add(&y0, &k1, 0.5 * dt_s), u, force_n, kinematic);
        let k3 = self.rhs(&add(&y0, &k2, 0.5 * dt_s), u, force_n, kinematic);
        let k4 = self.rhs(&add(&y0, &k3, dt_s), u, force_n, kinematic);
        let mut y = y0;
        for j in 0..7 {
            y[j] += dt_s / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
        self.state = DriveState { current_a: AbFrame { a: y[0], b: y[1] }, leg_extension_m: y[2], leg_velocity_m_s: y[3] };
        self.energy = EnergyLedger { electrical_in_j: y[4], copper_loss_j: y[5], mechanical_work_j: y[6] };
    }

    fn output(&self) -> DriveOutput {
        let m = &self.params.motor;
        let tr = &self.params.transmission;
        let theta = tr.shaft_angle_rad(self.state.leg_extension_m);
        let torque = electromagnetic_torque(m, self.state.current_a.to_array(), theta);
        let drive_force = tr.force_n(torque);
        DriveOutput {
            time_s: self.time_s,
            leg_extension_m: self.state.leg_extension_m,
            leg_velocity_m_s: self.state.leg_velocity_m_s,
            torque_n_m: torque,
            drive_force_n: drive_force,
            friction_force_n: self.friction.force_n,
            axial_force_n: drive_force - self.friction.force_n,
            current_ab_a: self.state.current_a,
            current_dq_a: park(self.state.current_a, m.electrical_angle_rad(theta)),
            control: self.control,
        }
    }

    /// Advances the stand-alone leg by `dt_s` towards the leg-extension reference `leg_ref_m`
    /// (m, from the zero pose) under the external axial force `external_force_n` (N, positive
    /// extending). See the module doc for the scheme. No allocation.
    pub fn step(&mut self, leg_ref_m: f64, external_force_n: f64, dt_s: f64) -> DriveOutput {
        self.run_controller_if_due(leg_ref_m, dt_s);
        let f_fr = self.friction.step(self.state.leg_velocity_m_s, dt_s);
        self.rk4(dt_s, external_force_n - f_fr, None);
        self.time_s += dt_s;
        self.output()
    }

    /// Advances the drive by `dt_s` with the leg motion imposed by the caller (hexapod
    /// mechanics): `leg_extension_m` and `leg_velocity_m_s` at the start of the step, velocity
    /// held over the step. Runs the controller (if due), the friction and the current dynamics,
    /// and returns the output whose `axial_force_n` the caller applies along the leg; the
    /// caller must also carry [`Self::reflected_inertia_kg`] as axial leg mass. The load mass
    /// and external force of the stand-alone harness are not used.
    pub fn step_kinematic(&mut self, leg_ref_m: f64, leg_extension_m: f64, leg_velocity_m_s: f64, dt_s: f64) -> DriveOutput {
        self.state.leg_extension_m = leg_extension_m;
        self.state.leg_velocity_m_s = leg_velocity_m_s;
        self.run_controller_if_due(leg_ref_m, dt_s);
        self.friction.step(leg_velocity_m_s, dt_s);
        self.rk4(dt_s, 0.0, Some(leg_velocity_m_s));
        self.time_s += dt_s;
        self.output()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::electric::stepper::{detent_energy_j, magnetic_energy_j};

    const DT: f64 = 1e-5;

    /// Acceptance: at standstill (theta_ref = theta = 0, a detent equilibrium, no load) after
    /// a transient from I_a = 1 A, the current errors vanish: |I_ref - I| < 1e-6 A on d and q.
    #[test]
    fn electric_drive_standstill_holds_with_zero_current_error() {
        let mut d = LinearDrive::new(DriveParams::default(), 0.0).unwrap();
        d.set_state(DriveState { current_a: AbFrame { a: 1.0, b: -0.5 }, ..DriveState::default() });
        let mut out = DriveOutput::default();
        for _ in 0..30_000 {
            out = d.step(0.0, 0.0, DT);
        }
        let c = out.control;
        let err_d = (c.current_ref_a.d - out.current_dq_a.d).abs();
        let err_q = (c.current_ref_a.q - out.current_dq_a.q).abs();
        println!("standstill: |dI_d| = {err_d:.3e} A, |dI_q| = {err_q:.3e} A, x = {:.3e} m", out.leg_extension_m);
        assert!(err_d < 1e-6 && err_q < 1e-6, "{err_d} {err_q}");
        assert!(out.leg_extension_m.abs() < 1e-8);
    }

    /// Acceptance (back-EMF sign by energy balance): over a 0.03 mm move and back,
    /// `integral U.I = integral T_e omega + integral R I^2 + Delta(L/2 I^2)` within 1 %, where
    /// the mechanical term excludes the (conservative) detent:
    /// `integral (T_e - T_det) omega = integral T_e omega + Delta E_det`.
    #[test]
    fn electric_drive_energy_balance_checks_back_emf_sign() {
        let p = DriveParams::default();
        let mut d = LinearDrive::new(p, 20.0).unwrap();
        let e0 = detent_energy_j(&p.motor, 0.0);
        let mut peak_v = 0.0f64;
        for k in 0..40_000 {
            let r = if k < 20_000 { 3e-5 } else { 0.0 };
            let o = d.step(r, 0.0, DT);
            peak_v = peak_v.max(o.leg_velocity_m_s.abs());
        }
        let s = d.state();
        let theta = p.transmission.shaft_angle_rad(s.leg_extension_m);
        let e = d.energy();
        let d_mag = magnetic_energy_j(&p.motor, s.current_a.to_array());
        let d_det = detent_energy_j(&p.motor, theta) - e0;
        let mech = e.mechanical_work_j + d_det;
        let rhs = mech + e.copper_loss_j + d_mag;
        println!(
            "energy: in = {:.6e} J, mech(EM) = {:.6e} J, copper = {:.6e} J, dWmag = {:.3e} J, \
             rel. error = {:.2e}, peak v = {:.3e} m/s",
            e.electrical_in_j,
            mech,
            e.copper_loss_j,
            d_mag,
            (e.electrical_in_j - rhs) / e.electrical_in_j,
            peak_v
        );
        assert!(((e.electrical_in_j - rhs) / e.electrical_in_j).abs() < 0.01);
        // The mechanical term is not negligible, so a wrong back-EMF sign would be caught.
        let mut gross = 0.0;
        let mut d2 = LinearDrive::new(p, 20.0).unwrap();
        let mut last = 0.0;
        for k in 0..40_000 {
            let r = if k < 20_000 { 3e-5 } else { 0.0 };
            d2.step(r, 0.0, DT);
            let w = d2.energy().mechanical_work_j;
            gross += (w - last).abs();
            last = w;
        }
        assert!(gross > 0.05 * e.electrical_in_j, "gross mech {gross}");
    }

    /// Acceptance: a positioning step 0 -> +0.1 mm with a 20 kg load (weight -196 N on the leg)
    /// settles within +-0.01 mm. The back-EMF limits the speed to 0.38 mm/s, so the move takes
    /// ~0.25 s; 1 s is simulated.
    #[test]
    fn electric_drive_step_0_1_mm_settles_within_0_01_mm() {
        let p = DriveParams::default();
        let m_load = 20.0;
        let mut d = LinearDrive::new(p, m_load).unwrap();
        let target = 1e-4;
        let tol = 1e-5;
        let n = 100_000;
        let (mut settle_t, mut peak_v, mut overshoot) = (0.0f64, 0.0f64, 0.0f64);
        let mut min_id = 0.0f64;
        let mut out = DriveOutput::default();
        for _ in 0..n {
            out = d.step(target, -m_load * 9.81, DT);
            if (out.leg_extension_m - target).abs() > tol {
                settle_t = out.time_s;
            }
            peak_v = peak_v.max(out.leg_velocity_m_s.abs());
            overshoot = overshoot.max(out.leg_extension_m - target);
            min_id = min_id.min(out.current_dq_a.d);
        }
        let final_err = out.leg_extension_m - target;
        println!(
            "step 0.1 mm, 20 kg: settling (+-0.01 mm) at {settle_t:.4} s, final error \
             {final_err:.3e} m, overshoot {overshoot:.3e} m, peak speed {peak_v:.4e} m/s \
             (U/(K_m K_w) = {:.4e}), min I_d = {min_id:.3} A",
            p.max_leg_speed_m_s()
        );
        assert!(settle_t < 0.5, "settling time {settle_t}");
        assert!(final_err.abs() < 1e-6, "final error {final_err}");
        // Under voltage saturation the d-axis PI cannot hold I_d = 0: I_d < 0 weakens the
        // field (U_q = K_m omega + L p omega I_d + R I_q), so the speed slightly exceeds the
        // I_d = 0 back-EMF limit U / (K_m K_w) (by ~4 % with the defaults).
        assert!(min_id < 0.0);
        assert!(peak_v <= p.max_leg_speed_m_s() * 1.1);
        assert!(peak_v > 0.8 * p.max_leg_speed_m_s());
    }

    /// Standstill under a constant load (20 kg weight, -196.2 N): the drive holds with zero
    /// current error (< 1e-6 A) after the transient, in static balance
    /// `K_w T_e - F_fr + F_ext = 0` where `K_w T_e = K_w (K_m I_q + T_det)`: the rotor sinks by
    /// ~0.5 nm, where the detent takes ~61 N of the load (the bristle only ~0.025 N).
    #[test]
    fn electric_drive_standstill_under_load_holds_with_zero_current_error() {
        let p = DriveParams::default();
        let mut d = LinearDrive::new(p, 20.0).unwrap();
        let f_ext = -20.0 * 9.81;
        let mut out = DriveOutput::default();
        for _ in 0..30_000 {
            out = d.step(0.0, f_ext, DT);
        }
        let c = out.control;
        let err_d = (c.current_ref_a.d - out.current_dq_a.d).abs();
        let err_q = (c.current_ref_a.q - out.current_dq_a.q).abs();
        let balance = out.drive_force_n - out.friction_force_n + f_ext;
        println!(
            "loaded standstill: I_q = {:.4e} A, |dI| = ({err_d:.2e}, {err_q:.2e}) A, \
             x = {:.3e} m, friction = {:.2} N, force balance residual = {balance:.2e} N",
            out.current_dq_a.q, out.leg_extension_m, out.friction_force_n
        );
        assert!(err_d < 1e-6 && err_q < 1e-6, "{err_d} {err_q}");
        assert!(balance.abs() < 1e-3 * f_ext.abs(), "{balance}");
        assert!(out.current_dq_a.q > 0.0 && out.current_dq_a.q < 2.6e-3);
        assert!(out.leg_extension_m.abs() < 1e-8);
    }

    /// The positioning step also settles with the per-phase PWM clamp and with back-EMF
    /// feed-forward enabled (both non-default options).
    #[test]
    fn electric_drive_step_settles_with_per_phase_limit_and_feedforward() {
        let mut p = DriveParams::default();
        p.control.voltage_limit = crate::electric::VoltageLimit::PerPhase;
        p.control.back_emf_feedforward = true;
        let mut d = LinearDrive::new(p, 20.0).unwrap();
        let mut settle_t = 0.0;
        for _ in 0..60_000 {
            let o = d.step(1e-4, 0.0, DT);
            if (o.leg_extension_m - 1e-4).abs() > 1e-5 {
                settle_t = o.time_s;
            }
        }
        println!("per-phase + feed-forward: settling at {settle_t:.4} s");
        assert!(settle_t < 0.5);
        assert!((d.state().leg_extension_m - 1e-4).abs() < 1e-6);
    }

    /// Kinematic coupling: with the leg held at rest off the reference, the drive pushes with
    /// (saturated) rated force towards it; the reflected inertia is J K_w^2.
    #[test]
    fn electric_drive_kinematic_mode_force_and_reflected_inertia() {
        let p = DriveParams::default();
        let mut d = LinearDrive::new(p, 0.0).unwrap();
        let mut out = DriveOutput::default();
        for _ in 0..5_000 {
            out = d.step_kinematic(1e-4, 0.0, 0.0, DT);
        }
        let rated = p.rated_force_n();
        assert!((out.axial_force_n - rated).abs() < 1e-3 * rated, "{}", out.axial_force_n);
        for _ in 0..5_000 {
            out = d.step_kinematic(-1e-4, 0.0, 0.0, DT);
        }
        assert!((out.axial_force_n + rated).abs() < 1e-3 * rated);
        assert!((d.reflected_inertia_kg() - 2.8e-5 * 1.57e5 * 1.57e5).abs() < 1e-6);
    }
}
