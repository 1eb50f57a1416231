//! fmi2DoStep through the C API in a tight loop: the ESC FMU per step, the plant FMU per RK4
//! substep, each against a baseline measured in the same run (the same arithmetic called
//! directly in Rust, no FFI, no state machine). Also counts heap allocations inside the loops.
//!
//! `cargo bench -p fmu` (or `cargo run --release -p fmu --bench step`).

use std::alloc::{GlobalAlloc, Layout, System};
use std::hint::black_box;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

#[path = "../tests/common/mod.rs"]
mod common;

use fmi_sys::fmi2::*;
use fmu::ffi::*;
use fmu::slave::plant::PlantSystem;
use fmu::variables::{esc, plant, Kind};
use vocesc_core::esc::LinearInput;
use vocesc_core::{EscLaw, Plant};

/// Counts allocations so the loops can show they allocate nothing (bench binary only).
struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

fn instance(kind: Kind, model: &Path, dir: &Path) -> fmi2Component {
    common::initialized(c"bench", kind, model, dir)
}

fn main() {
    let model_path = common::model("mass_spring");
    let scratch = common::scratch("vocesc-fmu-bench-");
    let dir = scratch.path();
    let model = vocesc_core::Model::load(&model_path).expect("model");
    let h = model.period() / 100.0;

    // ESC: fmi2DoStep alone, and with the J/u exchange of a master around it.
    let c = instance(Kind::Esc, &model_path, &dir.join("esc"));
    let steps = 10_000_000u64;
    let j_vr = [esc::J as u32];
    let u_vr = [esc::u(0) as u32];
    let mut u = [0.0];
    unsafe { fmi2SetReal(c, j_vr.as_ptr(), 1, [1.5].as_ptr()) };
    let a0 = ALLOCS.load(Ordering::Relaxed);
    let t0 = Instant::now();
    for k in 0..steps {
        let st = unsafe { fmi2DoStep(c, black_box(k as f64 * h), h, 1) };
        debug_assert_eq!(st, 0);
        black_box(st);
    }
    let esc_ns = t0.elapsed().as_nanos() as f64 / steps as f64;
    let esc_allocs = ALLOCS.load(Ordering::Relaxed) - a0;
    unsafe { fmi2GetReal(c, u_vr.as_ptr(), 1, u.as_mut_ptr()) };
    black_box(u);
    unsafe { fmi2Reset(c) };
    unsafe {
        fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0);
        fmi2EnterInitializationMode(c);
        fmi2ExitInitializationMode(c);
    }
    let t0 = Instant::now();
    for k in 0..steps {
        unsafe {
            fmi2SetReal(c, j_vr.as_ptr(), 1, [black_box(1.5)].as_ptr());
            fmi2DoStep(c, k as f64 * h, h, 1);
            fmi2GetReal(c, u_vr.as_ptr(), 1, u.as_mut_ptr());
        }
        black_box(u);
    }
    let esc_exchange_ns = t0.elapsed().as_nanos() as f64 / steps as f64;
    unsafe { fmi2FreeInstance(c) };

    // Baseline: the same closed-form update called directly.
    let law = EscLaw::from_model(&model).expect("gains");
    let t0 = Instant::now();
    let mut u_hat = 0.0;
    let mut p0 = law.phase(0.0);
    for k in 0..steps {
        let p1 = law.phase(black_box((k + 1) as f64 * h));
        u_hat += law.increment(LinearInput { j0: 1.5, j1: 0.0 }, p0, p1);
        black_box(law.force(0, u_hat, law.dither_at(p1)));
        p0 = p1;
    }
    let base_ns = t0.elapsed().as_nanos() as f64 / steps as f64;

    // Plant: fmi2DoStep with the default substeps, per substep.
    let c = instance(Kind::Plant, &model_path, &dir.join("plant"));
    let mut substeps = [0i32];
    unsafe {
        fmi2GetInteger(
            c,
            [plant::SUBSTEPS as u32].as_ptr(),
            1,
            substeps.as_mut_ptr(),
        )
    };
    let m = substeps[0] as u64;
    let psteps = 1_000_000u64;
    unsafe { fmi2SetReal(c, [plant::u(0) as u32].as_ptr(), 1, [20.0].as_ptr()) };
    let a0 = ALLOCS.load(Ordering::Relaxed);
    let t0 = Instant::now();
    for k in 0..psteps {
        black_box(unsafe { fmi2DoStep(c, k as f64 * h, h, 1) });
    }
    let plant_ns = t0.elapsed().as_nanos() as f64 / (psteps * m) as f64;
    let plant_allocs = ALLOCS.load(Ordering::Relaxed) - a0;
    unsafe { fmi2FreeInstance(c) };

    let values = model.resolve_parameters(&|_| None).unwrap();
    let mut sys = PlantSystem::new(Plant::with_parameters(&model, &values).unwrap());
    sys.u0[0] = 20.0;
    let mut x = vec![3.0, 0.0];
    let t0 = Instant::now();
    for k in 0..psteps {
        sys.advance(k as f64 * h, h, m as u32, black_box(&mut x));
    }
    let plant_base_ns = t0.elapsed().as_nanos() as f64 / (psteps * m) as f64;
    black_box(&x);

    println!("ESC FMU   fmi2DoStep                      {esc_ns:7.1} ns/step   ({steps} steps, {esc_allocs} allocations)");
    println!("ESC FMU   SetReal J + DoStep + GetReal u  {esc_exchange_ns:7.1} ns/step");
    println!(
        "baseline  closed-form update in Rust      {base_ns:7.1} ns/step   (FMU/baseline = {:.2})",
        esc_ns / base_ns
    );
    println!("plant FMU fmi2DoStep, {m} RK4 substeps     {plant_ns:7.1} ns/substep ({psteps} steps, {plant_allocs} allocations)");
    println!("baseline  PlantSystem::advance in Rust    {plant_base_ns:7.1} ns/substep (FMU/baseline = {:.2})", plant_ns / plant_base_ns);
}
