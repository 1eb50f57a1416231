//! FMU states: what an instance needs to continue bit for bit, and its serialized form
//! (magic, kind, mode, counts, then every value's bits, little-endian).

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
}

/// Why serialized bytes are not a state of this instance.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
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
    /// A state of the ESC given to the plant or the other way round.
    #[error("serialized state belongs to the other kind of FMU")]
    Kind,
    /// The mode byte is out of range.
    #[error("serialized state has an unknown mode")]
    Mode,
    /// Counts differ from this instance's.
    #[error("serialized state has different variable counts")]
    Counts,
}

const STATE_MAGIC: &[u8; 8] = b"VOCESC01";
const HEADER: usize = 8 + 3 + 8 + 24;

impl Snapshot {
    /// The serialized bytes.
    pub fn to_bytes(&self, kind: Kind) -> Vec<u8> {
        let mut b = Vec::with_capacity(self.size());
        b.extend_from_slice(STATE_MAGIC);
        b.push(kind as u8);
        b.push(self.mode as u8);
        b.push(self.stop_time.is_some() as u8);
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

    /// Decode bytes of an instance of `kind` with these counts.
    pub fn from_bytes(
        b: &[u8],
        kind: Kind,
        n_reals: usize,
        n_ints: usize,
    ) -> Result<Snapshot, SnapshotError> {
        let expected = HEADER + 8 * n_reals + 4 * n_ints;
        if b.len() != expected {
            return Err(SnapshotError::Length {
                got: b.len(),
                expected,
            });
        }
        if &b[..8] != STATE_MAGIC {
            return Err(SnapshotError::Magic);
        }
        if b[8] != kind as u8 {
            return Err(SnapshotError::Kind);
        }
        let mode = Mode::from_u8(b[9]).ok_or(SnapshotError::Mode)?;
        let u32_at =
            |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap_or([0; 4])) as usize;
        if u32_at(11) != n_reals || u32_at(15) != n_ints {
            return Err(SnapshotError::Counts);
        }
        let f64_at =
            |i: usize| f64::from_bits(u64::from_le_bytes(b[i..i + 8].try_into().unwrap_or([0; 8])));
        let base = 19;
        let reals = (0..n_reals).map(|k| f64_at(base + 24 + 8 * k)).collect();
        let ib = base + 24 + 8 * n_reals;
        let ints = (0..n_ints)
            .map(|k| i32::from_le_bytes(b[ib + 4 * k..ib + 4 * k + 4].try_into().unwrap_or([0; 4])))
            .collect();
        Ok(Snapshot {
            mode,
            time: f64_at(base),
            start_time: f64_at(base + 8),
            stop_time: (b[10] != 0).then(|| f64_at(base + 16)),
            reals,
            ints,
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
