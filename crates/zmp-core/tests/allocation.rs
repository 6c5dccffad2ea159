//! The per-cycle calls allocate nothing (counted by a global allocator in this test binary).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use zmp_core::{
    preview_input, AxisGenerator, CartState, InverseSystem, PreviewGains, PreviewParams,
    ReferenceTrack, StepPlan, TauSearch,
};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn control_cycle_calls_do_not_allocate() {
    let gains = PreviewGains::new(&PreviewParams::default()).unwrap();
    let plan = StepPlan::fig5();
    let track = ReferenceTrack::from_fn(0.005, 6.0, |t| plan.sagittal(t)).unwrap();
    let mut gen = AxisGenerator::new(&gains, CartState::default());
    let mut inv = InverseSystem::stabilized(&gains, [0.95, 0.951, 0.0]).unwrap();
    let search = TauSearch {
        window: 1.0,
        backward: 0.0,
    };
    let mut checksum = 0.0;
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for k in 0..2000 {
        let tau = k as f64 * 0.005;
        let uref = preview_input(&gains, &track, tau);
        let uaux = inv.step(0.01 * (k as f64 * 0.05).sin());
        gen.step(uref + uaux);
        checksum += track.value(tau) + gen.state().x;
        if k % 100 == 0 {
            inv.reset();
            if let zmp_core::TauOutcome::Found(t) = search.find(&gains, &track, tau, uref + uaux) {
                checksum += t;
            }
        }
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(checksum.is_finite());
    assert_eq!(after - before, 0, "allocations during the control cycle");
}
