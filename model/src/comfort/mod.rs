//! EN 12299 ride comfort, Mean Comfort Standard Method: frequency weightings Wd and
//! Wb, N_MV of one floor point from its three accelerations, and the mean over the
//! car body's floor points.
//!
//! Axes throughout: x along the car body (positive towards the leading end), y
//! lateral (positive to the left), z vertical (positive up); accelerations in m/s^2
//! as a floor accelerometer measures them (specific force: a constant such as
//! gravity or a tilt offset is removed by the weightings' 0.4 Hz high-pass).

mod floor;
mod nmv;
mod weighting;

pub use floor::{mean_comfort, FloorLayout, FloorPoint, MeanComfort, FLOOR_POINTS};
pub use nmv::{
    block_rms, comfort_scale, nmv, percentile, NmvOptions, NmvResult, NmvStream, DEFAULT_DISCARD_S,
    PERCENTILE_FRACTION, WINDOW_S,
};
pub use weighting::{
    UpwardStep, WbSet, Weighting, WeightingFilter, WeightingParams, MAX_SAMPLE_RATE_HZ,
    MIN_SAMPLE_RATE_HZ,
};

/// Why a comfort evaluation cannot be done. Each names the value at fault and what
/// is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ComfortError {
    /// The sample rate is outside what the digital weightings support.
    #[error(
        "sample_rate_hz = {sample_rate_hz}: must be in [{min_hz}, {max_hz}] Hz (the \
         weightings' 100 Hz band limit must lie well below Nyquist)"
    )]
    BadSampleRate {
        /// The rate given (Hz).
        sample_rate_hz: f64,
        /// Lowest rate accepted (Hz).
        min_hz: f64,
        /// Highest rate accepted (Hz).
        max_hz: f64,
    },
    /// The start-up time to discard is negative or not finite.
    #[error("discard_s = {0}: must be a finite number >= 0 s")]
    BadDiscard(f64),
    /// The three histories differ in length.
    #[error("acceleration histories differ in length: ax {ax}, ay {ay}, az {az} samples")]
    LengthMismatch {
        /// Samples of ax.
        ax: usize,
        /// Samples of ay.
        ay: usize,
        /// Samples of az.
        az: usize,
    },
    /// A sample is NaN or infinite.
    #[error("{signal}[{index}] = {value}: samples must be finite numbers")]
    NonFinite {
        /// Which history (ax_mps2, ay_mps2, az_mps2).
        signal: &'static str,
        /// Index of the sample (0-based).
        index: usize,
        /// The value found.
        value: f64,
    },
    /// Not one full 5 s window left after the discarded start.
    #[error(
        "record of {samples} samples at {sample_rate_hz} Hz ({record_s:.3} s) is too short: \
         the first {discard_s} s are discarded and one {window_s} s window is needed, at \
         least {needed} samples"
    )]
    TooShort {
        /// Samples given.
        samples: usize,
        /// Sample rate (Hz).
        sample_rate_hz: f64,
        /// Duration of the record, samples / rate (s).
        record_s: f64,
        /// Start-up time discarded (s).
        discard_s: f64,
        /// Window length (s).
        window_s: f64,
        /// Samples needed.
        needed: usize,
    },
    /// The per-point results do not match the floor layout.
    #[error("{got} per-point results for a floor layout of {expected} points")]
    PointCount {
        /// Results given.
        got: usize,
        /// Points of the layout.
        expected: usize,
    },
    /// A floor point coordinate is not finite, or the layout is empty.
    #[error("floor layout: {0}")]
    BadLayout(String),
}
