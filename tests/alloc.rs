//! The simulator's step loop allocates nothing (checked with a counting allocator).

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use uio_fdi::scenario::{ClosedLoop, Scenario};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn step_loop_does_not_allocate() {
    let sc = Scenario::load(Path::new("designs/scenarios/paper.yaml")).unwrap();
    let mut sim = ClosedLoop::new(&sc, 0);
    let first = sim.next().unwrap().unwrap();
    let before = ALLOCS.load(Ordering::Relaxed);
    let mut n = 1;
    let mut checksum = first.x.sum();
    for s in sim.by_ref() {
        checksum += s.unwrap().x.sum();
        n += 1;
    }
    let after = ALLOCS.load(Ordering::Relaxed);
    assert_eq!(n, sc.n_samples());
    assert!(checksum.is_finite());
    assert_eq!(after - before, 0, "allocations inside the step loop");
}
