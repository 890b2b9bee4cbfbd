//! The store (sqlx, SQLite): one file per table family, each holding its rows and queries, so
//! that another database can get its own queries family by family. SQL only through bound
//! parameters. Every value written as JSON or as an enum's name goes through [`to_json`] or
//! [`name_of`]: a value that cannot be serialised is an error, never an empty column.
//!
//! | file | tables |
//! |---|---|
//! | `specimens.rs` | `specimens`, `baselines` (a specimen's baseline runs) |
//! | `benches.rs` | `benches` |
//! | `jobs.rs` | `jobs` (queue, states, restart recovery) |
//! | `runs.rs` | `runs`, `channels` (with `codec.rs`), `spectra`; storing a finished job |
//! | `findings.rs` | `findings` (and their stored `finding_matches`) |
//! | `regressions.rs` | `regressions`, `regression_cases` |
//! | `studies.rs` | `studies`, `study_draws` |
//! | `signatures.rs` | `signatures`, `finding_matches` |

pub mod benches;
pub mod codec;
pub mod confirmations;
pub mod copy;
pub mod findings;
pub mod jobs;
pub mod regressions;
pub mod runs;
pub mod signatures;
pub mod specimens;
pub mod studies;

use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::Serialize;
use serde::de::DeserializeOwned;
use sqlx::AnyPool;
use sqlx::ConnectOptions;
use sqlx::any::{AnyConnectOptions, AnyPoolOptions};
use sqlx::postgres::PgConnectOptions;
use sqlx::sqlite::SqliteConnectOptions;

pub use benches::{Bench, bench, benches, ensure_sim_bench, upsert_network_bench};
pub use findings::{FindingRow, finding, findings};
pub use jobs::{
    JobEnd, JobFilter, JobRow, NewJob, cancel_queued, delete_queued, fail_job, finish_job, insert_job, interrupt_running, job, job_counts,
    jobs, queued_jobs, recover_interrupted, start_job, store_size, update_labels,
};
pub use runs::{
    Blob, RunRecord, RunRow, SpectrumPoint, encode_channels, recording, run, run_channels, run_reference, specimen_runs, spectra, store_run,
};
pub use specimens::{Specimen, add_baseline, baselines, insert_specimen, remove_baseline, specimen, specimens};

/// Milliseconds since the Unix epoch.
pub fn now_ms() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis() as i64)
}

/// Where the store lives: a SQLite file (the default) or a PostgreSQL database.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Db {
    /// A SQLite file, created and migrated on first open.
    Sqlite(PathBuf),
    /// A PostgreSQL URL (`postgres://` or `postgresql://`); the database must exist, its
    /// tables are created and migrated on first open.
    Postgres(String),
}

impl Db {
    /// `--db` / `HEXBENCH_DB` / the config file's `db`: `postgres://...` or
    /// `postgresql://...` is PostgreSQL; `sqlite://PATH` or `sqlite:PATH` or a bare path is a
    /// SQLite file.
    ///
    /// # Errors
    /// A PostgreSQL URL that does not parse, an empty path, or another URL scheme, as a message.
    pub fn parse(text: &str) -> Result<Db, String> {
        let lower = text.to_ascii_lowercase();
        if lower.starts_with("postgres://") || lower.starts_with("postgresql://") {
            PgConnectOptions::from_str(text).map_err(|e| format!("`{}` is not a PostgreSQL URL: {e}", redact(text)))?;
            return Ok(Db::Postgres(text.to_owned()));
        }
        let path = if let Some(rest) = lower.strip_prefix("sqlite://").map(|_| &text["sqlite://".len()..]) {
            rest
        } else if lower.starts_with("sqlite:") {
            &text["sqlite:".len()..]
        } else if let Some((scheme, _)) = text.split_once("://")
            && !scheme.is_empty()
            && scheme.chars().all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))
        {
            return Err(format!("`{scheme}://` is not a store: give a SQLite file (a path or sqlite://PATH) or postgres://..."));
        } else {
            text
        };
        let path = path.split_once('?').map_or(path, |(p, _)| p);
        if path.is_empty() {
            return Err("the SQLite file's path is empty".into());
        }
        Ok(Db::Sqlite(PathBuf::from(path)))
    }

    /// Whether this is PostgreSQL.
    pub fn is_postgres(&self) -> bool {
        matches!(self, Db::Postgres(_))
    }

    /// For logs: the file, or the URL without its password.
    pub fn display(&self) -> String {
        match self {
            Db::Sqlite(p) => p.display().to_string(),
            Db::Postgres(u) => redact(u),
        }
    }
}

/// A URL with its password replaced by `***`.
fn redact(url: &str) -> String {
    match url::Url::parse(url) {
        Ok(mut u) if u.password().is_some() => {
            let _ = u.set_password(Some("***"));
            u.to_string()
        }
        Ok(u) => u.to_string(),
        // Not a URL: hide whatever stands between `user:` and `@`.
        Err(_) => match url.split_once("://").and_then(|(scheme, rest)| Some((scheme, rest.rsplit_once('@')?))) {
            Some((scheme, (userinfo, host))) if userinfo.contains(':') => {
                format!("{scheme}://{}:***@{host}", userinfo.split_once(':').map_or(userinfo, |(u, _)| u))
            }
            _ => url.to_owned(),
        },
    }
}

/// Every table, parents before children (the order a copy inserts them in).
pub const TABLES: [&str; 16] = [
    "specimens",
    "benches",
    "jobs",
    "runs",
    "channels",
    "confirmations",
    "confirmation_channels",
    "spectra",
    "findings",
    "baselines",
    "regressions",
    "regression_cases",
    "studies",
    "study_draws",
    "signatures",
    "finding_matches",
];

/// Whether a pool is on PostgreSQL (else SQLite): for the few statements whose dialects differ.
pub fn is_postgres(pool: &AnyPool) -> bool {
    pool.connect_options().database_url.scheme().starts_with("postgres")
}

/// Opens the store (a SQLite file is created if missing) and migrates it: `migrations/` for
/// SQLite, `migrations/postgres/` for PostgreSQL (the same tables, numbers and meaning, in
/// each dialect's types).
///
/// # Errors
/// When the database cannot be opened or reached, or a migration fails.
pub async fn open(db: &Db) -> anyhow::Result<AnyPool> {
    sqlx::any::install_default_drivers();
    match db {
        Db::Sqlite(path) => open_sqlite(path).await,
        Db::Postgres(url) => {
            let opts = AnyConnectOptions::from_str(url)?;
            let pool = AnyPoolOptions::new()
                .max_connections(8)
                .acquire_timeout(std::time::Duration::from_secs(30))
                .connect_with(opts)
                .await
                .map_err(|e| anyhow::anyhow!("PostgreSQL at {}: {e}", redact(url)))?;
            sqlx::migrate!("../migrations/postgres").run(&pool).await?;
            Ok(pool)
        }
    }
}

async fn open_sqlite(path: &Path) -> anyhow::Result<AnyPool> {
    let url = SqliteConnectOptions::new().filename(path).create_if_missing(true).to_url_lossy();
    let opts = AnyConnectOptions::from_url(&url)?;
    // WAL, full sync, foreign keys and a 10 s busy timeout on every connection.
    let pool = AnyPoolOptions::new()
        .max_connections(8)
        .after_connect(|conn, _| {
            Box::pin(async move {
                use sqlx::Executor as _;
                conn.execute("PRAGMA busy_timeout = 10000").await?;
                conn.execute("PRAGMA journal_mode = WAL").await?;
                conn.execute("PRAGMA synchronous = FULL").await?;
                conn.execute("PRAGMA foreign_keys = ON").await?;
                Ok(())
            })
        })
        .connect_with(opts)
        .await?;
    sqlx::migrate!("../migrations").run(&pool).await?;
    Ok(pool)
}

/// A value as the JSON text of a column.
///
/// # Errors
/// [`sqlx::Error::Encode`] when the value cannot be serialised (never an empty column).
pub(crate) fn to_json<T: Serialize + ?Sized>(v: &T) -> sqlx::Result<String> {
    serde_json::to_string(v).map_err(|e| sqlx::Error::Encode(Box::new(e)))
}

/// A JSON column read back.
///
/// # Errors
/// [`sqlx::Error::ColumnDecode`] naming the column when its text is not the JSON of a `T`.
pub(crate) fn from_json<T: DeserializeOwned>(column: &str, text: &str) -> sqlx::Result<T> {
    serde_json::from_str(text).map_err(|e| sqlx::Error::ColumnDecode { index: column.into(), source: Box::new(e) })
}

/// The name serde gives a unit variant (`JobState::Succeeded` -> `succeeded`), for a TEXT
/// column.
///
/// # Errors
/// [`sqlx::Error::Encode`] when the value does not serialise as a string.
pub(crate) fn name_of<T: Serialize>(v: &T) -> sqlx::Result<String> {
    match serde_json::to_value(v).map_err(|e| sqlx::Error::Encode(Box::new(e)))? {
        serde_json::Value::String(s) => Ok(s),
        other => Err(sqlx::Error::Encode(format!("expected a name, got {other}").into())),
    }
}

/// A TEXT column holding a unit variant's serde name, read back.
///
/// # Errors
/// [`sqlx::Error::ColumnDecode`] naming the column when the name is not one of `T`'s.
pub(crate) fn from_name<T: DeserializeOwned>(column: &str, name: String) -> sqlx::Result<T> {
    serde_json::from_value(serde_json::Value::String(name))
        .map_err(|e| sqlx::Error::ColumnDecode { index: column.into(), source: Box::new(e) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::ser::Error as _;

    /// Serialises to an error, like a map with non-string keys would.
    struct Unserialisable;

    impl Serialize for Unserialisable {
        fn serialize<S: serde::Serializer>(&self, _: S) -> Result<S::Ok, S::Error> {
            Err(S::Error::custom("cannot be serialised"))
        }
    }

    #[test]
    fn a_serialisation_failure_is_an_error_not_an_empty_column() {
        let e = to_json(&Unserialisable).unwrap_err();
        assert!(matches!(e, sqlx::Error::Encode(_)), "{e:?}");
        assert!(e.to_string().contains("encod"), "{e}");
        // A map with non-string keys is a real value serde_json refuses.
        let map: std::collections::HashMap<(i32, i32), f64> = [((1, 2), 3.0)].into();
        assert!(matches!(to_json(&map), Err(sqlx::Error::Encode(_))));
        assert!(matches!(name_of(&Unserialisable), Err(sqlx::Error::Encode(_))));
        assert!(matches!(name_of(&3), Err(sqlx::Error::Encode(_))));
        assert_eq!(to_json(&[1.0, 2.5]).unwrap(), "[1.0,2.5]");
    }

    #[test]
    fn a_column_that_does_not_decode_names_itself() {
        let e = from_json::<[f64; 3]>("cog_m", "").unwrap_err();
        assert!(matches!(&e, sqlx::Error::ColumnDecode { index, .. } if index == "cog_m"), "{e:?}");
        let e = from_name::<crate::job::JobState>("state", "done".into()).unwrap_err();
        assert!(matches!(&e, sqlx::Error::ColumnDecode { index, .. } if index == "state"), "{e:?}");
        assert_eq!(from_name::<crate::job::JobState>("state", "queued".into()).unwrap(), crate::job::JobState::Queued);
        assert_eq!(name_of(&crate::job::JobState::Cancelled).unwrap(), "cancelled");
    }
}
