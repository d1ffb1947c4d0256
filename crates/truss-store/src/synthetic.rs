//! Synthetic runs: plausible counts made from a seed, for `truss bench store` and the store's tests.

use std::collections::BTreeMap;

use truss_core::rng::Rng;
use truss_core::{FruitRecord, TupleRow};
use truss_io::{CountSummaryFile, SourceIdentity};

use crate::{RunMeta, RunRecord, content_hash};

/// Trusses along a synthetic row: a few metres of ridge at about one truss per 0.3 m.
const TRUSSES: (u64, u64) = (8, 24);
/// Fruit per synthetic truss.
const FRUIT_PER_TRUSS: (u64, u64) = (2, 9);

impl RunRecord {
    /// A run of `meta` whose trusses and fruit are drawn from `seed` (deterministic): 8–23 trusses of
    /// 2–8 fruit, each fruit mature with a chance that grows with `seed % 10`, so that a season of seeds
    /// ripens. The hash covers the seed and the metadata, so different seeds or rows are different runs.
    #[must_use]
    pub fn synthetic(meta: RunMeta, seed: u64) -> Self {
        let mut rng = Rng::new(seed, 0x5707e);
        let span = |rng: &mut Rng, (lo, hi): (u64, u64)| lo + rng.next_u64() % (hi - lo);
        let n = span(&mut rng, TRUSSES);
        #[allow(clippy::cast_precision_loss)] // a digit
        let ripe = 0.1 + 0.08 * (seed % 10) as f64;
        let mut tuples = Vec::new();
        let mut fruits = Vec::new();
        let mut views = BTreeMap::new();
        for id in 1..=n {
            #[allow(clippy::cast_precision_loss)] // ids below 24
            let odometry_m = 0.3 * id as f64 + rng.uniform(-0.05, 0.05);
            let depth_m = rng.uniform(0.40, 0.50);
            let (mut mature, mut immature) = (0u32, 0u32);
            for _ in 0..span(&mut rng, FRUIT_PER_TRUSS) {
                let m = rng.chance(ripe);
                if m {
                    mature += 1;
                } else {
                    immature += 1;
                }
                fruits.push(FruitRecord {
                    truss_id: id,
                    x_m: odometry_m + rng.uniform(-0.05, 0.05),
                    y_m: rng.uniform(-0.1, 0.2),
                    z_m: depth_m + rng.uniform(-0.03, 0.03),
                    mature: m,
                    views: 3 + u32::try_from(rng.next_u64() % 10).unwrap_or(0),
                });
            }
            tuples.push(TupleRow {
                frame: id * 3,
                id,
                x_px: rng.uniform(200.0, 1000.0),
                y_px: rng.uniform(100.0, 600.0),
                x_m: rng.uniform(-0.1, 0.1),
                y_m: rng.uniform(-0.1, 0.2),
                w_px: 120.0,
                h_px: 160.0,
                w_m: 0.08,
                h_m: 0.12,
                mature,
                immature,
                depth_m,
                odometry_m,
            });
            views.insert(id, 5 + rng.next_u64() % 20);
        }
        let (mature, immature) = tuples.iter().fold((0, 0), |(m, i), t| {
            (m + u64::from(t.mature), i + u64::from(t.immature))
        });
        let identity = format!("{seed}|{}|{}|{}", meta.site, meta.row, meta.started_at);
        let summary = CountSummaryFile {
            truss_version: env!("CARGO_PKG_VERSION").to_owned(),
            source: SourceIdentity {
                path: format!("synthetic:{seed}"),
                hash: content_hash(&[("synthetic", identity.as_bytes())]),
            },
            recorded_at_unix_s: None,
            files: BTreeMap::new(),
            trusses: n,
            mature,
            immature,
            frames: n * 10,
            detector: "synthetic".to_owned(),
            settings: serde_json::json!({ "synthetic_seed": seed }),
            frames_without_depth: 0,
            detections_dropped: 0,
            fruits_detected: mature + immature,
            fruits_without_depth: 0,
            fruits_ambiguous_depth: 0,
            fruits_beyond_gate: 0,
            fruits_unassigned: 0,
            trusses_detected: n,
            trusses_beyond_gate: 0,
            trusses_without_fruit: 0,
            trusses_at_edge: 0,
            unconfirmed_tracks: 0,
            fruitless_tracks: 0,
            ripeness_disagreements: 0,
            odometry_correction_m: 0.0,
            post_detection_fps: 0.0,
        };
        Self {
            content_hash: summary.source.hash.clone(),
            meta,
            summary,
            tuples,
            fruits,
            views,
            frame: None,
        }
    }
}
