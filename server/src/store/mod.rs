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
//! | `signatures.rs` | `signatures`, `finding_matches` |

pub mod benches;
pub mod codec;
pub mod findings;
pub mod jobs;
pub mod regressions;
pub mod runs;
pub mod signatures;
pub mod specimens;

use std::path::Path;
use std::str::FromStr;
use std::time::Duration;

use serde::Serialize;
use serde::de::DeserializeOwned;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions, SqliteSynchronous};

pub use benches::{Bench, bench, benches, ensure_sim_bench, upsert_network_bench};
pub use findings::{FindingRow, finding, findings};
pub use jobs::{
    JobEnd, JobFilter, JobRow, NewJob, cancel_queued, delete_queued, fail_job, finish_job, insert_job, interrupt_running, job, job_counts,
    jobs, queued_jobs, recover_interrupted, start_job, store_size,
};
pub use runs::{Blob, RunRecord, RunRow, SpectrumPoint, encode_channels, recording, run, run_channels, run_reference, spectra, store_run};
pub use specimens::{Specimen, add_baseline, baselines, insert_specimen, remove_baseline, specimen, specimens};

/// Milliseconds since the Unix epoch.
pub fn now_ms() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis() as i64)
}

/// Opens (creating if missing) and migrates the database.
///
/// # Errors
/// When the file cannot be opened or a migration fails.
pub async fn open(path: &Path) -> anyhow::Result<SqlitePool> {
    let opts = SqliteConnectOptions::from_str("sqlite:")?
        .filename(path)
        .create_if_missing(true)
        .journal_mode(SqliteJournalMode::Wal)
        .synchronous(SqliteSynchronous::Full)
        .foreign_keys(true)
        .busy_timeout(Duration::from_secs(10));
    let pool = SqlitePoolOptions::new().max_connections(8).connect_with(opts).await?;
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
