//! `hexbench store copy`: every row of one store into another, empty one (a SQLite file's runs
//! into PostgreSQL, or back), value for value: ids, JSON text, channel blobs (the same codec's
//! bytes) and floats (binary, so bit for bit).

use sqlx::AnyConnection;
use sqlx::any::AnyRow;
use sqlx::{AnyPool, AssertSqlSafe, Row};

/// A column's type in both dialects.
#[derive(Debug, Clone, Copy)]
enum Ty {
    /// INTEGER / BIGINT.
    Int,
    /// REAL / DOUBLE PRECISION.
    Float,
    /// TEXT.
    Text,
    /// BLOB / BYTEA.
    Bytes,
}

use Ty::{Bytes, Float, Int, Text};

/// A table to copy: its name, the column its rows are read in the order of, and its columns.
type Table = (&'static str, &'static str, &'static [(&'static str, Ty)]);

/// Every table (parents first) with every column of the latest migration, and its primary key's
/// order (a unit test holds it to the migrated SQLite schema).
const SCHEMA: [Table; 16] = [
    (
        "specimens",
        "id",
        &[
            ("id", Int),
            ("name", Text),
            ("description", Text),
            ("mass_kg", Float),
            ("cog_m", Text),
            ("inertia_kg_m2", Text),
            ("created_at_ms", Int),
        ],
    ),
    (
        "benches",
        "id",
        &[
            ("id", Int),
            ("name", Text),
            ("kind", Text),
            ("model", Text),
            ("params_json", Text),
            ("limits_json", Text),
            ("driver", Text),
            ("addr", Text),
            ("abort_json", Text),
        ],
    ),
    (
        "jobs",
        "id",
        &[
            ("id", Int),
            ("state", Text),
            ("priority", Int),
            ("spec_json", Text),
            ("specimen_id", Int),
            ("bench_id", Int),
            ("baseline_kind", Text),
            ("baseline_run_id", Int),
            ("attempts", Int),
            ("interruptions", Int),
            ("progress", Float),
            ("error", Text),
            ("verdict", Text),
            ("run_id", Int),
            ("created_at_ms", Int),
            ("started_at_ms", Int),
            ("finished_at_ms", Int),
            ("kind", Text),
            ("end_reason", Text),
            ("end_run_time_s", Float),
            ("name", Text),
            ("notes", Text),
            ("operator", Text),
            ("worker_id", Text),
            ("lease_until_ms", Int),
            ("cancel_requested_ms", Int),
            ("parent_job_id", Int),
        ],
    ),
    (
        "runs",
        "id",
        &[
            ("id", Int),
            ("job_id", Int),
            ("specimen_id", Int),
            ("software_version", Text),
            ("seed", Text),
            ("spec_json", Text),
            ("bench_params_json", Text),
            ("baseline_json", Text),
            ("sample_rate_hz", Float),
            ("samples", Int),
            ("completed", Int),
            ("verdict", Text),
            ("confidence", Float),
            ("summary_json", Text),
            ("stored_bytes", Int),
            ("created_at_ms", Int),
            ("reference", Text),
        ],
    ),
    ("channels", "run_id, idx", &[("run_id", Int), ("idx", Int), ("kind", Text), ("name", Text), ("unit", Text), ("data", Bytes)]),
    (
        "confirmations",
        "run_id, idx",
        &[
            ("run_id", Int),
            ("idx", Int),
            ("candidate_hz", Float),
            ("spec_json", Text),
            ("twin_seed", Text),
            ("sample_rate_hz", Float),
            ("samples", Int),
            ("measured", Int),
            ("confirmed", Int),
            ("confirmation_json", Text),
        ],
    ),
    (
        "confirmation_channels",
        "run_id, confirmation_idx, idx",
        &[("run_id", Int), ("confirmation_idx", Int), ("idx", Int), ("kind", Text), ("name", Text), ("unit", Text), ("data", Bytes)],
    ),
    (
        "spectra",
        "run_id, channel, idx",
        &[
            ("run_id", Int),
            ("channel", Text),
            ("idx", Int),
            ("freq_hz", Float),
            ("run_magnitude", Float),
            ("baseline_magnitude", Float),
            ("ratio_magnitude", Float),
            ("run_phase_rad", Float),
            ("baseline_phase_rad", Float),
            ("coherence", Float),
            ("baseline_band_lower", Float),
            ("baseline_band_upper", Float),
        ],
    ),
    (
        "findings",
        "id",
        &[
            ("id", Int),
            ("run_id", Int),
            ("frequency_hz", Float),
            ("strength_db", Float),
            ("damping_ratio", Float),
            ("dofs", Text),
            ("legs", Text),
            ("region", Text),
            ("azimuth_deg", Float),
            ("offset_m", Float),
            ("onset_s", Float),
            ("mass_kg", Float),
            ("kind", Text),
            ("confidence", Float),
            ("detail_json", Text),
        ],
    ),
    ("baselines", "specimen_id, run_id", &[("specimen_id", Int), ("run_id", Int), ("created_at_ms", Int)]),
    (
        "regressions",
        "id",
        &[("id", Int), ("job_id", Int), ("software_version", Text), ("cases_json", Text), ("cases_total", Int), ("created_at_ms", Int)],
    ),
    (
        "regression_cases",
        "regression_id, idx",
        &[
            ("regression_id", Int),
            ("idx", Int),
            ("name", Text),
            ("why", Text),
            ("expected_verdict", Text),
            ("found_verdict", Text),
            ("pass", Int),
            ("time_s", Float),
            ("expected_freq_hz", Text),
            ("found_freq_hz", Text),
            ("freq_errors", Text),
            ("message", Text),
            ("job_id", Int),
        ],
    ),
    (
        "studies",
        "id",
        &[
            ("id", Int),
            ("job_id", Int),
            ("software_version", Text),
            ("spec_json", Text),
            ("seed", Text),
            ("draws_total", Int),
            ("created_at_ms", Int),
        ],
    ),
    ("study_draws", "study_id, idx", &[("study_id", Int), ("idx", Int), ("job_id", Int), ("result_json", Text), ("refused_json", Text)]),
    (
        "signatures",
        "id",
        &[
            ("id", Int),
            ("name", Text),
            ("description", Text),
            ("specimen_id", Int),
            ("run_id", Int),
            ("finding_id", Int),
            ("frequency_hz", Float),
            ("freq_lo_hz", Float),
            ("freq_hi_hz", Float),
            ("damping_lo", Float),
            ("damping_hi", Float),
            ("dofs", Text),
            ("region", Text),
            ("azimuth_deg", Float),
            ("offset_m", Float),
            ("created_at_ms", Int),
            ("updated_at_ms", Int),
        ],
    ),
    (
        "finding_matches",
        "finding_id",
        &[
            ("finding_id", Int),
            ("run_id", Int),
            ("signature_id", Int),
            ("signature_name", Text),
            ("confidence", Float),
            ("matched_at_ms", Int),
        ],
    ),
];

/// Rows copied per table, in [`super::TABLES`] order.
pub type Copied = Vec<(&'static str, u64)>;

/// Copies every row of `from` into `to`, in one transaction on `to`. `to` must hold no jobs,
/// runs, specimens or signatures (its own simulated bench, made on its first start, is replaced
/// by the source's benches).
///
/// # Errors
/// A non-empty target, or a read or write that fails (the target is then unchanged).
pub async fn copy(from: &AnyPool, to: &AnyPool) -> anyhow::Result<Copied> {
    for t in ["jobs", "runs", "specimens", "signatures"] {
        let n: i64 = sqlx::query(AssertSqlSafe(format!("SELECT count(*) AS n FROM {t}"))).fetch_one(to).await?.try_get("n")?;
        if n > 0 {
            anyhow::bail!("the target store is not empty: its `{t}` has {n} rows");
        }
    }
    let mut tx = to.begin().await?;
    sqlx::query("DELETE FROM benches").execute(&mut *tx).await?;
    let mut copied = Vec::new();
    for (table, order, columns) in SCHEMA {
        let names: Vec<&str> = columns.iter().map(|(c, _)| *c).collect();
        let select = format!("SELECT {} FROM {table} ORDER BY {order}", names.join(", "));
        let marks: Vec<String> = (1..=names.len()).map(|i| format!("${i}")).collect();
        let insert = format!("INSERT INTO {table} ({}) VALUES ({})", names.join(", "), marks.join(", "));
        let rows = sqlx::query(AssertSqlSafe(select)).fetch_all(from).await?;
        for r in &rows {
            insert_row(&mut tx, &insert, columns, r).await.map_err(|e| anyhow::anyhow!("{table}: {e}"))?;
        }
        copied.push((table, rows.len() as u64));
    }
    if super::is_postgres(to) {
        // Identity columns go on after the copied ids.
        for (table, order, _) in SCHEMA {
            if order == "id" {
                sqlx::query(AssertSqlSafe(format!(
                    "SELECT setval(pg_get_serial_sequence('{table}', 'id'), COALESCE((SELECT max(id) FROM {table}), 0) + 1, false)"
                )))
                .fetch_one(&mut *tx)
                .await?;
            }
        }
    }
    tx.commit().await?;
    Ok(copied)
}

async fn insert_row(tx: &mut AnyConnection, insert: &str, columns: &[(&str, Ty)], r: &AnyRow) -> sqlx::Result<()> {
    let mut q = sqlx::query(AssertSqlSafe(insert.to_owned()));
    for (c, ty) in columns {
        q = match ty {
            Int => q.bind(r.try_get::<Option<i64>, _>(*c)?),
            Float => q.bind(r.try_get::<Option<f64>, _>(*c)?),
            Text => q.bind(r.try_get::<Option<String>, _>(*c)?),
            Bytes => q.bind(r.try_get::<Option<Vec<u8>>, _>(*c)?),
        };
    }
    q.execute(&mut *tx).await?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The copy's table list is the migrated schema: every table and every column, so a new
    /// migration cannot leave a column behind in `store copy`.
    #[tokio::test]
    async fn the_copy_schema_is_every_table_and_column_of_the_migrations() {
        let dir = tempfile::tempdir().unwrap();
        let pool = super::super::open(&super::super::Db::Sqlite(dir.path().join("s.db"))).await.unwrap();
        // The `name` column of a query's rows, sorted.
        async fn names(pool: &AnyPool, sql: String) -> Vec<String> {
            let rows = sqlx::query(AssertSqlSafe(sql)).fetch_all(pool).await.unwrap();
            let mut v: Vec<String> = rows.iter().map(|r| r.try_get::<String, _>("name").unwrap()).collect();
            v.sort();
            v
        }
        let tables = names(
            &pool,
            "SELECT name FROM sqlite_master WHERE type = 'table' AND name NOT LIKE 'sqlite_%' AND name NOT LIKE '_sqlx%'".to_owned(),
        )
        .await;
        let mut listed: Vec<&str> = SCHEMA.iter().map(|t| t.0).collect();
        listed.sort_unstable();
        assert_eq!(tables, listed);
        for (table, _, columns) in SCHEMA {
            let have = names(&pool, format!("SELECT name FROM pragma_table_info('{table}')")).await;
            let mut want: Vec<&str> = columns.iter().map(|c| c.0).collect();
            want.sort_unstable();
            assert_eq!(have, want, "the columns of {table}");
        }
    }
}
