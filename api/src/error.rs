//! API errors: each maps to a status code and a JSON body; internal details of a 500 are
//! logged, never sent.

use axum::Json;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use urbanflow::export::ExportError;
use urbanflow::store::StoreError;

#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    #[error("{0}")]
    NotFound(String),
    #[error("{0}")]
    BadRequest(String),
    /// Well-formed, but not something the models can answer (e.g. a history too short).
    #[error("{0}")]
    Unprocessable(String),
    /// The server cannot answer this yet (e.g. no prediction model is trained).
    #[error("{0}")]
    Unavailable(String),
    #[error("internal error")]
    Internal(#[source] anyhow::Error),
    /// Not an error: the client holds the answer already (its If-None-Match names this
    /// ETag), so the handler stops early with a bare 304.
    #[error("not modified")]
    NotModified(axum::http::HeaderValue),
}

impl From<StoreError> for ApiError {
    fn from(e: StoreError) -> Self {
        match e {
            StoreError::RecordingNotFound(id) => {
                ApiError::NotFound(format!("recording {id} not found"))
            }
            other => ApiError::Internal(other.into()),
        }
    }
}

impl From<ExportError> for ApiError {
    fn from(e: ExportError) -> Self {
        match e {
            ExportError::Store(s) => s.into(),
            // The data dir's path is the server's business, not the client's.
            ExportError::MissingFile {
                recording, what, ..
            } => ApiError::NotFound(format!(
                "recording {recording} has no {what} on this server (its ingest files are missing)"
            )),
            other => ApiError::Internal(other.into()),
        }
    }
}

/// The machine-readable code of a status.
fn code_of(status: StatusCode) -> &'static str {
    match status {
        StatusCode::BAD_REQUEST => "bad_request",
        StatusCode::NOT_FOUND => "not_found",
        StatusCode::METHOD_NOT_ALLOWED => "method_not_allowed",
        StatusCode::REQUEST_TIMEOUT => "timeout",
        StatusCode::PAYLOAD_TOO_LARGE => "payload_too_large",
        StatusCode::UNSUPPORTED_MEDIA_TYPE => "unsupported_media_type",
        StatusCode::UNPROCESSABLE_ENTITY => "unprocessable",
        StatusCode::SERVICE_UNAVAILABLE => "unavailable",
        s if s.is_server_error() => "internal",
        _ => "error",
    }
}

fn body(status: StatusCode, message: &str) -> Response {
    let body = serde_json::json!({"error": {"code": code_of(status), "message": message}});
    (status, Json(body)).into_response()
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        if let ApiError::NotModified(etag) = self {
            return (StatusCode::NOT_MODIFIED, [(header::ETAG, etag)]).into_response();
        }
        let status = match &self {
            ApiError::NotFound(_) => StatusCode::NOT_FOUND,
            ApiError::BadRequest(_) => StatusCode::BAD_REQUEST,
            ApiError::Unprocessable(_) => StatusCode::UNPROCESSABLE_ENTITY,
            ApiError::Unavailable(_) => StatusCode::SERVICE_UNAVAILABLE,
            ApiError::Internal(e) => {
                tracing::error!(error = format!("{e:#}"), "request failed");
                StatusCode::INTERNAL_SERVER_ERROR
            }
            ApiError::NotModified(_) => unreachable!("answered above"),
        };
        body(status, &self.to_string())
    }
}

/// Gives the error responses that do not come from our handlers (axum's rejections, the
/// time-out and body-limit layers, a wrong method) the same JSON body as ours.
pub async fn json_errors(response: Response) -> Response {
    let status = response.status();
    let is_json = response
        .headers()
        .get(header::CONTENT_TYPE)
        .is_some_and(|v| v.as_bytes().starts_with(b"application/json"));
    if !(status.is_client_error() || status.is_server_error()) || is_json {
        return response;
    }
    let message = match status {
        StatusCode::REQUEST_TIMEOUT => "the request took too long".to_string(),
        StatusCode::PAYLOAD_TOO_LARGE => format!(
            "request bodies are limited to {} bytes",
            crate::BODY_LIMIT_BYTES
        ),
        StatusCode::METHOD_NOT_ALLOWED => "this endpoint does not take that method".to_string(),
        s => s.canonical_reason().unwrap_or("error").to_string(),
    };
    let mut out = body(status, &message);
    // Keep what the client needs to act on (e.g. `Allow` of a 405).
    if let Some(allow) = response.headers().get(header::ALLOW) {
        out.headers_mut().insert(header::ALLOW, allow.clone());
    }
    out
}
