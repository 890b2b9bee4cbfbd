//! Service configuration: command-line flags over environment variables over an optional
//! TOML file over defaults (see `docs/SERVICE.md`).

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use serde::Deserialize;

/// The keys of the TOML file (every key optional).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileConfig {
    /// Listen address (default: `127.0.0.1:8080`).
    pub addr: Option<String>,
    /// The store: a SQLite file (a path or `sqlite://PATH`; default: `hexbench.db` in the
    /// working directory) or a PostgreSQL URL (`postgres://USER@HOST/DB`).
    pub db: Option<String>,
    /// Bearer token every write needs (default: none; then only loopback addresses).
    pub token: Option<String>,
    /// Simulated bench slots run in parallel (default: one per core).
    pub sim_benches: Option<usize>,
    /// Jobs that may wait in the queue (default: `256`).
    pub queue_capacity: Option<usize>,
    /// Largest request body in bytes (default: `1048576`).
    pub max_body_bytes: Option<usize>,
    /// Folder of regression case files served and run instead of the embedded catalog
    /// (default: none, the `tests/faults` catalog embedded at build time).
    pub catalog_dir: Option<PathBuf>,
    /// Seconds a graceful shutdown (SIGTERM, Ctrl-C) waits for running jobs before it marks
    /// them `interrupted`, to resume after the restart (default: `30`).
    pub shutdown_grace_s: Option<f64>,
    /// Networked benches (`[[benches]]` tables).
    pub benches: Option<Vec<BenchConfig>>,
}

/// A networked bench in the config file:
/// `[[benches]] name = "rig-1", driver = "network", addr = "10.0.0.5:7000"`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BenchConfig {
    /// Unique name.
    pub name: String,
    /// `network` (a real-time controller over the bench link).
    pub driver: String,
    /// The controller's `host:port`.
    pub addr: String,
    /// `pneumatic` (default) or `electric`.
    pub model: Option<String>,
    /// Abort limits (defaults in docs/PROTOCOL.md).
    pub abort: Option<crate::link::AbortConfig>,
}

/// What the flags and environment gave (each `None` when not given).
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// `--addr` / `HEXBENCH_ADDR`.
    pub addr: Option<String>,
    /// `--db` / `HEXBENCH_DB`.
    pub db: Option<String>,
    /// `HEXBENCH_TOKEN`.
    pub token: Option<String>,
    /// `--sim-benches` / `HEXBENCH_SIM_BENCHES`.
    pub sim_benches: Option<usize>,
    /// `--queue-capacity` / `HEXBENCH_QUEUE_CAPACITY`.
    pub queue_capacity: Option<usize>,
    /// `--config` / `HEXBENCH_CONFIG`.
    pub config: Option<PathBuf>,
    /// `--bench NAME=ADDR` (networked pneumatic benches, added to the file's).
    pub benches: Vec<String>,
    /// `--catalog-dir` / `HEXBENCH_CATALOG_DIR`.
    pub catalog_dir: Option<PathBuf>,
    /// `--shutdown-grace-s` / `HEXBENCH_SHUTDOWN_GRACE_S`.
    pub shutdown_grace_s: Option<f64>,
}

/// The resolved configuration.
#[derive(Debug, Clone)]
pub struct Config {
    /// Listen address.
    pub addr: SocketAddr,
    /// The store.
    pub db: crate::store::Db,
    /// Bearer token for writes.
    pub token: Option<String>,
    /// Simulated bench slots.
    pub sim_benches: usize,
    /// Queue capacity.
    pub queue_capacity: usize,
    /// Body size limit in bytes.
    pub max_body_bytes: usize,
    /// Networked benches.
    pub benches: Vec<BenchConfig>,
    /// Catalog folder read at start (`None`: the embedded catalog).
    pub catalog_dir: Option<PathBuf>,
    /// How long a graceful shutdown waits for running jobs.
    pub shutdown_grace: std::time::Duration,
}

/// Default listen address.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8080";
/// Default queue capacity.
pub const DEFAULT_QUEUE_CAPACITY: usize = 256;
/// Default body limit.
pub const DEFAULT_MAX_BODY_BYTES: usize = 1 << 20;
/// Default shutdown grace, in s.
pub const DEFAULT_SHUTDOWN_GRACE_S: f64 = 30.0;

fn read_file(path: &Path) -> anyhow::Result<FileConfig> {
    let text = std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// A token as a client can send it in `Authorization: Bearer TOKEN`: not empty, visible ASCII
/// only (no spaces, no control characters). An empty or blank token is refused rather than
/// ignored: it would silently fall back to the file's token, or open writes to everyone.
fn check_token(source: &str, token: String) -> anyhow::Result<String> {
    if token.trim().is_empty() {
        anyhow::bail!("{source} is set but empty or blank: give a token, or unset it for an open loopback-only service");
    }
    if let Some(c) = token.chars().find(|c| !c.is_ascii_graphic()) {
        anyhow::bail!("{source} contains {c:?}: a bearer token must be visible ASCII without spaces");
    }
    Ok(token)
}

impl Config {
    /// Resolves flags/env over the TOML file over defaults, and checks the result.
    ///
    /// # Errors
    /// A bad value, an unreadable file, or a non-loopback address without a token.
    pub fn resolve(o: Overrides) -> anyhow::Result<Config> {
        let file = match &o.config {
            Some(p) => read_file(p)?,
            None => FileConfig::default(),
        };
        let addr_text = o.addr.or(file.addr).unwrap_or_else(|| DEFAULT_ADDR.into());
        let addr: SocketAddr = addr_text.parse().map_err(|e| anyhow::anyhow!("address `{addr_text}`: {e}"))?;
        let token = match (o.token, file.token) {
            (Some(t), _) => Some(check_token("HEXBENCH_TOKEN", t)?),
            (None, Some(t)) => Some(check_token("the config file's `token`", t)?),
            (None, None) => None,
        };
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let sim_benches = o.sim_benches.or(file.sim_benches).unwrap_or(cores);
        let queue_capacity = o.queue_capacity.or(file.queue_capacity).unwrap_or(DEFAULT_QUEUE_CAPACITY);
        if sim_benches == 0 || sim_benches > 1024 {
            anyhow::bail!("sim_benches must be within 1..=1024, got {sim_benches}");
        }
        if queue_capacity == 0 {
            anyhow::bail!("queue_capacity must be at least 1");
        }
        let grace_s = o.shutdown_grace_s.or(file.shutdown_grace_s).unwrap_or(DEFAULT_SHUTDOWN_GRACE_S);
        if !(0.0..=3600.0).contains(&grace_s) {
            anyhow::bail!("shutdown_grace_s must be within 0..=3600 s, got {grace_s}");
        }
        let mut benches = file.benches.unwrap_or_default();
        for b in &o.benches {
            let (name, a) = b.split_once('=').ok_or_else(|| anyhow::anyhow!("--bench `{b}`: expected NAME=HOST:PORT"))?;
            benches.push(BenchConfig { name: name.into(), driver: "network".into(), addr: a.into(), model: None, abort: None });
        }
        for b in &benches {
            check_bench(&b.name, &b.driver, &b.addr, b.model.as_deref(), &b.abort.unwrap_or_default())
                .map_err(|(field, message)| anyhow::anyhow!("bench `{}`: {field}: {message}", b.name))?;
        }
        if token.is_none() && !addr.ip().is_loopback() {
            anyhow::bail!("refusing to listen on {addr} without HEXBENCH_TOKEN: set a token or use a loopback address");
        }
        let db_source = if o.db.is_some() { "--db / HEXBENCH_DB" } else { "the config file's `db`" };
        let db_text = o.db.or(file.db).unwrap_or_else(|| "hexbench.db".into());
        let db = crate::store::Db::parse(&db_text).map_err(|e| anyhow::anyhow!("{db_source}: {e}"))?;
        Ok(Config {
            addr,
            db,
            token,
            sim_benches,
            queue_capacity,
            max_body_bytes: file.max_body_bytes.unwrap_or(DEFAULT_MAX_BODY_BYTES),
            benches,
            catalog_dir: o.catalog_dir.or(file.catalog_dir),
            shutdown_grace: std::time::Duration::from_secs_f64(grace_s),
        })
    }
}

/// Checks a networked bench's fields (a `[[benches]]` table, or the body of
/// `POST /api/benches`); returns the model.
///
/// # Errors
/// The first bad field and why, as `(field, message)`.
pub fn check_bench(
    name: &str,
    driver: &str,
    addr: &str,
    model: Option<&str>,
    abort: &crate::link::AbortConfig,
) -> Result<String, (String, String)> {
    if name.trim().is_empty() || name.len() > 100 {
        return Err(("name".into(), "must be 1..=100 characters".into()));
    }
    if driver != "network" {
        return Err(("driver".into(), format!("must be `network` (the in-process simulator exists already), got `{driver}`")));
    }
    let ok_addr = addr.rsplit_once(':').is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok_and(|p| p > 0));
    if !ok_addr {
        return Err(("addr".into(), format!("expected HOST:PORT, got `{addr}`")));
    }
    let model = model.unwrap_or("pneumatic");
    if !matches!(model, "pneumatic" | "electric") {
        return Err(("model".into(), format!("must be `pneumatic` or `electric`, got `{model}`")));
    }
    abort.validate()?;
    Ok(model.to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `--db`: a path or `sqlite:` URL is a SQLite file, `postgres://` PostgreSQL; anything
    /// else is refused naming the option (exit code 2 at the CLI).
    #[test]
    fn the_store_is_a_sqlite_file_or_a_postgres_url() {
        use crate::store::Db;
        let db = |t: &str| Config::resolve(Overrides { db: Some(t.into()), ..Default::default() }).map(|c| c.db);
        assert_eq!(db("x/h.db").unwrap(), Db::Sqlite(PathBuf::from("x/h.db")));
        assert_eq!(db("sqlite:///tmp/h.db").unwrap(), Db::Sqlite(PathBuf::from("/tmp/h.db")));
        assert_eq!(db("sqlite://h.db?mode=rwc").unwrap(), Db::Sqlite(PathBuf::from("h.db")));
        assert_eq!(db("sqlite:h.db").unwrap(), Db::Sqlite(PathBuf::from("h.db")));
        let pg = "postgres://hexbench:secret@db.lab:5432/hexbench";
        assert_eq!(db(pg).unwrap(), Db::Postgres(pg.into()));
        assert_eq!(Db::Postgres(pg.into()).display(), "postgres://hexbench:***@db.lab:5432/hexbench");
        assert!(db("postgresql://u@h/d").unwrap().is_postgres());
        for bad in ["mysql://u@h/d", "postgres://u@h:notaport/d", "sqlite://", ""] {
            let e = db(bad).unwrap_err().to_string();
            assert!(e.starts_with("--db / HEXBENCH_DB: "), "{bad}: {e}");
        }
        let e = db("postgres://u:pw@h:x/d").unwrap_err().to_string();
        assert!(!e.contains("pw"), "the password is not shown: {e}");
    }

    #[test]
    fn defaults_and_precedence() {
        let c = Config::resolve(Overrides::default()).unwrap();
        assert_eq!(c.addr.to_string(), DEFAULT_ADDR);
        assert_eq!(c.db, crate::store::Db::Sqlite(PathBuf::from("hexbench.db")));
        assert_eq!(c.queue_capacity, DEFAULT_QUEUE_CAPACITY);
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("h.toml");
        std::fs::write(&f, "addr = \"127.0.0.1:9000\"\nqueue_capacity = 7\nsim_benches = 3\ncatalog_dir = \"cases\"\n").unwrap();
        let c = Config::resolve(Overrides { config: Some(f.clone()), queue_capacity: Some(9), ..Default::default() }).unwrap();
        assert_eq!((c.addr.port(), c.queue_capacity, c.sim_benches), (9000, 9, 3));
        assert_eq!(c.catalog_dir, Some(PathBuf::from("cases")));
        let c = Config::resolve(Overrides { config: Some(f.clone()), catalog_dir: Some("other".into()), ..Default::default() }).unwrap();
        assert_eq!(c.catalog_dir, Some(PathBuf::from("other")));
        assert_eq!(Config::resolve(Overrides::default()).unwrap().catalog_dir, None);
        std::fs::write(&f, "[[benches]]\nname = \"rig\"\ndriver = \"network\"\naddr = \"127.0.0.1:7000\"\n").unwrap();
        let c = Config::resolve(Overrides { config: Some(f.clone()), benches: vec!["b2=localhost:7001".into()], ..Default::default() })
            .unwrap();
        assert_eq!(c.benches.iter().map(|b| b.name.as_str()).collect::<Vec<_>>(), ["rig", "b2"]);
        let bad = Overrides { benches: vec!["b3=nowhere".into()], ..Default::default() };
        assert!(Config::resolve(bad).unwrap_err().to_string().contains("addr"));
        std::fs::write(&f, "adr = 1\n").unwrap();
        assert!(Config::resolve(Overrides { config: Some(f), ..Default::default() }).is_err());
    }

    #[test]
    fn the_shutdown_grace_has_a_range() {
        let grace = |g: f64| Config::resolve(Overrides { shutdown_grace_s: Some(g), ..Default::default() });
        assert_eq!(Config::resolve(Overrides::default()).unwrap().shutdown_grace, std::time::Duration::from_secs(30));
        assert_eq!(grace(0.0).unwrap().shutdown_grace, std::time::Duration::ZERO);
        assert_eq!(grace(2.5).unwrap().shutdown_grace, std::time::Duration::from_millis(2500));
        for bad in [-1.0, 3600.5, f64::NAN, f64::INFINITY] {
            let e = grace(bad).unwrap_err().to_string();
            assert!(e.contains("shutdown_grace_s"), "{bad}: {e}");
        }
    }

    #[test]
    fn non_loopback_needs_a_token() {
        let o = Overrides { addr: Some("0.0.0.0:8080".into()), ..Default::default() };
        assert!(Config::resolve(o.clone()).is_err());
        assert!(Config::resolve(Overrides { token: Some("s3cret".into()), ..o }).is_ok());
    }

    #[test]
    fn an_empty_blank_or_spaced_token_is_refused_not_ignored() {
        let o = Overrides { addr: Some("0.0.0.0:8080".into()), ..Default::default() };
        for bad in ["", "   ", "\t", "two words", " s3cret", "s3cret\n"] {
            let e = Config::resolve(Overrides { token: Some(bad.into()), ..o.clone() }).unwrap_err().to_string();
            assert!(e.contains("HEXBENCH_TOKEN"), "{bad:?}: {e}");
        }
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("h.toml");
        std::fs::write(&f, "token = \"\"\n").unwrap();
        let e = Config::resolve(Overrides { config: Some(f.clone()), ..Default::default() }).unwrap_err().to_string();
        assert!(e.contains("`token`"), "{e}");
        // The environment's token wins over the file's, and is checked itself.
        std::fs::write(&f, "token = \"from-file\"\n").unwrap();
        let c = Config::resolve(Overrides { config: Some(f.clone()), token: Some("from-env".into()), ..o.clone() }).unwrap();
        assert_eq!(c.token.as_deref(), Some("from-env"));
        assert!(Config::resolve(Overrides { config: Some(f), token: Some(String::new()), ..o }).is_err());
    }
}
