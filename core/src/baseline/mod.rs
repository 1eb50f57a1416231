//! The two controllers the paper compares against (Section III.C), as alternative closed loops
//! selected by a model file's `[baseline]` section.
//!
//! - [`Ge2021`]: Grushkovskaya & Ebenbauer 2021, Eq. 6, a two-dither Lie-bracket ESC whose
//!   integrator state u is the plant input.
//! - [`Suttner2022`]: Suttner 2022, Eq. 9, two dithers entering the mechanical system through
//!   Y1 and Y2.
//!
//! Where the paper text and the authors' published models differ, [`Variant::Paper`] follows the
//! text (the default) and [`Variant::Authors`] the models.

mod ge2021;
mod suttner2022;

pub use ge2021::{Ge2021, Ge2021Loop};
pub use suttner2022::{alpha, log_2cosh, Suttner2022, Suttner2022Loop};

use crate::esc::ClosedLoop;
use crate::integrate::OdeSystem;
use crate::model::Model;

/// Which reading of a baseline to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// As the paper's text states it (default).
    Paper,
    /// As the authors' published Simulink comparison model implements it.
    Authors,
}

impl Variant {
    /// Name as written in model files.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Paper => "paper",
            Variant::Authors => "authors",
        }
    }
}

/// A baseline's own initial state (the paper starts GE2021 elsewhere than the proposed ESC).
#[derive(Clone, Debug, PartialEq)]
pub struct BaselineInitial {
    /// q(0).
    pub q: Vec<f64>,
    /// q̇(0).
    pub q_dot: Vec<f64>,
    /// The controller state u(0) (GE2021 only).
    pub u: f64,
}

/// A validated `[baseline]` section.
#[derive(Clone, Debug, PartialEq)]
pub enum BaselineSpec {
    /// Grushkovskaya & Ebenbauer 2021.
    Ge2021(Ge2021),
    /// Suttner 2022.
    Suttner2022(Suttner2022),
}

impl BaselineSpec {
    /// Citation-style name.
    pub fn name(&self) -> &'static str {
        match self {
            BaselineSpec::Ge2021(_) => "Grushkovskaya & Ebenbauer 2021 (Eq. 6)",
            BaselineSpec::Suttner2022(_) => "Suttner 2022 (Eq. 9)",
        }
    }

    /// Short name for files and tables.
    pub fn short(&self) -> &'static str {
        match self {
            BaselineSpec::Ge2021(_) => "GE2021",
            BaselineSpec::Suttner2022(_) => "Suttner2022",
        }
    }

    /// The variant in use.
    pub fn variant(&self) -> Variant {
        match self {
            BaselineSpec::Ge2021(g) => g.variant,
            BaselineSpec::Suttner2022(s) => s.variant,
        }
    }

    /// The same baseline with another variant.
    pub fn with_variant(&self, variant: Variant) -> BaselineSpec {
        let mut b = self.clone();
        match &mut b {
            BaselineSpec::Ge2021(g) => g.variant = variant,
            BaselineSpec::Suttner2022(s) => s.variant = variant,
        }
        b
    }

    /// Dither frequency (rad/s).
    pub fn omega(&self) -> f64 {
        match self {
            BaselineSpec::Ge2021(g) => g.omega(),
            BaselineSpec::Suttner2022(s) => s.omega,
        }
    }

    /// The baseline's initial state vector.
    pub fn initial_state(&self) -> Vec<f64> {
        let init = match self {
            BaselineSpec::Ge2021(g) => &g.initial,
            BaselineSpec::Suttner2022(s) => &s.initial,
        };
        let mut x = init.q.clone();
        x.extend_from_slice(&init.q_dot);
        if let BaselineSpec::Ge2021(_) = self {
            x.push(init.u);
        }
        x
    }

    /// Names of the state components (q…, q̇…, and `u` for GE2021).
    pub fn state_names(&self, model: &Model) -> Vec<String> {
        let mut names = model.f_inputs();
        if let BaselineSpec::Ge2021(_) = self {
            names.push("u".into());
        }
        names
    }

    /// The closed loop of this baseline on the model's plant.
    pub fn system(&self, model: &Model) -> BaselineLoop {
        match self {
            BaselineSpec::Ge2021(g) => BaselineLoop::Ge2021(Ge2021Loop::new(model, g)),
            BaselineSpec::Suttner2022(s) => {
                BaselineLoop::Suttner2022(Suttner2022Loop::new(model, s))
            }
        }
    }
}

/// A closed loop whose control force on the plant (the u in q̈ = f + u) can be read off, for
/// effort metrics.
pub trait Controlled: OdeSystem {
    /// Number of coordinates n.
    fn coordinates(&self) -> usize;
    /// The force vector u(t, x) entering q̈ (len n).
    fn force(&mut self, t: f64, x: &[f64], u: &mut [f64]);
}

impl Controlled for ClosedLoop {
    fn coordinates(&self) -> usize {
        self.n()
    }
    fn force(&mut self, t: f64, x: &[f64], u: &mut [f64]) {
        self.control(t, x, u)
    }
}

/// Either baseline loop.
#[derive(Clone, Debug)]
pub enum BaselineLoop {
    /// GE2021.
    Ge2021(Ge2021Loop),
    /// Suttner 2022.
    Suttner2022(Suttner2022Loop),
}

impl OdeSystem for BaselineLoop {
    fn dim(&self) -> usize {
        match self {
            BaselineLoop::Ge2021(s) => s.dim(),
            BaselineLoop::Suttner2022(s) => s.dim(),
        }
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        match self {
            BaselineLoop::Ge2021(s) => s.rhs(t, x, dx),
            BaselineLoop::Suttner2022(s) => s.rhs(t, x, dx),
        }
    }
}

impl Controlled for BaselineLoop {
    fn coordinates(&self) -> usize {
        match self {
            BaselineLoop::Ge2021(s) => s.coordinates(),
            BaselineLoop::Suttner2022(s) => s.coordinates(),
        }
    }
    fn force(&mut self, t: f64, x: &[f64], u: &mut [f64]) {
        match self {
            BaselineLoop::Ge2021(s) => s.force(t, x, u),
            BaselineLoop::Suttner2022(s) => s.force(t, x, u),
        }
    }
}
