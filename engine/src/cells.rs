//! Cell lists: columns periodic in x, rows that grow upward as disks climb (open box) or
//! wrap (periodic box). Cells are at least one diameter on a side, so two touching disks
//! are always in the same or adjacent cells; each cell keeps a doubly linked list of its
//! disks so moving a disk costs O(1) and allocates nothing.

use serde::{Deserialize, Serialize};

/// Marks the end of a list.
pub const NONE: u32 = u32::MAX;

/// Cell geometry and membership.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Cells {
    /// Number of columns (≥ 3) and their width L_x / nx ≥ σ.
    pub nx: usize,
    pub cell_w: f64,
    /// Number of rows currently allocated and their height ≥ σ.
    pub nz: usize,
    pub cell_h: f64,
    /// Rows wrap around (periodic box) instead of growing.
    pub periodic_z: bool,
    /// Box width, and height of a periodic box (the exact upper walls of the last cells).
    pub width: f64,
    pub height: f64,
    /// First disk of each cell, row-major (`row * nx + col`).
    head: Vec<u32>,
    next: Vec<u32>,
    prev: Vec<u32>,
    /// The cell of each disk.
    cell: Vec<u32>,
    /// (column, row) of each disk's cell: `cell` split once when the disk moves, so the
    /// event loop never divides by `nx` (a division is tens of cycles on the critical path
    /// of every prediction). Derived from `cell`, so not saved: see [`Cells::restore_coords`].
    #[serde(skip)]
    coords: Vec<[u32; 2]>,
}

impl Cells {
    /// Cells for `n` disks of diameter `sigma` in a box of width `width`; `height` set means a
    /// periodic box of that height, otherwise rows start at z = 0 and grow on demand.
    pub fn new(n: usize, sigma: f64, width: f64, height: Option<f64>) -> Cells {
        let nx = ((width / sigma).floor() as usize).max(3);
        let (nz, cell_h, periodic_z) = match height {
            Some(h) => {
                let nz = ((h / sigma).floor() as usize).max(3);
                (nz, h / nz as f64, true)
            }
            None => (4, sigma, false),
        };
        Cells {
            nx,
            cell_w: width / nx as f64,
            nz,
            cell_h,
            periodic_z,
            width,
            height: height.unwrap_or(f64::INFINITY),
            head: vec![NONE; nx * nz],
            next: vec![NONE; n],
            prev: vec![NONE; n],
            cell: vec![NONE; n],
            coords: vec![[NONE; 2]; n],
        }
    }

    /// Column and row of a point (x in [0, L_x]; in an open box row 0 extends down to −∞).
    pub fn locate(&self, x: f64, z: f64) -> (usize, usize) {
        let col = ((x / self.cell_w).floor().max(0.0) as usize).min(self.nx - 1);
        let row = (z / self.cell_h).floor().max(0.0) as usize;
        let row = if self.periodic_z {
            row.min(self.nz - 1)
        } else {
            row
        };
        (col, row)
    }

    /// Ensures that `row` exists (open box).
    pub fn grow_to(&mut self, row: usize) {
        if row >= self.nz {
            let new_nz = (row + 1).max(self.nz + self.nz / 2);
            self.head.resize(new_nz * self.nx, NONE);
            self.nz = new_nz;
        }
    }

    #[inline]
    pub fn index(&self, col: usize, row: usize) -> usize {
        row * self.nx + col
    }

    /// (column, row) of disk i.
    #[inline]
    pub fn cell_of(&self, i: usize) -> (usize, usize) {
        let [col, row] = self.coords[i];
        (col as usize, row as usize)
    }

    /// Rebuilds the (column, row) of every disk from its cell index (after deserialising,
    /// which does not store them).
    pub fn restore_coords(&mut self) {
        let nx = self.nx;
        self.coords = self
            .cell
            .iter()
            .map(|&c| {
                if c == NONE {
                    [NONE; 2]
                } else {
                    let c = c as usize;
                    [(c % nx) as u32, (c / nx) as u32]
                }
            })
            .collect();
    }

    pub fn insert(&mut self, i: usize, col: usize, row: usize) {
        self.grow_to(row);
        let c = self.index(col, row);
        let h = self.head[c];
        self.next[i] = h;
        self.prev[i] = NONE;
        if h != NONE {
            self.prev[h as usize] = i as u32;
        }
        self.head[c] = i as u32;
        self.cell[i] = c as u32;
        self.coords[i] = [col as u32, row as u32];
    }

    pub fn remove(&mut self, i: usize) {
        let (p, n) = (self.prev[i], self.next[i]);
        if p != NONE {
            self.next[p as usize] = n;
        } else {
            self.head[self.cell[i] as usize] = n;
        }
        if n != NONE {
            self.prev[n as usize] = p;
        }
        self.cell[i] = NONE;
        self.coords[i] = [NONE; 2];
    }

    /// Moves disk i to another cell.
    pub fn move_to(&mut self, i: usize, col: usize, row: usize) {
        self.remove(i);
        self.insert(i, col, row);
    }

    /// Calls `f` for every disk in the 3×3 block of cells around (col, row), including the
    /// centre cell; columns wrap, rows wrap in a periodic box and are clipped in an open one.
    /// Order: rows from below, columns from the left, each cell's list from its head (the
    /// order decides which of two exactly simultaneous contacts is taken).
    #[inline]
    pub fn for_neighbours(&self, col: usize, row: usize, mut f: impl FnMut(usize)) {
        let nx = self.nx;
        let cols = [
            if col == 0 { nx - 1 } else { col - 1 },
            col,
            if col + 1 == nx { 0 } else { col + 1 },
        ];
        let (rows, first, end) = if self.periodic_z {
            let below = if row == 0 { self.nz - 1 } else { row - 1 };
            let above = if row + 1 == self.nz { 0 } else { row + 1 };
            ([below, row, above], 0, 3)
        } else {
            let first = usize::from(row == 0);
            let end = if row + 1 < self.nz { 3 } else { 2 };
            ([row.wrapping_sub(1), row, row + 1], first, end)
        };
        for &r in &rows[first..end] {
            let heads = &self.head[r * nx..(r + 1) * nx];
            for &c in &cols {
                let mut j = heads[c];
                while j != NONE {
                    f(j as usize);
                    j = self.next[j as usize];
                }
            }
        }
    }

    /// Lower and upper x of a column, lower and upper z of a row (an open box's row 0
    /// reaches down to −∞).
    #[inline]
    pub fn bounds(&self, col: usize, row: usize) -> (f64, f64, f64, f64) {
        let x0 = col as f64 * self.cell_w;
        let x1 = if col + 1 == self.nx {
            self.width
        } else {
            (col + 1) as f64 * self.cell_w
        };
        let z0 = if row == 0 && !self.periodic_z {
            f64::NEG_INFINITY
        } else {
            row as f64 * self.cell_h
        };
        let z1 = if self.periodic_z && row + 1 == self.nz {
            self.height
        } else {
            (row + 1) as f64 * self.cell_h
        };
        (x0, x1, z0, z1)
    }

    /// Number of rows that hold or have held disks (memory in use).
    pub fn rows(&self) -> usize {
        self.nz
    }

    /// Bytes allocated for the lists.
    pub fn memory_bytes(&self) -> usize {
        4 * (self.head.capacity()
            + self.next.capacity()
            + self.prev.capacity()
            + self.cell.capacity()
            + 2 * self.coords.capacity())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbours_wrap_in_x_and_clip_in_z() {
        let mut cells = Cells::new(4, 1.0, 5.0, None);
        cells.insert(0, 0, 0);
        cells.insert(1, 4, 0);
        cells.insert(2, 2, 0);
        cells.insert(3, 0, 1);
        let mut seen = vec![];
        cells.for_neighbours(0, 0, |j| seen.push(j));
        seen.sort();
        assert_eq!(seen, vec![0, 1, 3]);
        cells.move_to(3, 2, 9);
        assert!(cells.rows() >= 10);
        let mut seen = vec![];
        cells.for_neighbours(0, 0, |j| seen.push(j));
        seen.sort();
        assert_eq!(seen, vec![0, 1]);
        assert_eq!(cells.cell_of(3), (2, 9));
    }
}
