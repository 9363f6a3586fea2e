//! Choosing between two values without a branch, where which one wins is as good as random
//! from one call to the next (the event tree's walk up from a leaf) and a mispredicted
//! branch, or a load through the chosen index, costs more than computing both.
//!
//! `if c { a } else { b }`, even through `std::hint::select_unpredictable`, is often
//! compiled by LLVM's x86 back end into a branch (always for a `u128`, in loops for a
//! `u64`: its cmov-to-branch conversion ignores the hint). Here the condition becomes an
//! all-ones-or-zero mask that LLVM cannot see through, and the words are blended with it.
//! The same barrier keeps two unpredictable conditions in one branch ([`both`]).

/// `x` unchanged, passed through an empty `asm!` block that keeps it in a register: LLVM
/// cannot see that it is a comparison's mask, so it cannot turn the blend into a select.
/// No instruction is emitted.
#[inline(always)]
fn opaque(mut x: u64) -> u64 {
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    // SAFETY: the template is a comment; it reads and writes only the register holding x.
    unsafe {
        std::arch::asm!("/* {0} */", inout(reg) x, options(pure, nomem, nostack, preserves_flags));
    }
    x
}

/// All ones if `c`, else zero.
#[inline(always)]
fn mask(c: bool) -> u64 {
    opaque(u64::from(c).wrapping_neg())
}

/// `a & b` with both evaluated, for one branch on two conditions: LLVM cannot see through
/// the mask to split it back into two branches (it does so with a plain `a & b`).
#[inline(always)]
pub fn both(a: bool, b: bool) -> bool {
    opaque(u64::from(a) & u64::from(b)) != 0
}

/// `if c { a } else { b }` on 64-bit words.
#[inline(always)]
pub fn word(c: bool, a: u64, b: u64) -> u64 {
    b ^ ((a ^ b) & mask(c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn selects_the_word_asked_for() {
        assert_eq!(word(true, 7, u64::MAX), 7);
        assert_eq!(word(false, 7, u64::MAX), u64::MAX);
    }

    #[test]
    fn both_is_and() {
        for (a, b) in [(false, false), (false, true), (true, false), (true, true)] {
            assert_eq!(both(a, b), a && b);
        }
    }
}
