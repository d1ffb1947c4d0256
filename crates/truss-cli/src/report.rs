//! `truss report`, and the store and report `truss demo` leaves in its folder.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use truss_store::{FramePicture, RunMeta, RunRecord};

/// Flags of `truss report`.
#[derive(Args)]
pub struct ReportArgs {
    /// The store: an SQLite file or a postgres:// URL.
    #[arg(long, default_value = truss_store::DEFAULT_LOCATION)]
    pub db: String,
    /// The HTML file to write (one self-contained file: no network, no scripts).
    #[arg(long, default_value = "report.html")]
    pub out: PathBuf,
}

/// Writes the report of `store` to `out`.
fn write_report(store: &mut truss_store::Store, out: &Path) -> Result<()> {
    let html = truss_store::report::html(store, &truss_store::now())?;
    std::fs::write(out, html).with_context(|| format!("writing {}", out.display()))?;
    Ok(())
}

/// `truss report`.
pub fn report(args: &ReportArgs) -> Result<()> {
    let mut store = crate::db::open(&args.db)?;
    write_report(&mut store, &args.out)?;
    println!("wrote {}", args.out.display());
    Ok(())
}

/// The demo's store file and report, inside its output folder.
pub const DEMO_DB: &str = "truss.db";
/// See [`DEMO_DB`].
pub const DEMO_REPORT: &str = "report.html";

/// `truss demo`'s last step: files the count in `count_dir` (with the picture `frame_png` and its
/// caption) into `out/truss.db` as row `demo` of site `demo`, and writes `out/report.html`.
pub fn demo_store(out: &Path, count_dir: &Path, frame_png: &Path, caption: &str) -> Result<()> {
    let db = out.join(DEMO_DB);
    let location = db.to_str().context("the demo folder's path is not UTF-8")?;
    let meta = RunMeta {
        site: "demo".to_owned(),
        row: "demo".to_owned(),
        robot: Some("truss sim".to_owned()),
        started_at: truss_store::now(),
    };
    let mut run = RunRecord::from_count_dir(count_dir, meta)?;
    run.frame = Some(FramePicture {
        caption: caption.to_owned(),
        png: std::fs::read(frame_png).with_context(|| format!("reading {}", frame_png.display()))?,
    });
    let mut store = crate::db::open(location)?;
    store.add_run(&run)?;
    let html = out.join(DEMO_REPORT);
    write_report(&mut store, &html)?;
    println!("store: {}\nreport: {}", db.display(), html.display());
    Ok(())
}
