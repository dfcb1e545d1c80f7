//! `bench labels`: the whole chain on a synthetic recording — detections (or the
//! simulated detector), tracks, the site (its file, or inferred from the tracks), road
//! coordinates, maneuvers and interacting pairs — scored against the truth.

use crate::bench::track::{self, TrackSource};
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::Path;
pub use urbanflow::labels::chain::Labelled;
use urbanflow::labels::chain::{InferSite, SiteSource, label_detections};
use urbanflow::labels::eval::{LabelReport, evaluate};
use urbanflow::site::SiteModel;
use urbanflow::site::infer::{reframe, scale_from_lanes};
use urbanflow::tracking::mot::evaluate_with_matches;
use urbanflow::tracking::pipeline::TrackingConfig;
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
    let source = match site {
        SiteChoice::File(p) => SiteSource::File(SiteModel::read(p)?),
        SiteChoice::Infer => SiteSource::Infer(InferSite {
            m_per_px: truth.meta.m_per_px,
            width_px: truth.meta.width,
            height_px: truth.meta.height,
            name: truth.meta.scenario.clone(),
            from: "the tracks".into(),
        }),
    };
    let site_kind = source.kind();
    let Labelled {
        site,
        tracked,
        pairs,
    } = label_detections(&detections, source, fps, n_frames, cfg)?;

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

/// Writes what `bench labels --save` keeps into `dir` (created): the site used
/// (`site.json`), the labelled points and tracks (`points.csv`, `tracks.csv`) and the
/// pairs (`pairs.csv`).
pub fn save(dir: &Path, out: &Labelled) -> Result<()> {
    std::fs::create_dir_all(dir)?;
    out.site.write(&dir.join("site.json"))?;
    track::write_tracks(dir, &out.tracked)?;
    let mut w = csv::Writer::from_path(dir.join("pairs.csv"))?;
    for p in &out.pairs {
        w.serialize(p)?;
    }
    w.flush()?;
    Ok(())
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
