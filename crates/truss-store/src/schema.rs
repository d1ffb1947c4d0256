//! The one schema, as numbered migrations applied in order when a store is opened. A store records each
//! version it applied in `truss_schema`; one newer than [`SCHEMA_VERSION`] is refused.
//!
//! The SQL is shared by both engines: `BIGINT`, `DOUBLE PRECISION` and `TEXT` mean the same to both, and
//! `{id}` stands for the engine's auto-numbered key. Times are UTC text (`YYYY-MM-DDTHH:MM:SSZ`), JSON is
//! text. Picks get their tables in the migration that lands with their pipeline.

use crate::backend::{Backend, Value};
use crate::{StoreError, time};

/// The newest schema version this build knows.
pub const SCHEMA_VERSION: i64 = MIGRATIONS.len() as i64;

/// The advisory-lock key under which PostgreSQL stores migrate (any fixed number; "truss" in ASCII).
const MIGRATION_LOCK: i64 = 0x74_72_75_73_73;

/// Migration `i + 1` is `MIGRATIONS[i]`.
pub const MIGRATIONS: [&str; 3] = [
    // 1: sites, rows, runs and what a count found.
    "CREATE TABLE sites (
        id {id},
        name TEXT NOT NULL UNIQUE
    );
    CREATE TABLE rows (
        id {id},
        site_id BIGINT NOT NULL REFERENCES sites (id),
        name TEXT NOT NULL,
        UNIQUE (site_id, name)
    );
    CREATE TABLE runs (
        id {id},
        row_id BIGINT NOT NULL REFERENCES rows (id),
        content_hash TEXT NOT NULL UNIQUE,
        source TEXT NOT NULL,
        robot TEXT,
        started_at TEXT NOT NULL,
        detector TEXT NOT NULL,
        settings TEXT NOT NULL,
        summary TEXT NOT NULL,
        truss_version TEXT NOT NULL,
        frames BIGINT NOT NULL,
        trusses BIGINT NOT NULL,
        mature BIGINT NOT NULL,
        immature BIGINT NOT NULL,
        ingested_at TEXT NOT NULL
    );
    CREATE INDEX runs_by_row_and_time ON runs (row_id, started_at);
    CREATE TABLE trusses (
        run_id BIGINT NOT NULL REFERENCES runs (id),
        truss_id BIGINT NOT NULL,
        frame BIGINT NOT NULL,
        position_m DOUBLE PRECISION NOT NULL,
        odometry_m DOUBLE PRECISION NOT NULL,
        x_m DOUBLE PRECISION NOT NULL,
        y_m DOUBLE PRECISION NOT NULL,
        depth_m DOUBLE PRECISION NOT NULL,
        w_m DOUBLE PRECISION NOT NULL,
        h_m DOUBLE PRECISION NOT NULL,
        x_px DOUBLE PRECISION NOT NULL,
        y_px DOUBLE PRECISION NOT NULL,
        w_px DOUBLE PRECISION NOT NULL,
        h_px DOUBLE PRECISION NOT NULL,
        mature BIGINT NOT NULL,
        immature BIGINT NOT NULL,
        views BIGINT,
        PRIMARY KEY (run_id, truss_id)
    );
    CREATE TABLE fruits (
        run_id BIGINT NOT NULL REFERENCES runs (id),
        fruit_index BIGINT NOT NULL,
        truss_id BIGINT NOT NULL,
        x_m DOUBLE PRECISION NOT NULL,
        y_m DOUBLE PRECISION NOT NULL,
        z_m DOUBLE PRECISION NOT NULL,
        mature BIGINT NOT NULL,
        views BIGINT NOT NULL,
        PRIMARY KEY (run_id, fruit_index)
    );",
    // 2: one annotated frame per run, for the report (PNG as base64 text: the same column on both engines).
    "CREATE TABLE frames (
        run_id BIGINT NOT NULL PRIMARY KEY REFERENCES runs (id),
        caption TEXT NOT NULL,
        png_base64 TEXT NOT NULL
    );",
    // 3: growth series (`truss grow`): per fruit its curves, per fruit and day its measurements.
    "CREATE TABLE grow_series (
        id {id},
        row_id BIGINT NOT NULL REFERENCES rows (id),
        content_hash TEXT NOT NULL UNIQUE,
        source TEXT NOT NULL,
        started_at TEXT NOT NULL,
        cloud TEXT NOT NULL,
        days BIGINT NOT NULL,
        fruits BIGINT NOT NULL,
        summary TEXT NOT NULL,
        truss_version TEXT NOT NULL,
        ingested_at TEXT NOT NULL
    );
    CREATE INDEX grow_series_by_row_and_time ON grow_series (row_id, started_at);
    CREATE TABLE growth (
        series_id BIGINT NOT NULL REFERENCES grow_series (id),
        fruit BIGINT NOT NULL,
        days_seen BIGINT NOT NULL,
        a_mm DOUBLE PRECISION,
        x0_day DOUBLE PRECISION,
        d_per_day DOUBLE PRECISION,
        g_max_mm_per_day DOUBLE PRECISION,
        r2 DOUBLE PRECISION,
        plateau_day DOUBLE PRECISION,
        harvest_day DOUBLE PRECISION,
        PRIMARY KEY (series_id, fruit)
    );
    CREATE TABLE fruit_days (
        series_id BIGINT NOT NULL REFERENCES grow_series (id),
        fruit BIGINT NOT NULL,
        day BIGINT NOT NULL,
        transverse_mm DOUBLE PRECISION NOT NULL,
        vertical_mm DOUBLE PRECISION NOT NULL,
        volume_mm3 DOUBLE PRECISION NOT NULL,
        stage TEXT NOT NULL
    );
    CREATE INDEX fruit_days_by_series ON fruit_days (series_id, fruit, day);",
];

/// The store's schema version (0 for a new store) — inside a transaction that holds the migration lock.
fn current_version(db: &mut dyn Backend) -> Result<i64, StoreError> {
    db.batch(
        "CREATE TABLE IF NOT EXISTS truss_schema (version BIGINT NOT NULL PRIMARY KEY, applied_at TEXT NOT NULL)",
    )?;
    let r = db.query("SELECT MAX(version) FROM truss_schema", &[])?;
    Ok(r.rows
        .first()
        .and_then(|r| r.first())
        .and_then(Value::as_int)
        .unwrap_or(0))
}

/// Brings the store up to `target` (at most [`SCHEMA_VERSION`]) in one transaction, under a lock so that
/// concurrent openers migrate once; gives the version found before.
///
/// # Errors
/// A store newer than this build, or a statement the engine refuses (the transaction is rolled back).
pub(crate) fn migrate(db: &mut dyn Backend, location: &str, target: i64) -> Result<i64, StoreError> {
    db.begin()?;
    let result = (|| {
        db.lock(MIGRATION_LOCK)?;
        let found = current_version(db)?;
        if found > SCHEMA_VERSION {
            return Err(StoreError::NewerSchema {
                location: location.to_owned(),
                found,
                supported: SCHEMA_VERSION,
            });
        }
        for version in (found + 1)..=target {
            let Some(sql) = usize::try_from(version - 1).ok().and_then(|i| MIGRATIONS.get(i)) else {
                break;
            };
            db.batch(&sql.replace("{id}", db.id_column()))?;
            db.execute(
                "INSERT INTO truss_schema (version, applied_at) VALUES (?, ?)",
                &[Value::Int(version), Value::Text(time::now())],
            )?;
        }
        Ok(found)
    })();
    match result {
        Ok(found) => {
            db.batch("COMMIT")?;
            Ok(found)
        }
        Err(e) => {
            let _ = db.batch("ROLLBACK");
            Err(e)
        }
    }
}
