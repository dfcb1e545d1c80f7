//! Binary masks as bits (64 pixels to a word, row by row) and the classical detector's
//! morphology on them: the opening by a 3×3 square and the closing by OpenCV's 5×5
//! ellipse, zero outside the mask, as `imgproc::morphology_ex` computes them on bytes
//! (tested against it), at a word's cost for 64 pixels.

/// A binary mask of `width` × `height` pixels.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BitMask {
    pub width: usize,
    pub height: usize,
    /// Words per row; the bits beyond `width` in a row's last word stay 0.
    pub stride: usize,
    pub words: Vec<u64>,
}

impl BitMask {
    pub fn new(width: usize, height: usize) -> BitMask {
        let stride = width.div_ceil(64);
        BitMask {
            width,
            height,
            stride,
            words: vec![0; stride * height],
        }
    }

    /// Sets pixel `(x, y)`.
    pub fn set(&mut self, x: usize, y: usize) {
        self.words[y * self.stride + x / 64] |= 1 << (x % 64);
    }

    pub fn get(&self, x: usize, y: usize) -> bool {
        self.words[y * self.stride + x / 64] >> (x % 64) & 1 != 0
    }

    /// The mask of the non-zero bytes of `bytes` (row-major, `width` wide).
    pub fn from_bytes(bytes: &[u8], width: usize) -> BitMask {
        let height = bytes.len() / width.max(1);
        let mut m = BitMask::new(width, height);
        for (y, row) in bytes.chunks_exact(width).enumerate() {
            for (x, _) in row.iter().enumerate().filter(|(_, b)| **b != 0) {
                m.set(x, y);
            }
        }
        m
    }

    /// Writes 255 for set pixels and 0 for the others into `out` (row-major, `width`
    /// wide), skipping empty words.
    pub fn write_bytes(&self, out: &mut [u8]) {
        out.fill(0);
        for y in 0..self.height {
            let row = &mut out[y * self.width..(y + 1) * self.width];
            for (k, &w) in self.words[y * self.stride..(y + 1) * self.stride]
                .iter()
                .enumerate()
            {
                let mut w = w;
                while w != 0 {
                    let j = w.trailing_zeros() as usize;
                    row[k * 64 + j] = 255;
                    w &= w - 1;
                }
            }
        }
    }

    /// `self & !other`.
    pub fn and_not(&self, other: &BitMask) -> BitMask {
        let mut out = self.clone();
        for (o, &b) in out.words.iter_mut().zip(&other.words) {
            *o &= !b;
        }
        out
    }

    fn row(&self, y: usize) -> &[u64] {
        &self.words[y * self.stride..(y + 1) * self.stride]
    }

    /// Each row combined with itself shifted by 1..=`r` pixels either way: AND (erosion)
    /// or OR (dilation) over the pixels within `r` along the row, 0 beyond its ends.
    fn horizontal(&self, r: usize, erode: bool) -> BitMask {
        let mut out = self.clone();
        if r == 0 {
            return out;
        }
        let last_mask = match self.width % 64 {
            0 => u64::MAX,
            b => (1u64 << b) - 1,
        };
        for y in 0..self.height {
            let src = self.row(y);
            let dst = &mut out.words[y * self.stride..(y + 1) * self.stride];
            for k in 0..self.stride {
                let (prev, next) = (
                    if k > 0 { src[k - 1] } else { 0 },
                    if k + 1 < self.stride { src[k + 1] } else { 0 },
                );
                let mut acc = src[k];
                // Most words are empty, and so are their neighbours.
                if acc == 0 && (erode || prev | next == 0) {
                    dst[k] = 0;
                    continue;
                }
                for s in 1..=r as u32 {
                    // Pixel x - s (bit j - s) and x + s (bit j + s).
                    let left = src[k] << s | prev >> (64 - s);
                    let right = src[k] >> s | next << (64 - s);
                    acc = if erode {
                        acc & left & right
                    } else {
                        acc | left | right
                    };
                }
                dst[k] = acc;
            }
            dst[self.stride - 1] &= last_mask;
        }
        out
    }

    /// Each pixel combined over the rows within `r` above and below: AND or OR, 0
    /// beyond the first and last rows.
    fn vertical(&self, r: usize, erode: bool) -> BitMask {
        let mut out = self.clone();
        for y in 0..self.height {
            let dst = &mut out.words[y * self.stride..(y + 1) * self.stride];
            for dy in 1..=r {
                for yy in [y.checked_sub(dy), Some(y + dy).filter(|&v| v < self.height)] {
                    match yy {
                        Some(yy) => {
                            let src = &self.words[yy * self.stride..(yy + 1) * self.stride];
                            for (d, &s) in dst.iter_mut().zip(src) {
                                *d = if erode { *d & s } else { *d | s };
                            }
                        }
                        None if erode => dst.fill(0),
                        None => {}
                    }
                }
            }
        }
        out
    }

    /// Erosion (`erode`) or dilation by a rectangle `2 rx + 1` wide and `2 ry + 1` tall.
    fn rect(&self, rx: usize, ry: usize, erode: bool) -> BitMask {
        self.horizontal(rx, erode).vertical(ry, erode)
    }

    /// Erosion or dilation by the 5×5 ellipse: the union of a 5×3 and a 1×5 rectangle.
    fn ellipse5(&self, erode: bool) -> BitMask {
        let (mut a, b) = (self.rect(2, 1, erode), self.rect(0, 2, erode));
        for (x, &y) in a.words.iter_mut().zip(&b.words) {
            *x = if erode { *x & y } else { *x | y };
        }
        a
    }

    /// The opening by a 3×3 square, then the closing by the 5×5 ellipse.
    pub fn open3_close5(&self) -> BitMask {
        let opened = self.rect(1, 1, true).rect(1, 1, false);
        opened.ellipse5(false).ellipse5(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cvmat::{disk, morph};
    use opencv::core::{self, Mat, Point, Size};
    use opencv::imgproc;
    use opencv::prelude::*;

    fn opencv_open3_close5(bytes: &[u8], width: usize) -> Vec<u8> {
        let m = crate::cvmat::mat_from_slice(bytes, 1, bytes.len() / width).unwrap();
        let square = imgproc::get_structuring_element(
            imgproc::MORPH_RECT,
            Size::new(3, 3),
            Point::new(-1, -1),
        )
        .unwrap();
        let opened = morph(&m, imgproc::MORPH_OPEN, &square).unwrap();
        let closed: Mat = morph(&opened, imgproc::MORPH_CLOSE, &disk(5).unwrap()).unwrap();
        assert_eq!(closed.typ(), core::CV_8UC1);
        closed.data_bytes().unwrap().to_vec()
    }

    #[test]
    fn the_morphology_on_bits_is_opencvs_on_bytes() {
        // Widths across word boundaries, blobs of every size, touching the borders.
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for (width, height) in [(64, 20), (130, 41), (191, 7), (5, 9)] {
            for density in [2u64, 5, 8] {
                let mut bytes = vec![0u8; width * height];
                for _ in 0..width * height * density as usize / 40 {
                    let (x, y) = (next() as usize % width, next() as usize % height);
                    let (w, h) = (1 + next() as usize % 6, 1 + next() as usize % 5);
                    for yy in y..(y + h).min(height) {
                        for xx in x..(x + w).min(width) {
                            bytes[yy * width + xx] = 255;
                        }
                    }
                }
                let bits = BitMask::from_bytes(&bytes, width);
                let mut ours = vec![7u8; width * height];
                bits.open3_close5().write_bytes(&mut ours);
                assert_eq!(
                    ours,
                    opencv_open3_close5(&bytes, width),
                    "{width}x{height}, density {density}"
                );
            }
        }
    }

    #[test]
    fn bits_round_trip_and_combine() {
        let mut a = BitMask::new(70, 3);
        a.set(0, 0);
        a.set(69, 2);
        a.set(64, 1);
        assert!(a.get(69, 2) && a.get(64, 1) && !a.get(63, 1));
        let mut bytes = vec![0u8; 210];
        a.write_bytes(&mut bytes);
        assert_eq!(BitMask::from_bytes(&bytes, 70), a);
        let mut b = BitMask::new(70, 3);
        b.set(64, 1);
        let c = a.and_not(&b);
        assert!(c.get(0, 0) && !c.get(64, 1));
    }
}
