//! `GET /api/v1/recordings/{id}/export/{format}` and `GET /api/v1/export/{format}` (the
//! whole dataset, or `?recordings=1,3`): the core's exports streamed as they are written.
//! NGSIM and the flat CSV go out as one CSV, the others as a zip built on the fly, so the
//! server's memory stays flat however large the download.

use crate::error::ApiError;
use crate::params::{Params, path_id};
use crate::{AppState, tagged, unless_held};
use axum::Router;
use axum::body::{Body, Bytes};
use axum::extract::{Path, State};
use axum::http::{HeaderMap, HeaderValue, Uri, header};
use axum::response::Response;
use axum::routing::get;
use std::io;
use urbanflow::export::{
    ChunkOut, ExportFormat, PlainSink, ZipSink, check_files, download_name, export,
};
use urbanflow::types::RecordingId;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/api/v1/recordings/{id}/export/{format}", get(one))
        .route("/api/v1/export/{format}", get(dataset))
}

/// Chunks in flight between the export and the socket.
const CHANNEL_CHUNKS: usize = 4;

fn format_of(raw: &str) -> Result<ExportFormat, ApiError> {
    raw.parse().map_err(|e: String| ApiError::BadRequest(e))
}

async fn one(
    State(state): State<AppState>,
    Path((id, format)): Path<(String, String)>,
    headers: HeaderMap,
    uri: Uri,
) -> Result<Response, ApiError> {
    let id = RecordingId(path_id("recording id", &id)?);
    let format = format_of(&format)?;
    Params::parse(uri.query())?.finish()?;
    let etag = unless_held(&headers, state.recording_etag(id).await?)?;
    let response = stream(&state, vec![id], format)?;
    Ok(tagged(etag, response))
}

async fn dataset(
    State(state): State<AppState>,
    Path(format): Path<String>,
    uri: Uri,
) -> Result<Response, ApiError> {
    let format = format_of(&format)?;
    let mut p = Params::parse(uri.query())?;
    let listed = p.text("recordings");
    p.finish()?;
    let ids = match listed {
        None => state
            .store
            .list_recordings()
            .await?
            .into_iter()
            .map(|r| r.id)
            .collect(),
        Some(list) => {
            let mut ids = Vec::new();
            for raw in list.split(',') {
                let id = RecordingId(path_id("each of recordings", raw.trim())?);
                if !ids.contains(&id) {
                    state.recording(id).await?;
                    ids.push(id);
                }
            }
            ids
        }
    };
    stream(&state, ids, format)
}

/// Sends the export's chunks into the response body.
struct ChannelOut(tokio::sync::mpsc::Sender<Result<Bytes, io::Error>>);

impl ChunkOut for ChannelOut {
    async fn send(&mut self, chunk: Vec<u8>) -> io::Result<()> {
        self.0
            .send(Ok(Bytes::from(chunk)))
            .await
            .map_err(|_| io::Error::new(io::ErrorKind::BrokenPipe, "the client went away"))
    }
}

/// Starts the export of `ids` in its own task and answers with its stream.
fn stream(
    state: &AppState,
    ids: Vec<RecordingId>,
    format: ExportFormat,
) -> Result<Response, ApiError> {
    // What would fail half-way through is checked while a clean error can still be sent.
    check_files(&ids, format, &state.data_dir)?;
    let (tx, mut rx) = tokio::sync::mpsc::channel(CHANNEL_CHUNKS);
    let (store, data_dir) = (state.store.clone(), state.data_dir.clone());
    let name = download_name(&ids, format);
    tokio::spawn(async move {
        let errors = tx.clone();
        let result = if format.is_single_csv() {
            let mut sink = PlainSink::new(ChannelOut(tx));
            export(&store, &ids, format, &data_dir, &mut sink).await
        } else {
            let mut sink = ZipSink::new(ChannelOut(tx));
            export(&store, &ids, format, &data_dir, &mut sink).await
        };
        if let Err(e) = result {
            // The status is sent already: the client learns of the failure from a body
            // cut short (an aborted chunked transfer), the log from this.
            tracing::error!(error = format!("{e:#}"), format = %format, "export failed");
            let _ = errors.send(Err(io::Error::other("export failed"))).await;
        }
    });
    let body = Body::from_stream(futures_util::stream::poll_fn(move |cx| rx.poll_recv(cx)));
    let content_type = if format.is_single_csv() {
        "text/csv; charset=utf-8"
    } else {
        "application/zip"
    };
    let mut response = Response::new(body);
    let h = response.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type));
    h.insert(
        header::CONTENT_DISPOSITION,
        HeaderValue::from_str(&format!("attachment; filename=\"{name}\""))
            .map_err(|e| ApiError::Internal(e.into()))?,
    );
    Ok(response)
}
