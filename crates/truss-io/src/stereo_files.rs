//! The files of a stereo pair: gray images in; the point cloud (`points.csv`, `points.ply`), the centres of
//! asked-for boxes (`boxes.csv`) and the located fruit (`detections_3d.csv`) out.

use std::fmt::Write as _;
use std::path::Path;

use truss_core::{BoxCentre, CloudPoint, GrayImage, LocatedDetection, RgbImage};

use crate::IoError;

/// Header of `points.csv`: the rectified left pixel, its disparity, the point in the rectified left camera
/// frame (metres) and its colour.
pub const POINTS_HEADER: &str = "u,v,disparity_px,x_m,y_m,z_m,r,g,b";

/// Header of `boxes.csv`: a box as given (rectified left pixels) and its 3D centre, metres (empty where it
/// has no valid disparity).
pub const BOXES_HEADER: &str = "x1,y1,x2,y2,x_m,y_m,z_m";

/// Header of `detections_3d.csv`: boxes in rectified pixels (the right box empty when unpaired), the fruit's
/// centre in the rectified left camera frame and its diameter, metres, and how it was located.
pub const LOCATED_HEADER: &str = "frame,class,score,x1,y1,x2,y2,right_x1,right_y1,right_x2,right_y2,\
                                  disparity_px,x_m,y_m,z_m,diameter_m,method";

/// Reads an image file as 8-bit gray: gray files as they are, colour ones as OpenCV's luma
/// ([`GrayImage::from_rgb`]).
///
/// # Errors
/// [`IoError::Image`] for a missing or undecodable file.
pub fn read_gray_image(path: &Path) -> Result<GrayImage, IoError> {
    let image_err = |e: &dyn std::fmt::Display| IoError::Image {
        path: path.to_owned(),
        message: e.to_string(),
    };
    let img = crate::run::decode(path, "the command line")?;
    if let image::DynamicImage::ImageLuma8(g) = img {
        let (w, h) = g.dimensions();
        return GrayImage::new(w, h, g.into_raw()).map_err(|e| image_err(&e));
    }
    let rgb = img.to_rgb8();
    let (w, h) = rgb.dimensions();
    let rgb = RgbImage::new(w, h, rgb.into_raw()).map_err(|e| image_err(&e))?;
    Ok(GrayImage::from_rgb(&rgb))
}

/// Writes `text` to `path`.
fn write(path: &Path, text: &str) -> Result<(), IoError> {
    crate::write_atomic(path, text.as_bytes())
}

/// Writes `points.csv` ([`POINTS_HEADER`]; metres with five decimals).
///
/// # Errors
/// [`IoError::Os`] when the file cannot be written.
pub fn write_points_csv(path: &Path, points: &[CloudPoint]) -> Result<(), IoError> {
    let mut csv = format!("{POINTS_HEADER}\n");
    for p in points {
        let ([x, y, z], [r, g, b]) = (p.position_m, p.rgb);
        let _ = writeln!(
            csv,
            "{},{},{},{x:.5},{y:.5},{z:.5},{r},{g},{b}",
            p.u, p.v, p.disparity_px
        );
    }
    write(path, &csv)
}

/// Writes `points.ply`: ASCII PLY, one coloured vertex per point (metres with five decimals).
///
/// # Errors
/// [`IoError::Os`] when the file cannot be written.
pub fn write_points_ply(path: &Path, points: &[CloudPoint]) -> Result<(), IoError> {
    let mut ply = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
        points.len()
    );
    for p in points {
        let ([x, y, z], [r, g, b]) = (p.position_m, p.rgb);
        let _ = writeln!(ply, "{x:.5} {y:.5} {z:.5} {r} {g} {b}");
    }
    write(path, &ply)
}

/// Writes `boxes.csv` ([`BOXES_HEADER`]).
///
/// # Errors
/// [`IoError::Os`] when the file cannot be written.
pub fn write_box_centres(path: &Path, boxes: &[BoxCentre]) -> Result<(), IoError> {
    let mut csv = format!("{BOXES_HEADER}\n");
    for b in boxes {
        let [x1, y1, x2, y2] = b.corners;
        let _ = write!(csv, "{x1},{y1},{x2},{y2},");
        let _ = match b.centre_m {
            Some([x, y, z]) => writeln!(csv, "{x:.5},{y:.5},{z:.5}"),
            None => writeln!(csv, ",,"),
        };
    }
    write(path, &csv)
}

/// Writes `detections_3d.csv` ([`LOCATED_HEADER`]): pixels with two decimals, the disparity with three,
/// metres with five.
///
/// # Errors
/// [`IoError::Os`] when the file cannot be written.
pub fn write_located(path: &Path, rows: &[LocatedDetection]) -> Result<(), IoError> {
    let mut csv = format!("{LOCATED_HEADER}\n");
    for row in rows {
        let (d, b) = (row.detection, row.detection.bbox);
        let _ = write!(
            csv,
            "{},{},{},{:.2},{:.2},{:.2},{:.2},",
            row.frame,
            d.class.name(),
            d.score,
            b.x1,
            b.y1,
            b.x2,
            b.y2
        );
        let Some(f) = row.fruit else {
            let _ = writeln!(csv, ",,,,,,,,,");
            continue;
        };
        match f.right {
            Some(r) => {
                let _ = write!(csv, "{:.2},{:.2},{:.2},{:.2},", r.x1, r.y1, r.x2, r.y2);
            }
            None => csv.push_str(",,,,"),
        }
        let [x, y, z] = f.centre_m;
        let _ = writeln!(
            csv,
            "{:.3},{x:.5},{y:.5},{z:.5},{:.5},{}",
            f.disparity_px, f.diameter_m, f.method
        );
    }
    write(path, &csv)
}

#[cfg(test)]
mod tests {
    use truss_core::{BBox, Class, Detection, FruitCentre};

    use super::*;

    fn temp(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("truss-io-stereo-{}-{name}", std::process::id()))
    }

    fn read(path: &Path) -> String {
        std::fs::read_to_string(path).unwrap_or_default()
    }

    #[test]
    fn point_clouds_as_csv_and_ply() -> Result<(), IoError> {
        let points = [CloudPoint {
            u: 3,
            v: 4,
            disparity_px: 23.5625,
            position_m: [0.1, -0.023_456_7, 1.5],
            rgb: [10, 20, 30],
        }];
        let (csv, ply) = (temp("points.csv"), temp("points.ply"));
        write_points_csv(&csv, &points)?;
        write_points_ply(&ply, &points)?;
        assert_eq!(
            read(&csv),
            "u,v,disparity_px,x_m,y_m,z_m,r,g,b\n3,4,23.5625,0.10000,-0.02346,1.50000,10,20,30\n"
        );
        let ply_text = read(&ply);
        assert!(
            ply_text.starts_with("ply\nformat ascii 1.0\nelement vertex 1\n"),
            "{ply_text}"
        );
        assert!(
            ply_text.ends_with("end_header\n0.10000 -0.02346 1.50000 10 20 30\n"),
            "{ply_text}"
        );
        let _ = (std::fs::remove_file(csv), std::fs::remove_file(ply));
        Ok(())
    }

    #[test]
    fn boxes_and_located_fruit() -> Result<(), IoError> {
        let boxes = [
            BoxCentre {
                corners: [250.0, 100.0, 300.5, 150.0],
                centre_m: Some([0.1, 0.2, 0.3]),
            },
            BoxCentre {
                corners: [1.0, 2.0, 3.0, 4.0],
                centre_m: None,
            },
        ];
        let p = temp("boxes.csv");
        write_box_centres(&p, &boxes)?;
        assert_eq!(
            read(&p),
            "x1,y1,x2,y2,x_m,y_m,z_m\n250,100,300.5,150,0.10000,0.20000,0.30000\n1,2,3,4,,,\n"
        );
        let det = Detection {
            class: Class::FruitMature,
            score: 0.9,
            bbox: BBox::new(240.0, 80.0, 300.0, 140.0),
        };
        let fruit = FruitCentre {
            right: Some(BBox::new(100.0, 80.0, 160.0, 140.0)),
            disparity_px: 140.25,
            centre_m: [0.01, 0.02, 0.3],
            diameter_m: 0.06,
            method: "rim_fit",
        };
        let rows = [
            LocatedDetection {
                frame: 7,
                detection: det,
                fruit: Some(fruit),
            },
            LocatedDetection {
                frame: 7,
                detection: det,
                fruit: Some(FruitCentre { right: None, ..fruit }),
            },
            LocatedDetection {
                frame: 7,
                detection: det,
                fruit: None,
            },
        ];
        write_located(&p, &rows)?;
        let text = read(&p);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], LOCATED_HEADER);
        assert_eq!(
            lines[1],
            "7,fruit_mature,0.9,240.00,80.00,300.00,140.00,100.00,80.00,160.00,140.00,140.250,0.01000,0.02000,0.30000,0.06000,rim_fit"
        );
        assert_eq!(
            lines[2],
            "7,fruit_mature,0.9,240.00,80.00,300.00,140.00,,,,,140.250,0.01000,0.02000,0.30000,0.06000,rim_fit"
        );
        assert_eq!(
            lines[3],
            "7,fruit_mature,0.9,240.00,80.00,300.00,140.00,,,,,,,,,,"
        );
        // Every row has the header's columns.
        for l in &lines {
            assert_eq!(l.split(',').count(), LOCATED_HEADER.split(',').count(), "{l}");
        }
        let _ = std::fs::remove_file(p);
        Ok(())
    }
}
