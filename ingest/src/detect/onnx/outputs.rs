//! A model's outputs decoded into raw boxes, one decoder per layout, each naming what
//! it found when the outputs do not fit the layout.

use super::{Layout, OnnxError};
use ort::session::SessionOutputs;
use std::path::Path;

/// The rows of a YOLOv8 output that hold the box (cx, cy, w, h); the class scores
/// follow.
const YOLOV8_BOX_ROWS: usize = 4;

/// A box as the model gives it, in model-input pixels, before the score threshold, the
/// class map and the letterbox are applied.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct RawBox {
    pub(super) x0: f32,
    pub(super) y0: f32,
    pub(super) x1: f32,
    pub(super) y1: f32,
    pub(super) score: f32,
    /// The model's class id, as a float (some layouts give them so); rounded to look it
    /// up.
    pub(super) class_id: f32,
}

/// An output tensor's shape and its values as floats.
struct OutputTensor {
    shape: Vec<i64>,
    data: Vec<f32>,
}

/// The outputs of one run of the model, with what their errors name.
pub(super) struct Outputs<'a, 'r> {
    pub(super) outputs: &'a SessionOutputs<'r>,
    pub(super) path: &'a Path,
    pub(super) layout: Layout,
}

impl Outputs<'_, '_> {
    fn mismatch(&self, message: String) -> OnnxError {
        OnnxError::Mismatch {
            path: self.path.to_path_buf(),
            layout: self.layout,
            message,
        }
    }

    /// The output `name` (or, unnamed, the one at `index`) as floats, whether the model
    /// wrote floats or integers.
    fn f32s(&self, name: Option<&str>, index: usize) -> Result<OutputTensor, OnnxError> {
        let outputs = self.outputs;
        let v = match name {
            Some(n) => outputs.get(n),
            None => (index < outputs.len()).then(|| &outputs[index]),
        }
        .ok_or_else(|| self.mismatch(format!("no output {}", name.unwrap_or("0"))))?;
        if let Ok((s, d)) = v.try_extract_tensor::<f32>() {
            return Ok(OutputTensor {
                shape: s.to_vec(),
                data: d.to_vec(),
            });
        }
        if let Ok((s, d)) = v.try_extract_tensor::<i64>() {
            return Ok(OutputTensor {
                shape: s.to_vec(),
                data: d.iter().map(|&x| x as f32).collect(),
            });
        }
        if let Ok((s, d)) = v.try_extract_tensor::<i32>() {
            return Ok(OutputTensor {
                shape: s.to_vec(),
                data: d.iter().map(|&x| x as f32).collect(),
            });
        }
        Err(self.mismatch(format!(
            "output {} is neither float nor integer",
            name.unwrap_or("0")
        )))
    }

    /// `yolov8`: one output `[1, 4 + nc, N]`, each column a box (cx, cy, w, h) and its
    /// class scores; a box's class is its best-scored one.
    pub(super) fn yolov8(&self) -> Result<Vec<RawBox>, OnnxError> {
        let OutputTensor { shape: s, data: d } = self.f32s(None, 0)?;
        if s.len() != 3 || s[1] <= YOLOV8_BOX_ROWS as i64 {
            return Err(self.mismatch(format!("output shape {s:?}, expected [1, 4+nc, N]")));
        }
        let (c, n) = (s[1] as usize, s[2] as usize);
        let mut raw = Vec::with_capacity(n);
        for i in 0..n {
            let at = |r: usize| d[r * n + i];
            let (mut best, mut id) = (f32::MIN, 0usize);
            for k in YOLOV8_BOX_ROWS..c {
                if at(k) > best {
                    best = at(k);
                    id = k - YOLOV8_BOX_ROWS;
                }
            }
            let (cx, cy, bw, bh) = (at(0), at(1), at(2), at(3));
            raw.push(RawBox {
                x0: cx - bw / 2.0,
                y0: cy - bh / 2.0,
                x1: cx + bw / 2.0,
                y1: cy + bh / 2.0,
                score: best,
                class_id: id as f32,
            });
        }
        Ok(raw)
    }

    /// `nms-free`: one output `[1, N, 6]`, rows (x1, y1, x2, y2, score, class).
    pub(super) fn nms_free(&self) -> Result<Vec<RawBox>, OnnxError> {
        let OutputTensor { shape: s, data: d } = self.f32s(None, 0)?;
        if s.len() != 3 || s[2] != 6 {
            return Err(self.mismatch(format!("output shape {s:?}, expected [1, N, 6]")));
        }
        Ok(d.chunks_exact(6)
            .map(|r| RawBox {
                x0: r[0],
                y0: r[1],
                x1: r[2],
                y1: r[3],
                score: r[4],
                class_id: r[5],
            })
            .collect())
    }

    /// `retinanet`: outputs `boxes [N, 4]` (x1, y1, x2, y2), `scores [N]`, `labels [N]`.
    pub(super) fn retinanet(&self) -> Result<Vec<RawBox>, OnnxError> {
        let OutputTensor { shape: sb, data: b } = self.f32s(Some("boxes"), 0)?;
        let sc = self.f32s(Some("scores"), 1)?.data;
        let labels = self.f32s(Some("labels"), 2)?.data;
        if sb.last() != Some(&4) || b.len() / 4 != sc.len() || sc.len() != labels.len() {
            return Err(self.mismatch(format!("boxes {sb:?} do not match scores/labels")));
        }
        Ok(b.chunks_exact(4)
            .enumerate()
            .map(|(i, r)| RawBox {
                x0: r[0],
                y0: r[1],
                x1: r[2],
                y1: r[3],
                score: sc[i],
                class_id: labels[i],
            })
            .collect())
    }

    /// `mmdeploy`: outputs `dets [1, N, 5]` (x1, y1, x2, y2, score) and `labels [1, N]`.
    pub(super) fn mmdeploy(&self) -> Result<Vec<RawBox>, OnnxError> {
        let OutputTensor {
            shape: sd,
            data: dets,
        } = self.f32s(Some("dets"), 0)?;
        let labels = self.f32s(Some("labels"), 1)?.data;
        if sd.last() != Some(&5) || dets.len() / 5 != labels.len() {
            return Err(self.mismatch(format!("dets {sd:?} do not match labels")));
        }
        Ok(dets
            .chunks_exact(5)
            .enumerate()
            .map(|(i, r)| RawBox {
                x0: r[0],
                y0: r[1],
                x1: r[2],
                y1: r[3],
                score: r[4],
                class_id: labels[i],
            })
            .collect())
    }
}
