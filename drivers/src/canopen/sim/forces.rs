//! The CiA 404 application of the simulated force / pressure node: both load
//! cells and the six HIS pressures as process values, channel by channel in
//! INT16 (0x7130) and INT32 (0x9130), sampled from the plant.
//!
//! Channels 1 and 2 are the left and right measured forces in 0.1 N (one
//! decimal, 0x6132); channels 3 to 8 are p_ul, p_ll, p_ur, p_lr, p_g1, p_g2 in
//! kPa, the order and units of the hisrig protocol's PRESSURES_A/B frames. Both
//! types saturate at their range.

use super::access::INJECTION;
use crate::canopen::od::ObjectDictionary;
use crate::simdev::Plant;

/// The force / pressure node's application.
#[derive(Debug, Clone, Default)]
pub(super) struct ForceApp {
    /// Both forces (N) as the freeze caught them.
    frozen: Option<[f64; 2]>,
    bias_n: f64,
}

impl ForceApp {
    /// Back to power-on (reset node).
    pub fn reset(&mut self, od: &ObjectDictionary) {
        self.frozen = None;
        self.bias_n = f64::from(od.i32(INJECTION, 4).unwrap_or(0));
    }

    fn forces_n(&self, plant: &Plant) -> [f64; 2] {
        match self.frozen {
            Some(f) => f,
            None => plant.measured_forces_n().map(|f| f + self.bias_n),
        }
    }

    /// The freeze (0x2100 sub 3, both forces) and bias (sub 4, N, both forces).
    pub fn on_injection(&mut self, od: &ObjectDictionary, plant: &Plant) {
        let freeze = od.u8(INJECTION, 3).unwrap_or(0) != 0;
        match (freeze, self.frozen) {
            (true, None) => self.frozen = Some(self.forces_n(plant)),
            (false, Some(_)) => self.frozen = None,
            _ => {}
        }
        self.bias_n = f64::from(od.i32(INJECTION, 4).unwrap_or(0));
    }

    /// Writes 0x7130 / 0x9130 sub 1..=8 from the plant.
    pub fn sample(&mut self, od: &mut ObjectDictionary, plant: &Plant) {
        let [f_l, f_r] = self.forces_n(plant);
        let p = plant.his_output().pressures;
        // Forces in 0.1 N, pressures in kPa.
        let channels = [
            f_l * 10.0,
            f_r * 10.0,
            p.ul_pa / 1e3,
            p.ll_pa / 1e3,
            p.ur_pa / 1e3,
            p.lr_pa / 1e3,
            p.g1_pa / 1e3,
            p.g2_pa / 1e3,
        ];
        for (k, v) in channels.into_iter().enumerate() {
            let sub = k as u8 + 1;
            // Saturating casts; NaN reads 0.
            let v = v.round();
            let _ = od.set_value_unchecked(0x7130, sub, &(v as i16).to_le_bytes());
            let _ = od.set_value_unchecked(0x9130, sub, &(v as i32).to_le_bytes());
        }
    }
}
