//! The colour detector on drawn scenes: discs of fruit colours on a leaf-green frame, with and without depth.

use super::config::TABLE;
use super::*;
use crate::params::Domain;
use truss_core::{BBox, Class, DepthImage, Lab, RgbImage, srgb_from_lab};

const W: u32 = 1280;
const H: u32 = 720;
/// Typical simulated-greenhouse focal length (camera.yaml of a row run).
const FX: f64 = 824.0;

fn lab(l: f64, a: f64, b: f64) -> [u8; 3] {
    srgb_from_lab(Lab { l, a, b })
}

/// Median leaf, green fruit and red fruit colours measured on simulated frames (CIELAB).
fn leaf() -> [u8; 3] {
    lab(39.0, -23.6, 24.0)
}
fn green() -> [u8; 3] {
    lab(50.0, -21.0, 37.0)
}
fn red() -> [u8; 3] {
    lab(47.0, 30.0, 38.0)
}

/// A disc in the scene: centre, radius (pixels), colour, depth of its surface (metres).
struct Disc {
    cx: f64,
    cy: f64,
    r: f64,
    rgb: [u8; 3],
    z: f64,
}

fn disc(cx: f64, cy: f64, z: f64, rgb: [u8; 3]) -> Disc {
    // A 55 mm fruit at depth z.
    Disc {
        cx,
        cy,
        r: FX * 0.0275 / z,
        rgb,
        z,
    }
}

/// A leaf-green frame at 0.5 m with `discs` drawn in order (later ones in front), depth if `with_depth`.
fn scene(discs: &[Disc], with_depth: bool) -> Frame {
    let mut rgb = vec![0u8; (W * H * 3) as usize];
    let mut depth = vec![500u16; (W * H) as usize];
    for y in 0..H as usize {
        for x in 0..W as usize {
            let i = y * W as usize + x;
            let mut c = leaf();
            for d in discs {
                if (x as f64 - d.cx).hypot(y as f64 - d.cy) <= d.r {
                    c = d.rgb;
                    depth[i] = (d.z * 1000.0) as u16;
                }
            }
            rgb[3 * i..3 * i + 3].copy_from_slice(&c);
        }
    }
    Frame {
        index: 0,
        timestamp_s: 0.0,
        rgb: RgbImage::new(W, H, rgb).unwrap(),
        depth: with_depth.then(|| DepthImage::new(W, H, depth, 0.001).unwrap()),
        odometry: None,
    }
}

fn truth_box(d: &Disc) -> BBox {
    BBox::new(
        (d.cx - d.r) as f32,
        (d.cy - d.r) as f32,
        (d.cx + d.r) as f32,
        (d.cy + d.r) as f32,
    )
}

/// The counter's default depth gate (`CountConfig::max_depth_m`), metres.
const GATE_M: f64 = 0.70;

fn detect(frame: &Frame, config: ColorConfig) -> Vec<Detection> {
    detect_gated(frame, config, GATE_M)
}

fn detect_gated(frame: &Frame, config: ColorConfig, max_depth_m: f64) -> Vec<Detection> {
    let mut d = ColorDetector::new(config, Intrinsics::centered(W, H, FX, FX), max_depth_m);
    let mut out = Vec::new();
    d.detect(frame, &mut out).unwrap();
    out
}

fn fruit(out: &[Detection]) -> Vec<Detection> {
    out.iter().copied().filter(|d| d.class.is_fruit()).collect()
}

/// The detection of `class` best overlapping `b`, and the IoU.
fn best(out: &[Detection], b: &BBox) -> Option<(Detection, f32)> {
    out.iter()
        .map(|d| (*d, d.bbox.iou(b)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
}

#[test]
fn separate_discs_give_tight_boxes_and_the_right_classes() {
    let discs = [disc(300.0, 300.0, 0.5, red()), disc(900.0, 400.0, 0.5, green())];
    for with_depth in [true, false] {
        let out = detect(&scene(&discs, with_depth), ColorConfig::default());
        let f = fruit(&out);
        assert_eq!(f.len(), 2, "depth {with_depth}: {f:?}");
        for (d, class) in discs.iter().zip([Class::FruitMature, Class::FruitImmature]) {
            let (det, iou) = best(&f, &truth_box(d)).unwrap();
            assert!(iou > 0.85, "depth {with_depth}: IoU {iou} for {det:?}");
            assert_eq!(det.class, class);
        }
        assert!(
            out.iter().all(|d| d.class != Class::Truss),
            "two fruit 0.6 m apart are no truss: {out:?}"
        );
    }
}

#[test]
fn touching_discs_are_split() {
    // Three touching green fruit in a row and two touching red ones, at 0.45 m.
    let r = FX * 0.0275 / 0.45;
    let discs = [
        disc(300.0, 360.0, 0.45, green()),
        disc(300.0 + 2.0 * r, 360.0, 0.45, green()),
        disc(300.0 + r, 360.0 + 1.9 * r, 0.45, green()),
        disc(900.0, 300.0, 0.45, red()),
        disc(900.0 + 1.95 * r, 300.0, 0.45, red()),
    ];
    let out = detect(&scene(&discs, true), ColorConfig::default());
    let f = fruit(&out);
    assert_eq!(f.len(), discs.len(), "{f:?}");
    for d in &discs {
        let (det, iou) = best(&f, &truth_box(d)).unwrap();
        assert!(iou > 0.7, "IoU {iou} for {det:?}");
    }
}

#[test]
fn highlights_do_not_split_a_fruit() {
    let d = disc(640.0, 360.0, 0.5, green());
    let mut frame = scene(std::slice::from_ref(&d), true);
    // A white specular spot, a fifth of the radius, above and left of the centre.
    let bytes = frame.rgb.as_bytes_mut();
    let (hx, hy, hr) = (d.cx - 0.35 * d.r, d.cy - 0.35 * d.r, 0.2 * d.r);
    for y in 0..H as usize {
        for x in 0..W as usize {
            if (x as f64 - hx).hypot(y as f64 - hy) <= hr {
                let i = 3 * (y * W as usize + x);
                bytes[i..i + 3].copy_from_slice(&[245, 245, 240]);
            }
        }
    }
    let f = fruit(&detect(&frame, ColorConfig::default()));
    assert_eq!(f.len(), 1, "{f:?}");
    assert!(f[0].bbox.iou(&truth_box(&d)) > 0.85, "{f:?}");
}

#[test]
fn far_fruit_are_dropped_by_depth() {
    let discs = [disc(300.0, 360.0, 0.5, red()), disc(900.0, 360.0, 1.2, red())];
    let f = fruit(&detect(&scene(&discs, true), ColorConfig::default()));
    assert_eq!(f.len(), 1, "{f:?}");
    assert!(f[0].bbox.iou(&truth_box(&discs[0])) > 0.85);
}

#[test]
fn trusses_are_groups_of_nearby_fruit_at_similar_depth() {
    let r = FX * 0.0275 / 0.5;
    let cluster = |x: f64, z: f64, rgb: [u8; 3]| {
        vec![
            disc(x, 250.0, z, rgb),
            disc(x + 2.0 * r, 250.0, z, rgb),
            disc(x + r, 250.0 + 1.9 * r, z, rgb),
        ]
    };
    // Two trusses 0.25 m apart side by side, and a third 0.18 m behind the first, partly hidden by it.
    let mut discs = cluster(150.0, 0.5, green());
    discs.extend(cluster(150.0 + FX * 0.25 / 0.5 + 2.0 * r, 0.5, red()));
    let rb = FX * 0.0275 / 0.68;
    let behind = vec![
        disc(180.0, 250.0 + 3.2 * r, 0.68, green()),
        disc(180.0 + 2.0 * rb, 250.0 + 3.2 * r, 0.68, green()),
        disc(180.0 + rb, 250.0 + 3.2 * r + 1.9 * rb, 0.68, green()),
    ];
    let mut all = behind;
    all.extend(discs);
    let out = detect(&scene(&all, true), ColorConfig::default());
    let trusses: Vec<BBox> = out
        .iter()
        .filter(|d| d.class == Class::Truss)
        .map(|d| d.bbox)
        .collect();
    assert_eq!(trusses.len(), 3, "{trusses:?}");
    for group in [&all[0..3], &all[3..6], &all[6..9]] {
        let union = group.iter().map(truth_box).reduce(|a, b| a.union(&b)).unwrap();
        let iou = trusses.iter().map(|t| t.iou(&union)).fold(0.0, f32::max);
        assert!(iou > 0.8, "IoU {iou} for {union:?} among {trusses:?}");
    }
}

#[test]
fn a_leaf_only_frame_has_no_detections() {
    let out = detect(&scene(&[], true), ColorConfig::default());
    assert!(out.is_empty(), "{out:?}");
}

#[test]
fn odd_frames_do_not_panic() {
    let k = Intrinsics::centered(W, H, FX, FX);
    let mut d = ColorDetector::new(ColorConfig::default(), k, GATE_M);
    let mut out = Vec::new();
    for (w, h) in [(1, 1), (2, 5), (7, 3), (641, 359)] {
        let frame = Frame {
            index: 0,
            timestamp_s: 0.0,
            rgb: RgbImage::new(w, h, vec![200; (w * h * 3) as usize]).unwrap(),
            // A depth image of the wrong size is ignored.
            depth: Some(DepthImage::new(3, 3, vec![0; 9], 0.001).unwrap()),
            odometry: None,
        };
        d.detect(&frame, &mut out).unwrap();
    }
    let bad = Intrinsics { fx: 0.0, ..k };
    let mut d = ColorDetector::new(ColorConfig::default(), bad, GATE_M);
    d.detect(&scene(&[disc(640.0, 360.0, 0.5, red())], true), &mut out)
        .unwrap();
}

#[test]
fn specs_parse_and_bad_ones_are_refused() {
    assert_eq!(ColorConfig::parse("").unwrap(), ColorConfig::default());
    let c = ColorConfig::parse("step=4, truss_link=2,min_truss_fruits=3").unwrap();
    assert_eq!((c.step, c.truss_link, c.min_truss_fruits), (4, 2.0, 3));
    for spec in [
        "step=0",
        "step=1.5",
        "miss=0.1",
        "step",
        "yellow_min=abc",
        "min_diameter=0.08",
        "min_score=2",
        "k_mature=nan",
        "step=2,step=3",
    ] {
        assert!(ColorConfig::parse(spec).is_err(), "{spec}");
    }
}

#[test]
fn the_depth_gate_is_the_builders_and_max_depth_points_to_the_settings_file() {
    // The far fruit at 1.2 m is gated out at the counter's 0.70 m and kept at a gate of 1.3 m.
    let discs = [disc(300.0, 360.0, 0.5, red()), disc(900.0, 360.0, 1.2, red())];
    let frame = scene(&discs, true);
    assert_eq!(
        fruit(&detect_gated(&frame, ColorConfig::default(), GATE_M)).len(),
        1
    );
    assert_eq!(fruit(&detect_gated(&frame, ColorConfig::default(), 1.3)).len(), 2);
    let e = ColorConfig::parse("max_depth=0.8").unwrap_err().to_string();
    assert!(e.contains("max_depth") && e.contains("`max_depth_m`"), "{e}");
}

/// An out-of-domain value of each domain (none for keys that take any finite number).
fn out_of_domain(domain: Domain) -> Option<String> {
    match domain {
        Domain::Finite => None,
        Domain::Positive => Some("0".into()),
        Domain::NonNegative => Some("-1".into()),
        Domain::Unit => Some("1.5".into()),
        Domain::Whole(_, hi) => Some((hi + 1).to_string()),
    }
}

#[test]
fn every_keys_errors_name_the_key() {
    for p in TABLE.params {
        let mut bad = vec!["abc".to_owned(), "inf".to_owned()];
        bad.extend(out_of_domain(p.domain));
        for value in bad {
            let spec = format!("{}={value}", p.name);
            let e = ColorConfig::parse(&spec).unwrap_err().to_string();
            assert!(e.contains(&format!("{}=", p.name)), "{spec}: {e}");
        }
    }
    let e = ColorConfig::parse("bogus=1").unwrap_err().to_string();
    assert!(e.contains("bogus") && e.contains("truss_radius_share"), "{e}");
}

/// Settings with every key away from its default.
pub(crate) fn all_changed() -> ColorConfig {
    ColorConfig {
        step: 3,
        yellow_min: 18.5,
        yellow_l_slope: 0.3,
        red_a_min: -7.25,
        min_chroma: 12.0,
        fruit_diameter_m: (0.035, 0.075),
        default_depth_m: 0.55,
        min_radius_share: 0.6,
        peak_merge: 0.45,
        assign_radius: 1.3,
        depth_edge_m: 0.01,
        max_hole_share: 0.65,
        k_mature: 1.01,
        truss_link: 1.6,
        truss_radius_share: 0.7,
        min_truss_fruits: 2,
        min_score: 0.3,
    }
}

#[test]
fn display_prints_every_key_and_parses_back() {
    let changed = all_changed();
    assert_eq!(ColorConfig::keys().count(), 18);
    for c in [ColorConfig::default(), changed] {
        let text = c.to_string();
        assert_eq!(text.split(',').count(), ColorConfig::keys().count(), "{text}");
        assert_eq!(ColorConfig::parse(&text).unwrap(), c, "{text}");
    }
    // Each key alone, so a key the table read into the wrong field would show.
    let d = ColorConfig::default();
    for key in ColorConfig::keys() {
        let pair = changed
            .to_string()
            .split(',')
            .find(|p| p.starts_with(&format!("{key}=")))
            .unwrap()
            .to_owned();
        let one = ColorConfig::parse(&pair).unwrap();
        assert_ne!(one, d, "{pair}");
        assert_eq!(ColorConfig::parse(&one.to_string()).unwrap(), one, "{pair}");
    }
    assert!(changed.to_string().contains("min_score=0.3,") || changed.to_string().ends_with("min_score=0.3"));
}

#[test]
fn serde_reads_and_writes_the_same_keys() {
    let c = all_changed();
    let json = serde_json::to_string(&c).unwrap();
    assert!(json.contains("\"min_diameter\":0.035"), "{json}");
    assert_eq!(serde_json::from_str::<ColorConfig>(&json).unwrap(), c);
    // Missing keys keep their defaults; unknown keys and bad values are refused, naming the key.
    let partial: ColorConfig = serde_json::from_str(r#"{"step": 4}"#).unwrap();
    assert_eq!(
        partial,
        ColorConfig {
            step: 4,
            ..ColorConfig::default()
        }
    );
    for (bad, says) in [
        (r#"{"stepp": 4}"#, "stepp"),
        (r#"{"step": 0}"#, "step=0"),
        (r#"{"min_diameter": 0.09}"#, "exceeds max_diameter"),
        (r#"{"max_depth": 0.8}"#, "max_depth_m"),
    ] {
        let e = serde_json::from_str::<ColorConfig>(bad).unwrap_err().to_string();
        assert!(e.contains(says), "{bad}: {e}");
    }
}

#[test]
fn validate_checks_settings_built_in_code() {
    assert!(ColorConfig::default().validate().is_ok());
    assert!(all_changed().validate().is_ok());
    let e = ColorConfig {
        step: 0,
        ..ColorConfig::default()
    }
    .validate()
    .unwrap_err()
    .to_string();
    assert!(e.contains("step=0"), "{e}");
    let e = ColorConfig {
        fruit_diameter_m: (0.08, 0.07),
        ..ColorConfig::default()
    }
    .validate()
    .unwrap_err()
    .to_string();
    assert!(e.contains("exceeds"), "{e}");
}
