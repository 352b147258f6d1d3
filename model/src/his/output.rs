//! What one HIS step reports: forces, every pressure and flow, and physical-limit flags.

/// The six states: four chamber pressures and two gas pressures (Pa, absolute).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pressures {
    /// Upper-left chamber p1 (line 1).
    pub ul_pa: f64,
    /// Lower-left chamber p2 (line 2).
    pub ll_pa: f64,
    /// Upper-right chamber p3 (line 2).
    pub ur_pa: f64,
    /// Lower-right chamber p4 (line 1).
    pub lr_pa: f64,
    /// Gas in accumulator 1 (at the UL end of line 1).
    pub g1_pa: f64,
    /// Gas in accumulator 2 (at the UR end of line 2).
    pub g2_pa: f64,
}

impl Pressures {
    /// Every volume at the same pressure.
    pub fn uniform(p_pa: f64) -> Self {
        Pressures {
            ul_pa: p_pa,
            ll_pa: p_pa,
            ur_pa: p_pa,
            lr_pa: p_pa,
            g1_pa: p_pa,
            g2_pa: p_pa,
        }
    }

    pub(crate) fn from_array(y: &[f64; 6]) -> Self {
        Pressures {
            ul_pa: y[0],
            ll_pa: y[1],
            ur_pa: y[2],
            lr_pa: y[3],
            g1_pa: y[4],
            g2_pa: y[5],
        }
    }
}

/// Volume flows at the end of a step (m^3/s), signs as in the reference note.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Flows {
    /// Q4: through line 1 into the lower-right chamber.
    pub line_1_m3_s: f64,
    /// Q2: through line 2 into the lower-left chamber.
    pub line_2_m3_s: f64,
    /// Qa1: out of accumulator 1.
    pub accumulator_1_m3_s: f64,
    /// Qa2: out of accumulator 2.
    pub accumulator_2_m3_s: f64,
    /// Leakage across the left piston, upper to lower chamber.
    pub leakage_left_m3_s: f64,
    /// Leakage across the right piston, upper to lower chamber.
    pub leakage_right_m3_s: f64,
    /// External leakage out of all four chambers together.
    pub leakage_external_m3_s: f64,
}

/// Physical limits reached during a step. The model clamps the state there and
/// sets a flag here, so a caller can warn; it never hides the limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct LimitFlags(u8);

impl LimitFlags {
    /// No limit reached.
    pub const NONE: LimitFlags = LimitFlags(0);
    /// Accumulator 1's gas reached the accumulator volume (bladder bottomed, no oil left).
    pub const GAS_1_BOTTOMED: LimitFlags = LimitFlags(1 << 0);
    /// Accumulator 2's gas reached the accumulator volume.
    pub const GAS_2_BOTTOMED: LimitFlags = LimitFlags(1 << 1);
    /// A chamber pressure fell to the vapour pressure (cavitation).
    pub const CAVITATION: LimitFlags = LimitFlags(1 << 2);
    /// The left stroke exceeded the chamber's capacity and was clamped.
    pub const STROKE_LEFT: LimitFlags = LimitFlags(1 << 3);
    /// The right stroke exceeded the chamber's capacity and was clamped.
    pub const STROKE_RIGHT: LimitFlags = LimitFlags(1 << 4);
    /// The step's input was not finite (or dt not positive): the state was held.
    pub const INPUT_REJECTED: LimitFlags = LimitFlags(1 << 5);

    const NAMES: [(LimitFlags, &'static str); 6] = [
        (
            Self::GAS_1_BOTTOMED,
            "accumulator 1 empty (gas at accumulator volume)",
        ),
        (
            Self::GAS_2_BOTTOMED,
            "accumulator 2 empty (gas at accumulator volume)",
        ),
        (
            Self::CAVITATION,
            "chamber pressure at vapour pressure (cavitation)",
        ),
        (Self::STROKE_LEFT, "left stroke beyond chamber capacity"),
        (Self::STROKE_RIGHT, "right stroke beyond chamber capacity"),
        (
            Self::INPUT_REJECTED,
            "non-finite input or step rejected, state held",
        ),
    ];

    /// True when no limit was reached.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// True when every flag of `other` is set here.
    pub fn contains(self, other: LimitFlags) -> bool {
        self.0 & other.0 == other.0
    }

    /// The raw bits, for recording.
    pub fn bits(self) -> u8 {
        self.0
    }

    /// Human-readable names of the flags that are set.
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        Self::NAMES
            .into_iter()
            .filter(move |(f, _)| self.contains(*f))
            .map(|(_, n)| n)
    }
}

impl std::ops::BitOr for LimitFlags {
    type Output = LimitFlags;
    fn bitor(self, rhs: LimitFlags) -> LimitFlags {
        LimitFlags(self.0 | rhs.0)
    }
}

impl std::ops::BitOrAssign for LimitFlags {
    fn bitor_assign(&mut self, rhs: LimitFlags) {
        self.0 |= rhs.0;
    }
}

/// Everything one step reports, at the end of the step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HisOutput {
    /// Rod force of the left cylinder F_L = A (p2 - p1) (N); negative resists an upward stroke.
    pub f_l_n: f64,
    /// Rod force of the right cylinder F_R = A (p4 - p3) (N).
    pub f_r_n: f64,
    /// All six pressures.
    pub pressures: Pressures,
    /// All flows.
    pub flows: Flows,
    /// Gas volume of accumulator 1 (m^3).
    pub gas_volume_1_m3: f64,
    /// Gas volume of accumulator 2 (m^3).
    pub gas_volume_2_m3: f64,
    /// Limits reached during this step.
    pub limits: LimitFlags,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_combine_and_name_themselves() {
        let f = LimitFlags::GAS_2_BOTTOMED | LimitFlags::CAVITATION;
        assert!(f.contains(LimitFlags::CAVITATION));
        assert!(!f.contains(LimitFlags::GAS_1_BOTTOMED));
        assert_eq!(f.names().count(), 2);
        assert!(LimitFlags::NONE.is_empty());
        assert_eq!(LimitFlags::NONE.names().count(), 0);
    }
}
