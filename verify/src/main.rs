//! `verify`: derive the Lie brackets and the closed-form averaged system of a model file with an
//! e-graph, and check them numerically (issue 4). A thin wrapper over [`verify::cli`].

use std::process::ExitCode;

use clap::Parser;

use verify::cli::VerifyArgs;

/// Derive ad_Ŷ^j Z (paper eq. 3, bracket convention ad_Y Z = (∂Z/∂x)Y − (∂Y/∂x)Z) and the
/// closed-form VOC-averaged system of a model file, then check them numerically.
///
/// Checks: 1 symbolic vs numerical brackets; 2 the exact average in closed form (kinks and Bessel
/// terms included) vs core's quadrature average, with the paper's Taylor form beside it; 3 full
/// loop vs closed-form average at ω, 2ω, 4ω (Corollary 1); 4 equilibrium, eigenvalues and decay
/// rate; 5 assumptions A2 and A3; 6 higher-order averaging (the O(1/ω) term vanishes; the
/// O(1/ω²) correction and the lifted trajectories of orders 1 and 2); 7 the exact periodic
/// orbit (shooting, Floquet multipliers) at ω, 2ω, 4ω against averaging's equilibrium, ripple
/// and decay rate. Expected failures are declared in the model file under
/// `[verify.expect.<check>]` (see docs/verify.md). Exit status 0: all checks pass or fail as
/// declared; 1: a check failed; 2: bad input.
#[derive(Parser, Debug)]
#[command(name = "verify", version)]
struct Cli {
    #[command(flatten)]
    args: VerifyArgs,
}

fn main() -> ExitCode {
    verify::cli::run(Cli::parse().args)
}
