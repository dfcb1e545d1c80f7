//! The one chain from a recording's detections to its labelled dataset, shared by the
//! worker and the benches: tracks in the site's world frame (a site file's, or one
//! inferred from tracks made in a provisional frame, then moved into its frame), road
//! coordinates, maneuvers and interacting pairs.

use crate::dataset::InteractionPair;
use crate::detection::Detection;
use crate::geometry::{Vec2, WorldFromRef};
use crate::labels::{find_pairs, label_tracks, locate_points};
use crate::site::SiteModel;
use crate::site::infer::{infer_site, reframe};
use crate::tracking::pipeline::{Tracked, TrackingConfig, track_detections};

/// Where a recording's site comes from.
#[derive(Debug, Clone)]
pub enum SiteSource {
    /// A site file, read already.
    File(SiteModel),
    /// Inferred from the tracks (centre, arms, lanes, stop lines); the scale is given.
    Infer(InferSite),
}

/// What inferring a site needs besides the tracks.
#[derive(Debug, Clone)]
pub struct InferSite {
    /// The scale, m per reference-frame pixel.
    pub m_per_px: f64,
    /// The reference frame's size, px: tracks are made in a provisional frame centred
    /// on it until the intersection's centre is found.
    pub width_px: u32,
    pub height_px: u32,
    /// The inferred site's name.
    pub name: String,
    /// What the site is inferred from, for its validation errors (a file name).
    pub from: String,
}

/// Why a chain could not run.
#[derive(Debug, thiserror::Error)]
pub enum ChainError {
    #[error(
        "the site could not be inferred from the tracks (too little traffic?); give a site file with --site: {0}"
    )]
    NoSite(#[source] crate::site::SiteError),
}

/// Where the site came from, as reports name it.
impl SiteSource {
    pub fn kind(&self) -> &'static str {
        match self {
            SiteSource::File(_) => "file",
            SiteSource::Infer(_) => "inferred",
        }
    }
}

/// The tracks of `detections` (`n_frames` frames at `fps`) and the site they lie in:
/// the file's, or one inferred from the tracks, which are then moved into its frame.
pub fn track_in_site(
    detections: &[Detection],
    source: SiteSource,
    fps: f64,
    n_frames: u32,
    cfg: &TrackingConfig,
) -> Result<(SiteModel, Tracked), ChainError> {
    match source {
        SiteSource::File(site) => {
            let tracked = track_detections(detections, &site.world(), fps, n_frames, cfg);
            Ok((site, tracked))
        }
        SiteSource::Infer(infer) => {
            let provisional = WorldFromRef {
                m_per_px: infer.m_per_px,
                center_ref_px: Vec2::new(infer.width_px as f64 / 2.0, infer.height_px as f64 / 2.0),
            };
            let mut tracked = track_detections(detections, &provisional, fps, n_frames, cfg);
            let site = infer_site(&tracked.tracks, &tracked.points, &provisional, &infer.name);
            site.validate(&format!("inferred from {}", infer.from))
                .map_err(ChainError::NoSite)?;
            reframe(&mut tracked.points, &provisional, &site.world());
            Ok((site, tracked))
        }
    }
}

/// A recording's tracks labelled in its site.
#[derive(Debug, Clone)]
pub struct Labelled {
    pub site: SiteModel,
    pub tracked: Tracked,
    pub pairs: Vec<InteractionPair>,
}

/// Road coordinates for every point, the maneuver of every track and the interacting
/// pairs, in `site`.
pub fn label(site: SiteModel, mut tracked: Tracked, fps: f64) -> Labelled {
    locate_points(&site, &mut tracked.points);
    label_tracks(&site, &mut tracked.tracks, &tracked.points);
    let pairs = find_pairs(&site, &tracked.tracks, &tracked.points, fps);
    Labelled {
        site,
        tracked,
        pairs,
    }
}

/// The whole chain: [`track_in_site`], then [`label`].
pub fn label_detections(
    detections: &[Detection],
    source: SiteSource,
    fps: f64,
    n_frames: u32,
    cfg: &TrackingConfig,
) -> Result<Labelled, ChainError> {
    let (site, tracked) = track_in_site(detections, source, fps, n_frames, cfg)?;
    Ok(label(site, tracked, fps))
}
