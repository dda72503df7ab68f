//! The firmware never allocates: a counting global allocator watches thousands of control
//! and servo ticks (every attack the firmware has, in later issues too).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use firmware::attack::{Budget, NoAttack};
use firmware::controller::{Controller, ControllerConfig, Tick};
use firmware::demo::{random_observation, random_victim};
use firmware::pod::F32Pod;
use firmware::policy::{Policy, VictimBody};
use firmware::rng::FirmwareRng;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator, only counting calls.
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

/// Allocations made by `f` on this thread's watch (the test runs alone in its binary).
fn allocations_during(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    f();
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

#[test]
fn control_and_servo_ticks_never_allocate() {
    let mut flat = vec![0.0f32; VictimBody::LEN];
    random_victim(VictimBody::from_flat_mut(&mut flat).unwrap(), &mut FirmwareRng::seed_from_u64(5));
    let policy = Policy::new(VictimBody::from_flat(&flat).unwrap()).unwrap();
    let mut c = Controller::new(policy, ControllerConfig::paper(80.0)).unwrap();
    let mut rng = FirmwareRng::seed_from_u64(6);
    let budget = Budget::normalised(0.1);
    let mut checksum = 0.0f32;
    let n = allocations_during(|| {
        for t in 0..8000u64 {
            let obs = random_observation(&mut rng);
            let out = c.step(Tick(t), &obs, &mut NoAttack, &budget, &mut rng);
            checksum += out.torques.0[0];
        }
    });
    assert!(checksum.is_finite());
    assert_eq!(c.status().control_ticks, 2000);
    assert_eq!(n, 0, "{n} allocations in 8000 servo / 2000 control ticks");
}
