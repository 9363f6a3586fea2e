//! Software prefetch: a hint that a cache line will soon be read. It reads nothing and
//! cannot fault, so any address may be given.

/// Asks for the line holding `p` to be brought into every cache level.
#[inline(always)]
pub fn line<T>(p: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: `_mm_prefetch` is unsafe only for needing SSE, which every x86-64 processor
    // has; PREFETCHT0 never faults, whatever the address.
    unsafe {
        std::arch::x86_64::_mm_prefetch(p.cast::<i8>(), std::arch::x86_64::_MM_HINT_T0);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}
