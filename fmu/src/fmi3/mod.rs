//! FMI 3.0 co-simulation: the same instances and slaves as FMI 2.0 behind the FMI 3.0 API.
//!
//! [`state`] is the FMI 3.0 state table on the instance's modes, [`description`] the FMI 3.0
//! modelDescription.xml and the value-reference mapping, [`ffi`] every exported fmi3 function
//! (with [`values`] and [`unsupported`]; `call` is what they all go through).

mod call;
pub mod description;
pub mod ffi;
pub mod state;
pub mod unsupported;
pub mod values;
