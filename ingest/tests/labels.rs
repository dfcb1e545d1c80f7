//! Road frame and labels on a synthetic recording: with its true site file and with the
//! site inferred from the tracks, the tracker-only chain labels maneuvers, lanes and
//! interacting pairs as the truth has them; a malformed site file is refused naming the
//! field.

mod common;

use common::synth;
use urbanflow::site::SiteModel;
use urbanflow_ingest::bench::labels::{self, SiteChoice};
use urbanflow_ingest::bench::track::TrackSource;

#[test]
fn labels_hold_with_the_site_file_and_with_the_inferred_site() {
    let dir = tempfile::tempdir().unwrap();
    let truth = synth(dir.path(), "four_way", 7, 40.0);
    assert!(!truth.pairs.is_empty(), "the clip needs interacting pairs");
    let site_file = dir.path().join("site.json");
    for choice in [SiteChoice::File(&site_file), SiteChoice::Infer] {
        let (r, out) = labels::run(
            dir.path(),
            TrackSource::Simulated(Default::default()),
            choice,
            &Default::default(),
            &mut |_, _, _| {},
        )
        .unwrap();
        let text = labels::format_table(&r);
        let l = &r.labels;
        assert!(l.crossing_vehicles >= 10, "{text}");
        assert!(l.maneuver_accuracy >= 0.95, "{text}");
        assert!(
            l.lane_accuracy >= 0.95 && l.section_accuracy >= 0.95,
            "{text}"
        );
        assert!(l.pair_precision >= 0.9 && l.pair_recall >= 0.9, "{text}");
        assert!(
            l.first_through_accuracy >= 0.95 && l.pet_mae_s <= 0.3,
            "{text}"
        );
        // Every point on the road has its coordinates; tracks that cross have entry and
        // exit sections.
        assert!(
            out.tracked
                .points
                .iter()
                .filter(|p| p.road.is_some())
                .count()
                * 10
                >= out.tracked.points.len() * 9
        );
        for t in out.tracked.tracks.iter().filter(|t| t.maneuver.is_some()) {
            assert!(t.entry_section.is_some() && t.exit_section.is_some());
        }
        if r.site == "inferred" {
            let truth_site = SiteModel::read(&site_file).unwrap();
            assert_eq!(out.site.arms.len(), truth_site.arms.len(), "{:?}", out.site);
            let (c, t) = (out.site.center_ref_px, truth_site.center_ref_px);
            assert!(
                (c[0] - t[0]).hypot(c[1] - t[1]) < 20.0,
                "centre {c:?} vs {t:?}"
            );
            assert!(r.scale_from_lanes_m_per_px.is_some());
        }
    }
}

#[test]
fn a_malformed_site_file_is_refused_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    synth(dir.path(), "tee", 2, 2.0);
    let good = std::fs::read_to_string(dir.path().join("site.json")).unwrap();
    let bench = |site: &str| {
        let p = dir.path().join("bad_site.json");
        std::fs::write(&p, site).unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_urbanflow-ingest"))
            .args(["bench", "labels", "--tracker-only", "--truth"])
            .arg(dir.path())
            .arg("--site")
            .arg(&p)
            .output()
            .unwrap();
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).to_string()
    };
    let e = bench(&good.replacen("\"lane_width_m\": 3.5", "\"lane_width_m\": 35.0", 1));
    assert!(e.contains("arms[0].lane_width_m"), "{e}");
    let e = bench(&good.replacen("\"m_per_px\"", "\"scale\"", 1));
    assert!(e.contains("scale") && e.contains("bad_site.json"), "{e}");
    let e = bench("{ \"name\": ");
    assert!(
        e.contains("bad_site.json") && e.contains("not a valid site"),
        "{e}"
    );
    // Two arms in one direction do not meet at a centre.
    let mut site: SiteModel = serde_json::from_str(&good).unwrap();
    site.arms[1].heading_deg = site.arms[0].heading_deg + 5.0;
    let e = bench(&serde_json::to_string(&site).unwrap());
    assert!(e.contains("arms[1].heading_deg"), "{e}");
}
