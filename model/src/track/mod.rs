//! Track irregularities after ERRI B176 (DT 290): spectra, seeded synthesis of a
//! track, evaluation at any position for the vehicle model, and PSD estimates.
//!
//! A generated [`Track`] is periodic (an inverse FFT over its length), so it can be
//! evaluated at any x: a trailing wheelset at `x - offset` before the start reads
//! the end of the track, continuously.

mod generate;
mod spectrum;
mod welch;

#[cfg(test)]
mod tests;

pub use generate::{
    Irregularity, Rails, Track, TrackSpec, MAX_LENGTH_M, MAX_SAMPLES, MIN_SAMPLES_PER_WAVELENGTH,
};
pub use spectrum::{
    band_variance, psd, Band, Channel, Level, CONTACT_HALF_SPACING_M, OMEGA_C_RAD_PER_M,
    OMEGA_R_RAD_PER_M, OMEGA_S_RAD_PER_M,
};
pub use welch::{welch_psd, PsdEstimate};

use std::fmt;

/// A track definition that cannot be generated, or a PSD estimate that cannot be
/// made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackError {
    /// A field is out of its range.
    #[error("{field} = {value}: {reason}")]
    Invalid {
        /// Which field (as in [`TrackSpec`]; the CLI option is `--` plus the field
        /// with `-` for `_`).
        field: &'static str,
        /// Its value as given.
        value: String,
        /// Why, with the allowed range.
        reason: String,
    },
}

impl TrackError {
    fn invalid(field: &'static str, value: impl fmt::Display, reason: impl Into<String>) -> Self {
        TrackError::Invalid {
            field,
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}
