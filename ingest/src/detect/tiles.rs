//! The tiles of the canvas in which the classical detector works on a frame at full
//! resolution: those within 2 px of where the frame at half resolution differs from the
//! background, and those its boxes' refinements read. Everything else of a frame is the
//! background and is never warped.

/// Canvas pixels per side of a tile (the warp region's bands are this tall too).
pub const TILE_PX: usize = 16;

/// A set of tiles over a canvas of `width` × `height` pixels (the last row and column
/// of tiles may be cut by its border).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tiles {
    pub cols: usize,
    pub rows: usize,
    width: usize,
    height: usize,
    on: Vec<bool>,
}

impl Tiles {
    /// No tile of the canvas.
    pub fn none(width: usize, height: usize) -> Tiles {
        let (cols, rows) = (width.div_ceil(TILE_PX), height.div_ceil(TILE_PX));
        Tiles {
            cols,
            rows,
            width,
            height,
            on: vec![false; cols * rows],
        }
    }

    /// Every tile of the canvas.
    pub fn all(width: usize, height: usize) -> Tiles {
        let mut t = Tiles::none(width, height);
        t.on.fill(true);
        t
    }

    pub fn is_on(&self, tx: usize, ty: usize) -> bool {
        self.on[ty * self.cols + tx]
    }

    pub fn count(&self) -> usize {
        self.on.iter().filter(|&&o| o).count()
    }

    /// Takes in the tile holding pixel `(x, y)`; a pixel off the canvas is ignored.
    pub fn mark(&mut self, x: i64, y: i64) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            self.on[(y as usize / TILE_PX) * self.cols + x as usize / TILE_PX] = true;
        }
    }

    /// The tiles of `self` that `done` does not hold.
    pub fn minus(&self, done: &Tiles) -> Tiles {
        let mut out = self.clone();
        for (o, &d) in out.on.iter_mut().zip(&done.on) {
            *o &= !d;
        }
        out
    }

    pub fn add(&mut self, other: &Tiles) {
        for (o, &d) in self.on.iter_mut().zip(&other.on) {
            *o |= d;
        }
    }

    /// The pixel columns `x0..x1` of the runs of tiles in tile row `ty`, cut at the
    /// canvas's border.
    pub fn column_runs(&self, ty: usize) -> Vec<(usize, usize)> {
        let mut runs = Vec::new();
        let mut tx = 0;
        while tx < self.cols {
            if !self.is_on(tx, ty) {
                tx += 1;
                continue;
            }
            let t0 = tx;
            while tx < self.cols && self.is_on(tx, ty) {
                tx += 1;
            }
            runs.push((t0 * TILE_PX, (tx * TILE_PX).min(self.width)));
        }
        runs
    }
}

/// The intersection of two sorted lists of disjoint ranges `start..end`.
pub fn intersect_runs(a: &[(usize, usize)], b: &[(usize, usize)]) -> Vec<(usize, usize)> {
    let (mut i, mut j, mut out) = (0, 0, Vec::new());
    while i < a.len() && j < b.len() {
        let (s, e) = (a[i].0.max(b[j].0), a[i].1.min(b[j].1));
        if s < e {
            out.push((s, e));
        }
        if a[i].1 < b[j].1 {
            i += 1;
        } else {
            j += 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_hold_the_pixels_marked_and_give_their_column_runs() {
        // 100 x 50 px: 7 x 4 tiles, the last column and row cut.
        let mut t = Tiles::none(100, 50);
        assert_eq!((t.cols, t.rows), (7, 4));
        t.mark(0, 0);
        t.mark(99, 49);
        t.mark(-1, 3);
        t.mark(100, 3);
        assert_eq!(t.count(), 2);
        t.mark(20, 40);
        assert!(t.is_on(0, 0) && t.is_on(6, 3) && t.is_on(1, 2) && !t.is_on(1, 1));
        assert_eq!(t.column_runs(0), vec![(0, 16)]);
        assert_eq!(t.column_runs(2), vec![(16, 32)]);
        assert_eq!(t.column_runs(3), vec![(96, 100)]);
        assert_eq!(Tiles::all(100, 50).count(), 28);
        assert_eq!(Tiles::all(100, 50).column_runs(3), vec![(0, 100)]);
    }

    #[test]
    fn tiles_not_yet_done_are_the_difference() {
        let mut t = Tiles::none(160, 160);
        for i in 0..6 {
            t.mark(8, 8 + 16 * i);
        }
        let mut done = Tiles::none(160, 160);
        done.mark(8, 8);
        done.mark(100, 100);
        let left = t.minus(&done);
        assert_eq!(left.count(), 5);
        assert!(!left.is_on(0, 0) && left.is_on(0, 1));
        done.add(&left);
        assert_eq!(done.count(), 7);
    }

    #[test]
    fn runs_intersect() {
        assert_eq!(
            intersect_runs(&[(0, 10), (20, 30)], &[(5, 25), (28, 40)]),
            vec![(5, 10), (20, 25), (28, 30)]
        );
        assert!(intersect_runs(&[(0, 5)], &[(5, 9)]).is_empty());
    }
}
