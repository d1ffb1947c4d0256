//! `truss cloud`: a run's or a recording's RGB-D frames fused into one metric point cloud
//! (`truss_grow::fuse`), written as PLY with each point's sample count and source pixel.

use std::collections::BTreeMap;
use std::path::Path;

use truss_core::{BBox, Class, Detection, FrameIndex};

use truss_grow::day::{DayResult, DaySettings, analyse_day_with};
use truss_grow::fuse::{FuseSettings, FusedCloud, Fusion};
use truss_io::FrameSource;
use truss_io::ply::{PlyCloud, PlyFormat, PlyProperty, PlyType, read_ply, write_ply};

use crate::PipelineError;

/// Fuses every `every`-th frame of `source` (1: all), calling `tick` after each frame read. With
/// `detections` (a detector's, by frame), each frame's fruit boxes label the points they cover
/// ([`Fusion::add_labelled`]): the cloud's `instances`.
///
/// # Errors
/// `every` of 0, a frame that cannot be read or lacks depth or odometry, a bad setting, or a source with
/// no frames.
pub fn fuse_source(
    name: &Path,
    source: &mut dyn FrameSource,
    settings: FuseSettings,
    every: u64,
    detections: Option<&BTreeMap<FrameIndex, Vec<Detection>>>,
    tick: &mut dyn FnMut(),
) -> Result<FusedCloud, PipelineError> {
    if every == 0 {
        return Err(PipelineError::Setting("--every must be at least 1".into()));
    }
    let camera = *source.camera();
    let mut fusion = Fusion::new(camera.intrinsics, camera.depth_scale_m, settings)?;
    let mut read = 0u64;
    while let Some(frame) = source.next_frame() {
        let frame = frame?;
        if read.is_multiple_of(every) {
            let fruit: Vec<BBox> = detections
                .and_then(|d| d.get(&frame.index))
                .into_iter()
                .flatten()
                .filter(|d| d.class != Class::Truss)
                .map(|d| d.bbox)
                .collect();
            fusion.add_labelled(&frame, &fruit)?;
        }
        read += 1;
        tick();
    }
    if read == 0 {
        return Err(PipelineError::NoFrames { run: name.to_owned() });
    }
    Ok(fusion.finish()?)
}

/// The fused cloud as PLY vertices: `x y z` (track frame, metres), colours, then `samples` (pixels
/// averaged into the point), `frame`, `u`, `v` (the first pixel behind it) and, when boxes labelled it,
/// `instance` (its fruit, −1 for none: what `truss grow` splits its clusters by).
#[must_use]
pub fn fused_ply(c: &FusedCloud) -> PlyCloud {
    let prop = |name: &str, kind: PlyType, values: Vec<f64>| PlyProperty {
        name: name.to_owned(),
        kind,
        values,
    };
    PlyCloud {
        points: c.points.clone(),
        normals: None,
        colours: Some(c.colours.clone()),
        extra: vec![
            prop(
                "samples",
                PlyType::U32,
                c.samples
                    .iter()
                    .map(|&n| n.min(u64::from(u32::MAX)) as f64)
                    .collect(),
            ),
            prop(
                "frame",
                PlyType::U32,
                c.pixels.iter().map(|p| p.0 as f64).collect(),
            ),
            prop(
                "u",
                PlyType::U16,
                c.pixels.iter().map(|p| f64::from(p.1)).collect(),
            ),
            prop(
                "v",
                PlyType::U16,
                c.pixels.iter().map(|p| f64::from(p.2)).collect(),
            ),
        ]
        .into_iter()
        .chain((!c.instances.is_empty()).then(|| {
            prop(
                INSTANCE_PROPERTY,
                PlyType::I32,
                c.instances.iter().map(|&i| i as f64).collect(),
            )
        }))
        .collect(),
    }
}

/// The PLY vertex property that names each point's fruit (−1: none).
pub const INSTANCE_PROPERTY: &str = "instance";

/// Writes [`fused_ply`] to `path` as binary little-endian PLY.
///
/// # Errors
/// The file cannot be written.
pub fn write_fused_ply(path: &Path, c: &FusedCloud) -> Result<(), PipelineError> {
    Ok(write_ply(
        path,
        &fused_ply(c),
        PlyFormat::BinaryLittleEndian,
        false,
    )?)
}

/// Reads one day's cloud (PLY with colours) and analyses it (`truss grow`'s day step); a fused cloud
/// whose points a detector's boxes labelled ([`INSTANCE_PROPERTY`], `truss cloud --detections`) splits its
/// clusters by them.
///
/// # Errors
/// An unreadable PLY, one without colours, or a cloud the day step refuses (named by its path).
pub fn analyse_ply(path: &Path, settings: &DaySettings) -> Result<DayResult, PipelineError> {
    let cloud = read_ply(path)?;
    let Some(rgb) = cloud.colours.as_ref() else {
        return Err(PipelineError::Setting(format!(
            "{}: the cloud has no red/green/blue properties (colour is needed)",
            path.display()
        )));
    };
    let instances: Option<Vec<i64>> = cloud
        .property(INSTANCE_PROPERTY)
        .map(|v| v.iter().map(|&i| i as i64).collect());
    analyse_day_with(&cloud.points, rgb, instances.as_deref(), settings).map_err(|source| {
        PipelineError::GrowAt {
            path: path.to_owned(),
            source,
        }
    })
}
