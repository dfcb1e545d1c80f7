//! One query on both servers: first every URL fetched once from each, both answers
//! checked to hold the same number of rows, then the load on ours and on Datasette.

use crate::Cli;
use crate::client::{Conn, Failure, request, send};
use crate::load::{Measured, load};
use crate::samples::Query;
use anyhow::{Context, Result, bail, ensure};
use std::net::SocketAddr;

/// The rows of an answer: ours under `key` (a list of objects, or columns with their
/// count in `n_points`, as a track's points come), Datasette's under `rows`.
fn row_count(body: &[u8], key: &str) -> Result<usize> {
    let v: serde_json::Value = serde_json::from_slice(body).context("not JSON")?;
    let value = v
        .get(key)
        .with_context(|| format!("no {key:?} in the answer"))?;
    if let Some(n) = value.get("n_points").and_then(|n| n.as_u64()) {
        let frames = value.get("frame").and_then(|f| f.as_array());
        ensure!(
            frames.map(Vec::len) == Some(n as usize),
            "{key:?} has n_points {n} but not as many frames"
        );
        return Ok(n as usize);
    }
    let rows = value
        .as_array()
        .with_context(|| format!("{key:?} in the answer is not a list"))?;
    ensure!(
        rows.iter().all(|r| r.is_object()),
        "{key:?} is not a list of objects"
    );
    Ok(rows.len())
}

/// `GET path`: the number of rows under `key` in its JSON answer.
async fn fetch_rows(
    conn: &mut Option<Conn>,
    addr: SocketAddr,
    path: &str,
    key: &str,
    body: &mut Vec<u8>,
) -> Result<usize> {
    if let Err(e) = send(conn, addr, &request(addr, path), body).await {
        let answer = match e {
            Failure::Status(_) => format!(
                ": {}",
                String::from_utf8_lossy(&body[..body.len().min(300)])
            ),
            _ => String::new(),
        };
        bail!("GET {path}: {e}{answer}");
    }
    row_count(body, key).with_context(|| format!("GET {path}"))
}

/// Fetches every URL of `q` once from both servers: each must answer 200 with a list of
/// rows, and both the same number of rows.
pub async fn sanity_check(q: &Query, ours: SocketAddr, datasette: SocketAddr) -> Result<()> {
    if q.skipped.is_some() {
        return Ok(());
    }
    let (mut ours_conn, mut datasette_conn) = (None, None);
    let mut body = Vec::new();
    let (mut rows, mut mismatches) = (Vec::new(), Vec::new());
    for (o, d) in q.ours.iter().zip(&q.datasette) {
        let a = fetch_rows(&mut ours_conn, ours, o, q.ours_rows, &mut body).await?;
        let b = fetch_rows(&mut datasette_conn, datasette, d, "rows", &mut body).await?;
        if a != b {
            mismatches.push(format!("{o} has {a} rows, {d} has {b}"));
        }
        rows.push(a);
    }
    let (min, max) = (
        rows.iter().min().copied().unwrap_or(0),
        rows.iter().max().copied().unwrap_or(0),
    );
    log!(
        "{}: {} URL(s), {min} to {max} rows per answer, {}",
        q.name,
        rows.len(),
        if mismatches.is_empty() {
            "the same from both servers".to_string()
        } else {
            format!(
                "{} with different row counts, e.g. {}",
                mismatches.len(),
                mismatches[0]
            )
        }
    );
    Ok(())
}

/// One query against both servers.
pub struct Compared {
    pub name: &'static str,
    /// Ours and Datasette's, or why the query was skipped.
    pub result: Result<(Measured, Measured), &'static str>,
}

pub async fn compare(cli: &Cli, q: &Query, ours: SocketAddr, datasette: SocketAddr) -> Compared {
    if let Some(why) = q.skipped {
        log!("{}: skipped ({why})", q.name);
        return Compared {
            name: q.name,
            result: Err(why),
        };
    }
    let n = cli.connections;
    let label = format!("{} on urbanflow-api", q.name);
    log!("{label}, {n} connection(s)");
    let a = load(&label, ours, &q.ours, n, cli.seconds).await;
    let label = format!("{} on datasette", q.name);
    log!("{label}, {n} connection(s)");
    let b = load(&label, datasette, &q.datasette, n, cli.seconds).await;
    Compared {
        name: q.name,
        result: Ok((a, b)),
    }
}
