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

pub use crate::model::{Ge2021, Suttner2022};
pub use ge2021::Ge2021Loop;
pub use suttner2022::{alpha, log_2cosh, Suttner2022Loop};

pub use crate::model::baseline::{BaselineInitial, BaselineSpec, Variant};

use crate::error::Result;
pub use crate::esc::Controlled;
use crate::integrate::OdeSystem;
use crate::model::Model;

/// Either baseline loop.
#[derive(Clone, Debug)]
pub enum BaselineLoop {
    /// GE2021.
    Ge2021(Ge2021Loop),
    /// Suttner 2022.
    Suttner2022(Suttner2022Loop),
}

impl BaselineLoop {
    /// The closed loop of `spec` on the model's plant.
    pub fn new(spec: &BaselineSpec, model: &Model) -> Result<Self> {
        Ok(match spec {
            BaselineSpec::Ge2021(g) => BaselineLoop::Ge2021(Ge2021Loop::new(model, g)?),
            BaselineSpec::Suttner2022(s) => {
                BaselineLoop::Suttner2022(Suttner2022Loop::new(model, s)?)
            }
        })
    }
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
