//! ONNX detectors through ONNX Runtime: the output layouts popular exporters write, found
//! from the model's outputs (or named), with letterboxing, tiling of frames much larger
//! than the model's input (4K footage with 30-px cars), NMS within and across tiles, a
//! class map onto car/van/truck/bus, and a score threshold.
//!
//! Layouts:
//! - `yolov8`: Ultralytics YOLOv8/YOLO11, one output `[1, 4 + nc, N]` (cx, cy, w, h, then
//!   the class scores; no NMS in the model);
//! - `nms-free`: end-to-end exports, one output `[1, N, 6]` (x1, y1, x2, y2, score, class);
//! - `retinanet`: torchvision, outputs `boxes [N, 4]`, `scores [N]`, `labels [N]`;
//! - `mmdeploy`: outputs `dets [1, N, 5]` (x1, y1, x2, y2, score) and `labels [1, N]`.
//!
//! Input: the model's first input, `[1, 3, H, W]` float RGB (sizes from the model, or
//! `input_size` where they are dynamic), scaled to 0..1 unless told otherwise.
//!
//! Boxes are axis-aligned in the frame: they become [`Detection`]s with
//! `axis_aligned = true`, and the tracker gives them their heading (the direction of
//! travel) and their footprint ([`urbanflow::detection::footprint_in_axis_box`]).
//!
//! Here the detector (the session, letterbox, tiles, threshold); in `classes` the class
//! maps, in `boxes` NMS, the letterbox and the tiles, in `outputs` each layout's decoder.

use crate::ort_runtime;
use opencv::core::{self, Mat, Rect, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;
use ort::session::Session;
use ort::value::{Tensor, TensorElementType, ValueType};
use std::path::{Path, PathBuf};

mod boxes;
mod classes;
mod outputs;

pub use boxes::{AxisBox, Letterbox, nms, tiles};
pub use classes::ClassMap;
use outputs::{Outputs, RawBox};

/// The output layouts understood.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Layout {
    Yolov8,
    NmsFree,
    Retinanet,
    Mmdeploy,
}

/// How pixel values are scaled before they reach the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum InputScale {
    /// RGB / 255 (Ultralytics, torchvision).
    Unit,
    /// RGB 0..255 as floats.
    Raw,
    /// (RGB / 255 - ImageNet mean) / ImageNet std (mmdetection without the
    /// normalisation baked in).
    Imagenet,
}

/// Tuning of an ONNX detector.
#[derive(Debug, Clone, PartialEq)]
pub struct OnnxConfig {
    /// The layout; found from the model's outputs when `None`.
    pub layout: Option<Layout>,
    /// The class map; by layout when `None` (coco91 for retinanet, coco80 otherwise).
    pub classes: Option<ClassMap>,
    pub score_threshold: f32,
    /// Boxes overlapping more than this are one vehicle (class-agnostic).
    pub nms_iou: f32,
    /// Input size for models whose input is dynamic, px (square).
    pub input_size: u32,
    pub input_scale: InputScale,
    /// Frames larger than this many times the input (on their longer side) are tiled
    /// at full resolution instead of shrunk.
    pub tile_above: f64,
    /// Overlap of neighbouring tiles, share of the tile.
    pub tile_overlap: f64,
}

impl Default for OnnxConfig {
    fn default() -> Self {
        OnnxConfig {
            layout: None,
            classes: None,
            score_threshold: 0.35,
            nms_iou: 0.5,
            input_size: 640,
            input_scale: InputScale::Unit,
            tile_above: 1.5,
            tile_overlap: 0.25,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum OnnxError {
    #[error("detector model {0} does not exist")]
    Missing(PathBuf),
    #[error("{path} is not an ONNX model ONNX Runtime can load: {message}")]
    NotOnnx { path: PathBuf, message: String },
    #[error(
        "{path}: unknown output layout (outputs: {outputs}); expected yolov8 [1, 4+nc, N], nms-free [1, N, 6], retinanet boxes/scores/labels or mmdeploy dets/labels (or name one with --layout)"
    )]
    UnknownLayout { path: PathBuf, outputs: String },
    #[error("{path}: input {input} is not [1, 3, H, W] float: {dtype}")]
    BadInput {
        path: PathBuf,
        input: String,
        dtype: String,
    },
    #[error("{path}: the model's outputs do not fit the {layout:?} layout: {message}")]
    Mismatch {
        path: PathBuf,
        layout: Layout,
        message: String,
    },
    #[error(transparent)]
    Runtime(#[from] ort_runtime::OrtError),
    #[error("running {path}: {message}")]
    Run { path: PathBuf, message: String },
    #[error(transparent)]
    OpenCv(#[from] opencv::Error),
}

/// A loaded ONNX detector.
pub struct OnnxDetector {
    path: PathBuf,
    session: Session,
    input: String,
    in_w: u32,
    in_h: u32,
    layout: Layout,
    classes: ClassMap,
    cfg: OnnxConfig,
}

fn describe(dtype: &ValueType) -> String {
    match dtype {
        ValueType::Tensor { ty, shape, .. } => format!("{ty:?}{:?}", &shape[..]),
        other => format!("{other}"),
    }
}

fn shape_of(dtype: &ValueType) -> Vec<i64> {
    dtype.tensor_shape().map(|s| s.to_vec()).unwrap_or_default()
}

/// The layout a model's outputs (name, shape) have, if any known one.
pub fn detect_layout(outputs: &[(String, Vec<i64>)]) -> Option<Layout> {
    let named = |n: &str| outputs.iter().find(|(o, _)| o == n).map(|(_, s)| s.clone());
    if let (Some(b), Some(s), Some(l)) = (named("boxes"), named("scores"), named("labels"))
        && b.len() == 2
        && s.len() == 1
        && l.len() == 1
    {
        return Some(Layout::Retinanet);
    }
    if let (Some(d), Some(l)) = (named("dets"), named("labels"))
        && d.len() == 3
        && l.len() == 2
    {
        return Some(Layout::Mmdeploy);
    }
    if outputs.len() == 1 && outputs[0].1.len() == 3 {
        let s = &outputs[0].1;
        let (a, b) = (s[1], s[2]);
        if b == 6 && a != 6 {
            return Some(Layout::NmsFree);
        }
        // [1, 4 + nc, N].
        if a >= 5 {
            return Some(Layout::Yolov8);
        }
    }
    None
}

impl OnnxDetector {
    pub fn open(path: &Path, cfg: OnnxConfig) -> Result<Self, OnnxError> {
        if !path.is_file() {
            return Err(OnnxError::Missing(path.to_path_buf()));
        }
        let env = ort_runtime::environment()?;
        let not_onnx = |e: ort::Error| OnnxError::NotOnnx {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        let session = Session::builder(env)
            .map_err(not_onnx)?
            .commit_from_file(path)
            .map_err(not_onnx)?;
        let input = session
            .inputs()
            .first()
            .ok_or_else(|| OnnxError::BadInput {
                path: path.to_path_buf(),
                input: "(none)".into(),
                dtype: "the model has no input".into(),
            })?;
        let in_shape = shape_of(input.dtype());
        let float = input.dtype().tensor_type() == Some(TensorElementType::Float32);
        if !float || in_shape.len() != 4 || (in_shape[1] != 3 && in_shape[1] >= 0) {
            return Err(OnnxError::BadInput {
                path: path.to_path_buf(),
                input: input.name().to_string(),
                dtype: describe(input.dtype()),
            });
        }
        let dim = |d: i64| if d > 0 { d as u32 } else { cfg.input_size };
        let (in_h, in_w) = (dim(in_shape[2]), dim(in_shape[3]));
        let outputs: Vec<(String, Vec<i64>)> = session
            .outputs()
            .iter()
            .map(|o| (o.name().to_string(), shape_of(o.dtype())))
            .collect();
        let layout = match cfg.layout.or_else(|| detect_layout(&outputs)) {
            Some(l) => l,
            None => {
                return Err(OnnxError::UnknownLayout {
                    path: path.to_path_buf(),
                    outputs: session
                        .outputs()
                        .iter()
                        .map(|o| format!("{} {}", o.name(), describe(o.dtype())))
                        .collect::<Vec<_>>()
                        .join(", "),
                });
            }
        };
        let classes = cfg.classes.clone().unwrap_or_else(|| match layout {
            Layout::Retinanet => ClassMap::coco91(),
            _ => ClassMap::coco80(),
        });
        tracing::info!(model = %path.display(), ?layout, in_w, in_h, "ONNX detector loaded");
        Ok(OnnxDetector {
            path: path.to_path_buf(),
            input: input.name().to_string(),
            session,
            in_w,
            in_h,
            layout,
            classes,
            cfg,
        })
    }

    pub fn layout(&self) -> Layout {
        self.layout
    }

    pub fn input_size(&self) -> (u32, u32) {
        (self.in_w, self.in_h)
    }

    /// The vehicles of a frame (BGR), axis-aligned boxes in its pixels.
    pub fn detect(&mut self, frame_bgr: &Mat) -> Result<Vec<AxisBox>, OnnxError> {
        let (w, h) = (frame_bgr.cols() as u32, frame_bgr.rows() as u32);
        let big = w as f64 > self.cfg.tile_above * self.in_w as f64
            || h as f64 > self.cfg.tile_above * self.in_h as f64;
        let mut all = Vec::new();
        if !big {
            all = self.run_window(frame_bgr, 0, 0)?;
        } else {
            let rects = tiles(w, h, self.in_w, self.in_h, self.cfg.tile_overlap);
            for r in &rects {
                let tile = Mat::roi(frame_bgr, *r)?.try_clone()?;
                let boxes = self.run_window(&tile, r.x, r.y)?;
                // A box cut by an inner tile edge is seen whole by the neighbour tile.
                let inner = |edge: i32, at: i32| edge != at;
                all.extend(boxes.into_iter().filter(|b| {
                    let m = TILE_EDGE_MARGIN_PX;
                    !((b.x0 - r.x as f32 <= m && inner(r.x, 0))
                        || (b.y0 - r.y as f32 <= m && inner(r.y, 0))
                        || ((r.x + r.width) as f32 - b.x1 <= m && inner(r.x + r.width, w as i32))
                        || ((r.y + r.height) as f32 - b.y1 <= m && inner(r.y + r.height, h as i32)))
                }));
            }
        }
        Ok(nms(all, self.cfg.nms_iou))
    }

    /// Runs the model on one window of the frame (letterboxed) placed at (ox, oy).
    fn run_window(&mut self, img: &Mat, ox: i32, oy: i32) -> Result<Vec<AxisBox>, OnnxError> {
        let (w, h) = (img.cols() as u32, img.rows() as u32);
        let window = Window {
            letterbox: Letterbox::fit(w, h, self.in_w, self.in_h),
            w,
            h,
            ox,
            oy,
        };
        let tensor = self.input_tensor(img, &window.letterbox)?;
        let raw = self.infer(tensor)?;
        let out = self.window_boxes(raw, &window);
        Ok(nms(out, self.cfg.nms_iou))
    }

    /// The model's input for `img`: letterboxed, NCHW float RGB.
    fn input_tensor(&self, img: &Mat, lb: &Letterbox) -> Result<Tensor<f32>, OnnxError> {
        let input = self.prepare(img, lb)?;
        Tensor::from_array(([1usize, 3, self.in_h as usize, self.in_w as usize], input)).map_err(
            |e: ort::Error| OnnxError::Run {
                path: self.path.clone(),
                message: e.to_string(),
            },
        )
    }

    /// One run of the model on `tensor`: its boxes as the layout gives them.
    fn infer(&mut self, tensor: Tensor<f32>) -> Result<Vec<RawBox>, OnnxError> {
        let outputs = self
            .session
            .run(ort::inputs![self.input.as_str() => tensor])
            .map_err(|e| OnnxError::Run {
                path: self.path.clone(),
                message: e.to_string(),
            })?;
        let outputs = Outputs {
            outputs: &outputs,
            path: &self.path,
            layout: self.layout,
        };
        match self.layout {
            Layout::Yolov8 => outputs.yolov8(),
            Layout::NmsFree => outputs.nms_free(),
            Layout::Retinanet => outputs.retinanet(),
            Layout::Mmdeploy => outputs.mmdeploy(),
        }
    }

    /// A window's raw boxes in frame pixels: those scored at least the threshold and of
    /// a mapped class, back through the letterbox, clamped to the window, placed at its
    /// origin, and at least [`MIN_BOX_SIDE_PX`] each way.
    fn window_boxes(&self, raw: Vec<RawBox>, window: &Window) -> Vec<AxisBox> {
        let (lb, ox, oy) = (&window.letterbox, window.ox, window.oy);
        let back =
            |v: f32, pad: f64, origin: i32| ((v as f64 - pad) / lb.scale) as f32 + origin as f32;
        let (fw, fh) = (window.w as f32, window.h as f32);
        let mut out = Vec::new();
        for r in raw {
            if r.score.is_nan() || r.score < self.cfg.score_threshold {
                continue;
            }
            let Some(class) = self.classes.get(r.class_id.round() as i64) else {
                continue;
            };
            let x0 = back(r.x0, lb.pad_x, 0).clamp(0.0, fw);
            let y0 = back(r.y0, lb.pad_y, 0).clamp(0.0, fh);
            let x1 = back(r.x1, lb.pad_x, 0).clamp(0.0, fw);
            let y1 = back(r.y1, lb.pad_y, 0).clamp(0.0, fh);
            if x1 - x0 < MIN_BOX_SIDE_PX || y1 - y0 < MIN_BOX_SIDE_PX {
                continue;
            }
            out.push(AxisBox {
                x0: x0 + ox as f32,
                y0: y0 + oy as f32,
                x1: x1 + ox as f32,
                y1: y1 + oy as f32,
                score: r.score,
                class,
            });
        }
        out
    }

    /// The letterboxed image as NCHW float RGB.
    fn prepare(&self, img: &Mat, lb: &Letterbox) -> Result<Vec<f32>, OnnxError> {
        let (w, h) = (img.cols() as f64, img.rows() as f64);
        let (sw, sh) = (
            ((w * lb.scale).round() as i32).max(1),
            ((h * lb.scale).round() as i32).max(1),
        );
        let mut resized = Mat::default();
        if sw == img.cols() && sh == img.rows() {
            resized = img.try_clone()?;
        } else {
            imgproc::resize(
                img,
                &mut resized,
                Size::new(sw, sh),
                0.0,
                0.0,
                imgproc::INTER_AREA,
            )?;
        }
        let mut boxed = Mat::new_size_with_default(
            Size::new(self.in_w as i32, self.in_h as i32),
            core::CV_8UC3,
            Scalar::all(LETTERBOX_GREY_LEVELS),
        )?;
        let dst = Rect::new(
            lb.pad_x as i32,
            lb.pad_y as i32,
            sw.min(self.in_w as i32),
            sh.min(self.in_h as i32),
        );
        {
            let src = Mat::roi(&resized, Rect::new(0, 0, dst.width, dst.height))?;
            let mut roi = boxed.roi_mut(dst)?;
            src.copy_to(&mut roi)?;
        }
        let bytes = boxed.data_bytes()?;
        let plane = (self.in_w * self.in_h) as usize;
        let mut out = vec![0f32; 3 * plane];
        const MEAN: [f32; 3] = [0.485, 0.456, 0.406];
        const STD: [f32; 3] = [0.229, 0.224, 0.225];
        for (i, px) in bytes.chunks_exact(3).enumerate() {
            for c in 0..3 {
                // BGR in, RGB planes out.
                let v = px[2 - c] as f32;
                out[c * plane + i] = match self.cfg.input_scale {
                    InputScale::Unit => v / 255.0,
                    InputScale::Raw => v,
                    InputScale::Imagenet => (v / 255.0 - MEAN[c]) / STD[c],
                };
            }
        }
        Ok(out)
    }
}

/// Boxes narrower or lower than this in the frame are dropped, px: no vehicle is that
/// small, and a box squeezed against the frame's border by clamping can be.
const MIN_BOX_SIDE_PX: f32 = 1.0;

/// A box of a tile that comes this close to an inner tile edge is dropped, px: the
/// neighbour tile sees it whole.
const TILE_EDGE_MARGIN_PX: f32 = 2.0;

/// The grey of the letterbox's padding, levels (what Ultralytics pads with in training).
const LETTERBOX_GREY_LEVELS: f64 = 114.0;

/// One window of the frame the model runs on: its size, where it lies in the frame, and
/// how it is letterboxed into the model's input.
struct Window {
    letterbox: Letterbox,
    /// The window's size, px.
    w: u32,
    h: u32,
    /// The window's top-left corner in the frame, px.
    ox: i32,
    oy: i32,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_from_output_shapes() {
        let one = |s: &[i64]| vec![("output0".to_string(), s.to_vec())];
        assert_eq!(detect_layout(&one(&[1, 84, 8400])), Some(Layout::Yolov8));
        assert_eq!(detect_layout(&one(&[1, 84, -1])), Some(Layout::Yolov8));
        assert_eq!(detect_layout(&one(&[1, 300, 6])), Some(Layout::NmsFree));
        assert_eq!(detect_layout(&one(&[1, 3, 7, 7])), None);
        let named = |v: &[(&str, &[i64])]| {
            v.iter()
                .map(|(n, s)| (n.to_string(), s.to_vec()))
                .collect::<Vec<_>>()
        };
        assert_eq!(
            detect_layout(&named(&[
                ("boxes", &[-1, 4]),
                ("scores", &[-1]),
                ("labels", &[-1])
            ])),
            Some(Layout::Retinanet)
        );
        assert_eq!(
            detect_layout(&named(&[("dets", &[1, -1, 5]), ("labels", &[1, -1])])),
            Some(Layout::Mmdeploy)
        );
    }
}
