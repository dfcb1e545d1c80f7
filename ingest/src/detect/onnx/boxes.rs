//! Axis-aligned boxes in frame pixels and what is done with them: non-maximum
//! suppression, the letterbox into a model's input, the tiles over a large frame.

use opencv::core::Rect;
use urbanflow::types::VehicleClass;

/// An axis-aligned box in frame pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisBox {
    pub x0: f32,
    pub y0: f32,
    pub x1: f32,
    pub y1: f32,
    pub score: f32,
    pub class: VehicleClass,
}

impl AxisBox {
    fn area(&self) -> f32 {
        (self.x1 - self.x0).max(0.0) * (self.y1 - self.y0).max(0.0)
    }
    fn iou(&self, o: &AxisBox) -> f32 {
        let w = (self.x1.min(o.x1) - self.x0.max(o.x0)).max(0.0);
        let h = (self.y1.min(o.y1) - self.y0.max(o.y0)).max(0.0);
        let inter = w * h;
        let union = self.area() + o.area() - inter;
        if union <= 0.0 { 0.0 } else { inter / union }
    }
}

/// Greedy non-maximum suppression (class-agnostic: one vehicle, one box).
pub fn nms(mut boxes: Vec<AxisBox>, iou: f32) -> Vec<AxisBox> {
    boxes.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut keep: Vec<AxisBox> = Vec::new();
    for b in boxes {
        if keep.iter().all(|k| k.iou(&b) <= iou) {
            keep.push(b);
        }
    }
    keep
}

/// The mapping from a model input back to the frame: `frame = (model - pad) / scale + origin`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Letterbox {
    pub scale: f64,
    pub pad_x: f64,
    pub pad_y: f64,
}

impl Letterbox {
    /// Fits a `w` x `h` image into `in_w` x `in_h`, keeping its aspect, centred.
    pub fn fit(w: u32, h: u32, in_w: u32, in_h: u32) -> Letterbox {
        let scale = (in_w as f64 / w as f64).min(in_h as f64 / h as f64);
        Letterbox {
            scale,
            pad_x: ((in_w as f64 - w as f64 * scale) / 2.0).floor(),
            pad_y: ((in_h as f64 - h as f64 * scale) / 2.0).floor(),
        }
    }
}

/// The tiles (x, y, w, h) covering a `w` x `h` frame with `tile`-sized windows
/// overlapping by `overlap` of a tile; the last row and column are moved in to end at
/// the border.
pub fn tiles(w: u32, h: u32, tile_w: u32, tile_h: u32, overlap: f64) -> Vec<Rect> {
    let starts = |len: u32, t: u32| -> Vec<u32> {
        if len <= t {
            return vec![0];
        }
        let stride = ((t as f64 * (1.0 - overlap)).round() as u32).max(1);
        let mut v: Vec<u32> = (0..)
            .map(|i| i * stride)
            .take_while(|&s| s + t < len)
            .collect();
        v.push(len - t);
        v.dedup();
        v
    };
    let (xs, ys) = (starts(w, tile_w), starts(h, tile_h));
    let mut out = Vec::new();
    for &y in &ys {
        for &x in &xs {
            out.push(Rect::new(
                x as i32,
                y as i32,
                tile_w.min(w) as i32,
                tile_h.min(h) as i32,
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn letterbox_keeps_the_aspect() {
        let lb = Letterbox::fit(1920, 1080, 640, 640);
        assert!((lb.scale - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!((lb.pad_x, lb.pad_y), (0.0, 140.0));
    }

    #[test]
    fn tiles_cover_the_frame_with_overlap() {
        let t = tiles(3840, 2160, 640, 640, 0.25);
        let (mut cover_x, mut cover_y) = (0, 0);
        for r in &t {
            assert!(r.x >= 0 && r.y >= 0 && r.x + r.width <= 3840 && r.y + r.height <= 2160);
            cover_x = cover_x.max(r.x + r.width);
            cover_y = cover_y.max(r.y + r.height);
        }
        assert_eq!((cover_x, cover_y), (3840, 2160));
        assert_eq!(tiles(500, 400, 640, 640, 0.25).len(), 1);
        let xs: Vec<i32> = tiles(640, 256, 256, 256, 0.25)
            .iter()
            .map(|r| r.x)
            .collect();
        assert_eq!(xs, vec![0, 192, 384]);
    }

    #[test]
    fn nms_keeps_the_best_of_overlapping_boxes() {
        let b = |x0: f32, s: f32| AxisBox {
            x0,
            y0: 0.0,
            x1: x0 + 10.0,
            y1: 10.0,
            score: s,
            class: VehicleClass::Car,
        };
        let kept = nms(vec![b(0.0, 0.5), b(1.0, 0.9), b(30.0, 0.4)], 0.5);
        assert_eq!(kept.len(), 2);
        assert_eq!(kept[0].score, 0.9);
    }
}
