//! An in-memory cache of JSON answers. Recordings never change once written, so an
//! answer about them stays right until the set of recordings changes (a new ingest, a
//! deletion): every key carries the database's generation, which a background task
//! bumps when it sees the recordings change, and entries of an older generation are
//! never hit again and age out. Bounded in bytes; the oldest entries go first.
//!
//! Handlers mark what may be cached ([`Cacheable`] in the response's extensions); the
//! middleware serves hits (304 included, from the stored ETag) and stores misses.

use crate::AppState;
use axum::body::{Body, Bytes};
use axum::extract::{Request, State};
use axum::http::{HeaderValue, Method, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::collections::{HashMap, VecDeque};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// Marks a response as cacheable.
#[derive(Debug, Clone, Copy)]
pub struct Cacheable;

/// Answers larger than this are not kept (a long track with its points is a few megabytes).
const MAX_ENTRY_BYTES: usize = 16 * 1024 * 1024;
/// How often the recordings are checked for changes.
pub const GENERATION_POLL: Duration = Duration::from_secs(2);

struct Entry {
    body: Bytes,
    etag: Option<HeaderValue>,
}

#[derive(Default)]
struct Inner {
    map: HashMap<String, Entry>,
    order: VecDeque<String>,
    bytes: usize,
}

/// The cache; a budget of 0 turns it off.
pub struct ResponseCache {
    budget: usize,
    generation: AtomicU64,
    inner: Mutex<Inner>,
}

impl ResponseCache {
    pub fn new(budget_bytes: usize) -> ResponseCache {
        ResponseCache {
            budget: budget_bytes,
            generation: AtomicU64::new(0),
            inner: Mutex::default(),
        }
    }

    pub fn enabled(&self) -> bool {
        self.budget > 0
    }

    /// Called when the recordings changed: every entry so far is stale.
    pub fn bump_generation(&self) {
        self.generation.fetch_add(1, Ordering::Relaxed);
        let mut inner = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        *inner = Inner::default();
    }

    fn key(&self, uri: &axum::http::Uri) -> String {
        format!(
            "{}|{}",
            self.generation.load(Ordering::Relaxed),
            uri.path_and_query().map_or("", |p| p.as_str())
        )
    }

    fn get(&self, key: &str) -> Option<(Bytes, Option<HeaderValue>)> {
        let inner = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        inner.map.get(key).map(|e| (e.body.clone(), e.etag.clone()))
    }

    fn put(&self, key: String, body: Bytes, etag: Option<HeaderValue>) {
        if body.len() > MAX_ENTRY_BYTES || body.len() > self.budget {
            return;
        }
        let mut inner = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        if inner.map.contains_key(&key) {
            return;
        }
        inner.bytes += body.len() + key.len();
        inner.order.push_back(key.clone());
        inner.map.insert(key, Entry { body, etag });
        while inner.bytes > self.budget {
            let Some(old) = inner.order.pop_front() else {
                break;
            };
            if let Some(e) = inner.map.remove(&old) {
                inner.bytes -= e.body.len() + old.len();
            }
        }
    }

    /// Entries and bytes held.
    pub fn size(&self) -> (usize, usize) {
        let inner = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        (inner.map.len(), inner.bytes)
    }
}

fn json_response(body: Bytes, etag: Option<HeaderValue>) -> Response {
    let mut r = Response::new(Body::from(body));
    r.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("application/json"),
    );
    if let Some(tag) = etag {
        r.headers_mut().insert(header::ETAG, tag);
    }
    r
}

/// The middleware: hits answered from memory, cacheable misses stored.
pub async fn layer(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let cache = &state.cache;
    if !cache.enabled() || req.method() != Method::GET {
        return next.run(req).await;
    }
    let key = cache.key(req.uri());
    if let Some((body, etag)) = cache.get(&key) {
        if let Some(tag) = &etag
            && crate::not_modified(req.headers(), tag)
        {
            return (StatusCode::NOT_MODIFIED, [(header::ETAG, tag.clone())]).into_response();
        }
        return json_response(body, etag);
    }
    let conditional = req.headers().contains_key(header::IF_NONE_MATCH);
    let response = next.run(req).await;
    let is_json = response
        .headers()
        .get(header::CONTENT_TYPE)
        .is_some_and(|v| v.as_bytes().starts_with(b"application/json"));
    if conditional
        || !is_json
        || response.status() != StatusCode::OK
        || response.extensions().get::<Cacheable>().is_none()
    {
        return response;
    }
    let etag = response.headers().get(header::ETAG).cloned();
    let (parts, body) = response.into_parts();
    match axum::body::to_bytes(body, MAX_ENTRY_BYTES).await {
        Ok(bytes) => {
            cache.put(key, bytes.clone(), etag);
            Response::from_parts(parts, Body::from(bytes))
        }
        // Larger than an entry may be: it was consumed, so build it again uncached.
        Err(_) => crate::error::ApiError::Internal(anyhow::anyhow!(
            "a cacheable answer exceeded {MAX_ENTRY_BYTES} bytes"
        ))
        .into_response(),
    }
}

/// Watches the recordings and bumps the cache's generation when they change.
pub async fn watch_generation(state: AppState) {
    let mut last = None;
    loop {
        match state.store.recordings_fingerprint().await {
            Ok(now) => {
                if last.is_some_and(|l| l != now) {
                    tracing::info!("recordings changed: answers cached so far are dropped");
                    state.cache.bump_generation();
                }
                last = Some(now);
            }
            Err(e) => tracing::warn!(error = %e, "cannot check the recordings for changes"),
        }
        tokio::time::sleep(GENERATION_POLL).await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_oldest_entries_go_first_and_generations_do_not_mix() {
        let c = ResponseCache::new(100);
        let uri = |s: &str| s.parse::<axum::http::Uri>().unwrap();
        let k1 = c.key(&uri("/a"));
        c.put(k1.clone(), Bytes::from(vec![0u8; 40]), None);
        let k2 = c.key(&uri("/b"));
        c.put(k2.clone(), Bytes::from(vec![0u8; 40]), None);
        assert!(c.get(&k1).is_some() && c.get(&k2).is_some());
        let k3 = c.key(&uri("/c"));
        c.put(k3.clone(), Bytes::from(vec![0u8; 40]), None);
        assert!(c.get(&k1).is_none(), "the oldest went");
        assert!(c.get(&k3).is_some());
        assert!(c.size().1 <= 100);
        c.bump_generation();
        assert_ne!(c.key(&uri("/c")), k3);
        assert_eq!(c.size().0, 0);
        // Too large for the budget: not kept.
        c.put(c.key(&uri("/d")), Bytes::from(vec![0u8; 200]), None);
        assert_eq!(c.size().0, 0);
    }
}
