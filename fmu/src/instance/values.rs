//! The values of an instance behind its variable table: get and set Reals and Integers (set is
//! all or nothing, within the declared ranges and the causality's modes), input and output
//! derivatives, and directional derivatives from the slave's Jacobian.

use super::{int_range, out_of_range, Instance};
use crate::state::{error, CallError, Mode, Status};
use crate::variables::{Causality, Table};

impl Instance {
    /// fmi2GetReal.
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<Status, CallError> {
        for (vr, o) in vrs.iter().zip(out.iter_mut()) {
            if (*vr as usize) >= self.table.n_reals {
                return error(format!("unknown Real value reference {vr}"));
            }
            let var = &self.table.vars[self.table.real_index[*vr as usize]];
            *o = match (var.causality, var.derivative) {
                // A local state derivative is computed from the values as they are now (an
                // input set since the last step changes it).
                (Causality::Local, Some(state)) => {
                    let state = self.table.vars[state].vr as usize;
                    let t = self.time;
                    let (slave, v) = self.values();
                    slave.output_derivative(v, t, state)?
                }
                _ => self.reals[*vr as usize],
            };
        }
        Ok(Status::Ok)
    }

    /// fmi2GetDirectionalDerivative: dvUnknown = (∂unknowns/∂knowns)·dvKnown at the current
    /// communication point. Unknowns are outputs and state derivatives, knowns are inputs and
    /// states (the `<Outputs>` and `<Derivatives>` of the model structure).
    pub fn directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<Status, CallError> {
        let table = &self.table;
        let var = |vr: u32| table.real(vr);
        let states: Vec<usize> = table.vars.iter().filter_map(|v| v.derivative).collect();
        for &vr in unknowns {
            match var(vr) {
                Some(v) if v.causality == Causality::Output || v.derivative.is_some() => {}
                Some(v) => {
                    return error(format!(
                        "`{}` (value reference {vr}) is neither an output nor a state derivative, \
                         so not an unknown of a directional derivative",
                        v.name
                    ))
                }
                None => return error(format!("unknown Real value reference {vr}")),
            }
        }
        for &vr in knowns {
            match var(vr) {
                Some(v)
                    if v.causality == Causality::Input
                        || states.contains(&table.real_index[vr as usize]) => {}
                Some(v) => {
                    return error(format!(
                        "`{}` (value reference {vr}) is neither an input nor a state, so not a \
                         known of a directional derivative",
                        v.name
                    ))
                }
                None => return error(format!("unknown Real value reference {vr}")),
            }
        }
        if let Some((j, d)) = dv_known.iter().enumerate().find(|(_, d)| !d.is_finite()) {
            return error(format!("dvKnown[{j}] = {d} is not finite"));
        }
        let u: Vec<usize> = unknowns.iter().map(|&vr| vr as usize).collect();
        let k: Vec<usize> = knowns.iter().map(|&vr| vr as usize).collect();
        let mut jac = vec![0.0; u.len() * k.len()];
        let t = self.time;
        let (slave, v) = self.values();
        slave.jacobian(v, t, &u, &k, &mut jac)?;
        for (i, out) in dv_unknown.iter_mut().enumerate() {
            *out = (0..k.len())
                .map(|j| jac[i * k.len() + j] * dv_known[j])
                .sum();
        }
        Ok(Status::Ok)
    }

    /// fmi2GetInteger.
    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<Status, CallError> {
        for (vr, o) in vrs.iter().zip(out.iter_mut()) {
            if self.table.integer(*vr).is_none() {
                return error(format!("unknown Integer value reference {vr}"));
            }
            *o = self.ints[*vr as usize];
        }
        Ok(Status::Ok)
    }

    /// Checks shared by fmi2SetReal/fmi2SetInteger: the variable may be set in this mode.
    fn settable(&self, causality: Causality, name: &str) -> Result<(), CallError> {
        let ok = match causality {
            Causality::Input => true,
            Causality::Parameter => matches!(self.mode, Mode::Instantiated | Mode::Initialization),
            Causality::CalculatedParameter | Causality::Output | Causality::Local => false,
        };
        if !ok {
            return error(format!(
                "variable `{name}` ({}) cannot be set in {}",
                causality.as_str(),
                self.mode_text()
            ));
        }
        Ok(())
    }

    /// fmi2SetReal. All-or-nothing: nothing changes if any entry is rejected.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<Status, CallError> {
        for (vr, v) in vrs.iter().zip(values) {
            let var = self.table.real(*vr).ok_or_else(|| CallError {
                status: Status::Error,
                message: format!("unknown Real value reference {vr}"),
            })?;
            self.settable(var.causality, &var.name)?;
            if !v.is_finite() {
                return error(format!("value {v} for `{}` is not finite", var.name));
            }
            if let Some(m) = out_of_range(var, *v) {
                return error(m);
            }
        }
        // Parameters are checked as a set when the slave refreshes (omega > 0, a plant that
        // evaluates); if that fails the old values come back, so a rejected call changes nothing.
        // Only a parameter needs the copy (inputs are set on every step, parameters rarely).
        let is_input =
            |t: &Table, vr: u32| t.vars[t.real_index[vr as usize]].causality == Causality::Input;
        let before = vrs
            .iter()
            .any(|vr| !is_input(&self.table, *vr))
            .then(|| self.reals.clone());
        for (vr, v) in vrs.iter().zip(values) {
            if is_input(&self.table, *vr) {
                // An input's polynomial is re-anchored at the current time (its slope is kept),
                // then its value replaced.
                self.reanchor_inputs();
            }
            self.reals[*vr as usize] = *v;
        }
        if let Some(before) = before {
            self.invalidate();
            if let Err(e) = self.refresh() {
                self.reals = before;
                self.invalidate();
                // The old values refreshed before; their outputs are recomputed the same way.
                let _ = self.refresh();
                return Err(e);
            }
        }
        Ok(Status::Ok)
    }

    /// Re-express the input polynomials at the current time (values at now, same slopes).
    fn reanchor_inputs(&mut self) {
        let t = self.time;
        let (slave, v) = self.values();
        slave.reanchor_inputs(v, t);
    }

    /// fmi2SetInteger.
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<Status, CallError> {
        for (vr, v) in vrs.iter().zip(values) {
            let var = self.table.integer(*vr).ok_or_else(|| CallError {
                status: Status::Error,
                message: format!("unknown Integer value reference {vr}"),
            })?;
            self.settable(var.causality, &var.name)?;
            if let Some((min, max)) = int_range(var) {
                if !(min..=max).contains(&(*v as i64)) {
                    return error(format!("`{}` must be in [{min}, {max}], got {v}", var.name));
                }
            }
        }
        for (vr, v) in vrs.iter().zip(values) {
            self.ints[*vr as usize] = *v;
        }
        Ok(Status::Ok)
    }

    /// fmi2SetRealInputDerivatives (order 1 only).
    pub fn set_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<Status, CallError> {
        for ((vr, o), v) in vrs.iter().zip(orders).zip(values) {
            let var = self
                .table
                .real(*vr)
                .filter(|v| v.causality == Causality::Input)
                .ok_or_else(|| CallError {
                    status: Status::Error,
                    message: format!("value reference {vr} is not a Real input"),
                })?;
            if *o != 1 {
                return error(format!(
                    "derivative order {o} of `{}`: only order 1 is supported",
                    var.name
                ));
            }
            if !v.is_finite() {
                return error(format!("derivative {v} of `{}` is not finite", var.name));
            }
        }
        self.reanchor_inputs();
        for (vr, v) in vrs.iter().zip(values) {
            let slot = self.slave.slope_slot(&self.table, *vr);
            self.reals[slot] = *v;
        }
        Ok(Status::Ok)
    }

    /// fmi2GetRealOutputDerivatives (order 1) at the current time.
    pub fn get_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        out: &mut [f64],
    ) -> Result<Status, CallError> {
        for ((vr, o), slot) in vrs.iter().zip(orders).zip(out.iter_mut()) {
            let var = self
                .table
                .real(*vr)
                .filter(|v| v.causality == Causality::Output)
                .ok_or_else(|| CallError {
                    status: Status::Error,
                    message: format!("value reference {vr} is not a Real output"),
                })?;
            if *o != 1 {
                return error(format!(
                    "derivative order {o} of `{}`: maxOutputDerivativeOrder is 1",
                    var.name
                ));
            }
            let t = self.time;
            let (slave, v) = self.values();
            *slot = slave.output_derivative(v, t, *vr as usize)?;
        }
        Ok(Status::Ok)
    }
}
