//! Conversions between our geometry types and OpenCV matrices.

use opencv::core::{Mat, Point2f, Vector};
use opencv::prelude::*;
use urbanflow::geometry::{Homography, Vec2};

/// A 3x3 CV_64F matrix of the homography.
pub fn mat_from_homography(h: &Homography) -> opencv::Result<Mat> {
    let m = h.0;
    Mat::from_slice_2d(&[
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ])
}

/// The homography of a 3x3 matrix (CV_64F or CV_32F); `None` when empty or not finite.
pub fn homography_from_mat(m: &Mat) -> opencv::Result<Option<Homography>> {
    if m.empty() || m.rows() != 3 || m.cols() != 3 {
        return Ok(None);
    }
    let mut f = Mat::default();
    m.convert_to(&mut f, opencv::core::CV_64F, 1.0, 0.0)?;
    let mut v = [0.0; 9];
    for r in 0..3 {
        for c in 0..3 {
            v[(r * 3 + c) as usize] = *f.at_2d::<f64>(r, c)?;
        }
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Ok(None);
    }
    Ok(Some(Homography::from_row_major(v)))
}

pub fn points(v: &[Vec2]) -> Vector<Point2f> {
    v.iter()
        .map(|p| Point2f::new(p.x as f32, p.y as f32))
        .collect()
}

/// A morphological operation (`imgproc::MORPH_*`) with `kernel`, zero outside the image.
pub fn morph(src: &Mat, op: i32, kernel: &Mat) -> opencv::Result<Mat> {
    let mut out = Mat::default();
    opencv::imgproc::morphology_ex(
        src,
        &mut out,
        op,
        kernel,
        opencv::core::Point::new(-1, -1),
        1,
        opencv::core::BORDER_CONSTANT,
        opencv::core::Scalar::all(0.0),
    )?;
    Ok(out)
}

/// An elliptic structuring element `d` px across.
pub fn disk(d: i32) -> opencv::Result<Mat> {
    opencv::imgproc::get_structuring_element(
        opencv::imgproc::MORPH_ELLIPSE,
        opencv::core::Size::new(d, d),
        opencv::core::Point::new(-1, -1),
    )
}

/// An owned matrix of `rows` rows and `channels` channels holding `data` (row-major).
pub fn mat_from_slice<T: opencv::core::DataType>(
    data: &[T],
    channels: i32,
    rows: usize,
) -> opencv::Result<Mat> {
    Mat::from_slice(data)?
        .reshape(channels, rows as i32)?
        .try_clone()
}
