//! The e-graph language of model expressions, exact constant folding, sound rewrite rules and
//! extraction of short expressions.
//!
//! Soundness: every rule is an identity of real functions on the common domain of both sides,
//! with two deliberate exceptions that only *widen* the domain and are standard for symbolic
//! derivatives: `a·0 → 0` and `a − a → 0` (also when `a` is undefined somewhere). There is no
//! `a/a → 1`, no `sign(a)² → 1`, no `√(a²) → a`, and powers combine only for non-negative integer
//! exponents (`a²·a⁻¹ → a` would hide that the left side is undefined at 0). Constants fold in
//! exact rational arithmetic ([`Rational`]), so `0.3·0.3` is exactly `0.09`.
//!
//! Limits: equality saturation is bounded by [`Limits`] (iterations, e-nodes, wall time). A limit
//! that is hit costs only compactness: extraction always returns a term of the input's e-class,
//! which the rules prove equal to the input.

use std::fmt;
use std::str::FromStr;
use std::time::{Duration, Instant};

use egg::{
    define_language, rewrite, Analysis, CostFunction, DidMerge, EGraph, Extractor, Id, Language,
    RecExpr, Rewrite, Runner, StopReason, Subst, Symbol, Var,
};
use vocesc_core::expr::{BinOp, Expr, Func};

use crate::rational::Rational;

/// A numeric leaf: an exact rational, or (when no exact decimal fits) an opaque `f64`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Const {
    /// Exact value.
    Rat(Rational),
    /// An `f64` by its bits; never folded.
    Float(u64),
}

impl Const {
    /// The constant for a model-file number (read as the decimal it prints as).
    pub fn from_f64(v: f64) -> Const {
        match Rational::from_f64_decimal(v) {
            Some(r) => Const::Rat(r),
            None => Const::Float(v.to_bits()),
        }
    }

    fn rat(self) -> Option<Rational> {
        match self {
            Const::Rat(r) => Some(r),
            Const::Float(_) => None,
        }
    }

    /// The constant as a model expression: a number, or `p/q` when the fraction has no
    /// terminating decimal.
    pub fn to_expr(self) -> Expr {
        match self {
            Const::Float(bits) => Expr::Num(f64::from_bits(bits)),
            Const::Rat(r) if r.denom() == 1 || r.is_terminating_decimal() => Expr::Num(r.to_f64()),
            Const::Rat(r) => Expr::Bin(
                BinOp::Div,
                Box::new(Expr::Num(r.numer() as f64)),
                Box::new(Expr::Num(r.denom() as f64)),
            ),
        }
    }
}

impl fmt::Display for Const {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Const::Rat(r) => write!(f, "{r}"),
            Const::Float(bits) => write!(f, "{:?}", f64::from_bits(*bits)),
        }
    }
}

impl FromStr for Const {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        // Only digits, so that symbols such as `inf` or `nan` stay symbols.
        if !s.starts_with(|c: char| c.is_ascii_digit() || c == '-' || c == '.') {
            return Err(format!("not a number: {s}"));
        }
        let v: f64 = s.parse().map_err(|_| format!("not a number: {s}"))?;
        Ok(Const::from_f64(v))
    }
}

define_language! {
    /// Model expressions as an e-graph language.
    pub enum Math {
        "+" = Add([Id; 2]),
        "-" = Sub([Id; 2]),
        "*" = Mul([Id; 2]),
        "/" = Div([Id; 2]),
        "^" = Pow([Id; 2]),
        "neg" = Neg(Id),
        "sin" = Sin(Id),
        "cos" = Cos(Id),
        "tan" = Tan(Id),
        "exp" = Exp(Id),
        "ln" = Ln(Id),
        "sqrt" = Sqrt(Id),
        "abs" = Abs(Id),
        "sign" = Sign(Id),
        "tanh" = Tanh(Id),
        "cosh" = Cosh(Id),
        "sinh" = Sinh(Id),
        "atan" = Atan(Id),
        "asin" = Asin(Id),
        "sat" = Sat(Id),
        "besselj0" = BesselJ0(Id),
        "besselj1" = BesselJ1(Id),
        Num(Const),
        Symbol(Symbol),
    }
}

fn call_node(f: Func, a: Id) -> Math {
    match f {
        Func::Sin => Math::Sin(a),
        Func::Cos => Math::Cos(a),
        Func::Tan => Math::Tan(a),
        Func::Exp => Math::Exp(a),
        Func::Ln => Math::Ln(a),
        Func::Sqrt => Math::Sqrt(a),
        Func::Abs => Math::Abs(a),
        Func::Sign => Math::Sign(a),
        Func::Tanh => Math::Tanh(a),
        Func::Cosh => Math::Cosh(a),
        Func::Sinh => Math::Sinh(a),
        Func::Atan => Math::Atan(a),
        Func::Asin => Math::Asin(a),
        Func::Sat => Math::Sat(a),
        Func::BesselJ0 => Math::BesselJ0(a),
        Func::BesselJ1 => Math::BesselJ1(a),
    }
}

fn node_call(n: &Math) -> Option<(Func, Id)> {
    Some(match *n {
        Math::Sin(a) => (Func::Sin, a),
        Math::Cos(a) => (Func::Cos, a),
        Math::Tan(a) => (Func::Tan, a),
        Math::Exp(a) => (Func::Exp, a),
        Math::Ln(a) => (Func::Ln, a),
        Math::Sqrt(a) => (Func::Sqrt, a),
        Math::Abs(a) => (Func::Abs, a),
        Math::Sign(a) => (Func::Sign, a),
        Math::Tanh(a) => (Func::Tanh, a),
        Math::Cosh(a) => (Func::Cosh, a),
        Math::Sinh(a) => (Func::Sinh, a),
        Math::Atan(a) => (Func::Atan, a),
        Math::Asin(a) => (Func::Asin, a),
        Math::Sat(a) => (Func::Sat, a),
        Math::BesselJ0(a) => (Func::BesselJ0, a),
        Math::BesselJ1(a) => (Func::BesselJ1, a),
        _ => return None,
    })
}

/// Append `e` to `rec` and return its id. Recursion depth is the depth of `e`.
fn push_expr(rec: &mut RecExpr<Math>, e: &Expr) -> Id {
    let node = match e {
        Expr::Num(v) => Math::Num(Const::from_f64(*v)),
        Expr::Sym(s) => Math::Symbol(Symbol::from(s.as_str())),
        Expr::Neg(a) => Math::Neg(push_expr(rec, a)),
        Expr::Call(f, a) => {
            let a = push_expr(rec, a);
            call_node(*f, a)
        }
        Expr::Bin(op, a, b) => {
            let ids = [push_expr(rec, a), push_expr(rec, b)];
            match op {
                BinOp::Add => Math::Add(ids),
                BinOp::Sub => Math::Sub(ids),
                BinOp::Mul => Math::Mul(ids),
                BinOp::Div => Math::Div(ids),
                BinOp::Pow => Math::Pow(ids),
            }
        }
    };
    rec.add(node)
}

/// `e` as a `RecExpr`.
pub fn to_rec(e: &Expr) -> RecExpr<Math> {
    let mut rec = RecExpr::default();
    push_expr(&mut rec, e);
    rec
}

/// A `RecExpr` back as an expression (iterative: children precede parents in a `RecExpr`).
pub fn from_rec(rec: &RecExpr<Math>) -> Expr {
    let nodes = rec.as_ref();
    let mut built: Vec<Expr> = Vec::with_capacity(nodes.len());
    for node in nodes {
        let get = |id: Id| built[usize::from(id)].clone();
        let bin = |op, [a, b]: [Id; 2]| Expr::Bin(op, Box::new(get(a)), Box::new(get(b)));
        let e = match node {
            Math::Num(c) => c.to_expr(),
            Math::Symbol(s) => Expr::Sym(s.as_str().to_string()),
            Math::Neg(a) => Expr::Neg(Box::new(get(*a))),
            Math::Add(ids) => bin(BinOp::Add, *ids),
            Math::Sub(ids) => bin(BinOp::Sub, *ids),
            Math::Mul(ids) => bin(BinOp::Mul, *ids),
            Math::Div(ids) => bin(BinOp::Div, *ids),
            Math::Pow(ids) => bin(BinOp::Pow, *ids),
            other => match node_call(other) {
                Some((f, a)) => Expr::Call(f, Box::new(get(a))),
                None => Expr::Num(f64::NAN),
            },
        };
        built.push(e);
    }
    built.pop().unwrap_or(Expr::Num(0.0))
}

/// Exact constant folding.
#[derive(Default)]
pub struct Fold;

impl Analysis<Math> for Fold {
    type Data = Option<Const>;

    fn make(egraph: &mut EGraph<Math, Self>, enode: &Math, _id: Id) -> Self::Data {
        let r = |id: &Id| egraph[*id].data.and_then(Const::rat);
        let folded = match enode {
            Math::Num(c) => return Some(*c),
            Math::Add([a, b]) => r(a)?.checked_add(r(b)?),
            Math::Sub([a, b]) => r(a)?.checked_sub(r(b)?),
            Math::Mul([a, b]) => r(a)?.checked_mul(r(b)?),
            Math::Div([a, b]) => r(a)?.checked_div(r(b)?),
            Math::Neg(a) => r(a)?.checked_neg(),
            Math::Pow([a, b]) => {
                let e = r(b)?.as_integer().filter(|e| e.abs() <= 64)?;
                r(a)?.pow(e as i64)
            }
            _ => None,
        };
        folded.map(Const::Rat)
    }

    fn merge(&mut self, to: &mut Self::Data, from: Self::Data) -> DidMerge {
        match (*to, from) {
            (None, Some(f)) => {
                *to = Some(f);
                DidMerge(true, false)
            }
            (Some(_), None) => DidMerge(false, true),
            // Two different constants in one class would mean an unsound rule; keep the first.
            _ => DidMerge(false, false),
        }
    }

    fn modify(egraph: &mut EGraph<Math, Self>, id: Id) {
        if let Some(c) = egraph[id].data {
            let leaf = egraph.add(Math::Num(c));
            egraph.union(id, leaf);
            let root = egraph.find(id);
            egraph[root].nodes.retain(|n| n.is_leaf());
        }
    }
}

type G = EGraph<Math, Fold>;

fn is_small_nonneg_int(var: &str) -> impl Fn(&mut G, Id, &Subst) -> bool {
    let var: Var = var
        .parse()
        .expect("pattern variables in this file are well formed");
    move |egraph, _, subst| {
        egraph[subst[var]]
            .data
            .and_then(Const::rat)
            .and_then(Rational::as_integer)
            .is_some_and(|n| (0..=64).contains(&n))
    }
}

/// The rewrite rules (see the module documentation for why each is sound).
pub fn rules() -> Vec<Rewrite<Math, Fold>> {
    let mut rules = vec![
        rewrite!("comm-add"; "(+ ?a ?b)" => "(+ ?b ?a)"),
        rewrite!("comm-mul"; "(* ?a ?b)" => "(* ?b ?a)"),
        rewrite!("assoc-add"; "(+ ?a (+ ?b ?c))" => "(+ (+ ?a ?b) ?c)"),
        rewrite!("assoc-mul"; "(* ?a (* ?b ?c))" => "(* (* ?a ?b) ?c)"),
        rewrite!("add-0"; "(+ ?a 0)" => "?a"),
        rewrite!("mul-0"; "(* ?a 0)" => "0"),
        rewrite!("mul-1"; "(* ?a 1)" => "?a"),
        rewrite!("div-1"; "(/ ?a 1)" => "?a"),
        rewrite!("pow-1"; "(^ ?a 1)" => "?a"),
        rewrite!("pow-0"; "(^ ?a 0)" => "1"),
        rewrite!("neg-neg"; "(neg (neg ?a))" => "?a"),
        rewrite!("sub-self"; "(- ?a ?a)" => "0"),
        rewrite!("add-neg-self"; "(+ ?a (neg ?a))" => "0"),
        rewrite!("square"; "(* ?a ?a)" => "(^ ?a 2)"),
        rewrite!("double"; "(+ ?a ?a)" => "(* 2 ?a)"),
        rewrite!("pow-succ"; "(* ?a (^ ?a ?n))" => "(^ ?a (+ ?n 1))" if is_small_nonneg_int("?n")),
        rewrite!("pow-add"; "(* (^ ?a ?m) (^ ?a ?n))" => "(^ ?a (+ ?m ?n))"
            if is_small_nonneg_int("?m") if is_small_nonneg_int("?n")),
        rewrite!("distribute"; "(* ?a (+ ?b ?c))" => "(+ (* ?a ?b) (* ?a ?c))"),
        rewrite!("factor"; "(+ (* ?a ?b) (* ?a ?c))" => "(* ?a (+ ?b ?c))"),
        rewrite!("mul-div"; "(* ?a (/ ?b ?c))" => "(/ (* ?a ?b) ?c)"),
        rewrite!("div-mul"; "(/ (* ?a ?b) ?c)" => "(* ?a (/ ?b ?c))"),
        rewrite!("div-div"; "(/ (/ ?a ?b) ?c)" => "(/ ?a (* ?b ?c))"),
        rewrite!("abs-sign"; "(* (abs ?a) (sign ?a))" => "?a"),
        rewrite!("sign-self"; "(* (sign ?a) ?a)" => "(abs ?a)"),
        rewrite!("abs-square"; "(^ (abs ?a) 2)" => "(^ ?a 2)"),
        rewrite!("abs-neg"; "(abs (neg ?a))" => "(abs ?a)"),
        rewrite!("sign-neg"; "(sign (neg ?a))" => "(neg (sign ?a))"),
        rewrite!("sin-neg"; "(sin (neg ?a))" => "(neg (sin ?a))"),
        rewrite!("tan-neg"; "(tan (neg ?a))" => "(neg (tan ?a))"),
        rewrite!("sinh-neg"; "(sinh (neg ?a))" => "(neg (sinh ?a))"),
        rewrite!("tanh-neg"; "(tanh (neg ?a))" => "(neg (tanh ?a))"),
        rewrite!("atan-neg"; "(atan (neg ?a))" => "(neg (atan ?a))"),
        rewrite!("cos-neg"; "(cos (neg ?a))" => "(cos ?a)"),
        rewrite!("cosh-neg"; "(cosh (neg ?a))" => "(cosh ?a)"),
    ];
    rules.extend(rewrite!("sub-def"; "(- ?a ?b)" <=> "(+ ?a (neg ?b))"));
    rules.extend(rewrite!("neg-def"; "(neg ?a)" <=> "(* -1 ?a)"));
    rules.extend(rewrite!("mul-neg"; "(* (neg ?a) ?b)" <=> "(neg (* ?a ?b))"));
    rules.extend(rewrite!("div-neg"; "(/ (neg ?a) ?b)" <=> "(neg (/ ?a ?b))"));
    rules
}

/// Extraction cost: tree size, with a fraction constant `p/q` counted as the three nodes it
/// prints as, so short readable terms win.
pub struct Readable;

impl CostFunction<Math> for Readable {
    type Cost = usize;
    fn cost<C>(&mut self, enode: &Math, mut costs: C) -> usize
    where
        C: FnMut(Id) -> usize,
    {
        let own = match enode {
            Math::Num(Const::Rat(r)) if r.denom() != 1 && !r.is_terminating_decimal() => 3,
            // `-1*a` reads worse than `-a`, and `a*(-b)` worse than `a - b` forms.
            Math::Num(Const::Rat(r)) if r.numer() < 0 => 2,
            Math::Neg(_) => 2,
            _ => 1,
        };
        enode.fold(own, |sum, id| sum.saturating_add(costs(id)))
    }
}

/// Bounds of one equality-saturation run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Most iterations.
    pub iterations: usize,
    /// Most e-nodes.
    pub nodes: usize,
    /// Most wall time.
    pub time: Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            iterations: 12,
            nodes: 3_000,
            // A safety net only: the node and iteration limits end the runs first, which keeps
            // the output the same from run to run and machine to machine.
            time: Duration::from_millis(100),
        }
    }
}

impl Limits {
    /// With another iteration limit.
    pub fn with_iterations(mut self, n: usize) -> Self {
        self.iterations = n;
        self
    }
    /// With another e-node limit.
    pub fn with_nodes(mut self, n: usize) -> Self {
        self.nodes = n;
        self
    }
    /// With another time limit.
    pub fn with_time(mut self, t: Duration) -> Self {
        self.time = t;
        self
    }
}

/// How one run ended.
#[derive(Clone, Debug, PartialEq)]
pub struct RunInfo {
    /// Why saturation stopped ("saturated", "iteration limit", …).
    pub stop: String,
    /// Iterations done.
    pub iterations: usize,
    /// E-nodes at the end.
    pub nodes: usize,
    /// Wall time of saturation and extraction (s).
    pub seconds: f64,
}

fn describe(stop: &Option<StopReason>) -> String {
    match stop {
        Some(StopReason::Saturated) => "saturated".into(),
        Some(StopReason::IterationLimit(n)) => format!("iteration limit ({n})"),
        Some(StopReason::NodeLimit(n)) => format!("node limit ({n})"),
        Some(StopReason::TimeLimit(t)) => format!("time limit ({:.0} ms)", t * 1e3),
        Some(StopReason::Other(s)) => s.clone(),
        None => "not run".into(),
    }
}

/// Simplify several expressions in one e-graph (they share subterms). Each result is the
/// cheapest term of its e-class, or the input itself when that is no larger.
pub fn simplify_all(exprs: &[Expr], limits: &Limits) -> (Vec<Expr>, RunInfo) {
    let groups: Vec<Vec<Expr>> = exprs.iter().map(|e| vec![e.clone()]).collect();
    simplify_with_alternatives(&groups, limits)
}

/// Like [`simplify_all`], where each entry is a list of expressions already known to be equal
/// (the first is the input; the others, such as a factored normal form, are seeded into its
/// e-class). The caller vouches for the equalities.
pub fn simplify_with_alternatives(groups: &[Vec<Expr>], limits: &Limits) -> (Vec<Expr>, RunInfo) {
    let start = Instant::now();
    let mut runner: Runner<Math, Fold> = Runner::default()
        .with_iter_limit(limits.iterations)
        .with_node_limit(limits.nodes)
        .with_time_limit(limits.time);
    let mut firsts = Vec::with_capacity(groups.len());
    for group in groups {
        firsts.push(runner.roots.len());
        for e in group {
            runner = runner.with_expr(&to_rec(e));
        }
    }
    for (g, &first) in groups.iter().zip(&firsts) {
        for k in 1..g.len() {
            let (a, b) = (runner.roots[first], runner.roots[first + k]);
            runner.egraph.union(a, b);
        }
    }
    runner.egraph.rebuild();
    let runner = runner.run(&rules());
    let extractor = Extractor::new(&runner.egraph, Readable);
    let out = groups
        .iter()
        .zip(&firsts)
        .map(|(group, &first)| {
            let (_, best) = extractor.find_best(runner.roots[first]);
            let best = from_rec(&best);
            let input = &group[0];
            if best.node_count() < input.node_count() {
                best
            } else {
                input.clone()
            }
        })
        .collect();
    let info = RunInfo {
        stop: describe(&runner.stop_reason),
        iterations: runner.iterations.len(),
        nodes: runner.egraph.total_number_of_nodes(),
        seconds: start.elapsed().as_secs_f64(),
    };
    (out, info)
}

#[cfg(test)]
mod tests {
    use super::*;
    use vocesc_core::expr::parse;

    fn simp(src: &str) -> String {
        let e = parse(src).unwrap().expr;
        let (out, _) = simplify_all(&[e], &Limits::default().with_time(Duration::from_secs(1)));
        out[0].to_string()
    }

    #[test]
    fn folds_and_cancels() {
        assert_eq!(simp("0.3*0.3"), "0.09");
        assert_eq!(simp("x*1 + 0"), "x");
        assert_eq!(simp("x - x"), "0");
        let six = simp("2*x*3");
        assert!(six == "6*x" || six == "x*6", "{six}");
        assert_eq!(simp("1/3 + 1/3"), "2/3");
        assert_eq!(simp("sign(x)*abs(x)"), "x");
        assert_eq!(simp("x*x*x"), "x^3");
    }

    #[test]
    fn refuses_unsound_rewrites() {
        assert_eq!(simp("x/x"), "x/x");
        assert_eq!(simp("sign(x)*sign(x)"), "sign(x)^2");
        assert_eq!(simp("sqrt(x^2)"), "sqrt(x^2)");
    }

    #[test]
    fn results_reparse_and_keep_their_value() {
        for src in [
            "-(alpha/m)*x - (beta/m)*x_dot + 3*0.3*(x - 1)^2",
            "0 - k*(2*(x - x_desired))*x_dot",
            "sin(-theta)*(1/3) - cos(-theta)",
        ] {
            let e = parse(src).unwrap().expr;
            let s = simp(src);
            let back = parse(&s).unwrap().expr;
            let env = |n: &str| match n {
                "x" => Some(0.4),
                "x_dot" => Some(-2.0),
                "theta" => Some(1.1),
                _ => Some(1.7),
            };
            let (a, b) = (e.eval(&env).unwrap(), back.eval(&env).unwrap());
            assert!((a - b).abs() < 1e-12 * a.abs().max(1.0), "{src} -> {s}");
        }
    }
}
