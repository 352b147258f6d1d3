//! The co-simulation as a test program of the real-time loop: each cycle the
//! physical wheelset's measured forces go into the vehicle model, the model takes
//! its step, and its new left/right strokes, delay-compensated and mapped to rig
//! units, are the request the safety layer sends. Before the scenario starts, the
//! actuators approach the start position from where they were armed.

use std::fmt::Write as _;

use hisrig_drivers::device::Measurements;
use hisrig_model::compensation::Compensator;
use hisrig_model::his::HisModel;
use hisrig_model::scenario::{CrosswindRun, RideRun, Signals, Step};
use hisrig_model::vehicle::Vehicle;
use hisrig_model::wind::LowPass2;
use hisrig_safety::AbortReason;

use super::quality::Quality;
use super::state::HilState;
use crate::scenario::RunOutcome;
use hisrig_runtime::config::{HilSection, Mapping};
use hisrig_runtime::record::{EventKind, FixedText};
use hisrig_runtime::task::{ProgramStep, TestProgram};

/// The scenario the model runs.
pub enum ScenarioRun {
    /// Ride comfort.
    Ride(Box<RideRun>),
    /// Crosswind gust.
    Crosswind(Box<CrosswindRun>),
}

impl ScenarioRun {
    /// Takes the next step of `vehicle`.
    pub fn step_vehicle(&mut self, vehicle: &mut Vehicle) -> Step {
        match self {
            ScenarioRun::Ride(r) => r.step(vehicle),
            ScenarioRun::Crosswind(r) => r.step(vehicle),
        }
    }

    /// Steps in the whole run.
    pub fn steps(&self) -> usize {
        match self {
            ScenarioRun::Ride(r) => r.steps(),
            ScenarioRun::Crosswind(r) => r.steps(),
        }
    }
}

impl ScenarioRun {
    /// The indices of the steps taken.
    pub fn finish(self) -> anyhow::Result<RunOutcome> {
        Ok(match self {
            ScenarioRun::Ride(r) => RunOutcome::Ride(Box::new(r.finish()?)),
            ScenarioRun::Crosswind(r) => RunOutcome::Crosswind(Box::new(r.finish())),
        })
    }
}

/// The delay compensation of both actuators on its band: the compensators work on
/// the desired and measured strokes low-passed at the band's edge (the rates
/// through the same filter: it is linear), the rest of the desired stroke goes out
/// as it is. Allocation-free after [`CommandShaper::new`].
pub struct CommandShaper {
    compensators: [Compensator; 2],
    /// Low-passes of the desired strokes, their rates and the measured strokes.
    band: Option<[[LowPass2; 2]; 3]>,
}

impl CommandShaper {
    /// Both compensators, on the band below `band_hz` (0: the whole band).
    pub fn new(compensators: [Compensator; 2], band_hz: f64, rate_hz: f64) -> anyhow::Result<Self> {
        let band = if band_hz > 0.0 {
            let lp = LowPass2::new(band_hz, rate_hz)?;
            Some([[lp; 2]; 3])
        } else {
            None
        };
        Ok(CommandShaper { compensators, band })
    }

    /// The commands (model units) for the desired strokes, their rates and the
    /// measured strokes; `start` settles the filters on these values.
    pub fn command(
        &mut self,
        desired_m: [f64; 2],
        desired_velocity_m_s: [f64; 2],
        measured_m: [f64; 2],
        start: bool,
    ) -> [f64; 2] {
        let mut command_m = [0.0; 2];
        for (i, c) in self.compensators.iter_mut().enumerate() {
            let (d, v, m) = (desired_m[i], desired_velocity_m_s[i], measured_m[i]);
            command_m[i] = match &mut self.band {
                // The compensator's correction on the band only: below it the
                // command leads as the compensator says, above it is the wish.
                Some([lp_d, lp_v, lp_m]) => {
                    if start {
                        lp_d[i].reset(d);
                        lp_v[i].reset(v);
                        lp_m[i].reset(m);
                    }
                    let dl = lp_d[i].step(d);
                    d + c.step(dl, lp_v[i].step(v), lp_m[i].step(m)) - dl
                }
                None => c.step(d, v, m),
            };
        }
        command_m
    }

    /// The compensators' estimates.
    pub fn estimates(&self) -> [hisrig_model::compensation::Estimate; 2] {
        self.compensators.each_ref().map(|c| c.estimate())
    }
}

/// The weight of a cosine blend at `s` in [0, 1]: 0 to 1 with zero slope at both
/// ends (the approach to the start position and the return to it).
fn cosine_blend(s: f64) -> f64 {
    0.5 - 0.5 * (std::f64::consts::PI * s).cos()
}

/// Time constant over which the return after the scenario fades out the last
/// command's velocity (s): 0.25 m/s stops within 2.5 mm at 25 m/s^2.
const RETURN_FADE_S: f64 = 0.01;

/// The hardware-in-the-loop program. Everything is allocated in [`HilProgram::new`].
pub struct HilProgram {
    vehicle: Vehicle,
    scenario: ScenarioRun,
    wheelset: usize,
    mapping: Mapping,
    shaper: CommandShaper,
    approach_ticks: u64,
    approach_from_m: [f64; 2],
    /// After the scenario: where the return to the start position began (rig
    /// positions), with what velocity (m/s) and at which tick.
    return_from: Option<([f64; 2], [f64; 2], u64)>,
    /// The last two requests sent during the scenario (rig positions, newest first).
    last_request_m: [[f64; 2]; 2],
    /// The strokes the model wants now (its last step's result) and their rates.
    desired_m: [f64; 2],
    desired_velocity_m_s: [f64; 2],
    /// Last valid measured rig position and force per side.
    last_position_m: [f64; 2],
    last_force_n: [f64; 2],
    quality: Quality,
    /// The numerical twin of the prototype, driven by the model's own strokes, and
    /// the low-pass of the measured-minus-twin force per side (none: the measured
    /// force alone).
    twin: HisModel,
    split: Option<[LowPass2; 2]>,
    dt_s: f64,
    energy_warn_ratio: f64,
    energy_stop_ratio: f64,
    energy_min_j: f64,
    warned: bool,
    note: Option<(EventKind, FixedText)>,
    record: HilState,
    signals: Signals,
}

impl HilProgram {
    /// The program for `vehicle` (its `wheelset` external) running `scenario`, with
    /// the `[hil]` settings and one compensator per actuator, at loop rate `rate_hz`.
    pub fn new(
        vehicle: Vehicle,
        scenario: ScenarioRun,
        hil: &HilSection,
        compensators: [Compensator; 2],
        rate_hz: f64,
    ) -> anyhow::Result<HilProgram> {
        let wheelset = hil.wheelset_index();
        let rest = vehicle.primary_strokes(wheelset);
        let twin = HisModel::new(&vehicle.config().his)?;
        let split = if hil.force_split_hz > 0.0 {
            let lp = LowPass2::new(hil.force_split_hz, rate_hz)?;
            Some([lp, lp])
        } else {
            None
        };
        Ok(HilProgram {
            shaper: CommandShaper::new(compensators, hil.compensation_band_hz, rate_hz)?,
            twin,
            split,
            dt_s: 1.0 / rate_hz,
            vehicle,
            scenario,
            wheelset,
            mapping: hil.mapping,
            approach_ticks: (hil.approach_s * rate_hz).round().max(1.0) as u64,
            approach_from_m: [0.0; 2],
            return_from: None,
            last_request_m: [[0.0; 2]; 2],
            desired_m: [rest.z_l_m, rest.z_r_m],
            desired_velocity_m_s: [rest.v_l_m_s, rest.v_r_m_s],
            last_position_m: [f64::NAN; 2],
            last_force_n: [f64::NAN; 2],
            quality: Quality::default(),
            energy_warn_ratio: hil.energy_warn_ratio,
            energy_stop_ratio: hil.energy_stop_ratio,
            energy_min_j: hil.energy_min_dissipated_j,
            warned: false,
            note: None,
            record: HilState::UNKNOWN,
            signals: Signals::NAN,
        })
    }

    /// Program time the whole run takes: the approach, the scenario and the return (s).
    pub fn duration_s(&self, rate_hz: f64) -> f64 {
        (2.0 * self.approach_ticks as f64 + self.scenario.steps() as f64) / rate_hz
    }

    /// Tracking and energy over the scenario so far.
    pub fn quality(&self) -> &Quality {
        &self.quality
    }

    /// The model's indices over the steps it took in the loop.
    pub fn finish(self) -> anyhow::Result<RunOutcome> {
        self.scenario.finish()
    }

    fn start_position_m(&self) -> f64 {
        self.mapping.rig_position_m(0.0)
    }

    fn abort(reason: AbortReason, value: f64, limit: f64) -> ProgramStep {
        ProgramStep::Abort {
            reason,
            value,
            limit,
        }
    }
}

impl TestProgram for HilProgram {
    type Topics = HilState;

    fn step(&mut self, tick: u64, _now_s: f64, m: &Measurements) -> ProgramStep {
        for i in 0..2 {
            if let Some(fb) = m.feedback[i] {
                if let (Some(p), Some(f)) = (fb.value.position_m, fb.value.force_n) {
                    self.last_position_m[i] = p;
                    self.last_force_n[i] = f;
                }
            }
        }
        self.record = HilState::UNKNOWN;
        // After the scenario, the same cosine back to the start position: a safe
        // stop from the strokes the mean wind still held asked for 0.5 m/s and
        // put 36-51 kN on the prototype.
        // It starts with the command's velocity, fading out over RETURN_FADE_S
        // (at most v0 times that of travel), so the hand-over asks for no jump in
        // velocity.
        if let Some((from, v0, since)) = self.return_from {
            let k = tick - since;
            if k >= self.approach_ticks {
                return ProgramStep::Finished;
            }
            let t = k as f64 * self.dt_s;
            let s = k as f64 / self.approach_ticks as f64;
            let w = cosine_blend(s);
            let fade = RETURN_FADE_S * (1.0 - (-t / RETURN_FADE_S).exp()) * (1.0 - w);
            let target = self.start_position_m();
            return ProgramStep::Request(
                [0, 1].map(|i| from[i] + w * (target - from[i]) + fade * v0[i]),
            );
        }
        if tick < self.approach_ticks {
            if tick == 0 {
                self.approach_from_m =
                    self.last_position_m
                        .map(|p| if p.is_finite() { p } else { 0.0 });
            }
            // A cosine blend: zero velocity at both ends.
            let s = tick as f64 / self.approach_ticks as f64;
            let w = cosine_blend(s);
            let target = self.start_position_m();
            return ProgramStep::Request(
                self.approach_from_m.map(|from| from + w * (target - from)),
            );
        }
        let measured_m = self.last_position_m.map(|p| self.mapping.model_stroke_m(p));
        let measured_n = self.last_force_n.map(|f| self.mapping.model_force_n(f));
        self.quality.observe(self.desired_m, measured_m, measured_n);
        // The twin's forces at the model's present strokes; the model gets the
        // prototype's below the crossover and the twin's above, so the stiff fast
        // part of the HIS never closes the loop through the actuator's lag.
        let out = self.twin.last_output();
        let twin_n = [out.f_l_n, out.f_r_n];
        let forces_n = match &mut self.split {
            Some(lp) => {
                let mut f = [0.0; 2];
                for i in 0..2 {
                    if tick == self.approach_ticks {
                        lp[i].reset(measured_n[i] - twin_n[i]);
                    }
                    f[i] = twin_n[i] + lp[i].step(measured_n[i] - twin_n[i]);
                }
                f
            }
            None => measured_n,
        };
        if !self
            .vehicle
            .set_external_his_forces(self.wheelset, forces_n)
        {
            return Self::abort(AbortReason::ModelFailed, self.signals.t_s, f64::NAN);
        }
        let signals = match self.scenario.step_vehicle(&mut self.vehicle) {
            Step::Stepped(s) => s,
            Step::Done => {
                let [p1, p0] = self.last_request_m;
                let v0 = [0, 1].map(|i| (p1[i] - p0[i]) / self.dt_s);
                // This cycle is the return's first: one period on from the last request.
                self.return_from = Some(([0, 1].map(|i| p1[i] + v0[i] * self.dt_s), v0, tick));
                self.record = HilState::UNKNOWN;
                return self.step(tick, _now_s, m);
            }
            Step::Rejected { t_s } => return Self::abort(AbortReason::ModelFailed, t_s, f64::NAN),
        };
        self.signals = signals;
        let desired_now = self.desired_m;
        let s = self.vehicle.primary_strokes(self.wheelset);
        // As the vehicle steps its own numerical units: once, with the final strokes.
        self.twin.step(s, self.dt_s);
        self.desired_m = [s.z_l_m, s.z_r_m];
        self.desired_velocity_m_s = [s.v_l_m_s, s.v_r_m_s];
        let command_m = self.shaper.command(
            self.desired_m,
            self.desired_velocity_m_s,
            measured_m,
            tick == self.approach_ticks,
        );
        let est = self.shaper.estimates();
        self.record = HilState {
            cycle: 0,
            t_s: f64::NAN,
            model_t_s: signals.t_s,
            desired_left_m: desired_now[0],
            desired_right_m: desired_now[1],
            desired_velocity_left_m_s: self.desired_velocity_m_s[0],
            desired_velocity_right_m_s: self.desired_velocity_m_s[1],
            measured_left_m: measured_m[0],
            measured_right_m: measured_m[1],
            command_left_m: command_m[0],
            command_right_m: command_m[1],
            model_force_left_n: forces_n[0],
            model_force_right_n: forces_n[1],
            twin_force_left_n: twin_n[0],
            twin_force_right_n: twin_n[1],
            tracking_error_left_m: desired_now[0] - measured_m[0],
            tracking_error_right_m: desired_now[1] - measured_m[1],
            estimated_delay_left_s: est[0].delay_s,
            estimated_delay_right_s: est[1].delay_s,
            amplitude_left: est[0].amplitude,
            amplitude_right: est[1].amplitude,
            energy_added_j: self.quality.energy_added_j(),
            energy_dissipated_j: self.quality.energy_absorbed_j(),
            roll_rad: signals.roll_rad,
            ay_centre_mps2: signals.ay_centre_mps2,
            az_centre_mps2: signals.az_centre_mps2,
            wind_mps: signals.wind_mps,
            ui: signals.ui,
        };
        // The energy indicator, judged once the prototype has absorbed enough.
        let absorbed = self.quality.energy_absorbed_j();
        if absorbed >= self.energy_min_j && absorbed > 0.0 {
            let ratio = self.quality.energy_added_j() / absorbed;
            if ratio > self.energy_stop_ratio {
                return Self::abort(AbortReason::EnergyAdded, ratio, self.energy_stop_ratio);
            }
            if ratio > self.energy_warn_ratio && !self.warned {
                self.warned = true;
                let mut text = FixedText::default();
                let _ = write!(
                    text,
                    "the loop is adding energy: {:.3} of what the prototype absorbed (warn at {}, stop at {}) at t = {:.2} s",
                    ratio, self.energy_warn_ratio, self.energy_stop_ratio, signals.t_s
                );
                self.note = Some((EventKind::Warning, text));
            }
        }
        let request = command_m.map(|c| self.mapping.rig_position_m(c));
        self.last_request_m = [request, self.last_request_m[0]];
        ProgramStep::Request(request)
    }

    fn topics(&self, cycle: u64, t_s: f64, running: bool) -> HilState {
        let mut h = if running {
            self.record
        } else {
            HilState::UNKNOWN
        };
        (h.cycle, h.t_s) = (cycle, t_s);
        h
    }

    fn take_note(&mut self) -> Option<(EventKind, FixedText)> {
        self.note.take()
    }
}
