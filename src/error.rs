//! Error types of the library. Every error names the scene key, the value and what was expected.

use thiserror::Error;

/// A bad closure parameter: `key` is the field name inside the closure's table.
#[derive(Debug, Clone, Error, PartialEq)]
#[error("{key}: {msg}")]
pub struct ParamError {
    /// Field name relative to the closure's table (e.g. `factor`).
    pub key: String,
    /// What was wrong and what was expected.
    pub msg: String,
}

impl ParamError {
    /// An error for field `key`.
    pub fn new(key: impl Into<String>, msg: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            msg: msg.into(),
        }
    }

    /// Prefixes the key with the table it lives in (`factor` -> `bridging.factor`).
    pub fn within(self, prefix: &str) -> Self {
        let key = if self.key.is_empty() {
            prefix.to_string()
        } else {
            format!("{prefix}.{}", self.key)
        };
        Self { key, msg: self.msg }
    }
}

/// Checks that `value` is finite and strictly positive.
pub fn positive(key: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(
            key,
            format!("expected a finite number > 0, got {value}"),
        ))
    }
}

/// Checks that `value` is finite and >= 0.
pub fn non_negative(key: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(
            key,
            format!("expected a finite number >= 0, got {value}"),
        ))
    }
}

/// Checks that `value` is finite and inside `[lo, hi]`.
pub fn in_range(key: &str, value: f64, lo: f64, hi: f64) -> Result<(), ParamError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(ParamError::new(
            key,
            format!("expected a finite number in [{lo}, {hi}], got {value}"),
        ))
    }
}

/// Checks that the integer `value` lies in lo..=hi.
pub fn int_in_range(key: &str, value: usize, lo: usize, hi: usize) -> Result<(), ParamError> {
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(ParamError::new(
            key,
            format!("expected an integer in {lo}..={hi}, got {value}"),
        ))
    }
}

/// Errors of the library.
#[derive(Debug, Error)]
pub enum Error {
    /// The scene is invalid; nothing was run.
    #[error("invalid scene: {0}")]
    Scene(String),
    /// A parameter of a closure or section is out of range.
    #[error("invalid scene: {0}")]
    Param(ParamError),
    /// The linear solver failed (did not converge, or the matrix is not SPD).
    #[error(
        "linear solver `{solver}` failed: {msg} (its settings: linear_solver.rtol, linear_solver.max_iterations, linear_solver.preconditioner)"
    )]
    Solver {
        /// Solver name.
        solver: String,
        /// What happened.
        msg: String,
    },
    /// The run produced non-finite numbers or broke an invariant.
    #[error("run stopped at t = {time:.6e} s (step {step}): {msg}")]
    Run {
        /// Simulated time \[s\].
        time: f64,
        /// Step number.
        step: usize,
        /// What happened.
        msg: String,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: String,
        /// The cause (not the error's `source`: printed as a chain it would be said twice).
        cause: std::io::Error,
    },
    /// The run stopped before its end (SIGINT, SIGTERM or `--until`), with a checkpoint.
    #[error("{0}")]
    Interrupted(String),
    /// Some runs of a batch (a sweep's points) failed or are missing; the others completed.
    #[error("{0}")]
    Incomplete(String),
}

impl Error {
    /// The process exit code for this error: 2 usage or scene, 3 numerical failure, 4 I/O,
    /// 130 interrupted.
    pub fn exit_code(&self) -> u8 {
        match self {
            Error::Scene(_) | Error::Param(_) => 2,
            Error::Solver { .. } | Error::Run { .. } | Error::Incomplete(_) => 3,
            Error::Io { .. } => 4,
            Error::Interrupted(_) => 130,
        }
    }
}

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl AsRef<std::path::Path>, cause: std::io::Error) -> Self {
        Self::Io {
            path: path.as_ref().display().to_string(),
            cause,
        }
    }
}

/// Reads a text file of at most `limit` bytes (a scene, a width table): a larger file, or one
/// that never ends (`/dev/zero`), is refused after `limit` bytes with its size named.
pub fn read_text(path: &std::path::Path, limit: u64, what: &str) -> Result<String> {
    use std::io::Read;
    // Only regular files: opening a FIFO or a device would block or never end, and what they
    // hold is not a file the user can fix. Content that cannot be the file asked for is bad
    // input (a scene error, exit 2), not an I/O failure.
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(Error::Scene(format!(
            "{}: not a regular file; expected {what}",
            path.display()
        )));
    }
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut bytes = Vec::new();
    f.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > limit {
        return Err(Error::Scene(format!(
            "{}: larger than {} MB, too large for {what}",
            path.display(),
            limit / 1_000_000
        )));
    }
    String::from_utf8(bytes).map_err(|_| {
        Error::Scene(format!(
            "{}: not UTF-8 text; expected {what}",
            path.display()
        ))
    })
}

/// Result with the library's error.
pub type Result<T, E = Error> = std::result::Result<T, E>;

// Not `#[from]`: that would also make the ParamError the error's source, and an error chain
// printed with `{:#}` would repeat the key and message.
impl From<ParamError> for Error {
    fn from(e: ParamError) -> Self {
        Error::Param(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The command line prints errors as a chain (`{:#}`): a bad parameter is named once.
    #[test]
    fn parameter_error_is_named_once() {
        let e = anyhow::Error::from(Error::from(ParamError::new(
            "numerics.cfl",
            "expected a number in (0, 1], got 2",
        )));
        assert_eq!(
            format!("{e:#}"),
            "invalid scene: numerics.cfl: expected a number in (0, 1], got 2"
        );
    }
}
