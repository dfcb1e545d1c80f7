//! What the box refinements read of a frame: the pixels of a slice across a box, and
//! what a slice is made of (foreground, darkened evenly, or held by the background:
//! part of a vehicle the background took in).

use super::config::HELD_ROAD_GAP_FG_MULTIPLE;
use super::{ClassicalDetector, known_colour};
use urbanflow::geometry::Vec2;

/// One frame on the canvas as the box refinements see it.
#[derive(Clone, Copy)]
pub(super) struct FramePixels<'a> {
    /// The frame warped onto the canvas, BGR.
    pub(super) warped: &'a [u8],
    /// 255 inside the frame.
    pub(super) valid: &'a [u8],
    /// The foreground (vehicles) and what is darkened evenly besides.
    pub(super) mask: &'a [u8],
    pub(super) dark: &'a [u8],
    /// The frame's exposure relative to the background.
    pub(super) gain: f32,
}

/// The shares of a slice across a box that are foreground (or darkened evenly) and, of
/// the rest, held by the background ([`ClassicalDetector::held_at`]).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct SliceCensus {
    pub(super) foreground: f64,
    pub(super) held: f64,
    /// The share held over the pixels whose road colour is known (at least half the
    /// slice), the masks aside.
    pub(super) held_known: Option<f64>,
}

impl SliceCensus {
    /// Foreground, dark or held: vehicle.
    pub(super) fn vehicle(&self) -> f64 {
        self.foreground + self.held
    }
}

/// The canvas pixels (rounded) of a slice across a box at `at`: a pixel apart from
/// `-half_w` to `half_w` along `across`.
pub(super) fn slice_pixels(
    at: Vec2,
    across: Vec2,
    half_w: f64,
) -> impl Iterator<Item = (i64, i64)> {
    std::iter::successors(Some(-half_w), |u| Some(u + 1.0))
        .take_while(move |&u| u <= half_w)
        .map(move |u| {
            let q = at + across * u;
            (q.x.round() as i64, q.y.round() as i64)
        })
}

impl ClassicalDetector {
    /// Whether canvas pixel `p` shows what the background holds there while the background
    /// is not the road (far from its typical colour): part of a vehicle the background
    /// took in. `None` outside the frame or where the road's colour is unknown.
    fn held_at(&self, p: usize, w: &[u8], v: &[u8], gain: f32) -> Option<bool> {
        if v[p] == 0 {
            return None;
        }
        let rt = known_colour(&self.road_typical, p)?;
        let levels = self.cfg.fg_levels as f32;
        let (mut frame_gap, mut road_gap) = (0.0f32, 0.0f32);
        for c in 0..3 {
            let b = self.background[p * 3 + c] as f32 * gain;
            frame_gap = frame_gap.max((w[p * 3 + c] as f32 - b).abs());
            road_gap = road_gap.max((b - rt[c] as f32 * gain).abs());
        }
        Some(frame_gap <= levels && road_gap > HELD_ROAD_GAP_FG_MULTIPLE * levels)
    }

    /// What the slice across a box at `at` (`half_w` either side along `across`, canvas
    /// pixels) is made of, over its pixels inside the frame; `None` when under half of
    /// it is.
    pub(super) fn slice_census(
        &self,
        at: Vec2,
        across: Vec2,
        half_w: f64,
        px: &FramePixels,
    ) -> Option<SliceCensus> {
        let FramePixels {
            warped: w,
            valid: v,
            mask,
            dark,
            gain,
        } = *px;
        let (width, height) = (self.size.width as i64, self.size.height as i64);
        let (mut n, mut fg, mut held) = (0usize, 0usize, 0usize);
        // Over the pixels whose road colour is known, held whatever the masks say.
        let (mut known, mut held_any) = (0usize, 0usize);
        for (x, y) in slice_pixels(at, across, half_w) {
            if x < 0 || y < 0 || x >= width || y >= height {
                continue;
            }
            let p = (y * width + x) as usize;
            if v[p] == 0 {
                continue;
            }
            n += 1;
            let h = self.held_at(p, w, v, gain);
            if let Some(h) = h {
                known += 1;
                held_any += usize::from(h);
            }
            if mask[p] != 0 || dark[p] != 0 {
                fg += 1;
            } else if h == Some(true) {
                held += 1;
            }
        }
        (n as f64 >= half_w && n > 0).then(|| SliceCensus {
            foreground: fg as f64 / n as f64,
            held: held as f64 / n as f64,
            held_known: (known as f64 >= half_w).then(|| held_any as f64 / known as f64),
        })
    }
}
