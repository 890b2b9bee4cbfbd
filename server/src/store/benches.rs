//! Benches: the simulated pool and the networked (physical) benches.

use serde::Serialize;
use sqlx::AnyPool;
use sqlx::Row;
use sqlx::any::AnyRow;

use super::{from_json, to_json};

/// A bench row.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct Bench {
    /// Id.
    pub id: i64,
    /// Unique name.
    pub name: String,
    /// `simulated` (a pool) or `physical` (one job at a time).
    pub kind: String,
    /// Model (`pneumatic`).
    pub model: String,
    /// Every model parameter.
    #[schema(value_type = Object)]
    pub params: serde_json::Value,
    /// Leg limits.
    #[schema(value_type = Object)]
    pub limits: serde_json::Value,
    /// How jobs run: `in_process` (the simulator in the service) or `network` (a real-time
    /// controller over the bench link).
    pub driver: String,
    /// The controller's `host:port` (network benches).
    pub addr: Option<String>,
    /// Abort limits (network benches; `null` = the defaults).
    #[schema(value_type = Option<Object>)]
    pub abort: Option<serde_json::Value>,
}

fn bench_of(r: &AnyRow) -> sqlx::Result<Bench> {
    let abort: Option<&str> = r.try_get("abort_json")?;
    Ok(Bench {
        id: r.try_get("id")?,
        name: r.try_get("name")?,
        kind: r.try_get("kind")?,
        model: r.try_get("model")?,
        params: from_json("params_json", r.try_get("params_json")?)?,
        limits: from_json("limits_json", r.try_get("limits_json")?)?,
        driver: r.try_get("driver")?,
        addr: r.try_get("addr")?,
        abort: abort.map(|a| from_json("abort_json", a)).transpose()?,
    })
}

/// Registers (or updates, by name) a networked bench; returns its id.
pub async fn upsert_network_bench(
    pool: &AnyPool,
    name: &str,
    model: &str,
    addr: &str,
    abort: &crate::link::AbortConfig,
) -> sqlx::Result<i64> {
    sqlx::query(
        "INSERT INTO benches (name, kind, model, params_json, limits_json, driver, addr, abort_json) \
         VALUES ($1, 'physical', $2, '{}', '{\"from\": \"handshake\"}', 'network', $3, $4) \
         ON CONFLICT (name) DO UPDATE SET kind = 'physical', model = excluded.model, driver = 'network', addr = excluded.addr, \
         abort_json = excluded.abort_json",
    )
    .bind(name)
    .bind(model)
    .bind(addr)
    .bind(to_json(abort)?)
    .execute(pool)
    .await?;
    sqlx::query("SELECT id FROM benches WHERE name = $1").bind(name).fetch_one(pool).await?.try_get("id")
}

/// Makes sure the default simulated bench exists; returns its id.
pub async fn ensure_sim_bench(pool: &AnyPool) -> anyhow::Result<i64> {
    let params = hexbench_sim::pneumatic::PneumaticParams::default();
    let bench = hexbench_sim::pneumatic::PneumaticBench::new(params)?;
    let l = bench.leg_limits();
    let limits = serde_json::json!({
        "min_length_m": l.min_length_m, "max_length_m": l.max_length_m,
        "debug": format!("{l:?}"),
    });
    sqlx::query(
        "INSERT INTO benches (name, kind, model, params_json, limits_json) VALUES ('sim-pneumatic', 'simulated', 'pneumatic', $1, $2) \
         ON CONFLICT (name) DO NOTHING",
    )
    .bind(to_json(&params)?)
    .bind(limits.to_string())
    .execute(pool)
    .await?;
    Ok(sqlx::query("SELECT id FROM benches WHERE name = 'sim-pneumatic'").fetch_one(pool).await?.try_get("id")?)
}

/// Every bench.
pub async fn benches(pool: &AnyPool) -> sqlx::Result<Vec<Bench>> {
    sqlx::query("SELECT * FROM benches ORDER BY id").fetch_all(pool).await?.iter().map(bench_of).collect()
}

/// A bench by id.
pub async fn bench(pool: &AnyPool, id: i64) -> sqlx::Result<Option<Bench>> {
    sqlx::query("SELECT * FROM benches WHERE id = $1").bind(id).fetch_optional(pool).await?.as_ref().map(bench_of).transpose()
}
