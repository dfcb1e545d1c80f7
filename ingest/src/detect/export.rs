//! Training sets for deep detectors: frames of a recording with YOLO-format labels, in
//! the layout Ultralytics trains from (`data.yaml`, `train/` and `val/` with `images/`
//! and `labels/`), so a detector can be fine-tuned on one's own site (as the paper did
//! with RetinaNet) and plugged back in with `--detector MODEL.onnx --classes urbanflow`.
//!
//! Labels come from a ground-truth folder: each visible vehicle's footprint mapped into
//! the frame's own pixels (the video is not stabilized), as the axis-aligned box around
//! it. The last fifth of the frames is the validation split, so that near-identical
//! neighbouring frames do not sit on both sides.

use crate::video::FrameSource;
use anyhow::{Context, Result};
use opencv::core::Vector;
use opencv::imgcodecs;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;
use urbanflow::geometry::Vec2;
use urbanflow::truth::{TrackRow, Truth, TruthPaths};
use urbanflow::types::VehicleClass;

/// The classes of exported training sets, in label-id order.
pub const TRAINING_CLASSES: [VehicleClass; 4] = [
    VehicleClass::Car,
    VehicleClass::Van,
    VehicleClass::Truck,
    VehicleClass::Bus,
];

/// What an export wrote.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ExportSummary {
    pub train_images: usize,
    pub val_images: usize,
    pub boxes: usize,
}

/// One YOLO label line: `class cx cy w h`, normalised to the image, clipped to it.
pub fn yolo_line(class_id: usize, corners: &[Vec2], w: f64, h: f64) -> Option<String> {
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in corners {
        x0 = x0.min(p.x);
        y0 = y0.min(p.y);
        x1 = x1.max(p.x);
        y1 = y1.max(p.y);
    }
    let (x0, y0, x1, y1) = (x0.max(0.0), y0.max(0.0), x1.min(w), y1.min(h));
    if x1 - x0 < 2.0 || y1 - y0 < 2.0 {
        return None;
    }
    Some(format!(
        "{class_id} {:.6} {:.6} {:.6} {:.6}",
        (x0 + x1) / 2.0 / w,
        (y0 + y1) / 2.0 / h,
        (x1 - x0) / w,
        (y1 - y0) / h
    ))
}

/// Writes every `every`-th frame of the recording in `truth_dir` with its labels.
pub fn export_from_truth(truth_dir: &Path, out: &Path, every: u32) -> Result<ExportSummary> {
    let truth = Truth::read(truth_dir)?;
    let m = &truth.meta;
    let world = m.world();
    let mut rows: BTreeMap<u32, Vec<&TrackRow>> = BTreeMap::new();
    for r in truth.tracks.iter().filter(|r| r.visible == 1) {
        rows.entry(r.frame).or_default().push(r);
    }
    let homographies: BTreeMap<u32, urbanflow::geometry::Homography> = truth
        .homographies
        .iter()
        .map(|h| (h.frame, h.frame_from_ref()))
        .collect();
    let every = every.max(1);
    let val_from = (m.n_frames as f64 * 0.8) as u32;
    for split in ["train", "val"] {
        for kind in ["images", "labels"] {
            std::fs::create_dir_all(out.join(split).join(kind))?;
        }
    }
    let mut source = FrameSource::open(&TruthPaths::new(truth_dir).video())?;
    let (w, h) = (source.info.width as f64, source.info.height as f64);
    let mut summary = ExportSummary::default();
    let mut frame = 0u32;
    while let Some(img) = source.next_bgr()? {
        let index = frame;
        frame += 1;
        if !index.is_multiple_of(every) {
            continue;
        }
        let Some(hm) = homographies.get(&index) else {
            continue;
        };
        let mut lines = Vec::new();
        for r in rows.get(&index).map(|v| v.as_slice()).unwrap_or(&[]) {
            let Some(id) = TRAINING_CLASSES.iter().position(|c| *c == r.class) else {
                continue;
            };
            let corners = r.footprint_ref_px(&world);
            let in_frame: Option<Vec<Vec2>> = corners.iter().map(|p| hm.apply(*p)).collect();
            if let Some(line) = in_frame.and_then(|c| yolo_line(id, &c, w, h)) {
                lines.push(line);
            }
        }
        let split = if index >= val_from { "val" } else { "train" };
        let name = format!("frame_{index:06}");
        let image_path = out.join(split).join("images").join(format!("{name}.jpg"));
        let params = Vector::<i32>::from_slice(&[imgcodecs::IMWRITE_JPEG_QUALITY, 95]);
        imgcodecs::imwrite(&image_path, &img, &params)
            .with_context(|| format!("writing {}", image_path.display()))?;
        let mut f =
            std::fs::File::create(out.join(split).join("labels").join(format!("{name}.txt")))?;
        for l in &lines {
            writeln!(f, "{l}")?;
        }
        summary.boxes += lines.len();
        if split == "val" {
            summary.val_images += 1;
        } else {
            summary.train_images += 1;
        }
    }
    let names: Vec<String> = TRAINING_CLASSES
        .iter()
        .enumerate()
        .map(|(i, c)| format!("  {i}: {c}"))
        .collect();
    std::fs::write(
        out.join("data.yaml"),
        format!(
            "# UrbanFlow training set from {}\n# fine-tune, export to ONNX, then: urbanflow-ingest detect VIDEO --detector MODEL.onnx --classes urbanflow\npath: {}\ntrain: train/images\nval: val/images\nnames:\n{}\n",
            truth_dir.display(),
            out.canonicalize().unwrap_or(out.to_path_buf()).display(),
            names.join("\n")
        ),
    )?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yolo_lines_are_normalised_and_clipped() {
        let sq = [
            Vec2::new(10.0, 20.0),
            Vec2::new(30.0, 20.0),
            Vec2::new(30.0, 30.0),
            Vec2::new(10.0, 30.0),
        ];
        assert_eq!(
            yolo_line(1, &sq, 100.0, 50.0).unwrap(),
            "1 0.200000 0.500000 0.200000 0.200000"
        );
        // Half outside on the left: clipped at 0.
        let left = sq.map(|p| p - Vec2::new(20.0, 0.0));
        assert_eq!(
            yolo_line(0, &left, 100.0, 50.0).unwrap(),
            "0 0.050000 0.500000 0.100000 0.200000"
        );
        let gone = sq.map(|p| p - Vec2::new(200.0, 0.0));
        assert_eq!(yolo_line(0, &gone, 100.0, 50.0), None);
    }
}
