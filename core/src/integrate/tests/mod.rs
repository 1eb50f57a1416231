//! Tests of the integrators against problems with known solutions.

mod dp5_tests;
mod driver_tests;
mod problems;
mod rk4_tests;
