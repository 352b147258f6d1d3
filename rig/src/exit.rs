//! How the `hisrig` binary ends: one [`ExitStatus`] per way a command can end, and
//! the [`CommandError`] every command returns, which says its status.

use hisrig_runtime::task::Outcome;
use hisrig_runtime::RuntimeError;

/// The process exit status of a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ExitStatus {
    /// 0: completed.
    Completed,
    /// 1: an error while running (I/O, internal).
    Failed,
    /// 2: bad input (arguments, config): nothing moved, nothing written.
    Usage,
    /// 3: interrupted (Ctrl-C, SIGTERM): safe stop done.
    Interrupted,
    /// 4: a fault stopped the run: safe stop done, see the events.
    Fault,
    /// 5: emergency stop.
    EStop,
    /// 6: the pre-run checks never passed: nothing moved.
    NotArmed,
}

impl ExitStatus {
    /// Every status, in code order.
    pub const ALL: [ExitStatus; 7] = [
        ExitStatus::Completed,
        ExitStatus::Failed,
        ExitStatus::Usage,
        ExitStatus::Interrupted,
        ExitStatus::Fault,
        ExitStatus::EStop,
        ExitStatus::NotArmed,
    ];

    /// The process exit code.
    pub fn code(self) -> u8 {
        match self {
            ExitStatus::Completed => 0,
            ExitStatus::Failed => 1,
            ExitStatus::Usage => 2,
            ExitStatus::Interrupted => 3,
            ExitStatus::Fault => 4,
            ExitStatus::EStop => 5,
            ExitStatus::NotArmed => 6,
        }
    }

    /// What the status means, as the reference and `--help` say it.
    pub fn meaning(self) -> &'static str {
        match self {
            ExitStatus::Completed => "completed",
            ExitStatus::Failed => "error while running (I/O, internal)",
            ExitStatus::Usage => "bad input (arguments, config): nothing moved, nothing written",
            ExitStatus::Interrupted => "interrupted (Ctrl-C, SIGTERM): safe stop done",
            ExitStatus::Fault => "a fault stopped the run: safe stop done, see the events",
            ExitStatus::EStop => "emergency stop",
            ExitStatus::NotArmed => "the pre-run checks never passed: nothing moved",
        }
    }

    /// The status of a run that ended with `outcome`.
    pub fn of_outcome(outcome: Outcome) -> ExitStatus {
        match outcome {
            Outcome::Completed => ExitStatus::Completed,
            Outcome::Interrupted => ExitStatus::Interrupted,
            Outcome::Fault => ExitStatus::Fault,
            Outcome::EStop => ExitStatus::EStop,
            Outcome::NotArmed | Outcome::Running => ExitStatus::NotArmed,
        }
    }
}

/// A command that did not complete, with the status it exits with.
#[derive(Debug, thiserror::Error)]
pub enum CommandError {
    /// Bad input: nothing was run (exit status 2).
    #[error("{0}")]
    Usage(String),
    /// The run failed (exit status 1).
    #[error(transparent)]
    Failed(#[from] anyhow::Error),
    /// The run ended in a way with its own status.
    #[error("{1}")]
    Ended(ExitStatus, String),
}

impl CommandError {
    /// The exit status for this failure.
    pub fn status(&self) -> ExitStatus {
        match self {
            CommandError::Usage(_) => ExitStatus::Usage,
            CommandError::Failed(_) => ExitStatus::Failed,
            CommandError::Ended(status, _) => *status,
        }
    }

    /// The process exit code.
    pub fn exit_code(&self) -> u8 {
        self.status().code()
    }
}

impl From<RuntimeError> for CommandError {
    fn from(e: RuntimeError) -> Self {
        match e {
            RuntimeError::Config(m) => CommandError::Usage(m),
            RuntimeError::StartUp(m) => CommandError::Ended(ExitStatus::NotArmed, m),
            other => CommandError::Failed(other.into()),
        }
    }
}

/// The command's result for a run that ended with `outcome`.
pub fn outcome_result(outcome: Outcome) -> Result<(), CommandError> {
    let status = ExitStatus::of_outcome(outcome);
    let text = match status {
        ExitStatus::Completed => return Ok(()),
        ExitStatus::Interrupted => "interrupted: safe stop done",
        ExitStatus::Fault => "a fault stopped the run: see /safety/events in run.mcap",
        ExitStatus::EStop => "emergency stop",
        _ => "the pre-run checks never passed (device present, enabled, sensors in range, loads near zero, HPU at pressure when configured): nothing moved",
    };
    Err(CommandError::Ended(status, text.into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_follow_the_documented_table() {
        let codes: Vec<u8> = ExitStatus::ALL.iter().map(|s| s.code()).collect();
        assert_eq!(codes, [0, 1, 2, 3, 4, 5, 6]);
        assert_eq!(ExitStatus::of_outcome(Outcome::Fault).code(), 4);
        assert_eq!(ExitStatus::of_outcome(Outcome::NotArmed).code(), 6);
        assert!(outcome_result(Outcome::Completed).is_ok());
        assert_eq!(outcome_result(Outcome::EStop).unwrap_err().exit_code(), 5);
    }
}
