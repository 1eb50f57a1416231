//! Native code for small tapes on x86-64 Unix systems (Linux, macOS, the BSDs).
//!
//! The one idea: each tape instruction becomes the SSE2 scalar instruction that the
//! interpreter's `match` arm executes (`addsd`, `mulsd`, …, a call for `powi`, `pow` and the
//! functions), in the same order and on the same register file, so a compiled tape gives the same
//! bits as the interpreter without its dispatch loop. Where executable memory cannot be had, the
//! tape stays interpreted.

use std::fmt;

use super::ast::{pow, Func};
use super::tape::Inst;

/// Signature of compiled code: register file, inputs, outputs.
type Entry = unsafe extern "C" fn(*mut f64, *const f64, *mut f64);

/// A compiled tape: executable memory owned by this value, shared by clones of the tape.
pub(super) struct Code {
    ptr: *mut libc::c_void,
    len: usize,
    entry: Entry,
}

// The code is immutable once made executable and reads no state of its own: every call passes
// its register file, inputs and outputs.
unsafe impl Send for Code {}
unsafe impl Sync for Code {}

impl fmt::Debug for Code {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Code({} bytes of x86-64)", self.len)
    }
}

impl Drop for Code {
    fn drop(&mut self) {
        // SAFETY: `ptr`/`len` are the mapping made in `Code::new`, unmapped only here.
        unsafe {
            libc::munmap(self.ptr, self.len);
        }
    }
}

impl Code {
    /// Run the code.
    ///
    /// # Safety
    /// `regs` must hold every register the tape names (inputs, constants, temporaries), `inputs`
    /// at least the tape's inputs and `outputs` room for all of its outputs.
    #[inline(always)]
    pub(super) unsafe fn call(&self, regs: *mut f64, inputs: *const f64, outputs: *mut f64) {
        // SAFETY: the caller's contract, and the code reads and writes only those three.
        unsafe { (self.entry)(regs, inputs, outputs) }
    }

    /// Machine code for `ops` (instruction k writes register `first_temp + k`), reading register
    /// r < `n_inputs` from the inputs and the rest from the register file, then writing
    /// `outputs`. None where executable memory cannot be mapped.
    pub(super) fn new(
        ops: &[Inst<u8>],
        n_inputs: usize,
        first_temp: usize,
        outputs: &[u8],
    ) -> Option<Code> {
        let bytes = emit(ops, n_inputs, first_temp, outputs);
        map_executable(&bytes)
    }
}

/// Copy `bytes` into a fresh mapping and make it read-and-execute (never writable and
/// executable at once).
fn map_executable(bytes: &[u8]) -> Option<Code> {
    let len = bytes.len().max(1);
    // SAFETY: an anonymous private mapping of `len` bytes; failure is checked before use.
    let ptr = unsafe {
        libc::mmap(
            std::ptr::null_mut(),
            len,
            libc::PROT_READ | libc::PROT_WRITE,
            libc::MAP_PRIVATE | libc::MAP_ANON,
            -1,
            0,
        )
    };
    if ptr == libc::MAP_FAILED {
        return None;
    }
    // SAFETY: the mapping is `len` ≥ `bytes.len()` bytes, writable, and ours alone.
    unsafe {
        std::ptr::copy_nonoverlapping(bytes.as_ptr(), ptr.cast::<u8>(), bytes.len());
    }
    // SAFETY: the same mapping; on failure it is unmapped and the tape stays interpreted.
    if unsafe { libc::mprotect(ptr, len, libc::PROT_READ | libc::PROT_EXEC) } != 0 {
        // SAFETY: the mapping made above.
        unsafe {
            libc::munmap(ptr, len);
        }
        return None;
    }
    // SAFETY: the mapping holds a whole function of signature `Entry` (see `emit`).
    let entry = unsafe { std::mem::transmute::<*mut libc::c_void, Entry>(ptr) };
    Some(Code { ptr, len, entry })
}

/// `x.powi(n)` for compiled code: the interpreter's own call, so the same bits.
extern "C" fn call_powi(x: f64, n: i32) -> f64 {
    x.powi(n)
}

/// `pow(a, b)` for compiled code.
extern "C" fn call_pow(a: f64, b: f64) -> f64 {
    pow(a, b)
}

/// Function `Func::ALL[id]` at x for compiled code (NaN for an id out of range, which `emit`
/// never writes).
extern "C" fn call_func(id: u32, x: f64) -> f64 {
    Func::ALL.get(id as usize).map_or(f64::NAN, |f| f.apply(x))
}

/// Base registers of the operands: the register file, the inputs and the outputs. Code without
/// calls keeps them in the argument registers (rdi, rsi, rdx); code with calls moves them to
/// callee-saved ones (rbx, r12, r13), which the calls keep.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Base {
    Regs,
    Inputs,
    Outputs,
}

/// x86-64 machine code, appended byte by byte.
struct Asm {
    code: Vec<u8>,
    /// Whether the bases are in callee-saved registers ([`Base`]).
    saved: bool,
}

impl Asm {
    fn bytes(&mut self, b: &[u8]) {
        self.code.extend_from_slice(b);
    }

    /// ModRM (mod = 10, 32-bit displacement), SIB where the base needs one, and the
    /// displacement of `[base + 8·index]` with `reg` in ModRM's reg field.
    fn memory(&mut self, reg: u8, base: Base, index: usize) {
        let disp = i32::try_from(8 * index).unwrap_or(i32::MAX);
        let modrm = 0x80 | (reg << 3);
        match (self.saved, base) {
            (false, Base::Regs) => self.code.push(modrm | 0b111), // rdi
            (false, Base::Inputs) => self.code.push(modrm | 0b110), // rsi
            (false, Base::Outputs) => self.code.push(modrm | 0b010), // rdx
            (true, Base::Regs) => self.code.push(modrm | 0b011),  // rbx
            (true, Base::Inputs) => self.bytes(&[modrm | 0b100, 0x24]), // r12, by SIB
            (true, Base::Outputs) => self.code.push(modrm | 0b101), // r13
        }
        self.bytes(&disp.to_le_bytes());
    }

    /// An SSE2 scalar-double instruction `F2 0F op` between `xmm` and `[base + 8·index]`.
    fn sse_memory(&mut self, op: u8, xmm: u8, base: Base, index: usize) {
        self.code.push(0xF2);
        if self.saved && base != Base::Regs {
            self.code.push(0x41); // REX.B: r12 or r13
        }
        self.bytes(&[0x0F, op]);
        self.memory(xmm, base, index);
    }

    /// `F2 0F op` with both operands xmm0.
    fn sse_xmm0(&mut self, op: u8) {
        self.bytes(&[0xF2, 0x0F, op, 0xC0]);
    }

    /// `mov rax, imm64; call rax`.
    fn call(&mut self, target: usize) {
        self.bytes(&[0x48, 0xB8]);
        self.bytes(&(target as u64).to_le_bytes());
        self.bytes(&[0xFF, 0xD0]);
    }

    /// `mov edi, imm32`.
    fn edi(&mut self, v: u32) {
        self.code.push(0xBF);
        self.bytes(&v.to_le_bytes());
    }
}

const MOVSD_LOAD: u8 = 0x10;
const MOVSD_STORE: u8 = 0x11;
const ADDSD: u8 = 0x58;
const MULSD: u8 = 0x59;
const SUBSD: u8 = 0x5C;
const DIVSD: u8 = 0x5E;

/// The function body for `Code::new`: System V calling convention, register file in rdi,
/// inputs in rsi, outputs in rdx. Every value passes through xmm0 (xmm1 for a second operand).
/// An operand already in xmm0 is not loaded again, and a result is stored to its register only
/// where some later load reads it: the first pass finds those loads (they do not depend on the
/// stores), the second emits.
fn emit(ops: &[Inst<u8>], n_inputs: usize, first_temp: usize, outputs: &[u8]) -> Vec<u8> {
    let mut read = vec![false; 256];
    body(ops, n_inputs, first_temp, outputs, None, &mut read);
    body(
        ops,
        n_inputs,
        first_temp,
        outputs,
        Some(&read),
        &mut vec![false; 256],
    )
}

/// One pass of [`emit`]: with `stored` None every result is stored; `read` collects the
/// registers loaded from memory.
fn body(
    ops: &[Inst<u8>],
    n_inputs: usize,
    first_temp: usize,
    outputs: &[u8],
    stored: Option<&[bool]>,
    read: &mut [bool],
) -> Vec<u8> {
    let calls = ops
        .iter()
        .any(|i| matches!(i, Inst::Powi(..) | Inst::Powf(..) | Inst::Call(..)));
    let mut a = Asm {
        code: Vec::with_capacity(16 * ops.len() + 32),
        saved: calls,
    };
    if calls {
        // push rbx; push r12; push r13 (the stack is then 16-byte aligned for calls);
        // mov rbx, rdi; mov r12, rsi; mov r13, rdx.
        a.bytes(&[0x53, 0x41, 0x54, 0x41, 0x55]);
        a.bytes(&[0x48, 0x89, 0xFB, 0x49, 0x89, 0xF4, 0x49, 0x89, 0xD5]);
    }
    let at = |r: u8| -> (Base, usize) {
        let r = r as usize;
        if r < n_inputs {
            (Base::Inputs, r)
        } else {
            (Base::Regs, r)
        }
    };
    // The register whose value xmm0 holds, to skip reloading it.
    let mut in_xmm0: Option<u8> = None;
    let load = |a: &mut Asm, in_xmm0: &mut Option<u8>, read: &mut [bool], xmm: u8, r: u8| {
        if xmm == 0 && *in_xmm0 == Some(r) {
            return;
        }
        read[r as usize] = true;
        let (base, i) = at(r);
        a.sse_memory(MOVSD_LOAD, xmm, base, i);
        if xmm == 0 {
            *in_xmm0 = Some(r);
        }
    };
    // `op xmm0, r` where xmm0 holds x: by register when r is x.
    let with = |a: &mut Asm, read: &mut [bool], op: u8, x: Option<u8>, r: u8| {
        if x == Some(r) {
            a.sse_xmm0(op);
            return;
        }
        read[r as usize] = true;
        let (base, i) = at(r);
        a.sse_memory(op, 0, base, i);
    };
    for (k, inst) in ops.iter().enumerate() {
        let dst = first_temp + k;
        match *inst {
            Inst::Add(x, y) | Inst::Sub(x, y) | Inst::Mul(x, y) | Inst::Div(x, y) => {
                let op = match inst {
                    Inst::Add(..) => ADDSD,
                    Inst::Sub(..) => SUBSD,
                    Inst::Mul(..) => MULSD,
                    _ => DIVSD,
                };
                load(&mut a, &mut in_xmm0, read, 0, x);
                with(&mut a, read, op, Some(x), y);
            }
            Inst::Neg(x) => {
                load(&mut a, &mut in_xmm0, read, 0, x);
                // movq rax, xmm0; btc rax, 63; movq xmm0, rax: the sign bit flipped, as `-x`.
                a.bytes(&[0x66, 0x48, 0x0F, 0x7E, 0xC0]);
                a.bytes(&[0x48, 0x0F, 0xBA, 0xF8, 0x3F]);
                a.bytes(&[0x66, 0x48, 0x0F, 0x6E, 0xC0]);
            }
            Inst::Powi(x, n) => {
                load(&mut a, &mut in_xmm0, read, 0, x);
                a.edi(n as u32);
                a.call(call_powi as extern "C" fn(f64, i32) -> f64 as usize);
            }
            Inst::Powf(x, y) => {
                load(&mut a, &mut in_xmm0, read, 0, x);
                load(&mut a, &mut in_xmm0, read, 1, y);
                a.call(call_pow as extern "C" fn(f64, f64) -> f64 as usize);
            }
            Inst::Call(f, x) => {
                load(&mut a, &mut in_xmm0, read, 0, x);
                let id = Func::ALL.iter().position(|&g| g == f).unwrap_or(usize::MAX);
                a.edi(u32::try_from(id).unwrap_or(u32::MAX));
                a.call(call_func as extern "C" fn(u32, f64) -> f64 as usize);
            }
            Inst::MulAdd(x, y, z) | Inst::MulSub(x, y, z) => {
                // x*y ± z: the product rounded, then the sum (no FMA), as the interpreter.
                load(&mut a, &mut in_xmm0, read, 0, x);
                with(&mut a, read, MULSD, Some(x), y);
                let op = if matches!(inst, Inst::MulAdd(..)) {
                    ADDSD
                } else {
                    SUBSD
                };
                // xmm0 holds the product now, not x.
                with(&mut a, read, op, None, z);
            }
            Inst::SubMul(x, y, z) => {
                // z − x*y: xmm0 = x*y, xmm1 = z, xmm1 −= xmm0, movapd xmm0, xmm1.
                load(&mut a, &mut in_xmm0, read, 0, x);
                with(&mut a, read, MULSD, Some(x), y);
                load(&mut a, &mut in_xmm0, read, 1, z);
                a.bytes(&[0xF2, 0x0F, 0x5C, 0xC8]);
                a.bytes(&[0x66, 0x0F, 0x28, 0xC1]);
            }
        }
        if stored.is_none_or(|s| s[dst]) {
            a.sse_memory(MOVSD_STORE, 0, Base::Regs, dst);
        }
        // An output is written as soon as it is computed.
        for (j, &r) in outputs.iter().enumerate() {
            if r as usize == dst {
                a.sse_memory(MOVSD_STORE, 0, Base::Outputs, j);
            }
        }
        in_xmm0 = u8::try_from(dst).ok();
    }
    // Outputs that are inputs or constants.
    for (j, &r) in outputs.iter().enumerate() {
        if (r as usize) < first_temp {
            load(&mut a, &mut in_xmm0, read, 0, r);
            a.sse_memory(MOVSD_STORE, 0, Base::Outputs, j);
        }
    }
    if calls {
        // pop r13; pop r12; pop rbx.
        a.bytes(&[0x41, 0x5D, 0x41, 0x5C, 0x5B]);
    }
    a.code.push(0xC3); // ret
    a.code
}
