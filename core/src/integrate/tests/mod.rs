//! Tests of the integrators against problems with known solutions.

mod dop853_tests;
mod dp5_tests;
mod driver_tests;
mod problems;
mod rk4_tests;
