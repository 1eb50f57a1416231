//! Benchmark: one evaluation of a plant's f and J, four ways, on mass_spring and on the
//! flapper: core's tape ([`Plant::f_and_j`], native code on x86-64), the same expressions'
//! tape interpreted (`Tape::eval_interpreted`, the loop the native code replaced), a closure
//! tree built here (issue 31's alternative: each node a boxed closure calling its children), and
//! for mass_spring a hand-written Rust function. Prints ns per evaluation (best of several
//! passes, the ways taking turns within each) and the ratios to the hand-written one. Run with `cargo bench --bench tape`.

use std::time::Instant;

use vocesc_core::expr::{BinOp, Expr, Func, Tape};
use vocesc_core::{Model, Plant};

const EVALS: usize = 2_000_000;
const PASSES: usize = 7;

type Node = Box<dyn Fn(&[f64]) -> f64>;

/// A hand-written f and J: x = (q, q̇) in, (f…, J) out.
type Hand = fn(&[f64], &mut [f64]);

/// The closure tree of `e`: inputs by position, parameters folded to numbers.
fn closure(e: &Expr, inputs: &[String], model: &Model) -> Node {
    match e {
        Expr::Num(v) => {
            let v = *v;
            Box::new(move |_| v)
        }
        Expr::Sym(s) => match inputs.iter().position(|i| i == s) {
            Some(i) => Box::new(move |x| x[i]),
            None => {
                let v = model
                    .parameter(s)
                    .or((s == "pi").then_some(std::f64::consts::PI))
                    .unwrap_or_else(|| panic!("unknown name {s}"));
                Box::new(move |_| v)
            }
        },
        Expr::Neg(a) => {
            let a = closure(a, inputs, model);
            Box::new(move |x| -a(x))
        }
        Expr::Bin(op, a, b) => {
            let (a, b) = (closure(a, inputs, model), closure(b, inputs, model));
            match op {
                BinOp::Add => Box::new(move |x| a(x) + b(x)),
                BinOp::Sub => Box::new(move |x| a(x) - b(x)),
                BinOp::Mul => Box::new(move |x| a(x) * b(x)),
                BinOp::Div => Box::new(move |x| a(x) / b(x)),
                BinOp::Pow => Box::new(move |x| a(x).powf(b(x))),
            }
        }
        Expr::Call(f, a) => {
            let a = closure(a, inputs, model);
            let f = *f;
            match f {
                Func::Sin => Box::new(move |x| a(x).sin()),
                Func::Cos => Box::new(move |x| a(x).cos()),
                Func::Abs => Box::new(move |x| a(x).abs()),
                _ => Box::new(move |x| f.apply(a(x))),
            }
        }
    }
}

/// Time per evaluation of `eval` over one pass of [`EVALS`] evaluations at inputs that move a
/// little each time (so nothing is hoisted), and the sum of its outputs.
fn time(x0: &[f64], mut eval: impl FnMut(&[f64], &mut [f64]), outputs: usize) -> (f64, f64) {
    let mut x = x0.to_vec();
    let mut out = vec![0.0; outputs];
    let mut sum = 0.0;
    let start = Instant::now();
    for _ in 0..EVALS {
        eval(std::hint::black_box(&x), &mut out);
        sum += out.iter().sum::<f64>();
        x[0] += 1e-9;
    }
    (start.elapsed().as_secs_f64() / EVALS as f64 * 1e9, sum)
}

/// Keep the faster of `best` and a new (time, sum).
fn keep(best: &mut (f64, f64), new: (f64, f64)) {
    if new.0 < best.0 {
        *best = new;
    }
}

fn hand_mass_spring(x: &[f64], out: &mut [f64]) {
    out[0] = -20.0 * x[0] - 2.0 * x[1];
    out[1] = (x[0] - 1.0) * (x[0] - 1.0);
}

fn run(name: &str, hand: Option<Hand>) {
    let path = format!("{}/../models/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let model = Model::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let mut plant = Plant::new(&model).expect("the shipped model compiles");
    let n = model.n();
    let inputs: Vec<String> = (0..n)
        .map(|i| model.coordinates[i].clone())
        .chain((0..n).map(|i| model.velocity(i)))
        .collect();
    let trees: Vec<Node> = model
        .f
        .iter()
        .chain(std::iter::once(&model.j))
        .map(|e| closure(e, &inputs, &model))
        .collect();
    let exprs: Vec<Expr> = model
        .f
        .iter()
        .chain(std::iter::once(&model.j))
        .cloned()
        .collect();
    let names: Vec<&str> = inputs.iter().map(String::as_str).collect();
    let mut interpreted =
        Tape::compile(&exprs, &names, &|s| model.parameter(s)).unwrap_or_else(|e| panic!("{e}"));
    let x0: Vec<f64> = (0..2 * n).map(|i| 0.3 + 0.1 * i as f64).collect();
    // The ways take turns within each pass, so a host that slows down for a while slows all of
    // them alike; the best pass of each counts.
    let none = (f64::INFINITY, 0.0);
    let (mut tape, mut interp, mut tree, mut by_hand) = (none, none, none, none);
    for _ in 0..PASSES {
        keep(&mut tape, time(&x0, |x, out| plant.f_and_j(x, out), n + 1));
        keep(
            &mut interp,
            time(&x0, |x, out| interpreted.eval_interpreted(x, out), n + 1),
        );
        keep(
            &mut tree,
            time(
                &x0,
                |x, out| {
                    for (o, t) in out.iter_mut().zip(&trees) {
                        *o = t(x);
                    }
                },
                n + 1,
            ),
        );
        if let Some(h) = hand {
            keep(&mut by_hand, time(&x0, h, n + 1));
        }
    }
    let ((t_tape, s_tape), (t_interp, s_interp), (t_tree, s_tree)) = (tape, interp, tree);
    println!(
        "{name}: f and J, {} outputs (best of {PASSES} × {EVALS})",
        n + 1
    );
    println!("  tape         : {t_tape:6.2} ns/eval");
    println!("  interpreted  : {t_interp:6.2} ns/eval  (the tape without native code)");
    println!("  closure tree : {t_tree:6.2} ns/eval");
    if hand.is_some() {
        let (t_hand, s_hand) = by_hand;
        println!("  hand-written : {t_hand:6.2} ns/eval");
        println!(
            "  ratios to hand-written: tape {:.2}, interpreted {:.2}, closure tree {:.2} (issue 31's target: tape <= 1.3)",
            t_tape / t_hand,
            t_interp / t_hand,
            t_tree / t_hand
        );
        let rel = |a: f64| ((a - s_hand) / s_hand).abs();
        println!(
            "  sums agree: tape {:.1e}, interpreted {:.1e}, tree {:.1e} relative",
            rel(s_tape),
            rel(s_interp),
            rel(s_tree)
        );
    } else {
        println!(
            "  ratios to the tape: interpreted {:.2}, closure tree {:.2}",
            t_interp / t_tape,
            t_tree / t_tape
        );
        let rel = |a: f64| ((a - s_tape) / s_tape).abs();
        println!(
            "  sums agree: interpreted {:.1e}, tree {:.1e} relative",
            rel(s_interp),
            rel(s_tree)
        );
    }
}

fn main() {
    run("mass_spring", Some(hand_mass_spring));
    run("flapper", None);
}
