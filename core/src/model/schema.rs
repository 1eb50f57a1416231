//! The raw schema of a model file, as serde reads it; spans are byte ranges in the file.
//! [`super::build`] turns it into a validated [`super::Model`].

use indexmap::IndexMap;
use serde::de::{self, Deserializer, Visitor};
use serde::Deserialize;
use toml::Spanned;

/// A number, or an expression of parameters written as a string.
#[derive(Clone, Debug)]
pub(super) enum RawScalar {
    Num(f64),
    Expr(String),
}

impl<'de> Deserialize<'de> for RawScalar {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = RawScalar;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number or an expression string such as \"2*pi*26.3\"")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> std::result::Result<RawScalar, E> {
                Ok(RawScalar::Num(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> std::result::Result<RawScalar, E> {
                Ok(RawScalar::Num(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> std::result::Result<RawScalar, E> {
                Ok(RawScalar::Num(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> std::result::Result<RawScalar, E> {
                Ok(RawScalar::Expr(v.to_string()))
            }
        }
        d.deserialize_any(V)
    }
}

pub(super) type SScalar = Spanned<RawScalar>;
pub(super) type SVec<T> = Spanned<Vec<Spanned<T>>>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawModel {
    pub(super) name: Option<Spanned<String>>,
    pub(super) description: Option<String>,
    #[serde(default)]
    pub(super) parameters: IndexMap<Spanned<String>, SScalar>,
    #[serde(default)]
    pub(super) parameter_info: IndexMap<Spanned<String>, RawParameterInfo>,
    pub(super) plant: RawPlant,
    pub(super) esc: RawEsc,
    pub(super) initial: RawInitial,
    pub(super) simulation: RawSimulation,
    pub(super) baseline: Option<RawBaseline>,
    pub(super) verify: Option<RawVerify>,
    pub(super) map: Option<RawMap>,
}

/// `[map]`: the model's defaults for `vocesc map`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawMap {
    pub(super) omega_range: Option<SVec<RawScalar>>,
    pub(super) k_range: Option<SVec<RawScalar>>,
    pub(super) points: Option<SVec<i64>>,
}

/// `[parameter_info]` entry: the unit and description of one parameter (both optional).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawParameterInfo {
    pub(super) unit: Option<String>,
    pub(super) description: Option<String>,
}

/// `[baseline]`: one flat table for every kind; fields that do not apply to the kind are errors.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawBaseline {
    pub(super) kind: Spanned<String>,
    pub(super) variant: Option<Spanned<String>>,
    // Grushkovskaya & Ebenbauer 2021.
    pub(super) gamma: Option<SScalar>,
    pub(super) epsilon: Option<SScalar>,
    pub(super) eta: Option<SScalar>,
    pub(super) input: Option<SVec<RawScalar>>,
    // Suttner 2022.
    pub(super) lambda: Option<SVec<RawScalar>>,
    pub(super) mu: Option<SVec<RawScalar>>,
    pub(super) omega: Option<SScalar>,
    pub(super) y1: Option<SVec<RawScalar>>,
    pub(super) y2: Option<SVec<RawScalar>>,
    pub(super) initial: RawBaselineInitial,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawBaselineInitial {
    pub(super) q: SVec<RawScalar>,
    pub(super) q_dot: Option<SVec<RawScalar>>,
    pub(super) u: Option<SScalar>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPlant {
    pub(super) coordinates: SVec<String>,
    pub(super) f: SVec<String>,
    #[serde(rename = "J", alias = "j")]
    pub(super) j: Spanned<String>,
    pub(super) minimizer: Option<Spanned<IndexMap<Spanned<String>, SScalar>>>,
    pub(super) units: Option<IndexMap<Spanned<String>, String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawEsc {
    pub(super) c: SVec<RawScalar>,
    pub(super) a: SVec<RawScalar>,
    pub(super) k: SScalar,
    pub(super) omega: SScalar,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawInitial {
    pub(super) q: SVec<RawScalar>,
    pub(super) q_dot: Option<SVec<RawScalar>>,
    pub(super) u_hat: Option<SScalar>,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
pub(super) enum RawIntegrator {
    Rk4,
    Dp5,
    Dop853,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSimulation {
    pub(super) t_end: SScalar,
    pub(super) samples: Option<Spanned<i64>>,
    pub(super) integrator: Option<Spanned<RawIntegrator>>,
    pub(super) steps_per_period: Option<Spanned<i64>>,
    pub(super) rtol: Option<Spanned<f64>>,
    pub(super) atol: Option<Spanned<f64>>,
    pub(super) bound: Option<Spanned<f64>>,
    pub(super) average_nodes: Option<Spanned<i64>>,
}

/// `[verify]`: only `expect` tables, whose fields core checks for shape.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawVerify {
    #[serde(default)]
    pub(super) expect: IndexMap<Spanned<String>, Spanned<RawExpect>>,
}

/// One `[verify.expect.<name>]` table: a check's declared failure (`verdict`, `reason`,
/// `failing`, `numbers`), or pinned equations (`state = "expression"`, for `averaged`,
/// `exact_average` and `ad1` … `ad<j>`). Read key by key so every key and value keeps its span;
/// which keys a table may have is decided in [`super::build`].
pub(super) struct RawExpect {
    pub(super) verdict: Option<Spanned<String>>,
    pub(super) reason: Option<Spanned<String>>,
    /// The sub-criteria that fail.
    pub(super) failing: Option<SVec<String>>,
    /// The measured numbers, each with a tolerance.
    pub(super) numbers: IndexMap<Spanned<String>, Spanned<RawExpectedNumber>>,
    /// The removed one-sided form: read only to say what replaced it.
    pub(super) at_least: Option<Spanned<toml::Value>>,
    /// The removed one-sided form: read only to say what replaced it.
    pub(super) at_most: Option<Spanned<toml::Value>>,
    /// Every other key with a string value: a pinned equation, `state = "expression"`.
    pub(super) pins: Vec<(Spanned<String>, Spanned<String>)>,
}

impl<'de> Deserialize<'de> for RawExpect {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawExpect;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(
                    "a table of `verdict`, `reason`, `failing` and `numbers`, or of pinned \
                     equations `state = \"expression\"`",
                )
            }
            fn visit_map<A: de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> std::result::Result<RawExpect, A::Error> {
                let mut t = RawExpect {
                    verdict: None,
                    reason: None,
                    failing: None,
                    numbers: IndexMap::new(),
                    at_least: None,
                    at_most: None,
                    pins: Vec::new(),
                };
                while let Some(key) = map.next_key::<Spanned<String>>()? {
                    match key.get_ref().as_str() {
                        "verdict" => t.verdict = Some(map.next_value()?),
                        "reason" => t.reason = Some(map.next_value()?),
                        "failing" => t.failing = Some(map.next_value()?),
                        "numbers" => t.numbers = map.next_value()?,
                        "at_least" => t.at_least = Some(map.next_value()?),
                        "at_most" => t.at_most = Some(map.next_value()?),
                        _ => {
                            let value: Spanned<String> = map.next_value().map_err(|_| {
                                de::Error::custom(format!(
                                    "unknown field `{}`: a [verify.expect] table has `verdict`, \
                                     `reason`, `failing` and `numbers`, or pinned equations \
                                     `state = \"expression\"`",
                                    key.get_ref()
                                ))
                            })?;
                            t.pins.push((key, value));
                        }
                    }
                }
                Ok(t)
            }
        }
        d.deserialize_map(V)
    }
}

/// `name = { value = 1.5, rel = 0.05 }` in `numbers`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawExpectedNumber {
    pub(super) value: Spanned<f64>,
    pub(super) rel: Option<Spanned<f64>>,
    pub(super) abs: Option<Spanned<f64>>,
}
