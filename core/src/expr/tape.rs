//! Compilation of expressions to a flat register tape for fast evaluation.
//!
//! Register file layout: `[inputs | constants | temporaries]`. Instruction
//! `k` writes temporary `k` and reads only inputs, constants and earlier
//! temporaries, so one forward pass evaluates everything.

use std::collections::HashMap;

use crate::expr::ast::{pow, small_int, BinOp, Expr, Func};

/// A symbol that is neither an input nor a known constant.
#[derive(Clone, Debug, PartialEq)]
pub struct UnknownSymbol(pub String);

impl std::fmt::Display for UnknownSymbol {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "unknown name `{}`", self.0)
    }
}

impl std::error::Error for UnknownSymbol {}

/// One instruction, generic over how registers are named: compile time uses
/// [`Slot`], the finished tape plain `u32` register indices.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(super) enum Inst<R> {
    Add(R, R),
    Sub(R, R),
    Mul(R, R),
    Div(R, R),
    Neg(R),
    /// Integer power by repeated multiplication.
    Powi(R, i32),
    /// General power (same semantics as `Expr::eval`).
    Powf(R, R),
    Call(Func, R),
    /// `a*b + c`, two roundings (no FMA), so bit-equal to the unfused pair.
    MulAdd(R, R, R),
    /// `a*b - c`.
    MulSub(R, R, R),
    /// `c - a*b`.
    SubMul(R, R, R),
}

impl<R: Copy> Inst<R> {
    fn operands(self) -> [Option<R>; 3] {
        match self {
            Inst::Add(a, b) | Inst::Sub(a, b) | Inst::Mul(a, b) | Inst::Div(a, b) => {
                [Some(a), Some(b), None]
            }
            Inst::Powf(a, b) => [Some(a), Some(b), None],
            Inst::Neg(a) | Inst::Powi(a, _) | Inst::Call(_, a) => [Some(a), None, None],
            Inst::MulAdd(a, b, c) | Inst::MulSub(a, b, c) | Inst::SubMul(a, b, c) => {
                [Some(a), Some(b), Some(c)]
            }
        }
    }

    fn map<S>(self, f: impl Fn(R) -> S) -> Inst<S> {
        match self {
            Inst::Add(a, b) => Inst::Add(f(a), f(b)),
            Inst::Sub(a, b) => Inst::Sub(f(a), f(b)),
            Inst::Mul(a, b) => Inst::Mul(f(a), f(b)),
            Inst::Div(a, b) => Inst::Div(f(a), f(b)),
            Inst::Neg(a) => Inst::Neg(f(a)),
            Inst::Powi(a, n) => Inst::Powi(f(a), n),
            Inst::Powf(a, b) => Inst::Powf(f(a), f(b)),
            Inst::Call(func, a) => Inst::Call(func, f(a)),
            Inst::MulAdd(a, b, c) => Inst::MulAdd(f(a), f(b), f(c)),
            Inst::MulSub(a, b, c) => Inst::MulSub(f(a), f(b), f(c)),
            Inst::SubMul(a, b, c) => Inst::SubMul(f(a), f(b), f(c)),
        }
    }
}

/// Fuse `x*y ± c` into one instruction where the product has no other use: fewer dispatches per
/// evaluation, same arithmetic (two roundings, no FMA), so results stay bit-equal.
fn fuse_multiply_add(insts: &mut [Inst<Slot>], outs: &[Slot]) {
    let mut uses = vec![0u32; insts.len()];
    let count = |s: Slot, uses: &mut [u32]| {
        if let Slot::Temp(k) = s {
            uses[k as usize] += 1;
        }
    };
    for inst in insts.iter() {
        for s in inst.operands().into_iter().flatten() {
            count(s, &mut uses);
        }
    }
    for &s in outs {
        count(s, &mut uses);
    }
    let single_mul = |s: Slot, insts: &[Inst<Slot>], uses: &[u32]| match s {
        Slot::Temp(k) if uses[k as usize] == 1 => match insts[k as usize] {
            Inst::Mul(a, b) => Some((a, b)),
            _ => None,
        },
        _ => None,
    };
    for k in 0..insts.len() {
        let fused = match insts[k] {
            Inst::Add(p, q) => single_mul(p, insts, &uses)
                .map(|(a, b)| Inst::MulAdd(a, b, q))
                .or_else(|| single_mul(q, insts, &uses).map(|(a, b)| Inst::MulAdd(a, b, p))),
            Inst::Sub(p, q) => single_mul(p, insts, &uses)
                .map(|(a, b)| Inst::MulSub(a, b, q))
                .or_else(|| single_mul(q, insts, &uses).map(|(a, b)| Inst::SubMul(a, b, p))),
            _ => None,
        };
        if let Some(f) = fused {
            // The product's only use is gone; dead-code elimination drops it.
            for s in insts[k].operands().into_iter().flatten() {
                if let Slot::Temp(j) = s {
                    if matches!(insts[j as usize], Inst::Mul(..)) && uses[j as usize] == 1 {
                        uses[j as usize] = 0;
                    }
                }
            }
            insts[k] = f;
        }
    }
}

/// Register reference during compilation, before the number of constants
/// (and so the position of the temporaries) is known.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Slot {
    Input(u32),
    Const(u32),
    Temp(u32),
}

/// Value of a compiled subtree: folded to a number, or held in a register.
#[derive(Clone, Copy, Debug)]
enum Val {
    Const(f64),
    Reg(Slot),
}

/// Index as `u32`; saturates only beyond 4 billion entries, far past what
/// fits in memory as `Expr` nodes.
fn index(i: usize) -> u32 {
    u32::try_from(i).unwrap_or(u32::MAX)
}

struct Compiler<'a> {
    inputs: &'a [&'a str],
    constants: &'a dyn Fn(&str) -> Option<f64>,
    const_values: Vec<f64>,
    const_ids: HashMap<u64, u32>,
    insts: Vec<Inst<Slot>>,
    inst_ids: HashMap<Inst<Slot>, u32>,
}

impl Compiler<'_> {
    fn register(&mut self, v: Val) -> Slot {
        match v {
            Val::Reg(s) => s,
            Val::Const(c) => {
                // Keyed by bits so that 0.0 / -0.0 and NaNs stay distinct.
                let next = index(self.const_values.len());
                let id = *self.const_ids.entry(c.to_bits()).or_insert(next);
                if id == next {
                    self.const_values.push(c);
                }
                Slot::Const(id)
            }
        }
    }

    /// Append an instruction unless an identical one exists (hash-consing).
    fn emit(&mut self, inst: Inst<Slot>) -> Val {
        // IEEE addition and multiplication are commutative, so ordering the
        // operands lets `a*b` and `b*a` share one instruction.
        let inst = match inst {
            Inst::Add(a, b) if b < a => Inst::Add(b, a),
            Inst::Mul(a, b) if b < a => Inst::Mul(b, a),
            other => other,
        };
        let next = index(self.insts.len());
        let id = *self.inst_ids.entry(inst).or_insert(next);
        if id == next {
            self.insts.push(inst);
        }
        Val::Reg(Slot::Temp(id))
    }

    fn symbol(&self, name: &str) -> Result<Val, UnknownSymbol> {
        if let Some(i) = self.inputs.iter().position(|n| *n == name) {
            return Ok(Val::Reg(Slot::Input(index(i))));
        }
        match (self.constants)(name) {
            Some(v) => Ok(Val::Const(v)),
            None if name == "pi" => Ok(Val::Const(std::f64::consts::PI)),
            None => Err(UnknownSymbol(name.to_string())),
        }
    }

    fn expr(&mut self, e: &Expr) -> Result<Val, UnknownSymbol> {
        Ok(match e {
            Expr::Num(v) => Val::Const(*v),
            Expr::Sym(s) => self.symbol(s)?,
            Expr::Neg(a) => {
                let a = self.expr(a)?;
                self.neg(a)
            }
            Expr::Call(f, a) => match self.expr(a)? {
                Val::Const(c) => Val::Const(f.apply(c)),
                Val::Reg(r) => self.emit(Inst::Call(*f, r)),
            },
            Expr::Bin(op, a, b) => {
                let a = self.expr(a)?;
                let b = self.expr(b)?;
                self.binary(*op, a, b)
            }
        })
    }

    fn neg(&mut self, a: Val) -> Val {
        match a {
            Val::Const(c) => Val::Const(-c),
            Val::Reg(r) => {
                // --x is exactly x.
                if let Slot::Temp(k) = r {
                    if let Some(Inst::Neg(inner)) = self.insts.get(k as usize) {
                        return Val::Reg(*inner);
                    }
                }
                self.emit(Inst::Neg(r))
            }
        }
    }

    /// Emit `a op b`, folding constants and applying only rewrites that are
    /// exact for every input (including NaN, infinities and signed zeros),
    /// so the tape agrees with `Expr::eval`.
    fn binary(&mut self, op: BinOp, a: Val, b: Val) -> Val {
        let bits = |v: Val| match v {
            Val::Const(c) => Some(c.to_bits()),
            Val::Reg(_) => None,
        };
        let (one, minus_one) = (1f64.to_bits(), (-1f64).to_bits());
        let (zero, minus_zero) = (0f64.to_bits(), (-0f64).to_bits());
        match (op, a, b) {
            (_, Val::Const(x), Val::Const(y)) => return Val::Const(op.apply(x, y)),
            (BinOp::Add, x, y) if bits(y) == Some(minus_zero) => return x,
            (BinOp::Add, x, y) if bits(x) == Some(minus_zero) => return y,
            (BinOp::Sub, x, y) if bits(y) == Some(zero) => return x,
            (BinOp::Mul | BinOp::Div, x, y) if bits(y) == Some(one) => return x,
            (BinOp::Mul, x, y) if bits(x) == Some(one) => return y,
            (BinOp::Mul, x, y) if bits(y) == Some(minus_one) => return self.neg(x),
            (BinOp::Mul, x, y) if bits(x) == Some(minus_one) => return self.neg(y),
            (BinOp::Pow, x, Val::Const(c)) => {
                if let (Some(n), Val::Reg(r)) = (small_int(c), x) {
                    // Same values as `pow`: powi(x, 0) = 1, powi(x, 1) = x,
                    // powi(x, 2) = x*x exactly.
                    return match n {
                        0 => Val::Const(1.0),
                        1 => x,
                        2 => self.emit(Inst::Mul(r, r)),
                        _ => self.emit(Inst::Powi(r, n)),
                    };
                }
            }
            _ => {}
        }
        let (ra, rb) = (self.register(a), self.register(b));
        self.emit(match op {
            BinOp::Add => Inst::Add(ra, rb),
            BinOp::Sub => Inst::Sub(ra, rb),
            BinOp::Mul => Inst::Mul(ra, rb),
            BinOp::Div => Inst::Div(ra, rb),
            BinOp::Pow => Inst::Powf(ra, rb),
        })
    }
}

/// Expressions compiled to a flat register tape.
///
/// Constant subtrees are folded, common subexpressions are shared across all
/// outputs, and evaluation is a single loop over the instructions that does
/// not allocate. Operations and folding use the same arithmetic as
/// [`Expr::eval`] and only rewrites that are exact (`x*1`, `--x`, `x^2` as
/// `x*x`), so results agree with it bit for bit.
#[derive(Clone, Debug)]
pub struct Tape {
    ops: Vec<Inst<u32>>,
    /// `[inputs | constants | temporaries]`, constants preloaded.
    regs: Vec<f64>,
    n_inputs: usize,
    first_temp: usize,
    outputs: Vec<u32>,
    /// Register file of [`Tape::eval_batch`]: one row of `batch_points` values per register,
    /// constant rows preloaded; empty until the first batched call.
    batch: Vec<f64>,
    batch_points: usize,
    /// The same tape with one-byte register numbers over a fixed file of [`SMALL_REGS`], when
    /// all registers fit (every model file so far): indexing an array of 256 by a `u8` needs
    /// no bounds check, and inputs are copied in first, so an operand is one load with no
    /// branch. Same instructions in the same order, so the same bits as the general loop.
    /// Boxed: a [`Tape`] stays small where it is held by value.
    small: Option<Box<SmallTape>>,
}

/// Registers of a [`SmallTape`]: every `u8` names one.
const SMALL_REGS: usize = 256;

#[derive(Clone, Debug)]
struct SmallTape {
    ops: Vec<Inst<u8>>,
    /// `[inputs | constants | temporaries | unused]`, constants preloaded.
    regs: Box<[f64; SMALL_REGS]>,
    outputs: Vec<u8>,
    /// The same instructions as native code ([`super::jit`]), where the platform has it.
    #[cfg(all(target_arch = "x86_64", unix))]
    native: Native,
}

/// Interpreted calls after which a tape gets native code: most of the tapes a run builds are
/// evaluated a few times, and mapping code costs a few system calls.
#[cfg(all(target_arch = "x86_64", unix))]
const NATIVE_AFTER: u32 = 64;

/// Whether a [`SmallTape`] has native code yet.
#[cfg(all(target_arch = "x86_64", unix))]
#[derive(Clone, Debug)]
enum Native {
    /// Interpreted so far, this many calls.
    Pending(u32),
    Ready(std::sync::Arc<super::jit::Code>),
    /// Executable memory was refused: interpreted for good.
    Unavailable,
}

impl SmallTape {
    /// The small form of a tape whose `regs` (inputs, constants, temporaries) number at most
    /// [`SMALL_REGS`]; None otherwise.
    fn new(ops: &[Inst<u32>], regs: &[f64], outputs: &[u32]) -> Option<SmallTape> {
        if regs.len() > SMALL_REGS {
            return None;
        }
        let byte = |r: u32| u8::try_from(r).unwrap_or(u8::MAX);
        let mut file = Box::new([0.0; SMALL_REGS]);
        file[..regs.len()].copy_from_slice(regs);
        let ops: Vec<Inst<u8>> = ops.iter().map(|i| i.map(byte)).collect();
        let outputs: Vec<u8> = outputs.iter().map(|&r| byte(r)).collect();
        Some(SmallTape {
            #[cfg(all(target_arch = "x86_64", unix))]
            native: Native::Pending(0),
            ops,
            regs: file,
            outputs,
        })
    }

    /// Evaluate at `inputs` (missing ones NaN): by native code where there is some (from the
    /// [`NATIVE_AFTER`]-th call on) and the slices have the tape's lengths, otherwise
    /// interpreted.
    #[inline(always)]
    fn eval(&mut self, n_inputs: usize, first_temp: usize, inputs: &[f64], outputs: &mut [f64]) {
        #[cfg(all(target_arch = "x86_64", unix))]
        match &mut self.native {
            Native::Ready(code) => {
                if inputs.len() >= n_inputs && outputs.len() >= self.outputs.len() {
                    // SAFETY: the file holds all SMALL_REGS registers the u8 numbers can name,
                    // the inputs at least the n_inputs the code reads, the outputs room for all.
                    unsafe {
                        code.call(
                            self.regs.as_mut_ptr(),
                            inputs.as_ptr(),
                            outputs.as_mut_ptr(),
                        )
                    };
                    return;
                }
            }
            Native::Pending(calls) => {
                *calls += 1;
                if *calls >= NATIVE_AFTER {
                    self.compile_native(n_inputs, first_temp);
                }
            }
            Native::Unavailable => {}
        }
        self.interpret(n_inputs, first_temp, inputs, outputs);
    }

    /// Make the native code now (or learn that there can be none).
    #[cfg(all(target_arch = "x86_64", unix))]
    #[cold]
    fn compile_native(&mut self, n_inputs: usize, first_temp: usize) {
        self.native = match super::jit::Code::new(&self.ops, n_inputs, first_temp, &self.outputs) {
            Some(code) => Native::Ready(code.into()),
            None => Native::Unavailable,
        };
    }

    /// Whether [`SmallTape::eval`] runs native code (when the slices have the tape's lengths).
    #[cfg(test)]
    fn has_native_code(&self) -> bool {
        #[cfg(all(target_arch = "x86_64", unix))]
        return matches!(self.native, Native::Ready(_));
        #[cfg(not(all(target_arch = "x86_64", unix)))]
        return false;
    }

    /// [`SmallTape::eval`] by the interpreter loop.
    #[inline(always)]
    fn interpret(
        &mut self,
        n_inputs: usize,
        first_temp: usize,
        inputs: &[f64],
        outputs: &mut [f64],
    ) {
        let r = &mut *self.regs;
        // By index, not `copy_from_slice`: a memcpy call costs more than a handful of moves.
        for (i, reg) in r.iter_mut().take(n_inputs).enumerate() {
            *reg = inputs.get(i).copied().unwrap_or(f64::NAN);
        }
        for (k, op) in self.ops.iter().enumerate() {
            let v = match *op {
                Inst::Add(a, b) => r[a as usize] + r[b as usize],
                Inst::Sub(a, b) => r[a as usize] - r[b as usize],
                Inst::Mul(a, b) => r[a as usize] * r[b as usize],
                Inst::Div(a, b) => r[a as usize] / r[b as usize],
                Inst::Neg(a) => -r[a as usize],
                Inst::Powi(a, n) => r[a as usize].powi(n),
                Inst::Powf(a, b) => pow(r[a as usize], r[b as usize]),
                Inst::Call(f, a) => f.apply(r[a as usize]),
                Inst::MulAdd(a, b, c) => r[a as usize] * r[b as usize] + r[c as usize],
                Inst::MulSub(a, b, c) => r[a as usize] * r[b as usize] - r[c as usize],
                Inst::SubMul(a, b, c) => r[c as usize] - r[a as usize] * r[b as usize],
            };
            // first_temp + k < SMALL_REGS by construction; the mask only tells the compiler.
            r[(first_temp + k) % SMALL_REGS] = v;
        }
        for (out, &reg) in outputs.iter_mut().zip(&self.outputs) {
            *out = r[reg as usize];
        }
    }
}

impl Tape {
    /// Compile `exprs` (the outputs) over the ordered `inputs` (symbol names
    /// bound to input slots; a repeated name binds to its first slot). Any
    /// other symbol is looked up in `constants`, then `pi` = π; anything else
    /// is an [`UnknownSymbol`] (the first one met, depth first).
    ///
    /// Subtrees that do not depend on inputs are folded to constants, common
    /// subexpressions are shared, integer exponents up to
    /// [`crate::expr::POWI_MAX`] use `powi` (`x^2` is `x*x`).
    ///
    /// Recursion depth equals the expression depth.
    pub fn compile(
        exprs: &[Expr],
        inputs: &[&str],
        constants: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<Tape, UnknownSymbol> {
        let mut c = Compiler {
            inputs,
            constants,
            const_values: Vec::new(),
            const_ids: HashMap::new(),
            insts: Vec::new(),
            inst_ids: HashMap::new(),
        };
        let mut outs = Vec::with_capacity(exprs.len());
        for e in exprs {
            let v = c.expr(e)?;
            outs.push(c.register(v));
        }
        fuse_multiply_add(&mut c.insts, &outs);
        // Drop instructions no output needs: peepholes such as `--x -> x`
        // can orphan an instruction emitted just before.
        let mut live = vec![false; c.insts.len()];
        let mark = |s: Slot, live: &mut [bool]| {
            if let Slot::Temp(k) = s {
                live[k as usize] = true;
            }
        };
        for &s in &outs {
            mark(s, &mut live);
        }
        for k in (0..c.insts.len()).rev() {
            if live[k] {
                for s in c.insts[k].operands().into_iter().flatten() {
                    mark(s, &mut live);
                }
            }
        }
        let mut renumber = vec![0u32; c.insts.len()];
        let mut kept = Vec::new();
        for (k, inst) in c.insts.iter().enumerate() {
            if live[k] {
                renumber[k] = index(kept.len());
                kept.push(*inst);
            }
        }
        let n_inputs = inputs.len();
        let first_temp = n_inputs + c.const_values.len();
        let resolve = |s: Slot| match s {
            Slot::Input(i) => i,
            Slot::Const(j) => index(n_inputs).saturating_add(j),
            Slot::Temp(k) => index(first_temp).saturating_add(renumber[k as usize]),
        };
        let mut regs = vec![f64::NAN; n_inputs];
        regs.extend_from_slice(&c.const_values);
        regs.resize(first_temp + kept.len(), 0.0);
        let ops: Vec<Inst<u32>> = kept.iter().map(|i| i.map(resolve)).collect();
        let outputs: Vec<u32> = outs.into_iter().map(resolve).collect();
        Ok(Tape {
            small: SmallTape::new(&ops, &regs, &outputs).map(Box::new),
            ops,
            regs,
            n_inputs,
            first_temp,
            outputs,
            batch: Vec::new(),
            batch_points: 0,
        })
    }

    /// Number of inputs expected by [`Tape::eval`].
    pub fn n_inputs(&self) -> usize {
        self.n_inputs
    }

    /// Number of outputs written by [`Tape::eval`].
    pub fn n_outputs(&self) -> usize {
        self.outputs.len()
    }

    /// Number of instructions.
    pub fn len(&self) -> usize {
        self.ops.len()
    }

    /// Whether there are no instructions (every output is an input or a
    /// constant).
    pub fn is_empty(&self) -> bool {
        self.ops.is_empty()
    }

    /// Evaluate at `inputs`, writing `outputs`. Does not allocate.
    ///
    /// Slice lengths should equal [`Tape::n_inputs`] and [`Tape::n_outputs`];
    /// a mismatch fails a `debug_assert!`. Without debug assertions it never
    /// panics: missing inputs read as NaN, extra inputs are ignored, and only
    /// the outputs that fit are written.
    #[inline(always)]
    pub fn eval(&mut self, inputs: &[f64], outputs: &mut [f64]) {
        debug_assert_eq!(
            inputs.len(),
            self.n_inputs,
            "Tape::eval: wrong number of inputs"
        );
        debug_assert_eq!(
            outputs.len(),
            self.outputs.len(),
            "Tape::eval: wrong number of outputs"
        );
        if let Some(small) = &mut self.small {
            small.eval(self.n_inputs, self.first_temp, inputs, outputs);
            return;
        }
        self.eval_general(inputs, outputs);
    }

    /// [`Tape::eval`] without native code: the interpreter, which native code must match bit
    /// for bit (for tests and the tape benchmark).
    #[doc(hidden)]
    pub fn eval_interpreted(&mut self, inputs: &[f64], outputs: &mut [f64]) {
        if let Some(small) = &mut self.small {
            small.interpret(self.n_inputs, self.first_temp, inputs, outputs);
            return;
        }
        self.eval_general(inputs, outputs);
    }

    /// The interpreter over the general register file (registers beyond [`SMALL_REGS`]).
    #[inline(always)]
    fn eval_general(&mut self, inputs: &[f64], outputs: &mut [f64]) {
        // Input registers are read straight from `inputs` (no copy: for a handful of values the
        // memcpy call would cost more than the arithmetic). Missing inputs read as NaN.
        let n_in = self.n_inputs;
        let regs = &mut self.regs;
        #[inline(always)]
        fn get(regs: &[f64], inputs: &[f64], n_in: usize, i: u32) -> f64 {
            let i = i as usize;
            if i < n_in {
                inputs.get(i).copied().unwrap_or(f64::NAN)
            } else {
                regs[i]
            }
        }
        let base = self.first_temp;
        for (k, op) in self.ops.iter().enumerate() {
            let v = {
                let r = |i: u32| get(regs, inputs, n_in, i);
                match *op {
                    Inst::Add(a, b) => r(a) + r(b),
                    Inst::Sub(a, b) => r(a) - r(b),
                    Inst::Mul(a, b) => r(a) * r(b),
                    Inst::Div(a, b) => r(a) / r(b),
                    Inst::Neg(a) => -r(a),
                    Inst::Powi(a, n) => r(a).powi(n),
                    Inst::Powf(a, b) => pow(r(a), r(b)),
                    Inst::Call(f, a) => f.apply(r(a)),
                    Inst::MulAdd(a, b, c) => r(a) * r(b) + r(c),
                    Inst::MulSub(a, b, c) => r(a) * r(b) - r(c),
                    Inst::SubMul(a, b, c) => r(c) - r(a) * r(b),
                }
            };
            regs[base + k] = v;
        }
        for (out, &reg) in outputs.iter_mut().zip(&self.outputs) {
            *out = get(regs, inputs, n_in, reg);
        }
    }

    /// Evaluate at `m` points in one pass: `inputs[i*m + j]` is input i at point j, and output o
    /// at point j is written to `outputs[o*m + j]`. Each instruction runs over all points before
    /// the next, so the dispatch is paid once per instruction instead of once per point; every
    /// point sees the same operations in the same order as [`Tape::eval`], so the results are
    /// the same bits. Allocates only when `m` changes.
    ///
    /// Missing inputs read as NaN, extra inputs are ignored, and only the outputs that fit are
    /// written (as in [`Tape::eval`]).
    pub fn eval_batch(&mut self, m: usize, inputs: &[f64], outputs: &mut [f64]) {
        if m == 0 {
            return;
        }
        if self.batch_points != m || self.batch.len() != self.regs.len() * m {
            self.batch.clear();
            for &r in &self.regs {
                self.batch.extend(std::iter::repeat_n(r, m));
            }
            self.batch_points = m;
        }
        let n_in = self.n_inputs * m;
        let given = inputs.len().min(n_in);
        self.batch[..given].copy_from_slice(&inputs[..given]);
        self.batch[given..n_in].fill(f64::NAN);
        let base = self.first_temp;
        for (k, op) in self.ops.iter().enumerate() {
            // Operands are inputs, constants or earlier temporaries: all below the target row.
            let (src, rest) = self.batch.split_at_mut((base + k) * m);
            let dst = &mut rest[..m];
            let row = |i: u32| &src[i as usize * m..(i as usize + 1) * m];
            match *op {
                Inst::Add(a, b) => zip2(dst, row(a), row(b), |x, y| x + y),
                Inst::Sub(a, b) => zip2(dst, row(a), row(b), |x, y| x - y),
                Inst::Mul(a, b) => zip2(dst, row(a), row(b), |x, y| x * y),
                Inst::Div(a, b) => zip2(dst, row(a), row(b), |x, y| x / y),
                Inst::Neg(a) => zip1(dst, row(a), |x| -x),
                Inst::Powi(a, n) => zip1(dst, row(a), |x| x.powi(n)),
                Inst::Powf(a, b) => zip2(dst, row(a), row(b), pow),
                Inst::Call(f, a) => zip1(dst, row(a), |x| f.apply(x)),
                Inst::MulAdd(a, b, c) => zip3(dst, row(a), row(b), row(c), |x, y, z| x * y + z),
                Inst::MulSub(a, b, c) => zip3(dst, row(a), row(b), row(c), |x, y, z| x * y - z),
                Inst::SubMul(a, b, c) => zip3(dst, row(a), row(b), row(c), |x, y, z| z - x * y),
            }
        }
        for (out, &reg) in outputs.chunks_mut(m).zip(&self.outputs) {
            let r = reg as usize * m;
            let n = out.len();
            out.copy_from_slice(&self.batch[r..r + n]);
        }
    }
}

/// `dst[j] = f(a[j])`.
#[inline(always)]
fn zip1(dst: &mut [f64], a: &[f64], f: impl Fn(f64) -> f64) {
    for (d, &x) in dst.iter_mut().zip(a) {
        *d = f(x);
    }
}

/// `dst[j] = f(a[j], b[j])`.
#[inline(always)]
fn zip2(dst: &mut [f64], a: &[f64], b: &[f64], f: impl Fn(f64, f64) -> f64) {
    for ((d, &x), &y) in dst.iter_mut().zip(a).zip(b) {
        *d = f(x, y);
    }
}

/// `dst[j] = f(a[j], b[j], c[j])`.
#[inline(always)]
fn zip3(dst: &mut [f64], a: &[f64], b: &[f64], c: &[f64], f: impl Fn(f64, f64, f64) -> f64) {
    for (((d, &x), &y), &z) in dst.iter_mut().zip(a).zip(b).zip(c) {
        *d = f(x, y, z);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::parse::parse;

    fn p(src: &str) -> Expr {
        parse(src).unwrap().expr
    }

    fn consts(s: &str) -> Option<f64> {
        match s {
            "alpha" => Some(20.0),
            "m" => Some(1.0),
            "beta" => Some(0.3),
            "g" => Some(9.81),
            "L" => Some(0.7),
            "k_d1" => Some(2.575e-5),
            "k_L" => Some(5.322e-13),
            "a" => Some(1.7),
            "b" => Some(-0.4),
            _ => None,
        }
    }

    fn close(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits()
            || (a.is_nan() && b.is_nan())
            || (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
    }

    /// Evaluate each expression with `Expr::eval` and with the tape; compare.
    fn agree(exprs: &[Expr], inputs: &[&str], points: &[Vec<f64>]) {
        let mut tape = Tape::compile(exprs, inputs, &consts).unwrap();
        let mut out = vec![0.0; exprs.len()];
        for pt in points {
            tape.eval(pt, &mut out);
            for (e, &got) in exprs.iter().zip(&out) {
                let env = |s: &str| {
                    inputs
                        .iter()
                        .position(|n| *n == s)
                        .map(|i| pt[i])
                        .or_else(|| consts(s))
                };
                let want = e.eval(&env).unwrap();
                assert!(close(want, got), "{e} at {pt:?}: eval {want}, tape {got}");
            }
        }
    }

    use crate::test_rng::Rng;

    fn random_tree(rng: &mut Rng, depth: usize) -> Expr {
        const NUMS: [f64; 9] = [0.0, 1.0, -1.0, 2.0, 3.0, 0.5, -0.0, 1e-7, 4.0];
        const SYMS: [&str; 6] = ["x", "y", "z", "a", "b", "pi"];
        const OPS: [BinOp; 5] = [BinOp::Add, BinOp::Sub, BinOp::Mul, BinOp::Div, BinOp::Pow];
        if depth == 0 || rng.below(4) == 0 {
            return if rng.below(3) == 0 {
                Expr::Num(NUMS[rng.below(NUMS.len())])
            } else {
                Expr::sym(SYMS[rng.below(SYMS.len())])
            };
        }
        let sub = |rng: &mut Rng| Box::new(random_tree(rng, depth - 1));
        match rng.below(8) {
            0 => Expr::Neg(sub(rng)),
            1 => Expr::Call(Func::ALL[rng.below(Func::ALL.len())], sub(rng)),
            _ => {
                let op = OPS[rng.below(OPS.len())];
                let l = sub(rng);
                Expr::Bin(op, l, sub(rng))
            }
        }
    }

    /// Native code ([`super::super::jit`]) against the interpreter, bit for bit (NaN for NaN:
    /// IEEE leaves the payload of a NaN from two NaN operands open): 400 random tapes of 1–4
    /// outputs over every function and power, at points with zeros of both signs, infinities,
    /// NaN, huge and tiny values, and a tape of more than 128 registers (long displacements).
    #[test]
    fn native_code_matches_the_interpreter_bit_for_bit() {
        #[cfg(all(target_arch = "x86_64", unix))]
        const NATIVE_AFTER_CALLS: u32 = NATIVE_AFTER;
        #[cfg(not(all(target_arch = "x86_64", unix)))]
        const NATIVE_AFTER_CALLS: u32 = 0;
        let mut rng = Rng::new(0x5EED_7A9E);
        let specials = [
            0.0,
            -0.0,
            1.0,
            -2.5,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            1e300,
            -1e-300,
            5e-324,
            0.7,
            3.0,
        ];
        let inputs = ["x", "y", "z"];
        let mut native = 0;
        let mut tapes: Vec<Vec<Expr>> = (0..400)
            .map(|_| {
                let outs = 1 + rng.below(4);
                (0..outs).map(|_| random_tree(&mut rng, 6)).collect()
            })
            .collect();
        // 120 chained sums and products: registers beyond 128, a call among them.
        let mut long = p("x");
        for i in 0..120 {
            long = if i % 2 == 0 {
                Expr::Bin(
                    BinOp::Add,
                    Box::new(long),
                    Box::new(Expr::Num(i as f64 + 0.5)),
                )
            } else {
                Expr::Bin(BinOp::Mul, Box::new(long), Box::new(p("sin(y) + 1.25")))
            };
        }
        tapes.push(vec![long, p("z"), p("pi")]);
        for exprs in &tapes {
            let mut tape = Tape::compile(exprs, &inputs, &consts).unwrap();
            let mut a = vec![0.0; exprs.len()];
            let mut b = vec![0.0; exprs.len()];
            // Past the interpreted first calls.
            for _ in 0..NATIVE_AFTER_CALLS {
                tape.eval(&[0.1, 0.2, 0.3], &mut a);
            }
            if tape.small.as_ref().is_some_and(|s| s.has_native_code()) {
                native += 1;
            }
            for k in 0..24 {
                let pt: Vec<f64> = (0..3)
                    .map(|i| {
                        if k < 12 {
                            specials[(k + 5 * i) % specials.len()]
                        } else {
                            rng.range(-4.0, 4.0)
                        }
                    })
                    .collect();
                tape.eval(&pt, &mut a);
                tape.eval_interpreted(&pt, &mut b);
                for (o, (x, y)) in a.iter().zip(&b).enumerate() {
                    assert!(
                        x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()),
                        "output {o} of {exprs:?} at {pt:?}: native {x:e}, interpreter {y:e}"
                    );
                }
            }
        }
        if cfg!(all(target_arch = "x86_64", unix)) {
            assert_eq!(
                native,
                tapes.len(),
                "every tape should have native code here"
            );
        }
    }

    /// A tape gets native code on its NATIVE_AFTER-th call, not before (most tapes are evaluated
    /// a few times, and mapping code costs system calls), and dropping it unmaps the code:
    /// 20,000 tapes made native and dropped leave no executable anonymous memory behind (a leak
    /// would be 80 MB of it; other tests' live code is far less).
    #[cfg(all(target_arch = "x86_64", target_os = "linux"))]
    #[test]
    fn native_code_comes_on_the_64th_call_and_goes_with_the_tape() {
        let exprs = [p("x*y + sin(x)"), p("x - 2*y")];
        let mut out = [0.0; 2];
        let mut tape = Tape::compile(&exprs, &["x", "y"], &consts).unwrap();
        for call in 1..=NATIVE_AFTER {
            let native_before = tape.small.as_ref().is_some_and(|s| s.has_native_code());
            assert!(!native_before, "native code before call {call}");
            tape.eval(&[0.5, 0.25], &mut out);
        }
        assert!(tape.small.as_ref().is_some_and(|s| s.has_native_code()));
        /// Bytes of anonymous read-and-execute mappings of this process.
        fn anonymous_code() -> usize {
            let maps = std::fs::read_to_string("/proc/self/maps").unwrap();
            maps.lines()
                .filter_map(|l| {
                    let f: Vec<&str> = l.split_whitespace().collect();
                    (f.len() == 5 && f[1] == "r-xp").then(|| {
                        let (a, b) = f[0].split_once('-').unwrap();
                        let hex = |s: &str| usize::from_str_radix(s, 16).unwrap();
                        hex(b) - hex(a)
                    })
                })
                .sum()
        }
        let before = anonymous_code();
        for _ in 0..20_000 {
            let mut t = tape.clone();
            t.small.as_mut().unwrap().native = Native::Pending(0);
            for _ in 0..NATIVE_AFTER {
                t.eval(&[0.5, 0.25], &mut out);
            }
            assert!(t.small.as_ref().is_some_and(|s| s.has_native_code()));
        }
        let after = anonymous_code();
        assert!(
            after < before + (16 << 20),
            "executable anonymous memory went from {before} to {after} bytes"
        );
    }

    /// Batched evaluation equals one `eval` per point, bit for bit (NaNs as NaNs), including
    /// outputs that are inputs or constants and a second call with another point count.
    #[test]
    fn batch_matches_eval_bit_for_bit() {
        let mut rng = Rng::new(0x5eed_ba7c);
        let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
        for _ in 0..200 {
            let mut exprs: Vec<Expr> = (0..3).map(|_| random_tree(&mut rng, 6)).collect();
            exprs.push(Expr::sym("y"));
            exprs.push(Expr::Num(2.5));
            let inputs = ["x", "y", "z"];
            let mut tape = Tape::compile(&exprs, &inputs, &consts).unwrap();
            for m in [7, 32] {
                let points: Vec<[f64; 3]> = (0..m)
                    .map(|_| {
                        [
                            rng.range(-2.0, 2.0),
                            rng.range(-2.0, 2.0),
                            rng.range(0.0, 3.0),
                        ]
                    })
                    .collect();
                let mut batch_in = vec![0.0; 3 * m];
                for (j, pt) in points.iter().enumerate() {
                    for i in 0..3 {
                        batch_in[i * m + j] = pt[i];
                    }
                }
                let mut batch_out = vec![0.0; exprs.len() * m];
                tape.eval_batch(m, &batch_in, &mut batch_out);
                let mut one = vec![0.0; exprs.len()];
                for (j, pt) in points.iter().enumerate() {
                    tape.eval(pt, &mut one);
                    for (o, &want) in one.iter().enumerate() {
                        let got = batch_out[o * m + j];
                        assert!(same(want, got), "output {o} at {pt:?}: {want} vs {got}");
                    }
                }
            }
        }
    }

    #[test]
    fn random_trees_match_eval() {
        let mut rng = Rng::new(0x0123_4567_89ab_cdef);
        for _ in 0..300 {
            let exprs: Vec<Expr> = (0..3).map(|_| random_tree(&mut rng, 6)).collect();
            let points: Vec<Vec<f64>> = (0..5)
                .map(|_| {
                    vec![
                        rng.range(-2.0, 2.0),
                        rng.range(-2.0, 2.0),
                        rng.range(0.0, 3.0),
                    ]
                })
                .collect();
            agree(&exprs, &["x", "y", "z"], &points);
        }
    }

    #[test]
    fn examples_and_derivatives_match_eval() {
        let srcs = [
            "-(alpha/m)*x - (beta/m)*x_dot",
            "(g/L)*sin(theta) - beta/(m*L)*theta_dot^3",
            "-k_d1*abs(phi_dot)*z_dot + g - k_L*phi_dot^2",
        ];
        let inputs = ["x", "x_dot", "theta", "theta_dot", "phi_dot", "z_dot"];
        let mut exprs: Vec<Expr> = srcs.iter().map(|s| p(s)).collect();
        for s in srcs {
            for v in inputs {
                exprs.push(p(s).diff(v));
            }
        }
        let mut rng = Rng::new(99);
        let points: Vec<Vec<f64>> = (0..50)
            .map(|_| (0..inputs.len()).map(|_| rng.range(-3.0, 3.0)).collect())
            .collect();
        agree(&exprs, &inputs, &points);
    }

    #[test]
    fn constants_fold_to_a_single_multiply() {
        let tape = Tape::compile(&[p("(alpha/m)*x")], &["x"], &consts).unwrap();
        assert_eq!(tape.len(), 1);
        let mut tape = Tape::compile(
            &[p("-(alpha/m)*x - (beta/m)*x_dot")],
            &["x", "x_dot"],
            &consts,
        )
        .unwrap();
        // 0.3*x_dot, then (-20)*x minus it, fused into one instruction.
        assert_eq!(tape.len(), 2);
        assert!(matches!(tape.ops[1], Inst::MulSub(..)), "{:?}", tape.ops);
        let mut out = [0.0];
        tape.eval(&[2.0, 10.0], &mut out);
        assert_eq!(out[0], -20.0 * 2.0 - 0.3 * 10.0);
        let tape = Tape::compile(&[p("sin(pi/2) * g^2 + ln(L)")], &[], &consts).unwrap();
        assert!(tape.is_empty());
    }

    #[test]
    fn common_subexpressions_are_shared() {
        let e = p("sin(theta)*x + sin(theta)");
        let tape = Tape::compile(&[e], &["theta", "x"], &consts).unwrap();
        // sin, then * and + fused: the second sin(theta) reuses the first.
        assert_eq!(tape.len(), 2);
        let calls = tape
            .ops
            .iter()
            .filter(|op| matches!(op, Inst::Call(Func::Sin, _)))
            .count();
        assert_eq!(calls, 1);
        // Shared across outputs, and across operand order of * and +.
        let exprs = [
            p("x*y + sin(theta)"),
            p("sin(theta) + y*x"),
            p("cos(theta)*sin(theta)"),
        ];
        let tape = Tape::compile(&exprs, &["theta", "x", "y"], &consts).unwrap();
        // sin, x*y + sin (fused), cos, cos*sin.
        assert_eq!(tape.len(), 4);
        assert_eq!(tape.outputs[0], tape.outputs[1]);
    }

    #[test]
    fn fused_multiply_add_is_bit_equal_and_keeps_shared_products() {
        let mut env_x: f64 = 0.0;
        for src in [
            "x*y + z",
            "z + x*y",
            "x*y - z",
            "z - x*y",
            "x*y - z*x",
            "(x*y)^2 + x*y",
        ] {
            let e = p(src);
            let mut tape =
                Tape::compile(std::slice::from_ref(&e), &["x", "y", "z"], &consts).unwrap();
            for k in 0..50 {
                env_x += 0.37;
                let (x, y, z) = (
                    env_x.sin() * 1e3,
                    (k as f64).cos() / 7.0,
                    1.0 / (k as f64 + 0.3),
                );
                let want = e
                    .eval(&|n| match n {
                        "x" => Some(x),
                        "y" => Some(y),
                        "z" => Some(z),
                        _ => None,
                    })
                    .unwrap();
                let mut out = [0.0];
                tape.eval(&[x, y, z], &mut out);
                assert_eq!(out[0].to_bits(), want.to_bits(), "{src} at {x} {y} {z}");
            }
        }
        // A product used twice is computed once and not fused away.
        let tape = Tape::compile(&[p("(x*y)^2 + x*y")], &["x", "y"], &consts).unwrap();
        let muls = tape
            .ops
            .iter()
            .filter(|op| matches!(op, Inst::Mul(..)))
            .count();
        assert!(muls >= 1, "{:?}", tape.ops);
    }

    #[test]
    fn power_lowering() {
        let ops = |src: &str| Tape::compile(&[p(src)], &["x", "y"], &consts).unwrap().ops;
        assert!(matches!(ops("x^2").as_slice(), [Inst::Mul(a, b)] if a == b));
        assert!(matches!(ops("x^3").as_slice(), [Inst::Powi(_, 3)]));
        assert!(matches!(ops("x^-2").as_slice(), [Inst::Powi(_, -2)]));
        assert!(matches!(ops("x^(alpha/4)").as_slice(), [Inst::Powi(_, 5)]));
        assert!(ops("x^1").is_empty());
        assert!(ops("x^0").is_empty());
        assert!(matches!(ops("x^0.5").as_slice(), [Inst::Powf(..)]));
        assert!(matches!(ops("x^100").as_slice(), [Inst::Powf(..)]));
        assert!(matches!(ops("x^y").as_slice(), [Inst::Powf(..)]));
        assert!(matches!(ops("--x*y").as_slice(), [Inst::Mul(..)]));
        assert_eq!(ops("-(x*(-1)) + y").len(), 1, "dead Neg removed");
        assert!(matches!(ops("x*(-1)").as_slice(), [Inst::Neg(_)]));
        assert!(
            matches!(ops("x + 0").as_slice(), [Inst::Add(..)]),
            "x+0 is not exact for x = -0"
        );
        let mut t = Tape::compile(&[p("x^0"), p("x^2"), p("x^-3")], &["x"], &consts).unwrap();
        let mut out = [0.0; 3];
        t.eval(&[f64::NAN], &mut out);
        assert_eq!(out[0], 1.0);
        t.eval(&[-2.0], &mut out);
        assert_eq!(out, [1.0, 4.0, -0.125]);
    }

    #[test]
    fn outputs_may_be_inputs_or_constants() {
        let mut tape =
            Tape::compile(&[p("y"), p("alpha*2"), p("x")], &["x", "y"], &consts).unwrap();
        assert!(tape.is_empty());
        assert_eq!((tape.n_inputs(), tape.n_outputs()), (2, 3));
        let mut out = [0.0; 3];
        tape.eval(&[1.5, -2.5], &mut out);
        assert_eq!(out, [-2.5, 40.0, 1.5]);
    }

    #[test]
    fn symbol_resolution_order() {
        // Inputs shadow constants, constants shadow pi.
        let c = |s: &str| match s {
            "x" => Some(100.0),
            "pi" => Some(3.0),
            _ => None,
        };
        let mut tape = Tape::compile(&[p("x + pi")], &["x"], &c).unwrap();
        let mut out = [0.0];
        tape.eval(&[1.0], &mut out);
        assert_eq!(out[0], 4.0);
        let mut tape = Tape::compile(&[p("pi")], &[], &|_| None).unwrap();
        tape.eval(&[], &mut out);
        assert_eq!(out[0], std::f64::consts::PI);
        // Repeated input names bind to the first slot.
        let mut tape = Tape::compile(&[p("x")], &["x", "x"], &|_| None).unwrap();
        tape.eval(&[7.0, 8.0], &mut out);
        assert_eq!(out[0], 7.0);
    }

    #[test]
    fn unknown_symbol_is_reported() {
        let err = Tape::compile(&[p("x + 1"), p("x*qq")], &["x"], &consts).unwrap_err();
        assert_eq!(err, UnknownSymbol("qq".into()));
        assert_eq!(err.to_string(), "unknown name `qq`");
    }

    #[test]
    fn repeated_eval_reuses_registers() {
        let mut tape = Tape::compile(&[p("x*x + y"), p("sin(x)")], &["x", "y"], &consts).unwrap();
        let mut out = [0.0; 2];
        for i in 0..100 {
            let x = f64::from(i) * 0.1;
            tape.eval(&[x, 1.0], &mut out);
            assert_eq!(out, [x * x + 1.0, x.sin()]);
        }
    }

    #[cfg(debug_assertions)]
    #[test]
    #[should_panic(expected = "wrong number of inputs")]
    fn wrong_lengths_fail_debug_assert() {
        let mut tape = Tape::compile(&[p("x + y")], &["x", "y"], &consts).unwrap();
        tape.eval(&[1.0], &mut [0.0]);
    }

    #[cfg(not(debug_assertions))]
    #[test]
    fn wrong_lengths_evaluate_what_fits() {
        let mut tape = Tape::compile(&[p("x + y"), p("x")], &["x", "y"], &consts).unwrap();
        let mut out = [0.0; 1];
        tape.eval(&[1.0, 2.0, 3.0], &mut out);
        assert_eq!(out, [3.0]);
        let mut out = [0.0; 3];
        tape.eval(&[1.0], &mut out);
        assert!(out[0].is_nan());
        assert_eq!(out[1..], [1.0, 0.0]);
    }
}
