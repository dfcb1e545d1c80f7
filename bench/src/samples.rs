//! What the URLs are built from: recordings, tracks, frames and pages of pairs sampled
//! from the database, and the four queries built from them, each as the same rows asked
//! of both servers URL by URL.

use anyhow::{Context, Result, ensure};
use std::path::Path;
use urbanflow::store::Store;
use urbanflow::types::{GlobalTrackId, RecordingId, TrackId};

/// Recordings sampled for the per-recording queries.
const MAX_RECORDINGS: usize = 8;
/// Tracks, and frames, sampled per recording.
const PER_RECORDING: usize = 16;
/// Pages of pairs sampled.
const MAX_PAIR_PAGES: usize = 16;
/// Page size of the paged queries (tracks, pairs).
const PAGE: usize = 100;

/// One sampled recording: tracks spread over its ids, frames spread over those that have
/// vehicles.
#[derive(Debug)]
pub struct SampledRecording {
    pub id: i64,
    pub tracks: Vec<i64>,
    pub frames: Vec<i64>,
}

/// What the URLs are built from.
#[derive(Debug)]
pub struct Samples {
    pub n_recordings: u64,
    pub n_tracks: u64,
    pub n_points: u64,
    pub n_pairs: u64,
    pub recordings: Vec<SampledRecording>,
    /// The maneuver filtered on (TL when any track has it, else the most common one) and
    /// the recordings that have tracks with it.
    pub maneuver: Option<String>,
    pub maneuver_recordings: Vec<i64>,
    /// The pair kind filtered on (GS-TL when present, else the most common one) and the
    /// ids after which the sampled pages start (`None`: the first page).
    pub pair_kind: Option<String>,
    pub pair_pages: Vec<Option<i64>>,
}

/// Up to `n` items of `items`, evenly spread from the first.
fn spread<T: Clone>(items: &[T], n: usize) -> Vec<T> {
    if items.len() <= n {
        return items.to_vec();
    }
    (0..n).map(|i| items[i * items.len() / n].clone()).collect()
}

/// `preferred` when it is among `counts` (value, count), else the most common value.
fn pick(counts: &[(String, i64)], preferred: &str) -> Option<String> {
    if counts.iter().any(|(v, _)| v == preferred) {
        return Some(preferred.to_string());
    }
    counts
        .iter()
        .max_by_key(|(_, n)| *n)
        .map(|(v, _)| v.clone())
}

impl Samples {
    pub async fn load(db: &Path) -> Result<Samples> {
        let store = Store::open_read_only(db)
            .await
            .with_context(|| format!("opening {}", db.display()))?;
        let samples = Samples::query(&store).await;
        store.close().await;
        samples
    }

    async fn query(store: &Store) -> Result<Samples> {
        let pool = store.pool();
        let count = async |sql: &'static str| {
            let n: i64 = sqlx::query_scalar(sql).fetch_one(pool).await?;
            anyhow::Ok(n as u64)
        };
        let (n_recordings, n_tracks, n_points, n_pairs) = (
            count("SELECT count(*) FROM recordings").await?,
            count("SELECT count(*) FROM tracks").await?,
            count("SELECT count(*) FROM track_points").await?,
            count("SELECT count(*) FROM pairs").await?,
        );

        let ids: Vec<i64> = sqlx::query_scalar("SELECT id FROM recordings ORDER BY id")
            .fetch_all(pool)
            .await?;
        ensure!(!ids.is_empty(), "the database has no recordings");
        let mut recordings = Vec::new();
        for id in spread(&ids, MAX_RECORDINGS) {
            let tracks: Vec<i64> = sqlx::query_scalar(
                "SELECT track_id FROM tracks WHERE recording_id = ? ORDER BY track_id",
            )
            .bind(id)
            .fetch_all(pool)
            .await?;
            let frames: Vec<i64> = sqlx::query_scalar(
                "SELECT DISTINCT frame FROM track_points WHERE recording_id = ? ORDER BY frame",
            )
            .bind(id)
            .fetch_all(pool)
            .await?;
            recordings.push(SampledRecording {
                id,
                tracks: spread(&tracks, PER_RECORDING),
                frames: spread(&frames, PER_RECORDING),
            });
        }

        let maneuvers: Vec<(String, i64)> = sqlx::query_as(
            "SELECT maneuver, count(*) FROM tracks WHERE maneuver IS NOT NULL GROUP BY maneuver",
        )
        .fetch_all(pool)
        .await?;
        let maneuver = pick(&maneuvers, "TL");
        let maneuver_recordings = match &maneuver {
            Some(m) => {
                let ids: Vec<i64> = sqlx::query_scalar(
                    "SELECT DISTINCT recording_id FROM tracks WHERE maneuver = ? \
                     ORDER BY recording_id",
                )
                .bind(m)
                .fetch_all(pool)
                .await?;
                spread(&ids, MAX_RECORDINGS)
            }
            None => Vec::new(),
        };

        let kinds: Vec<(String, i64)> =
            sqlx::query_as("SELECT kind, count(*) FROM pairs GROUP BY kind")
                .fetch_all(pool)
                .await?;
        let pair_kind = pick(&kinds, "GS-TL");
        let pair_pages = match &pair_kind {
            Some(k) => {
                let ids: Vec<i64> =
                    sqlx::query_scalar("SELECT id FROM pairs WHERE kind = ? ORDER BY id")
                        .bind(k)
                        .fetch_all(pool)
                        .await?;
                // The first page, then the full pages after it: each starts after the
                // last id of the page before.
                let full = (ids.len() / PAGE).max(1);
                let starts: Vec<Option<i64>> = (0..full)
                    .map(|p| p.checked_sub(1).map(|q| ids[(q + 1) * PAGE - 1]))
                    .collect();
                spread(&starts, MAX_PAIR_PAGES)
            }
            None => Vec::new(),
        };

        Ok(Samples {
            n_recordings,
            n_tracks,
            n_points,
            n_pairs,
            recordings,
            maneuver,
            maneuver_recordings,
            pair_kind,
            pair_pages,
        })
    }

    /// The four queries; `db` is the database's route in Datasette's URLs.
    pub fn queries(&self, db: &str) -> Vec<Query> {
        let mut tracks = Query::new(
            "tracks_by_maneuver",
            "tracks",
            self.maneuver.is_none().then_some("no track has a maneuver"),
        );
        if let Some(m) = &self.maneuver {
            for r in &self.maneuver_recordings {
                tracks.push(
                    format!("/api/v1/recordings/{r}/tracks?maneuver={m}&limit={PAGE}"),
                    format!(
                        "/{db}/tracks.json?recording_id={r}&maneuver={m}&_size={PAGE}&_shape=objects&_nocount=1&_nosuggest=1"
                    ),
                );
            }
        }
        let mut points = Query::new("track_points", "points", None);
        let mut frames = Query::new("frame", "vehicles", None);
        for rec in &self.recordings {
            let r = rec.id;
            for &t in &rec.tracks {
                let gid = GlobalTrackId::new(RecordingId(r), TrackId(t));
                points.push(
                    format!("/api/v1/tracks/{gid}?points=true"),
                    format!(
                        "/{db}/track_points.json?recording_id={r}&track_id={t}&_size=max&_shape=objects&_nocount=1&_nosuggest=1"
                    ),
                );
            }
            for &f in &rec.frames {
                frames.push(
                    format!("/api/v1/recordings/{r}/frames/{f}"),
                    format!(
                        "/{db}/track_points.json?recording_id={r}&frame={f}&_size=max&_shape=objects&_nocount=1&_nosuggest=1"
                    ),
                );
            }
        }
        let mut pairs = Query::new(
            "pairs_by_kind",
            "pairs",
            self.pair_kind
                .is_none()
                .then_some("the database has no pairs"),
        );
        if let Some(k) = &self.pair_kind {
            for start in &self.pair_pages {
                let (ours, theirs) = match start {
                    Some(id) => (format!("&after={id}"), format!("&_next={id}")),
                    None => (String::new(), String::new()),
                };
                pairs.push(
                    format!("/api/v1/pairs?kind={k}&limit={PAGE}{ours}"),
                    format!("/{db}/pairs.json?kind={k}&_size={PAGE}&_shape=objects&_nocount=1&_nosuggest=1{theirs}"),
                );
            }
        }
        for q in [&mut points, &mut frames] {
            if q.ours.is_empty() {
                q.skipped = Some("no sampled recording has points");
            }
        }
        vec![tracks, points, pairs, frames]
    }
}

/// One kind of request: the same rows asked of both servers, URL by URL.
pub struct Query {
    pub name: &'static str,
    /// The key of the array of rows in our answers (Datasette's is `rows`).
    pub ours_rows: &'static str,
    pub ours: Vec<String>,
    pub datasette: Vec<String>,
    /// Why the query is not run, when it is not.
    pub skipped: Option<&'static str>,
}

impl Query {
    /// A query without URLs yet; `skipped` is why it cannot run, if it cannot.
    fn new(name: &'static str, ours_rows: &'static str, skipped: Option<&'static str>) -> Query {
        Query {
            name,
            ours_rows,
            ours: Vec::new(),
            datasette: Vec::new(),
            skipped,
        }
    }

    fn push(&mut self, ours: String, datasette: String) {
        self.ours.push(ours);
        self.datasette.push(datasette);
    }
}
