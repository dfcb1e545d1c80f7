//! `bench labels`: the whole chain on a synthetic recording — detections (or the
//! simulated detector), tracks, the site (its file, or inferred from the tracks), road
//! coordinates, maneuvers and interacting pairs — scored against the truth.

use crate::track::{self, TrackSource};
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::Path;
use urbanflow::dataset::InteractionPair;
use urbanflow::geometry::{Vec2, WorldFromRef};
use urbanflow::labels::eval::{LabelReport, evaluate};
use urbanflow::labels::{find_pairs, label_tracks, locate_points};
use urbanflow::site::SiteModel;
use urbanflow::site::infer::{infer_site, reframe, scale_from_lanes};
use urbanflow::tracking::mot::evaluate_with_matches;
use urbanflow::tracking::pipeline::{Tracked, TrackingConfig, track_detections};
use urbanflow::truth::Truth;

/// Where the site model comes from.
pub enum SiteChoice<'a> {
    File(&'a Path),
    /// Inferred from the tracks; the scale is the truth's (given, as `--m-per-px` gives
    /// it to `detect`), the centre, arms, lanes and stop lines are not.
    Infer,
}

#[derive(Debug, Clone, Serialize)]
pub struct LabelBenchReport {
    /// "video", "csv" or "tracker-only".
    pub mode: String,
    /// "file" or "inferred".
    pub site: String,
    pub site_notes: Vec<String>,
    /// The scale the inferred lane widths imply if lanes are 3.5 m wide, m/px.
    pub scale_from_lanes_m_per_px: Option<f64>,
    pub mota: f64,
    pub idf1: f64,
    pub tracks: usize,
    #[serde(flatten)]
    pub labels: LabelReport,
}

/// The labelled outcome of a run.
pub struct Labelled {
    pub site: SiteModel,
    pub tracked: Tracked,
    pub pairs: Vec<InteractionPair>,
}

/// Runs the bench.
pub fn run(
    truth_dir: &Path,
    source: TrackSource<'_>,
    site: SiteChoice<'_>,
    cfg: &TrackingConfig,
    progress: &mut dyn FnMut(&str, u64, u64),
) -> Result<(LabelBenchReport, Labelled)> {
    let truth = Truth::read(truth_dir)?;
    let site_path = truth_dir.join("site.json");
    let true_site = SiteModel::read(&site_path).with_context(|| {
        format!(
            "the label bench takes the truth of sections and lanes from {} (the synthetic generator writes it)",
            site_path.display()
        )
    })?;
    let (mode, detections, _) = track::detections(truth_dir, &truth, source, progress)?;
    let (fps, n_frames) = (truth.meta.fps, truth.meta.n_frames);
    let (site, site_kind, mut tracked) = match site {
        SiteChoice::File(p) => {
            let site = SiteModel::read(p)?;
            let tracked = track_detections(&detections, &site.world(), fps, n_frames, cfg);
            (site, "file", tracked)
        }
        SiteChoice::Infer => {
            // A provisional frame centred on the image until the centre is found.
            let provisional = WorldFromRef {
                m_per_px: truth.meta.m_per_px,
                center_ref_px: Vec2::new(
                    truth.meta.width as f64 / 2.0,
                    truth.meta.height as f64 / 2.0,
                ),
            };
            let mut tracked = track_detections(&detections, &provisional, fps, n_frames, cfg);
            let site = infer_site(
                &tracked.tracks,
                &tracked.points,
                &provisional,
                &truth.meta.scenario,
            );
            site.validate("inferred from the tracks").context(
                "the site could not be inferred from the tracks (too little traffic?); give --site",
            )?;
            reframe(&mut tracked.points, &provisional, &site.world());
            (site, "inferred", tracked)
        }
    };
    locate_points(&site, &mut tracked.points);
    label_tracks(&site, &mut tracked.tracks, &tracked.points);
    let pairs = find_pairs(&site, &tracked.tracks, &tracked.points, fps);

    // Matching against the truth happens in the truth's world frame.
    let mut in_truth = tracked.clone();
    reframe(
        &mut in_truth.points,
        &site.world(),
        &track::world_of(&truth),
    );
    let (mot, matches) = evaluate_with_matches(&truth.tracks, &in_truth, fps, track::MATCH_IOU);
    let labels = evaluate(
        &truth,
        &true_site,
        &site,
        &tracked.tracks,
        &tracked.points,
        &pairs,
        &matches,
    );
    Ok((
        LabelBenchReport {
            mode: mode.to_string(),
            site: site_kind.to_string(),
            site_notes: site.notes.clone(),
            scale_from_lanes_m_per_px: (site_kind == "inferred")
                .then(|| scale_from_lanes(&site))
                .flatten(),
            mota: mot.mota,
            idf1: mot.idf1,
            tracks: tracked.tracks.len(),
            labels,
        },
        Labelled {
            site,
            tracked,
            pairs,
        },
    ))
}

/// The report as a table.
pub fn format_table(r: &LabelBenchReport) -> String {
    let l = &r.labels;
    let mut s = format!(
        "labels ({}, site {}): {} tracks (MOTA {:.3}, IDF1 {:.3})\n",
        r.mode, r.site, r.tracks, r.mota, r.idf1
    );
    s.push_str(&format!(
        "maneuver accuracy {:.4} over {} vehicles crossing the box\n",
        l.maneuver_accuracy, l.crossing_vehicles
    ));
    s.push_str(&format!(
        "section accuracy {:.4}, lane accuracy {:.4} over {} matched points\n",
        l.section_accuracy, l.lane_accuracy, l.matched_points
    ));
    s.push_str(&format!(
        "pairs: precision {:.4}, recall {:.4} ({} found, {} in the truth, {} matched); first through {:.4}; PET MAE {:.3} s\n",
        l.pair_precision, l.pair_recall, l.pairs, l.truth_pairs, l.matched_pairs, l.first_through_accuracy, l.pet_mae_s
    ));
    if let Some(k) = r.scale_from_lanes_m_per_px {
        s.push_str(&format!(
            "scale the lane widths imply (3.5 m lanes): {k:.4} m/px\n"
        ));
    }
    for n in &r.site_notes {
        s.push_str(&format!("site: {n}\n"));
    }
    s
}
