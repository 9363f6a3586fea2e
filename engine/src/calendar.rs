//! The event queue as a calendar (Paul, J. Comput. Phys. 221, 615 (2007)): one pending
//! event time per disk, filed by time into buckets of width Δ, only the current bucket
//! kept in order.
//!
//! - Bucket b holds the times t with ⌊t/Δ⌋ = b (a monotone function of t, so every event of
//!   an earlier bucket is earlier). The current bucket's events are in a binary heap,
//!   ordered exactly by (time, disk) as the tree of [`crate::queue`] orders them; the next
//!   `n_slots` − 1 buckets are unordered doubly linked lists, in a ring of slots; later
//!   events wait in an overflow list, sorted into the ring each time it comes round.
//! - Setting a disk's time unlinks it from where it was (O(1) in a list, O(log m) in the
//!   heap of m events) and files it anew; when the heap empties, the next non-empty
//!   bucket's list is heaped. With Δ chosen so that a bucket holds a few events, a set costs
//!   O(1) on average whatever N, and touches a few cache lines instead of a path of log₂N
//!   tree nodes.
//! - Δ affects the cost only, never the order: it is re-chosen from the pending times when
//!   the queue is built and when the clock rebases.

/// No disk (end of a list).
const NONE: u32 = u32::MAX;
/// `slot` of a disk held in the heap.
const IN_HEAP: u32 = u32::MAX;
/// Pending events per bucket aimed at when Δ is chosen.
const PER_BUCKET: f64 = 4.0;

/// Pending event times in a calendar of buckets.
#[derive(Debug, Clone)]
pub struct Calendar {
    /// 1/Δ.
    inv_width: f64,
    /// Buckets in the ring (a power of two); slot `n_slots` is the overflow list.
    n_slots: usize,
    /// The bucket whose events are in the heap.
    current: u64,
    /// Each disk's time.
    times: Vec<f64>,
    /// Where each disk is filed: a ring slot, the overflow (`n_slots`), or [`IN_HEAP`].
    slot: Vec<u32>,
    /// Each disk's neighbours in its list ([`NONE`] at the ends), or (`next`) its place in
    /// the heap.
    next: Vec<u32>,
    prev: Vec<u32>,
    /// First disk of each slot's list.
    heads: Vec<u32>,
    /// Events filed in the ring's lists (not the heap, not the overflow).
    n_listed: usize,
    /// The current bucket's disks, a binary min-heap on (time, disk).
    heap: Vec<u32>,
}

impl Calendar {
    /// A calendar for `n` events, all at +∞.
    pub fn new(n: usize) -> Calendar {
        Calendar::from_times(std::iter::repeat_n(f64::INFINITY, n))
    }

    /// A calendar holding these times (disk i at the i-th), with Δ chosen from them.
    pub fn from_times(times: impl IntoIterator<Item = f64>) -> Calendar {
        let times: Vec<f64> = times.into_iter().collect();
        let n = times.len();
        let n_slots = n.max(2).next_power_of_two();
        let mut cal = Calendar {
            inv_width: 1.0,
            n_slots,
            current: 0,
            times,
            slot: crate::hugepages::filled(IN_HEAP, n),
            next: crate::hugepages::filled(NONE, n),
            prev: crate::hugepages::filled(NONE, n),
            heads: vec![NONE; n_slots + 1],
            n_listed: 0,
            heap: Vec::new(),
        };
        cal.refile();
        cal
    }

    /// Chooses Δ from the pending times, so that about [`PER_BUCKET`] events fall in a
    /// bucket near the earliest one, and files every event anew.
    pub fn refile(&mut self) {
        let n = self.times.len();
        let earliest = self.times.iter().copied().fold(f64::INFINITY, f64::min);
        // The density of pending times just after the earliest, from the m-th gap.
        let mut gaps: Vec<f64> = self.times.iter().map(|&t| t - earliest).collect();
        let width = if n >= 2 && earliest.is_finite() {
            let m = (n / 16).clamp(1, n - 1);
            let (_, &mut gap, _) = gaps.select_nth_unstable_by(m, f64::total_cmp);
            PER_BUCKET * gap / m as f64
        } else {
            1.0
        };
        self.inv_width = if width > 0.0 && width.is_finite() {
            1.0 / width
        } else {
            1.0
        };
        self.heads.fill(NONE);
        self.heap.clear();
        self.n_listed = 0;
        self.current = if earliest.is_finite() {
            self.bucket(earliest)
        } else {
            0
        };
        for i in 0..n {
            self.file(i);
        }
    }

    /// The bucket of time t, ⌊t/Δ⌋ (t ≥ 0; +∞ saturates).
    #[inline]
    fn bucket(&self, t: f64) -> u64 {
        (t * self.inv_width) as u64
    }

    /// Sets disk i's time.
    #[inline]
    pub fn set(&mut self, i: usize, t: f64) {
        debug_assert!(t >= 0.0, "event times are ≥ 0, not {t}");
        self.unfile(i);
        self.times[i] = t;
        self.file(i);
    }

    /// The disk with the earliest time (the lower index on equal times) and that time.
    #[inline]
    pub fn min(&mut self) -> (usize, f64) {
        if self.times.is_empty() {
            return (0, f64::INFINITY);
        }
        while self.heap.is_empty() {
            self.advance();
        }
        let i = self.heap[0] as usize;
        (i, self.times[i])
    }

    /// Bytes allocated for the calendar.
    pub fn memory_bytes(&self) -> usize {
        8 * self.times.capacity()
            + 4 * (self.slot.capacity()
                + self.next.capacity()
                + self.prev.capacity()
                + self.heads.capacity()
                + self.heap.capacity())
    }

    /// Subtracts `shift` from every time (rebasing the clock) and files them anew.
    pub fn shift(&mut self, shift: f64) {
        for t in &mut self.times {
            *t -= shift;
        }
        self.refile();
    }

    /// Files disk i by its time: in the heap if in (or before) the current bucket, in a
    /// ring slot within `n_slots` buckets, in the overflow otherwise.
    #[inline]
    fn file(&mut self, i: usize) {
        let b = self.bucket(self.times[i]);
        if b <= self.current {
            self.push(i);
        } else if b - self.current < self.n_slots as u64 {
            self.link(i, (b as usize) & (self.n_slots - 1));
            self.n_listed += 1;
        } else {
            self.link(i, self.n_slots);
        }
    }

    /// Takes disk i out of wherever it is filed.
    #[inline]
    fn unfile(&mut self, i: usize) {
        let s = self.slot[i];
        if s == IN_HEAP {
            self.remove(self.next[i] as usize);
        } else {
            let (p, n) = (self.prev[i], self.next[i]);
            if p == NONE {
                self.heads[s as usize] = n;
            } else {
                self.next[p as usize] = n;
            }
            if n != NONE {
                self.prev[n as usize] = p;
            }
            if (s as usize) < self.n_slots {
                self.n_listed -= 1;
            }
        }
    }

    /// Puts disk i at the head of slot s's list.
    #[inline]
    fn link(&mut self, i: usize, s: usize) {
        let head = self.heads[s];
        self.slot[i] = s as u32;
        self.prev[i] = NONE;
        self.next[i] = head;
        if head != NONE {
            self.prev[head as usize] = i as u32;
        }
        self.heads[s] = i as u32;
    }

    /// Moves on to the next bucket: its list goes into the (empty) heap. Coming round to
    /// slot 0 sorts the overflow into the ring; with the ring empty, the calendar jumps to
    /// the overflow's earliest bucket.
    #[cold]
    fn advance(&mut self) {
        if self.n_listed == 0 {
            let mut earliest = u64::MAX;
            let mut k = self.heads[self.n_slots];
            while k != NONE {
                earliest = earliest.min(self.bucket(self.times[k as usize]));
                k = self.next[k as usize];
            }
            self.current = earliest;
            self.take_overflow();
            return;
        }
        self.current += 1;
        let s = (self.current as usize) & (self.n_slots - 1);
        if s == 0 {
            self.take_overflow();
        }
        let mut k = std::mem::replace(&mut self.heads[s], NONE);
        while k != NONE {
            let after = self.next[k as usize];
            self.n_listed -= 1;
            self.push(k as usize);
            k = after;
        }
    }

    /// Files anew every overflow event that now falls within the ring.
    fn take_overflow(&mut self) {
        let mut k = std::mem::replace(&mut self.heads[self.n_slots], NONE);
        while k != NONE {
            let after = self.next[k as usize];
            self.file(k as usize);
            k = after;
        }
    }

    /// Whether disk a's event comes before disk b's: earlier time, or equal times and the
    /// lower index (times are ≥ +0, whose bit patterns order as their values).
    #[inline(always)]
    fn before(&self, a: u32, b: u32) -> bool {
        let (ta, tb) = (
            self.times[a as usize].to_bits(),
            self.times[b as usize].to_bits(),
        );
        (ta, a) < (tb, b)
    }

    /// Puts disk i into the heap.
    #[inline]
    fn push(&mut self, i: usize) {
        self.slot[i] = IN_HEAP;
        self.heap.push(i as u32);
        self.sift_up(self.heap.len() - 1);
    }

    /// Takes the disk at heap position k out of the heap.
    #[inline]
    fn remove(&mut self, k: usize) {
        let last = self.heap.pop().expect("a disk in the heap");
        if k < self.heap.len() {
            self.heap[k] = last;
            self.next[last as usize] = k as u32;
            self.sift_down(k);
            self.sift_up(self.next[last as usize] as usize);
        }
    }

    fn sift_up(&mut self, mut k: usize) {
        let i = self.heap[k];
        while k > 0 {
            let parent = (k - 1) / 2;
            let p = self.heap[parent];
            if !self.before(i, p) {
                break;
            }
            self.heap[k] = p;
            self.next[p as usize] = k as u32;
            k = parent;
        }
        self.heap[k] = i;
        self.next[i as usize] = k as u32;
    }

    fn sift_down(&mut self, mut k: usize) {
        let len = self.heap.len();
        let i = self.heap[k];
        loop {
            let left = 2 * k + 1;
            if left >= len {
                break;
            }
            let right = left + 1;
            let child = if right < len && self.before(self.heap[right], self.heap[left]) {
                right
            } else {
                left
            };
            let c = self.heap[child];
            if !self.before(c, i) {
                break;
            }
            self.heap[k] = c;
            self.next[c as usize] = k as u32;
            k = child;
        }
        self.heap[k] = i;
        self.next[i as usize] = k as u32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// The earliest (time, index) of a reference list.
    fn earliest(times: &[f64]) -> (usize, f64) {
        times.iter().enumerate().fold(
            (0, f64::INFINITY),
            |acc, (j, &tj)| if tj < acc.1 { (j, tj) } else { acc },
        )
    }

    #[test]
    fn pops_in_order_with_ties_to_lower_index() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        let n = 1000;
        let mut cal = Calendar::new(n);
        let mut reference = vec![f64::INFINITY; n];
        for _ in 0..20_000 {
            let i = rng.random_range(0..n);
            // Coarse times make ties frequent.
            let t = (rng.random::<f64>() * 50.0).floor();
            cal.set(i, t);
            reference[i] = t;
            assert_eq!(cal.min(), earliest(&reference));
        }
    }

    /// An event loop's use: the earliest disk gets a later time, others are set too, now
    /// and then everything shifts; times spread over many ring lengths and the overflow.
    #[test]
    fn follows_an_event_loop() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(11);
        let n = 300;
        let mut reference: Vec<f64> = (0..n).map(|_| rng.random::<f64>()).collect();
        let mut cal = Calendar::from_times(reference.iter().copied());
        for step in 0..200_000 {
            let (i, now) = cal.min();
            assert_eq!((i, now), earliest(&reference), "step {step}");
            // Mostly short gaps, sometimes far beyond the ring, sometimes never.
            let gap = match rng.random_range(0..100) {
                0 => f64::INFINITY,
                1..=3 => rng.random::<f64>() * 1e3,
                _ => rng.random::<f64>() * 1e-2,
            };
            cal.set(i, now + gap);
            reference[i] = now + gap;
            if rng.random_range(0..2) == 0 {
                let j = rng.random_range(0..n);
                let t = now + rng.random::<f64>() * 0.1;
                cal.set(j, t);
                reference[j] = t;
            }
            if step % 50_000 == 49_999 {
                let shift = now.floor();
                cal.shift(shift);
                for t in &mut reference {
                    *t -= shift;
                }
            }
        }
    }

    #[test]
    fn all_infinite_and_single() {
        let mut cal = Calendar::new(3);
        assert_eq!(cal.min(), (0, f64::INFINITY));
        cal.set(2, 5.0);
        assert_eq!(cal.min(), (2, 5.0));
        cal.set(2, f64::INFINITY);
        assert_eq!(cal.min(), (0, f64::INFINITY));
        let mut one = Calendar::from_times([0.25]);
        assert_eq!(one.min(), (0, 0.25));
        one.set(0, 1e9);
        assert_eq!(one.min(), (0, 1e9));
    }
}
