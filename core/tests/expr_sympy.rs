//! Property tests of the expression engine against SymPy (issue 10, item 6).
//!
//! proptest draws expressions over x and y (every function of [`Func::ALL`], the five operators,
//! small dyadic constants, `pi`) and points in [−2, 2]², and checks for each
//!
//! (a) the printer and parser: `parse(e.to_string())` evaluates bit for bit like `e`;
//! (b) the tape: [`Tape`] on e and ∂e/∂x agrees with [`Expr::eval`] (to 1e-12 relative: the tape
//!     fuses multiply-adds);
//! (c) the value and the derivative: `e` and `e.diff("x")` against SymPy's exact value and
//!     `sympy.diff`, evaluated at the same doubles to 30 digits, within 1e-9·max(1, |value|).
//!
//! SymPy is not asked for what core computed: the test writes the tree out in SymPy's own syntax
//! (fully parenthesised, `ln` as `log`, `sat` as Max/Min, `besselj0` as `besselj(0, ·)`) and
//! SymPy differentiates it itself. It runs as one persistent process (`sympy_oracle.py`, JSON
//! lines) under `$VOCESC_PYTHON`, by default the workspace's `.venv/bin/python`; a missing
//! python or SymPy fails the test with the command that installs it. Points where either side is
//! not real and finite (ln of a negative, a pole) are left out of (c), and the test requires
//! that most points are compared. On failure proptest shrinks to a minimal expression and point.
//! The seed is fixed, so every run draws the same cases.

use std::cell::{Cell, RefCell};
use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use serde_json::{json, Value};
use vocesc_core::expr::{parse, BinOp, Expr, Func, Tape};

const INSTALL: &str = "create the venv with `bash scripts/python-env` at the workspace root \
                       (or set VOCESC_PYTHON to a python that has sympy)";

/// The SymPy process: requests on stdin, one JSON answer a line on stdout.
struct Sympy {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
}

impl Sympy {
    fn start() -> Sympy {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        let python = std::env::var_os("VOCESC_PYTHON")
            .map(PathBuf::from)
            .unwrap_or_else(|| root.join(".venv/bin/python"));
        let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/sympy_oracle.py");
        let mut child = Command::new(&python)
            .arg(&script)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot run {}: {e}; {INSTALL}", python.display()));
        let stdin = child.stdin.take().unwrap();
        let stdout = BufReader::new(child.stdout.take().unwrap());
        let mut s = Sympy {
            child,
            stdin,
            stdout,
        };
        let hello = s.read();
        if let Some(err) = hello.get("error") {
            panic!("{}: {err}; {INSTALL}", python.display());
        }
        assert!(hello.get("sympy").is_some(), "unexpected greeting {hello}");
        s
    }

    fn read(&mut self) -> Value {
        let mut line = String::new();
        let n = self.stdout.read_line(&mut line).unwrap();
        assert!(n > 0, "the SymPy process ended; {INSTALL}");
        serde_json::from_str(&line).unwrap()
    }

    /// (value, ∂/∂x) at each point, `None` where SymPy's is not real and finite.
    fn eval(&mut self, text: &str, points: &[(f64, f64)]) -> Result<Vec<Option<[f64; 2]>>, String> {
        let pts: Vec<[f64; 2]> = points.iter().map(|&(x, y)| [x, y]).collect();
        let req = json!({ "expr": text, "points": pts });
        writeln!(self.stdin, "{req}").unwrap();
        self.stdin.flush().unwrap();
        let reply = self.read();
        if let Some(err) = reply.get("error") {
            return Err(format!("SymPy failed on {text}: {err}"));
        }
        Ok(reply["values"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| {
                v.as_array()
                    .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
            })
            .collect())
    }
}

impl Drop for Sympy {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `e` in SymPy's syntax, every operation parenthesised.
fn sympy_text(e: &Expr) -> String {
    match e {
        Expr::Num(v) => format!("Rational('{v}')"),
        Expr::Sym(s) => s.clone(),
        Expr::Neg(a) => format!("(-{})", sympy_text(a)),
        Expr::Bin(op, a, b) => {
            let op = match op {
                BinOp::Add => "+",
                BinOp::Sub => "-",
                BinOp::Mul => "*",
                BinOp::Div => "/",
                BinOp::Pow => "**",
            };
            format!("({} {op} {})", sympy_text(a), sympy_text(b))
        }
        Expr::Call(f, a) => {
            let a = sympy_text(a);
            match f {
                Func::Ln => format!("log({a})"),
                Func::Abs => format!("Abs({a})"),
                Func::Sat => format!("Max(-1, Min(1, {a}))"),
                Func::BesselJ0 => format!("besselj(0, {a})"),
                Func::BesselJ1 => format!("besselj(1, {a})"),
                f => format!("{}({a})", f.name()),
            }
        }
    }
}

fn leaf() -> impl Strategy<Value = Expr> {
    prop_oneof![
        4 => prop_oneof![Just(Expr::sym("x")), Just(Expr::sym("y"))],
        1 => Just(Expr::sym("pi")),
        // Dyadic constants in [−2, 2], negative ones included (printed like a unary minus).
        3 => (-8i32..=8).prop_map(|k| Expr::Num(f64::from(k) / 4.0)),
    ]
}

fn expr() -> impl Strategy<Value = Expr> {
    leaf().prop_recursive(4, 24, 2, |inner| {
        let op = prop_oneof![
            Just(BinOp::Add),
            Just(BinOp::Sub),
            Just(BinOp::Mul),
            Just(BinOp::Div)
        ];
        prop_oneof![
            1 => inner.clone().prop_map(|a| Expr::Neg(Box::new(a))),
            4 => (op, inner.clone(), inner.clone())
                .prop_map(|(op, a, b)| Expr::Bin(op, Box::new(a), Box::new(b))),
            // Integer powers (powi in core), and a general power now and then.
            2 => (inner.clone(), -2i32..=4).prop_map(|(a, k)| {
                Expr::Bin(BinOp::Pow, Box::new(a), Box::new(Expr::Num(f64::from(k))))
            }),
            1 => (inner.clone(), inner.clone())
                .prop_map(|(a, b)| Expr::Bin(BinOp::Pow, Box::new(a), Box::new(b))),
            3 => (proptest::sample::select(Func::ALL.to_vec()), inner)
                .prop_map(|(f, a)| Expr::Call(f, Box::new(a))),
        ]
    })
}

fn eval_at(e: &Expr, (x, y): (f64, f64)) -> f64 {
    e.eval(&|s| match s {
        "x" => Some(x),
        "y" => Some(y),
        _ => None,
    })
    .unwrap()
}

fn same_bits(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    same_bits(a, b) || (a - b).abs() <= rel * a.abs().max(b.abs()).max(1.0)
}

fn usable(v: f64) -> bool {
    v.is_finite() && v.abs() < 1e8
}

#[test]
fn expressions_agree_with_sympy() {
    let sympy = RefCell::new(Sympy::start());
    let (points_total, points_compared) = (Cell::new(0usize), Cell::new(0usize));
    let config = Config {
        cases: 300,
        failure_persistence: None,
        ..Config::default()
    };
    let mut runner =
        TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha));
    let points = proptest::collection::vec((-2.0..2.0f64, -2.0..2.0f64), 4);
    let result = runner.run(&(expr(), points), |(e, pts)| {
        let printed = e.to_string();
        let reparsed = parse(&printed)
            .map_err(|err| TestCaseError::fail(format!("{printed:?} does not parse: {err}")))?
            .expr;
        let d = e.diff("x");
        let mut tape = Tape::compile(&[e.clone(), d.clone()], &["x", "y"], &|_| None)
            .map_err(|err| TestCaseError::fail(format!("tape: {err:?}")))?;
        let text = sympy_text(&e);
        let want = sympy
            .borrow_mut()
            .eval(&text, &pts)
            .map_err(TestCaseError::fail)?;
        for (&p, want) in pts.iter().zip(&want) {
            let (v, dv) = (eval_at(&e, p), eval_at(&d, p));
            // (a) printer and parser.
            let r = eval_at(&reparsed, p);
            prop_assert!(
                same_bits(v, r),
                "{e:?} printed {printed:?} at {p:?}: {v} vs {r}"
            );
            // (b) tape against the tree walk.
            let mut out = [0.0; 2];
            tape.eval(&[p.0, p.1], &mut out);
            prop_assert!(
                close(v, out[0], 1e-12),
                "tape of {printed} at {p:?}: {} vs {v}",
                out[0]
            );
            prop_assert!(
                close(dv, out[1], 1e-12),
                "tape of d/dx {printed} at {p:?}: {} vs {dv}",
                out[1]
            );
            // (c) SymPy.
            points_total.set(points_total.get() + 1);
            let Some([sv, sd]) = *want else { continue };
            if !(usable(v) && usable(dv) && usable(sv) && usable(sd)) {
                continue;
            }
            points_compared.set(points_compared.get() + 1);
            prop_assert!(
                close(v, sv, 1e-9),
                "{printed} at {p:?}: core {v}, SymPy {sv} ({text})"
            );
            prop_assert!(
                close(dv, sd, 1e-9),
                "d/dx {printed} at {p:?}: core {dv} (from {d}), SymPy {sd} ({text})"
            );
        }
        Ok(())
    });
    if let Err(err) = result {
        panic!("{err}");
    }
    let (total, compared) = (points_total.get(), points_compared.get());
    eprintln!("{compared} of {total} points compared with SymPy");
    assert!(
        compared * 2 >= total,
        "only {compared} of {total} points were real and finite on both sides"
    );
}
