//! Actuator identification: the frequency response from command to measured
//! position of one servo-hydraulic actuator, and a pure delay + second-order
//! model fitted to it.
//!
//! The excitation ([`multisine`], built on [`crate::multisine::MultisineDesign`])
//! is a periodic multisine on the lines of an FFT of one period, so the response
//! is read line by line from whole periods with no window and no leakage
//! ([`frf`], on [`crate::multisine::period_spectra`]); the model
//! `H(f) = gain e^(-j 2 pi f delay) / (1 - (f/f_n)^2 + j 2 zeta f/f_n)` is
//! fitted to it by Levenberg-Marquardt ([`fit`]). Pure computation, no I/O.

pub mod fit;
pub mod frf;
pub mod multisine;

pub use fit::{fit_actuator, ActuatorFit, ActuatorModel, FitError};
pub use frf::{line_response, FrfPoint};
pub use multisine::IdentMultisine;

/// Complex numbers of the responses.
pub type Complex = rustfft::num_complex::Complex64;
