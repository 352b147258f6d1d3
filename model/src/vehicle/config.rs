//! What sits at the primary vertical positions: the nine train types of the study
//! and the HIS layout.

use crate::his::HisParams;

/// Primary vertical damper curve of the study: 'std', or -50 % / +50 % of its force.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DamperCurve {
    /// -50 % of the standard force.
    Low,
    /// The standard bilinear curve.
    Std,
    /// +50 % of the standard force.
    High,
}

/// Where an HIS unit's forces come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HisSource {
    /// The vehicle owns a numerical `HisModel` for the wheelset and steps it once
    /// per vehicle step with that step's final strokes (co-simulation).
    Numerical,
    /// The caller supplies the two forces before each step
    /// (`Vehicle::set_external_his_forces`): the hardware-in-the-loop hook.
    External,
}

/// The vertical element at the two primary positions of one wheelset, in parallel
/// with the (possibly scaled) primary coil springs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PrimaryVertical {
    /// A primary vertical damper with the given curve at each position.
    SpringDamper {
        /// Damper curve.
        curve: DamperCurve,
    },
    /// No damper; one HIS unit acting on the left and right positions.
    SpringHis(HisSource),
}

/// The suspension configuration: the primary spring scaling and, per wheelset,
/// what acts in parallel with it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleConfig {
    /// Factor on the primary vertical spring stiffness k1z (1 nominal).
    pub k1z_factor: f64,
    /// Per wheelset (0 leading), the primary vertical element.
    pub primary: [PrimaryVertical; 4],
    /// Parameters of every HIS unit (used only by `SpringHis` positions).
    pub his: HisParams,
}

impl Default for VehicleConfig {
    /// The standard car, Type 5.
    fn default() -> Self {
        TrainType::Type5.config()
    }
}

/// The study's train configurations: Types 1-9 vary k1z by -50/0/+50 % (rows) and
/// the damper curve low/std/high (columns); `His` is the HIS layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrainType {
    /// k1z -50 %, damping low.
    Type1,
    /// k1z -50 %, damping std.
    Type2,
    /// k1z -50 %, damping high.
    Type3,
    /// k1z nominal, damping low.
    Type4,
    /// k1z nominal, damping std: the standard car.
    Type5,
    /// k1z nominal, damping high.
    Type6,
    /// k1z +50 %, damping low.
    Type7,
    /// k1z +50 %, damping std.
    Type8,
    /// k1z +50 %, damping high.
    Type9,
    /// Soft springs as Type 1, no primary vertical dampers, one numerical HIS unit
    /// per wheelset.
    His,
}

impl TrainType {
    /// Types 1-9 by number; `None` outside 1..=9.
    pub fn from_number(n: u8) -> Option<TrainType> {
        use TrainType::*;
        [
            Type1, Type2, Type3, Type4, Type5, Type6, Type7, Type8, Type9,
        ]
        .get(usize::from(n).checked_sub(1)?)
        .copied()
    }

    /// The configuration with default HIS parameters.
    pub fn config(self) -> VehicleConfig {
        self.config_with_his(HisSource::Numerical, HisParams::default())
    }

    /// The configuration; for `His`, with the given HIS source and parameters.
    pub fn config_with_his(self, source: HisSource, his: HisParams) -> VehicleConfig {
        use DamperCurve::*;
        use TrainType::*;
        let (k1z_factor, curve) = match self {
            Type1 => (0.5, Some(Low)),
            Type2 => (0.5, Some(Std)),
            Type3 => (0.5, Some(High)),
            Type4 => (1.0, Some(Low)),
            Type5 => (1.0, Some(Std)),
            Type6 => (1.0, Some(High)),
            Type7 => (1.5, Some(Low)),
            Type8 => (1.5, Some(Std)),
            Type9 => (1.5, Some(High)),
            His => (0.5, None),
        };
        let element = match curve {
            Some(curve) => PrimaryVertical::SpringDamper { curve },
            None => PrimaryVertical::SpringHis(source),
        };
        VehicleConfig {
            k1z_factor,
            primary: [element; 4],
            his,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn types_follow_the_study_table() {
        assert_eq!(TrainType::from_number(0), None);
        assert_eq!(TrainType::from_number(10), None);
        let t1 = TrainType::from_number(1).unwrap().config();
        assert_eq!(t1.k1z_factor, 0.5);
        assert_eq!(
            t1.primary[0],
            PrimaryVertical::SpringDamper {
                curve: DamperCurve::Low
            }
        );
        let t8 = TrainType::from_number(8).unwrap().config();
        assert_eq!(t8.k1z_factor, 1.5);
        assert_eq!(
            t8.primary[3],
            PrimaryVertical::SpringDamper {
                curve: DamperCurve::Std
            }
        );
        let his = TrainType::His.config();
        assert_eq!(his.k1z_factor, t1.k1z_factor);
        assert!(his
            .primary
            .iter()
            .all(|p| *p == PrimaryVertical::SpringHis(HisSource::Numerical)));
    }
}
