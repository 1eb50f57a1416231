//! FMU states: what an instance needs to continue bit for bit, and its serialized form
//! (marker and format version, kind, mode, flags, counts, then every value's bits,
//! little-endian).

use crate::state::Mode;
use crate::variables::Kind;

/// A saved FMU state.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// The mode.
    pub mode: Mode,
    /// The clock.
    pub time: f64,
    /// fmi2SetupExperiment's startTime.
    pub start_time: f64,
    /// fmi2SetupExperiment's stopTime, if defined.
    pub stop_time: Option<f64>,
    /// Every Real, internal slots included.
    pub reals: Vec<f64>,
    /// Every Integer.
    pub ints: Vec<i32>,
    /// After fmi2Discard: the slave asked to terminate (fmi2Terminated).
    pub terminate: bool,
}

/// Why serialized bytes are not a state of this instance.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SnapshotError {
    /// Wrong length.
    #[error("serialized state has {got} bytes, expected {expected}")]
    Length {
        /// Bytes given.
        got: usize,
        /// Bytes expected.
        expected: usize,
    },
    /// No vocesc marker.
    #[error("serialized state does not start with the vocesc marker")]
    Magic,
    /// The vocesc marker with a format version this library does not read.
    #[error("serialized state has format version {found:?}, this library reads {expected:?}")]
    Version {
        /// The two version bytes found, as text.
        found: String,
        /// The version written by this library.
        expected: &'static str,
    },
    /// A state of the ESC given to the plant or the other way round.
    #[error("serialized state belongs to the other kind of FMU")]
    Kind,
    /// The mode byte is out of range.
    #[error("serialized state has an unknown mode {0}")]
    Mode(u8),
    /// The mode is Fatal, which fmi2GetFMUstate never saves (nothing is allowed after Fatal).
    #[error("serialized state has mode Fatal, which no saved FMU state can have")]
    FatalMode,
    /// The stop-time flag is neither 0 nor 1.
    #[error("serialized state has stop-time flag {0}, expected 0 or 1")]
    StopFlag(u8),
    /// The terminate flag is neither 0 nor 1.
    #[error("serialized state has terminate flag {0}, expected 0 or 1")]
    TerminateFlag(u8),
    /// Counts differ from this instance's.
    #[error("serialized state has different variable counts")]
    Counts,
    /// A clock or a Real is NaN or infinite.
    #[error("serialized state: {what} = {value} is not finite")]
    NotFinite {
        /// Which number (`time`, `Real 3`).
        what: String,
        /// Its value.
        value: f64,
    },
    /// The clocks contradict each other (time before startTime, stopTime before startTime).
    #[error("serialized state: {0}")]
    Clocks(String),
    /// An Integer outside its declared range.
    #[error("serialized state: `{name}` = {value} is outside its declared range [{min}, {max}]")]
    IntegerRange {
        /// Variable name.
        name: String,
        /// Value found.
        value: i32,
        /// Declared minimum.
        min: i64,
        /// Declared maximum.
        max: i64,
    },
    /// The values decode but the FMU refuses them (a parameter limit, a plant that does not
    /// evaluate).
    #[error("serialized state has values this FMU refuses: {0}")]
    Refused(String),
}

const STATE_MAGIC: &[u8; 6] = b"VOCESC";
const STATE_VERSION: &str = "02";
const HEADER: usize = 8 + 4 + 8 + 24;

impl Snapshot {
    /// The serialized bytes.
    pub fn to_bytes(&self, kind: Kind) -> Vec<u8> {
        let mut b = Vec::with_capacity(self.size());
        b.extend_from_slice(STATE_MAGIC);
        b.extend_from_slice(STATE_VERSION.as_bytes());
        b.push(kind as u8);
        b.push(self.mode as u8);
        b.push(self.stop_time.is_some() as u8);
        b.push(self.terminate as u8);
        b.extend_from_slice(&(self.reals.len() as u32).to_le_bytes());
        b.extend_from_slice(&(self.ints.len() as u32).to_le_bytes());
        for v in [self.time, self.start_time, self.stop_time.unwrap_or(0.0)] {
            b.extend_from_slice(&v.to_bits().to_le_bytes());
        }
        for v in &self.reals {
            b.extend_from_slice(&v.to_bits().to_le_bytes());
        }
        for v in &self.ints {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b
    }

    /// Length of [`Snapshot::to_bytes`].
    pub fn size(&self) -> usize {
        HEADER + 8 * self.reals.len() + 4 * self.ints.len()
    }

    /// Decode bytes of an instance of `kind` with these counts, checking everything that does
    /// not need the variable table: marker and format version, length, kind, mode (Fatal is
    /// refused: it is never saved), the stop-time flag, counts, and that every number is finite
    /// with time and stopTime not before startTime. Integer ranges and parameter limits are the
    /// instance's to check ([`crate::instance::Instance::deserialize`]).
    pub fn from_bytes(
        b: &[u8],
        kind: Kind,
        n_reals: usize,
        n_ints: usize,
    ) -> Result<Snapshot, SnapshotError> {
        if b.len() >= 8 && b[..6] == STATE_MAGIC[..] && &b[6..8] != STATE_VERSION.as_bytes() {
            return Err(SnapshotError::Version {
                found: String::from_utf8_lossy(&b[6..8]).into_owned(),
                expected: STATE_VERSION,
            });
        }
        let expected = HEADER + 8 * n_reals + 4 * n_ints;
        if b.len() != expected {
            return Err(SnapshotError::Length {
                got: b.len(),
                expected,
            });
        }
        if b[..6] != STATE_MAGIC[..] {
            return Err(SnapshotError::Magic);
        }
        if b[8] != kind as u8 {
            return Err(SnapshotError::Kind);
        }
        let mode = match Mode::from_u8(b[9]) {
            None => return Err(SnapshotError::Mode(b[9])),
            Some(Mode::Fatal) => return Err(SnapshotError::FatalMode),
            Some(m) => m,
        };
        if b[10] > 1 {
            return Err(SnapshotError::StopFlag(b[10]));
        }
        if b[11] > 1 {
            return Err(SnapshotError::TerminateFlag(b[11]));
        }
        let u32_at =
            |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap_or([0; 4])) as usize;
        if u32_at(12) != n_reals || u32_at(16) != n_ints {
            return Err(SnapshotError::Counts);
        }
        let f64_at =
            |i: usize| f64::from_bits(u64::from_le_bytes(b[i..i + 8].try_into().unwrap_or([0; 8])));
        let finite = |what: &dyn Fn() -> String, value: f64| {
            if value.is_finite() {
                Ok(value)
            } else {
                Err(SnapshotError::NotFinite {
                    what: what(),
                    value,
                })
            }
        };
        let base = 20;
        let time = finite(&|| "time".into(), f64_at(base))?;
        let start_time = finite(&|| "startTime".into(), f64_at(base + 8))?;
        let stop_time = match b[10] {
            0 => None,
            _ => Some(finite(&|| "stopTime".into(), f64_at(base + 16))?),
        };
        if time < start_time {
            return Err(SnapshotError::Clocks(format!(
                "time {time} is before startTime {start_time}"
            )));
        }
        if let Some(stop) = stop_time.filter(|s| *s < start_time) {
            return Err(SnapshotError::Clocks(format!(
                "stopTime {stop} is before startTime {start_time}"
            )));
        }
        let reals = (0..n_reals)
            .map(|k| finite(&|| format!("Real {k}"), f64_at(base + 24 + 8 * k)))
            .collect::<Result<Vec<f64>, _>>()?;
        let ib = base + 24 + 8 * n_reals;
        let ints = (0..n_ints)
            .map(|k| i32::from_le_bytes(b[ib + 4 * k..ib + 4 * k + 4].try_into().unwrap_or([0; 4])))
            .collect();
        Ok(Snapshot {
            mode,
            time,
            start_time,
            stop_time,
            reals,
            ints,
            terminate: b[11] == 1,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_bit_for_bit() {
        let s = Snapshot {
            mode: Mode::StepComplete,
            time: 0.1,
            start_time: -0.0,
            stop_time: Some(2.5),
            reals: vec![f64::MIN_POSITIVE, -1.0, 1e300],
            ints: vec![7, -3],
            terminate: true,
        };
        let b = s.to_bytes(Kind::Plant);
        assert_eq!(b.len(), s.size());
        assert_eq!(Snapshot::from_bytes(&b, Kind::Plant, 3, 2), Ok(s));
        assert_eq!(
            Snapshot::from_bytes(&b, Kind::Esc, 3, 2),
            Err(SnapshotError::Kind)
        );
    }
}
