//! Errors of the core, as values. The Python layer turns them into exceptions.

use std::fmt;

/// What can go wrong in sloshy.
#[derive(Clone, Debug, PartialEq)]
pub enum SphError {
    /// A parameter or an input array was rejected; nothing was changed.
    InvalidArgument {
        /// The argument's name, as in the Python API.
        name: &'static str,
        /// What is wrong with it.
        message: String,
    },
    /// A step produced a non-finite state or moved a fluid particle out of the domain; the
    /// world keeps the state from before that step.
    Divergence {
        /// The number of the step that failed (the world has completed `step - 1` steps).
        step: u64,
        /// Simulated time at the start of that step.
        time: f64,
        /// Stable id of the first (lowest-id) fluid particle at fault (its insertion index
        /// while no particle has been removed).
        particle: usize,
        /// What was wrong with it.
        reason: &'static str,
    },
}

impl SphError {
    /// Shorthand for [`SphError::InvalidArgument`].
    pub fn invalid(name: &'static str, message: impl Into<String>) -> Self {
        SphError::InvalidArgument {
            name,
            message: message.into(),
        }
    }
}

impl fmt::Display for SphError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SphError::InvalidArgument { name, message } => write!(f, "{name}: {message}"),
            SphError::Divergence { step, time, particle, reason } => write!(
                f,
                "simulation diverged at step {step} (t = {time}): fluid particle {particle} {reason}; \
                 the world keeps its state from before that step (try a smaller dt)"
            ),
        }
    }
}

impl std::error::Error for SphError {}
