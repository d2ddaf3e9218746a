//! Build-only check that `tsubu-core` (with `default-features = false, features = ["libm"]`)
//! pulls in nothing from `std`.
//!
//! This crate is `#![no_std]` and provides its own `#[panic_handler]` and `#[global_allocator]`.
//! If any dependency linked `std`, the build would fail with a duplicate `panic_impl` lang item
//! (or a second global allocator). It is not a workspace member (its own profiles set
//! `panic = "abort"`); build it with
//!
//! ```text
//! cargo build --manifest-path nostd-check/Cargo.toml --release
//! ```
//!
//! The core allocates only at world creation (capacities are fixed), so a bump allocator over a
//! fixed static arena that never frees is enough.
#![no_std]

use core::alloc::{GlobalAlloc, Layout};
use core::cell::UnsafeCell;
use core::sync::atomic::{AtomicUsize, Ordering};

use tsubu_core::{Material, ParticleSpec, Wall, WallMotion, WallShape, World, WorldConfig, V3};

/// Bytes of the static arena.
const ARENA_BYTES: usize = 1 << 20;

/// A bump allocator over a fixed static arena; `dealloc` is a no-op.
struct Arena {
    mem: UnsafeCell<[u8; ARENA_BYTES]>,
    used: AtomicUsize,
}

// SAFETY: the arena hands out disjoint ranges (reserved with a compare-exchange on `used`) and
// never touches the bytes itself.
unsafe impl Sync for Arena {}

// SAFETY: every returned pointer is aligned to `layout.align()`, points to `layout.size()` bytes
// inside the arena that no other allocation overlaps, and stays valid forever.
unsafe impl GlobalAlloc for Arena {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let base = self.mem.get() as usize;
        let mut used = self.used.load(Ordering::Relaxed);
        loop {
            let Some(start) = (base + used).checked_next_multiple_of(layout.align()) else {
                return core::ptr::null_mut();
            };
            let Some(end) = (start - base).checked_add(layout.size()) else {
                return core::ptr::null_mut();
            };
            if end > ARENA_BYTES {
                return core::ptr::null_mut();
            }
            match self
                .used
                .compare_exchange_weak(used, end, Ordering::Relaxed, Ordering::Relaxed)
            {
                Ok(_) => return start as *mut u8,
                Err(now) => used = now,
            }
        }
    }

    unsafe fn dealloc(&self, _ptr: *mut u8, _layout: Layout) {}
}

#[global_allocator]
static ALLOCATOR: Arena = Arena {
    mem: UnsafeCell::new([0; ARENA_BYTES]),
    used: AtomicUsize::new(0),
};

#[panic_handler]
fn panic(_info: &core::panic::PanicInfo) -> ! {
    loop {
        core::hint::spin_loop();
    }
}

fn two_spheres(steps: u32) -> tsubu_core::Result<u64> {
    let r = 0.001;
    let lo = V3::new(0.0, 0.0, 0.0);
    let hi = V3::new(0.01, 0.01, 0.01);
    let mut w = World::new(WorldConfig::new(1e-5, lo, hi, r, 2))?;
    let m = w.add_material(Material::new(5e6, 0.3, 2500.0))?;
    w.add_wall(Wall {
        shape: WallShape::Plane {
            point: lo,
            normal: V3::new(0.0, 0.0, 1.0),
        },
        material: m,
        motion: WallMotion::default(),
    })?;
    // One sphere resting just inside the floor, one falling onto it slightly off-axis.
    w.add_particle(ParticleSpec::at(V3::new(0.005, 0.005, 0.00099), r, m))?;
    let mut top = ParticleSpec::at(V3::new(0.0052, 0.005, 0.0031), r, m);
    top.velocity = V3::new(0.0, 0.0, -0.5);
    w.add_particle(top)?;
    w.run(steps as u64)?;
    Ok(w.state_hash())
}

/// Create a world with a floor and two spheres, step it `steps` times and return
/// [`World::state_hash`] (0 if anything failed).
#[no_mangle]
pub extern "C" fn tsubu_nostd_check(steps: u32) -> u64 {
    two_spheres(steps).unwrap_or(0)
}
