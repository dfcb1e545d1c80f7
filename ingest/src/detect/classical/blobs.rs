//! Blobs to boxes: the contours of the foreground mask, pieces of one vehicle joined
//! (a windscreen that looked like a shadow cuts a car in two), blobs of several
//! vehicles split ([`super::split`]), each piece's minimum-area rectangle shrunk by the
//! blur, slivers dropped, and boxes cut by the frame's border classified by what shows
//! and completed to their class's typical length.

use super::ClassicalDetector;
use super::config::{BORDER_CONTACT_PX, MERGE_WIDTH_SLACK_PX, PIECES_PER_MIN_AREA};
use opencv::core::{Mat, Point, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use urbanflow::detection::{
    Detection, MAX_VEHICLE_LENGTH_M, MAX_VEHICLE_WIDTH_M, class_from_size, class_from_visible_size,
    fold_axis, typical_size_m,
};
use urbanflow::geometry::{Vec2, unit};

/// A blob: its box, its border points, their convex hull, and its contour while it is
/// one piece.
struct Blob {
    rect: BlobBox,
    points: Vec<Vec2>,
    hull: Vector<Point>,
    contour: Option<Vector<Point>>,
}

/// A blob's box before classification.
pub(super) struct BlobBox {
    pub(super) center: Vec2,
    pub(super) axis: f64,
    pub(super) length: f64,
    pub(super) width: f64,
    pub(super) fill: f64,
}

/// One vehicle's part of a blob: its box and the blob's border points that are its.
pub(super) struct Piece {
    pub(super) rect: BlobBox,
    pub(super) border: Vec<Vec2>,
}

/// Two blobs of [`ClassicalDetector::merge_pieces`] to join (indices `i < j`), and the
/// rectangle of their union.
struct PieceJoin {
    i: usize,
    j: usize,
    union: BlobBox,
}

impl ClassicalDetector {
    /// Oriented boxes of the blobs of a foreground mask, in the mask's (canvas) pixels.
    pub fn boxes(&self, frame: u32, mask: &Mat, valid: &Mat) -> opencv::Result<Vec<Detection>> {
        let mut contours = Vector::<Vector<Point>>::new();
        imgproc::find_contours(
            mask,
            &mut contours,
            imgproc::RETR_EXTERNAL,
            imgproc::CHAIN_APPROX_NONE,
            Point::new(0, 0),
        )?;
        let k = self.cfg.m_per_px;
        let min_area_px = self.cfg.min_area_m2 / (k * k);
        let min_width_px = self.cfg.min_width_m / k;
        // Pieces down to a fraction of the minimum: a hood cut off by a windscreen that
        // looked like a shadow is one.
        let mut blobs: Vec<Blob> = Vec::new();
        for contour in contours.iter() {
            if imgproc::contour_area(&contour, false)? < min_area_px / PIECES_PER_MIN_AREA {
                continue;
            }
            let points: Vec<Vec2> = contour
                .iter()
                .map(|p| Vec2::new(p.x as f64, p.y as f64))
                .collect();
            let mut hull = Vector::<Point>::new();
            imgproc::convex_hull(&contour, &mut hull, false, true)?;
            blobs.push(Blob {
                rect: blob_box(&contour)?,
                points,
                hull,
                contour: Some(contour),
            });
        }
        self.merge_pieces(&mut blobs)?;
        let mut out = Vec::new();
        for blob in blobs {
            if blob.rect.length * blob.rect.width * blob.rect.fill < min_area_px {
                continue;
            }
            let pieces = match &blob.contour {
                Some(c) => self.split(c, mask)?,
                None => vec![Piece {
                    rect: blob.rect,
                    border: blob.points,
                }],
            };
            for mut piece in pieces {
                let shrink = 2.0 * self.cfg.edge_spread_px;
                piece.rect.length = (piece.rect.length - shrink).max(1.0);
                piece.rect.width = (piece.rect.width - shrink).max(1.0);
                let contact = border_contact(&piece.border, valid)?;
                let truncated = !contact.is_empty();
                // Narrower than any vehicle: only what the border cut lengthwise.
                if piece.rect.width < min_width_px && !cut_lengthwise(&contact, piece.rect.axis) {
                    continue;
                }
                if let Some(d) = self.detection(frame, piece.rect, &piece.border, truncated) {
                    out.push(d);
                }
            }
        }
        Ok(out)
    }

    /// Joins pieces of one vehicle: two blobs whose union is no wider than the wider of
    /// them across its axis, with a gap along it under `join_gap_m`, and no longer than
    /// a bus. Vehicles queued in a lane keep gaps of 1.8 m or more; vehicles side by
    /// side make a union wider than either.
    fn merge_pieces(&self, blobs: &mut Vec<Blob>) -> opencv::Result<()> {
        loop {
            let Some(PieceJoin { i, j, union: u }) = self.pieces_to_join(blobs)? else {
                return Ok(());
            };
            let b = blobs.swap_remove(j);
            let a = &mut blobs[i];
            a.points.extend(b.points);
            let both: Vector<Point> = a.hull.iter().chain(b.hull.iter()).collect();
            imgproc::convex_hull(&both, &mut a.hull, false, true)?;
            let area = a.rect.length * a.rect.width * a.rect.fill
                + b.rect.length * b.rect.width * b.rect.fill;
            a.rect = BlobBox {
                fill: (area / (u.length * u.width)).min(1.0),
                ..u
            };
            a.contour = None;
        }
    }

    /// The first two blobs (in index order) that [`Self::merge_pieces`] joins.
    fn pieces_to_join(&self, blobs: &[Blob]) -> opencv::Result<Option<PieceJoin>> {
        let k = self.cfg.m_per_px;
        let gap_px = self.cfg.join_gap_m / k;
        for i in 0..blobs.len() {
            for j in i + 1..blobs.len() {
                let (a, b) = (&blobs[i], &blobs[j]);
                let reach = (a.rect.length + b.rect.length) / 2.0 + gap_px;
                if (a.rect.center - b.rect.center).norm() > reach {
                    continue;
                }
                // The union's rectangle and extents are those of its hull: the hull of
                // the two hulls.
                let both: Vector<Point> = a.hull.iter().chain(b.hull.iter()).collect();
                let u = min_rect(&both)?;
                if u.length * k > MAX_VEHICLE_LENGTH_M || u.width * k > MAX_VEHICLE_WIDTH_M {
                    continue;
                }
                let along = unit(u.axis);
                let across = Vec2::new(-along.y, along.x);
                let extent = |pts: &Vector<Point>, d: Vec2| {
                    let (lo, hi) = pts
                        .iter()
                        .map(|p| Vec2::new(p.x as f64, p.y as f64).dot(&d))
                        .fold((f64::MAX, f64::MIN), |(l, h), v| (l.min(v), h.max(v)));
                    hi - lo + 1.0
                };
                let wide = extent(&a.hull, across).max(extent(&b.hull, across));
                let long = extent(&a.hull, along) + extent(&b.hull, along);
                if u.width <= wide + MERGE_WIDTH_SLACK_PX && u.length - long <= gap_px {
                    return Ok(Some(PieceJoin { i, j, union: u }));
                }
            }
        }
        Ok(None)
    }

    /// The detection of one piece's box, classified by its size (by what shows of it when
    /// the frame's border cuts it, and then completed away from the border to its class's
    /// typical length); `None` when too little of it shows or it lies off the road.
    fn detection(
        &self,
        frame: u32,
        mut b: BlobBox,
        border_points: &[Vec2],
        truncated: bool,
    ) -> Option<Detection> {
        let k = self.cfg.m_per_px;
        let (l_m, w_m) = (b.length * k, b.width * k);
        let mut class = class_from_size(l_m, w_m);
        if truncated {
            // The visible part only: the width tells big from small, the length is
            // completed away from the border to the class's typical one.
            class = class_from_visible_size(l_m, w_m);
            let typical = typical_size_m(class).0 / k;
            if b.length < self.cfg.min_truncated_share * typical {
                // Mostly outside the frame: not yet (or no longer) a vehicle to place.
                return None;
            }
            if b.length < typical {
                let dir = unit(b.axis);
                let side: f64 = border_points
                    .iter()
                    .map(|p| (p - b.center).dot(&dir))
                    .sum::<f64>();
                let away = if side > 0.0 { -1.0 } else { 1.0 };
                b.center += dir * (away * (typical - b.length) / 2.0);
                b.length = typical;
            }
        }
        if let Some(road) = &self.road {
            let (x, y) = (b.center.x.round() as i64, b.center.y.round() as i64);
            let (w, h) = (self.size.width as i64, self.size.height as i64);
            if x < 0 || y < 0 || x >= w || y >= h || road[(y * w + x) as usize] == 0 {
                return None;
            }
        }
        Some(Detection {
            frame,
            x_ref_px: b.center.x,
            y_ref_px: b.center.y,
            axis_ref_rad: fold_axis(b.axis),
            length_px: b.length,
            width_px: b.width,
            score: b.fill.clamp(0.0, 1.0) as f32,
            class,
            truncated,
            axis_aligned: false,
        })
    }
}

/// The minimum-area rectangle of a set of pixel centres, grown by one pixel (half a
/// pixel on each side: the centres lie inside the blob's edge).
pub(super) fn blob_box(points: &Vector<Point>) -> opencv::Result<BlobBox> {
    let area = imgproc::contour_area(points, false)?.max(points.len() as f64);
    let r = min_rect(points)?;
    Ok(BlobBox {
        fill: (area / (r.length * r.width)).min(1.0),
        ..r
    })
}

/// The minimum-area rectangle of a set of pixel centres, grown by one pixel, with no
/// fill (1).
fn min_rect(points: &Vector<Point>) -> opencv::Result<BlobBox> {
    let r = imgproc::min_area_rect(points)?;
    let (sw, sh) = (r.size.width as f64 + 1.0, r.size.height as f64 + 1.0);
    let a = (r.angle as f64).to_radians();
    let (length, width, axis) = if sw >= sh {
        (sw, sh, a)
    } else {
        (sh, sw, a + std::f64::consts::FRAC_PI_2)
    };
    Ok(BlobBox {
        center: Vec2::new(r.center.x as f64, r.center.y as f64),
        axis,
        length,
        width,
        fill: 1.0,
    })
}

/// The border points of a blob that lie within [`BORDER_CONTACT_PX`] of the frame's
/// border (of `valid`): where it reaches the edge of what the frame shows.
fn border_contact(points: &[Vec2], valid: &Mat) -> opencv::Result<Vec<Vec2>> {
    let (w, h) = (valid.cols(), valid.rows());
    let v = valid.data_bytes()?;
    let mut out = Vec::new();
    let r = BORDER_CONTACT_PX;
    for p in points {
        let (x, y) = (p.x as i32, p.y as i32);
        for (dx, dy) in [(-r, 0), (r, 0), (0, -r), (0, r)] {
            let (nx, ny) = (x + dx, y + dy);
            if nx < 0 || ny < 0 || nx >= w || ny >= h || v[(ny * w + nx) as usize] == 0 {
                out.push(*p);
                break;
            }
        }
    }
    Ok(out)
}

/// Whether the frame's border cuts a box along its length (the contact points spread
/// farther along its axis than across it): what shows of a vehicle driving beside the
/// border is narrower than the vehicle, what shows of one crossing it is not.
fn cut_lengthwise(contact: &[Vec2], axis_rad: f64) -> bool {
    let along = unit(axis_rad);
    let across = Vec2::new(-along.y, along.x);
    let spread = |d: Vec2| {
        let (lo, hi) = contact
            .iter()
            .map(|p| p.dot(&d))
            .fold((f64::MAX, f64::MIN), |(l, h), t| (l.min(t), h.max(t)));
        hi - lo
    };
    !contact.is_empty() && spread(along) > spread(across)
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{H, W, all_valid, detector, mask};
    use opencv::core::{Rect, Scalar};
    use opencv::imgproc;
    use urbanflow::types::VehicleClass;

    #[test]
    fn a_sliver_at_the_border_is_no_vehicle_but_a_vehicle_cut_lengthwise_is() {
        // The frame covers x >= 10 and y >= 10 of the canvas.
        let mut valid = all_valid();
        imgproc::rectangle(
            &mut valid,
            Rect::new(0, 0, W, 10),
            Scalar::all(0.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        imgproc::rectangle(
            &mut valid,
            Rect::new(0, 0, 10, H),
            Scalar::all(0.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        // A strip 0.4 m wide along a lane, out of the left border; a car beside the top
        // border with 1 m of its width in view.
        let m = mask(&[(10, 60, 40, 4), (100, 10, 45, 10)]);
        let found = detector().boxes(0, &m, &valid).unwrap();
        assert_eq!(found.len(), 1, "{found:?}");
        assert!(
            found[0].truncated && (found[0].x_ref_px - 122.0).abs() < 2.0,
            "{found:?}"
        );
    }

    #[test]
    fn a_blob_becomes_a_box_of_its_size() {
        let d = detector();
        // A car 4.6 x 1.8 m at 0.1 m/px, blurred by the edge spread on each side.
        let e: f64 = 1.2;
        let (l, w) = (46.0 + 2.0 * e, 18.0 + 2.0 * e);
        let found = d
            .boxes(
                0,
                &mask(&[(50, 40, l.round() as i32, w.round() as i32)]),
                &all_valid(),
            )
            .unwrap();
        assert_eq!(found.len(), 1);
        let b = &found[0];
        assert!(
            (b.length_px - 46.0).abs() < 1.0 && (b.width_px - 18.0).abs() < 1.0,
            "{b:?}"
        );
        assert!(b.axis_ref_rad.abs() < 1e-6 && !b.truncated);
        assert_eq!(b.class, VehicleClass::Car);
        // A strip 0.9 m wide (a car's edge showing beside a tree) is no vehicle.
        let strip = mask(&[(50, 40, l.round() as i32, (9.0 + 2.0 * e).round() as i32)]);
        assert!(d.boxes(0, &strip, &all_valid()).unwrap().is_empty());
    }

    #[test]
    fn a_vehicle_cut_by_the_frame_border_is_completed_and_flagged() {
        let d = detector();
        // 30 px of a car visible at the right border.
        let found = d
            .boxes(0, &mask(&[(W - 30, 50, 30, 20)]), &all_valid())
            .unwrap();
        assert_eq!(found.len(), 1);
        let b = &found[0];
        assert!(b.truncated);
        assert!((b.length_px - 46.0).abs() < 1e-6, "{b:?}");
        // Completed away from the border: its end stays at the border.
        assert!(
            (b.x_ref_px + b.length_px / 2.0 - W as f64).abs() < 2.0,
            "{b:?}"
        );
        // Less than half of it in view: not placed yet.
        let mostly_out = mask(&[(W - 20, 50, 20, 20)]);
        assert!(d.boxes(0, &mostly_out, &all_valid()).unwrap().is_empty());
    }

    #[test]
    fn touching_vehicles_are_split_and_pieces_of_one_are_joined() {
        let d = detector();
        // Two cars nose to tail joined by a thin bridge (a shadow that was not dropped).
        let queue = mask(&[(10, 50, 48, 20), (58, 58, 4, 4), (62, 50, 48, 20)]);
        assert_eq!(d.boxes(0, &queue, &all_valid()).unwrap().len(), 2);
        // One car whose windscreen (6 px) cut it in two: one box.
        let cut = mask(&[(10, 50, 15, 20), (31, 50, 27, 20)]);
        let found = d.boxes(0, &cut, &all_valid()).unwrap();
        assert_eq!(found.len(), 1, "{found:?}");
        assert!((found[0].length_px - 45.6).abs() < 1.5, "{:?}", found[0]);
        // Two cars 2 m apart in one lane stay two.
        let apart = mask(&[(10, 50, 48, 20), (78, 50, 48, 20)]);
        assert_eq!(d.boxes(0, &apart, &all_valid()).unwrap().len(), 2);
        // A bus and a truck side by side, joined by a shadow: the blob is too long for a
        // vehicle as well as too wide, and is cut across.
        let side = mask(&[(10, 20, 122, 27), (70, 47, 30, 10), (70, 57, 82, 27)]);
        let mut found = d.boxes(0, &side, &all_valid()).unwrap();
        found.sort_by(|a, b| b.length_px.total_cmp(&a.length_px));
        assert_eq!(found.len(), 2, "{found:?}");
        assert!((found[0].length_px - 120.0).abs() < 3.0, "{found:?}");
        assert!((found[1].length_px - 80.0).abs() < 3.0, "{found:?}");
    }
}
