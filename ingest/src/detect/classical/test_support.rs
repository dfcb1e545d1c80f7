//! What the classical detector's tests share: a small canvas, backgrounds and
//! detectors on it, masks and frames drawn on it.

use super::{Background, ClassicalConfig, ClassicalDetector};
use opencv::core::{self, Mat, Rect, Scalar, Size};
use opencv::imgproc;

pub(super) const W: i32 = 200;
pub(super) const H: i32 = 120;

pub(super) fn background(image: Vec<u8>, road_colour: Vec<u8>) -> Background {
    Background {
        image,
        width: W as usize,
        height: H as usize,
        canvas: crate::detect::canvas::Canvas::reference(W as usize, H as usize),
        n_samples: 0,
        pixels_restored: 0,
        foreground_counts: vec![0; (W * H) as usize],
        valid_counts: vec![0; (W * H) as usize],
        road_colour,
        road_typical: Vec::new(),
    }
}

pub(super) fn detector() -> ClassicalDetector {
    let bg = background(
        vec![90; (W * H * 3) as usize],
        vec![0; (W * H * 3) as usize],
    );
    ClassicalDetector::new(&bg, None, ClassicalConfig::new(0.1)).unwrap()
}

pub(super) fn mask(rects: &[(i32, i32, i32, i32)]) -> Mat {
    let mut m =
        Mat::new_size_with_default(Size::new(W, H), core::CV_8UC1, Scalar::all(0.0)).unwrap();
    for &(x, y, w, h) in rects {
        imgproc::rectangle(
            &mut m,
            Rect::new(x, y, w, h),
            Scalar::all(255.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
    }
    m
}

pub(super) fn all_valid() -> Mat {
    Mat::new_size_with_default(Size::new(W, H), core::CV_8UC1, Scalar::all(255.0)).unwrap()
}

/// A frame of six light vans on asphalt (100), their shadows (50) to the lower
/// right, each with dark glass (42, a shadow's ratio) across its front end: the top
/// row drives west (the glass away from the sun), the others east.
pub(super) fn vans_in_the_sun() -> Mat {
    let mut frame =
        Mat::new_size_with_default(Size::new(W, H), core::CV_8UC3, Scalar::all(100.0)).unwrap();
    let mut rect = |x: i32, y: i32, w: i32, h: i32, c: f64| {
        imgproc::rectangle(
            &mut frame,
            Rect::new(x, y, w, h),
            Scalar::all(c),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
    };
    for (row, y) in [10, 48, 86].into_iter().enumerate() {
        for x in [20, 120] {
            rect(x + 5, y + 4, 52, 20, 50.0);
            rect(x, y, 52, 20, 200.0);
            let glass_x = if row == 0 { x + 2 } else { x + 42 };
            rect(glass_x, y + 2, 8, 16, 42.0);
        }
    }
    frame
}

/// Paints `colour` (BGR) over x in `xs`, rows 50..75 (a bus's 2.5 m), of a W x H image.
pub(super) fn paint(img: &mut [u8], xs: std::ops::Range<i32>, colour: [u8; 3]) {
    for y in 50..75 {
        for x in xs.clone() {
            let p = ((y * W + x) * 3) as usize;
            img[p..p + 3].copy_from_slice(&colour);
        }
    }
}
