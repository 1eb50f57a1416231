//! FMI 3.0 co-simulation: the same instances and slaves as FMI 2.0 behind the FMI 3.0 API.
//!
//! [`state`] is the FMI 3.0 state table on the instance's modes, [`description`] the FMI 3.0
//! modelDescription.xml and the value-reference mapping, [`ffi`] every exported fmi3 function.

pub mod description;
pub mod ffi;
pub mod state;
