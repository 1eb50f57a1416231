//! FMU states: snapshots of an instance's values, mode and clock behind opaque handles the host
//! holds ([`StateHandle`]), and their serialized bytes, checked completely before they are used.

use super::{int_range, out_of_range, Instance, StateHandle};
use crate::slave::Values;
use crate::snapshot::{Snapshot, SnapshotError};
use crate::state::{error, CallError, Status};

impl Instance {
    fn snapshot(&self) -> Snapshot {
        Snapshot {
            mode: self.mode,
            time: self.time,
            start_time: self.start_time,
            stop_time: self.stop_time,
            reals: self.reals.clone(),
            ints: self.ints.clone(),
            terminate: self.terminate_requested,
        }
    }

    fn position(&self, h: StateHandle) -> Option<usize> {
        self.states
            .iter()
            .position(|s| std::ptr::eq(&**s as *const Snapshot, h as *const Snapshot))
    }

    /// fmi2GetFMUstate: a new handle, or `existing` overwritten.
    pub fn get_state(&mut self, existing: StateHandle) -> Result<StateHandle, CallError> {
        let snap = self.snapshot();
        self.store(snap, existing)
    }

    /// `snap` in a new handle, or in `existing` (which must be this instance's).
    fn store(&mut self, snap: Snapshot, existing: StateHandle) -> Result<StateHandle, CallError> {
        if existing.is_null() {
            let b = Box::new(snap);
            let h = &*b as *const Snapshot as StateHandle;
            self.states.push(b);
            Ok(h)
        } else {
            let i = self.position(existing).ok_or_else(|| CallError {
                status: Status::Error,
                message: "FMUstate was not created by this instance".into(),
            })?;
            *self.states[i] = snap;
            Ok(existing)
        }
    }

    fn restore(&mut self, s: Snapshot) -> Result<Status, CallError> {
        if s.reals.len() != self.reals.len() || s.ints.len() != self.ints.len() {
            return error("FMUstate does not fit this instance");
        }
        self.mode = s.mode;
        self.time = s.time;
        self.start_time = s.start_time;
        self.stop_time = s.stop_time;
        self.reals = s.reals;
        self.ints = s.ints;
        self.terminate_requested = s.terminate;
        self.invalidate();
        Ok(Status::Ok)
    }

    /// fmi2SetFMUstate.
    pub fn set_state(&mut self, h: StateHandle) -> Result<Status, CallError> {
        let i = self.position(h).ok_or_else(|| CallError {
            status: Status::Error,
            message: "FMUstate was not created by this instance (or was freed)".into(),
        })?;
        let s = (*self.states[i]).clone();
        self.restore(s)
    }

    /// fmi2FreeFMUstate.
    pub fn free_state(&mut self, h: StateHandle) -> Result<Status, CallError> {
        if h.is_null() {
            return Ok(Status::Ok);
        }
        let i = self.position(h).ok_or_else(|| CallError {
            status: Status::Error,
            message: "FMUstate was not created by this instance (or was already freed)".into(),
        })?;
        self.states.swap_remove(i);
        Ok(Status::Ok)
    }

    fn state_ref(&self, h: StateHandle) -> Result<&Snapshot, CallError> {
        self.position(h)
            .map(|i| &*self.states[i])
            .ok_or_else(|| CallError {
                status: Status::Error,
                message: "FMUstate was not created by this instance".into(),
            })
    }

    /// fmi2SerializedFMUstateSize.
    pub fn serialized_size(&self, h: StateHandle) -> Result<usize, CallError> {
        Ok(self.state_ref(h)?.size())
    }

    /// fmi2SerializeFMUstate into `buf` (exactly the serialized size or larger).
    pub fn serialize(&self, h: StateHandle, buf: &mut [u8]) -> Result<Status, CallError> {
        let bytes = self.state_ref(h)?.to_bytes(self.kind);
        if buf.len() < bytes.len() {
            return error(format!(
                "buffer of {} bytes is too small for {}",
                buf.len(),
                bytes.len()
            ));
        }
        buf[..bytes.len()].copy_from_slice(&bytes);
        Ok(Status::Ok)
    }

    /// The state in `bytes`, checked completely: [`Snapshot::from_bytes`], then every Integer in
    /// its declared range, then the parameters as the slave checks them when they are set
    /// (ω > 0, a plant that evaluates), on a copy: the instance's values are not touched.
    fn decode(&mut self, bytes: &[u8]) -> Result<Snapshot, SnapshotError> {
        let s = Snapshot::from_bytes(bytes, self.kind, self.reals.len(), self.ints.len())?;
        for (k, v) in s.ints.iter().enumerate() {
            let Some(var) = self.table.integer(k as u32) else {
                continue;
            };
            if let Some((min, max)) =
                int_range(var).filter(|(a, b)| !(*a..=*b).contains(&(*v as i64)))
            {
                return Err(SnapshotError::IntegerRange {
                    name: var.name.clone(),
                    value: *v,
                    min,
                    max,
                });
            }
        }
        for (vr, v) in s.reals.iter().enumerate().take(self.table.n_reals) {
            if let Some(m) = self
                .table
                .real(vr as u32)
                .and_then(|var| out_of_range(var, *v))
            {
                return Err(SnapshotError::Refused(m));
            }
        }
        let mut reals = s.reals.clone();
        self.invalidate();
        let checked = self.slave.refresh(
            Values {
                table: &self.table,
                reals: &mut reals,
                ints: &s.ints,
            },
            s.time,
            false,
        );
        // The caches are now the copy's; they are rebuilt from the instance's values on use.
        self.invalidate();
        checked.map_err(|e| SnapshotError::Refused(e.message))?;
        Ok(s)
    }

    /// fmi2DeSerializeFMUstate: a new handle, or `existing` overwritten.
    pub fn deserialize(
        &mut self,
        bytes: &[u8],
        existing: StateHandle,
    ) -> Result<StateHandle, CallError> {
        let s = self
            .decode(bytes)
            .map_err(|e| CallError::new(e.to_string()))?;
        self.store(s, existing)
    }
}
