//! The API's one error type: a JSON body `{error, field, message}` and a status code.
//! Internal errors are logged and never sent to the client.

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

/// An error answer.
#[derive(Debug)]
pub enum ApiError {
    /// 400: malformed JSON, a field of the wrong shape, a bad query parameter.
    BadRequest { field: Option<String>, message: String },
    /// 401: a write without the right bearer token.
    Unauthorized,
    /// 404: no such resource.
    NotFound { what: &'static str },
    /// 409: an illegal state change.
    Conflict { field: Option<String>, message: String },
    /// 413: the body is over the size limit.
    TooLarge { message: String },
    /// 422: well-formed but invalid (a job outside the bench's limits, an unknown reference).
    Invalid { field: Option<String>, message: String },
    /// 429: the queue is full.
    QueueFull { retry_after_s: u64 },
    /// 503: the server is shutting down (draining) and takes no jobs.
    ShuttingDown { retry_after_s: u64 },
    /// 503: the database's storage is full; nothing was written.
    StorageFull { retry_after_s: u64 },
    /// 503: every place for expensive reads stayed taken (see `HEAVY_READS`).
    Busy { retry_after_s: u64 },
    /// 500: logged, never detailed to the client.
    Internal(anyhow::Error),
}

/// The JSON body of every error.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct ErrorBody {
    /// Machine-readable kind: `bad_request`, `unauthorized`, `not_found`, `conflict`,
    /// `payload_too_large`, `invalid`, `queue_full`, `shutting_down`, `storage_full`, `busy`, `internal`.
    pub error: &'static str,
    /// JSON path of the offending field, when there is one.
    pub field: Option<String>,
    /// Human-readable explanation.
    pub message: String,
}

impl ApiError {
    /// The status code.
    pub fn status_code(&self) -> StatusCode {
        match self {
            ApiError::BadRequest { .. } => StatusCode::BAD_REQUEST,
            ApiError::Unauthorized => StatusCode::UNAUTHORIZED,
            ApiError::NotFound { .. } => StatusCode::NOT_FOUND,
            ApiError::Conflict { .. } => StatusCode::CONFLICT,
            ApiError::TooLarge { .. } => StatusCode::PAYLOAD_TOO_LARGE,
            ApiError::Invalid { .. } => StatusCode::UNPROCESSABLE_ENTITY,
            ApiError::QueueFull { .. } => StatusCode::TOO_MANY_REQUESTS,
            ApiError::ShuttingDown { .. } | ApiError::StorageFull { .. } | ApiError::Busy { .. } => StatusCode::SERVICE_UNAVAILABLE,
            ApiError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    /// 400 naming a field.
    pub fn bad(field: impl Into<String>, message: impl Into<String>) -> Self {
        ApiError::BadRequest { field: Some(field.into()), message: message.into() }
    }

    /// 422 naming a field.
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        ApiError::Invalid { field: Some(field.into()), message: message.into() }
    }

    /// From an axum extractor rejection (keeps its status: 400, 413, 415, ...).
    pub fn from_rejection(status: StatusCode, text: String) -> Self {
        match status {
            StatusCode::PAYLOAD_TOO_LARGE => ApiError::TooLarge { message: text },
            _ => ApiError::BadRequest { field: None, message: text },
        }
    }
}

impl From<sqlx::Error> for ApiError {
    fn from(e: sqlx::Error) -> Self {
        // SQLite's SQLITE_FULL (13): the database's disk is full. Nothing is wrong with the
        // request: the client may retry once the operator has freed space.
        if e.as_database_error().and_then(|d| d.code()).is_some_and(|c| c == "13") {
            tracing::error!(error = %e, "storage full");
            return ApiError::StorageFull { retry_after_s: 30 };
        }
        ApiError::Internal(e.into())
    }
}

impl From<crate::scheduler::SubmitError> for ApiError {
    fn from(e: crate::scheduler::SubmitError) -> Self {
        match e {
            crate::scheduler::SubmitError::Full => ApiError::QueueFull { retry_after_s: 5 },
            crate::scheduler::SubmitError::Draining => ApiError::ShuttingDown { retry_after_s: 10 },
            crate::scheduler::SubmitError::Db(e) => e.into(),
        }
    }
}

impl From<anyhow::Error> for ApiError {
    fn from(e: anyhow::Error) -> Self {
        ApiError::Internal(e)
    }
}

impl From<axum::extract::rejection::BytesRejection> for ApiError {
    fn from(r: axum::extract::rejection::BytesRejection) -> Self {
        ApiError::from_rejection(r.status(), r.body_text())
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = self.status_code();
        let (error, field, message) = match self {
            ApiError::BadRequest { field, message } => ("bad_request", field, message),
            ApiError::Unauthorized => ("unauthorized", None, "this write needs `Authorization: Bearer <token>`".to_owned()),
            ApiError::NotFound { what } => ("not_found", None, format!("no such {what}")),
            ApiError::Conflict { field, message } => ("conflict", field, message),
            ApiError::TooLarge { message } => ("payload_too_large", None, message),
            ApiError::Invalid { field, message } => ("invalid", field, message),
            ApiError::QueueFull { retry_after_s } => return retry_later(status, "queue_full", "the job queue is full", retry_after_s),
            ApiError::ShuttingDown { retry_after_s } => {
                return retry_later(status, "shutting_down", "the server is shutting down and takes no jobs", retry_after_s);
            }
            ApiError::StorageFull { retry_after_s } => {
                return retry_later(status, "storage_full", "the database's disk is full; nothing was written", retry_after_s);
            }
            ApiError::Busy { retry_after_s } => {
                return retry_later(status, "busy", "too many large reads at once", retry_after_s);
            }
            ApiError::Internal(e) => {
                tracing::error!(error = %e, "internal error");
                ("internal", None, "internal error (logged)".to_owned())
            }
        };
        let mut r = (status, axum::Json(ErrorBody { error, field, message })).into_response();
        if status == StatusCode::UNAUTHORIZED {
            r.headers_mut().insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        r
    }
}

/// A refusal to retry later: the JSON error body and `Retry-After`.
fn retry_later(status: StatusCode, error: &'static str, message: &str, retry_after_s: u64) -> Response {
    let body = ErrorBody { error, field: None, message: format!("{message}; retry in {retry_after_s} s") };
    let mut r = (status, axum::Json(body)).into_response();
    r.headers_mut().insert(header::RETRY_AFTER, HeaderValue::from(retry_after_s));
    r
}

/// A handler result.
pub type ApiResult<T> = Result<T, ApiError>;
