//! The load: `connections` keep-alive connections in a closed loop (each sends its next
//! request as soon as the previous answer is read), round-robin over a list of requests,
//! a warm-up, then a window whose completed requests give requests/s and the latency
//! percentiles.

use crate::WARM_UP;
use crate::client::{Failure, request, send};
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// How long a request still in flight at the end of a phase may take to finish.
const DRAIN: Duration = Duration::from_secs(120);
/// What one connection saw.
#[derive(Default)]
struct Tally {
    /// Latencies of the successful requests, µs.
    latencies_us: Vec<u32>,
    failed: u64,
    first_failure: Option<String>,
    /// When the request still in flight at the end was sent, if one was.
    unfinished_since: Option<Instant>,
}

/// One connection's closed loop: requests round-robin over `urls` until `end`, recording
/// those that complete after `measure_from`.
async fn connection(
    addr: SocketAddr,
    urls: Arc<Vec<Vec<u8>>>,
    next: Arc<AtomicUsize>,
    measure_from: Instant,
    end: tokio::time::Instant,
) -> Tally {
    let mut tally = Tally::default();
    let mut conn = None;
    let mut body = Vec::new();
    while tokio::time::Instant::now() < end {
        let req = &urls[next.fetch_add(1, Ordering::Relaxed) % urls.len()];
        let started = Instant::now();
        // A request still in flight at the end is neither a success nor a failure; it is
        // let finish (up to DRAIN) so that the server is idle when the next phase starts,
        // rather than still working off this one's backlog.
        let request = send(&mut conn, addr, req, &mut body);
        tokio::pin!(request);
        let Ok(outcome) = tokio::time::timeout_at(end, &mut request).await else {
            tally.unfinished_since = Some(started);
            let _ = tokio::time::timeout(DRAIN, request).await;
            break;
        };
        let done = Instant::now();
        let connect_failed = matches!(outcome, Err(Failure::Connect(_)));
        if done >= measure_from {
            match outcome {
                Ok(()) => {
                    let us = done.duration_since(started).as_micros();
                    tally.latencies_us.push(us.min(u128::from(u32::MAX)) as u32);
                }
                Err(e) => {
                    tally.failed += 1;
                    tally.first_failure.get_or_insert_with(|| e.to_string());
                }
            }
        }
        if connect_failed {
            // Do not spin on a refused connection.
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    }
    tally
}

/// One query against one server.
pub struct Measured {
    pub rps: f64,
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub failed: u64,
    /// Requests still in flight when the measurement ended.
    pub unfinished: u64,
}

/// Nearest-rank percentile `p` (0..=100) of sorted `v`, ms.
fn percentile_ms(sorted: &[u32], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0 * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    f64::from(sorted[rank - 1]) / 1000.0
}

/// Loads `addr` with GETs of `paths` over `connections` connections: the warm-up, then
/// `seconds`.
pub async fn load(
    label: &str,
    addr: SocketAddr,
    paths: &[String],
    connections: u32,
    seconds: u64,
) -> Measured {
    let requests = paths.iter().map(|p| request(addr, p)).collect();
    load_requests(label, addr, requests, connections, seconds).await
}

/// Loads `addr` with raw `requests`, round-robin, over `connections` connections.
pub async fn load_requests(
    label: &str,
    addr: SocketAddr,
    requests: Vec<Vec<u8>>,
    connections: u32,
    seconds: u64,
) -> Measured {
    let urls: Arc<Vec<Vec<u8>>> = Arc::new(requests);
    let next = Arc::new(AtomicUsize::new(0));
    let measure_from = Instant::now() + WARM_UP;
    let window = Duration::from_secs(seconds);
    let end = tokio::time::Instant::from_std(measure_from + window);
    let mut set = tokio::task::JoinSet::new();
    for _ in 0..connections {
        set.spawn(connection(
            addr,
            urls.clone(),
            next.clone(),
            measure_from,
            end,
        ));
    }
    let mut latencies = Vec::new();
    let (mut failed, mut first_failure) = (0, None);
    let (mut unfinished, mut oldest) = (0, None::<Instant>);
    while let Some(t) = set.join_next().await {
        let Ok(t) = t else { continue };
        latencies.extend(t.latencies_us);
        failed += t.failed;
        first_failure = first_failure.or(t.first_failure);
        if let Some(since) = t.unfinished_since {
            unfinished += 1;
            oldest = Some(oldest.map_or(since, |o| o.min(since)));
        }
    }
    if let Some(f) = first_failure {
        log!("{label}: {failed} failed request(s), the first: {f}");
    }
    // With slow answers, say how many the window cut off.
    if let Some(oldest) = oldest.filter(|o| end.into_std().duration_since(*o) > WARM_UP) {
        log!(
            "{label}: {} completed, {unfinished} still in flight at the end (not counted), the oldest \
             for {:.1} s",
            latencies.len(),
            end.into_std().duration_since(oldest).as_secs_f64()
        );
    }
    latencies.sort_unstable();
    Measured {
        rps: latencies.len() as f64 / window.as_secs_f64(),
        p50_ms: percentile_ms(&latencies, 50.0),
        p99_ms: percentile_ms(&latencies, 99.0),
        failed,
        unfinished,
    }
}
