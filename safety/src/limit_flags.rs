//! Which limits of the envelope shaped a setpoint: a small bit set, shared by the
//! envelope and the causes that report it.

/// Which limits shaped a setpoint: a small bit set. Empty exactly when the
/// setpoint is the request (and every limit held).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct LimitFlags(u8);

impl LimitFlags {
    /// No limit applied: the setpoint is the request.
    pub const NONE: LimitFlags = LimitFlags(0);
    /// The request was beyond the stroke, or braking for the stroke limit shaped it.
    pub const STROKE: LimitFlags = LimitFlags(1);
    /// The velocity limit shaped it.
    pub const VELOCITY: LimitFlags = LimitFlags(2);
    /// The acceleration limit shaped it (also: braking towards the request).
    pub const ACCELERATION: LimitFlags = LimitFlags(4);
    /// The request was not a finite number; the setpoint brakes to a stop instead.
    pub const NON_FINITE: LimitFlags = LimitFlags(8);

    const NAMES: [(LimitFlags, &'static str); 4] = [
        (LimitFlags::STROKE, "stroke"),
        (LimitFlags::VELOCITY, "velocity"),
        (LimitFlags::ACCELERATION, "acceleration"),
        (LimitFlags::NON_FINITE, "non-finite request"),
    ];

    /// True when every flag of `other` is set.
    pub fn contains(self, other: LimitFlags) -> bool {
        self.0 & other.0 == other.0
    }

    /// True when no flag is set.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The raw bits.
    pub fn bits(self) -> u8 {
        self.0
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

impl std::fmt::Display for LimitFlags {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.is_empty() {
            return f.write_str("none");
        }
        let mut first = true;
        for (flag, name) in Self::NAMES {
            if self.contains(flag) {
                if !first {
                    f.write_str("+")?;
                }
                f.write_str(name)?;
                first = false;
            }
        }
        Ok(())
    }
}
