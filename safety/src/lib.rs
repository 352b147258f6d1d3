//! hisrig safety logic: envelope limits, watchdogs, the run state machine and
//! safe-stop trajectories. Pure logic: no I/O, no threads, no clock reads (time
//! comes in as `now_s` arguments), no allocation in the per-cycle functions, and
//! no dependency on the rest of the workspace, so both the real-time loop and the
//! device side can use it.
//!
//! Inputs are measurements ([`Observation`]) and requests ([`Request`]); outputs
//! are decisions ([`Decision`]). The [`Supervisor`] ties the parts together and is
//! the only path from a program's setpoints to the device:
//!
//! ```
//! use hisrig_safety::{Limits, Observation, Supervisor};
//!
//! let mut sup = Supervisor::new(Limits::default(), 0.001).unwrap();
//! // Each cycle: measurements in, the program's request through, decision out.
//! sup.observe(0.001, &Observation::default());
//! let decision = sup.filter([0.0, 0.0]);
//! assert!(!decision.send); // Idle: nothing goes to the device
//! ```

#![warn(missing_docs)]

pub mod cause;
pub mod envelope;
pub mod hpu;
pub mod limit_flags;
pub mod limits;
pub mod list;
pub mod observation;
pub mod preflight;
pub mod safe_stop;
pub mod state;
pub mod supervisor;
pub mod watchdog;

pub use cause::{AbortReason, Cause, Causes, Sensor};
pub use envelope::{AxisEnvelope, Envelope, LimitFlags, Limited, Setpoint};
pub use hpu::{HpuLimits, HpuObservation};
pub use limits::{ActuatorLimits, Limits, LimitsError};
pub use list::FixedList;
pub use observation::{
    ActuatorObservation, BusState, DeviceState, DeviceStatus, LinkCounters, NodeAlarm, NodeAlarms,
    NodeCondition, Observation, Side, MAX_NODE_ALARMS, PRESSURE_CHANNELS,
};
pub use preflight::{Check, CheckSet, PreflightReport, RestDetector};
pub use safe_stop::SafeStop;
pub use state::{Refusal, Request, RunState, StateMachine, Transition};
pub use supervisor::{Decision, DeviceCommand, Event, Events, Supervisor};
