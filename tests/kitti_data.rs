//! The KITTI readers on the licensed real data (../shared/data/kitti, read in place), against
//! the per-sequence counts in ../shared/data/README.md.

mod common;

use cbmot::data::kitti::{read_labels, KittiRoot};
use cbmot::data::results::ScoreTransform;
use cbmot::detections::Class;

#[test]
fn kitti_sequences_read_with_the_documented_counts() {
    let Some(data) = common::shared_data() else { return };
    let root = KittiRoot::new(data.join("kitti"), "pointrcnn");
    assert!(root.path().is_dir(), "missing {}", root.path().display());
    let val = root.sequences("val").unwrap();
    assert_eq!(val, ["0001", "0006", "0008", "0010", "0012", "0013", "0014", "0015", "0016", "0018", "0019"]);
    assert_eq!(root.sequences("train").unwrap().len(), 10);
    // seq, frames, Car GT, Van GT, Pedestrian GT, DontCare, det Car, det Pedestrian, det Cyclist
    for (seq, frames, car, van, ped, dc, dcar, dped, dcyc) in [
        ("0001", 447, 2681, 140, 112, 1241, 4418, 983, 189),
        ("0012", 78, 144, 0, 64, 105, 248, 81, 56),
        ("0013", 340, 55, 69, 929, 935, 1147, 2043, 921),
    ] {
        let f = root.frames(&[seq.to_string()], ScoreTransform::Sigmoid { temperature: 1.0 }).unwrap();
        assert_eq!(f.len(), frames, "{seq} frames");
        assert!(f[0].first && f[1..].iter().all(|x| !x.first));
        assert!((f[10].timestamp - 1.0).abs() < 1e-12, "10 Hz");
        let n = |c: Class| f.iter().flat_map(|x| &x.detections).filter(|d| d.class == c).count();
        assert_eq!((n(Class::Car), n(Class::Pedestrian), n(Class::Bicycle)), (dcar, dped, dcyc), "{seq} detections");
        // Logits through the sigmoid are probabilities.
        assert!(f.iter().flat_map(|x| &x.detections).all(|d| d.score > 0.0 && d.score < 1.0));
        let l = read_labels(&root.label_file(seq)).unwrap();
        let k = |t: &str| l.iter().filter(|x| x.kind == t).count();
        assert_eq!((k("Car"), k("Van"), k("Pedestrian"), k("DontCare")), (car, van, ped, dc), "{seq} labels");
        assert!(l.iter().filter(|x| x.kind == "DontCare").all(|x| x.track_id == -1));
    }
}

#[test]
fn kitti_tracking_writes_one_result_file_per_sequence() {
    let Some(data) = common::shared_data() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("res");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_cbmot"))
        .args(["track", "--preset", "count-based", "--score-transform", "sigmoid", "--kitti-split", "0001,0012"])
        .arg("--kitti")
        .arg(data.join("kitti"))
        .arg("--kitti-out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Count-based with min-hits 1 and active-th 1 writes exactly the detections (spec §7), so
    // every detection row comes back, in camera coordinates, with its 2D box and alpha.
    for (seq, n) in [("0001", 4418 + 983 + 189), ("0012", 248 + 81 + 56)] {
        let text = std::fs::read_to_string(out.join(format!("{seq}.txt"))).unwrap();
        let rows: Vec<Vec<&str>> = text.lines().map(|l| l.split(' ').collect()).collect();
        assert_eq!(rows.len(), n, "{seq}");
        assert!(rows.iter().all(|r| r.len() == 18));
        let dets = std::fs::read_to_string(data.join(format!("kitti/detections/pointrcnn_Car/{seq}.txt"))).unwrap();
        let d: Vec<f64> = dets.lines().next().unwrap().split(',').map(|x| x.parse().unwrap()).collect();
        // The first Car detection of frame 0: h w l x y z ry and the 2D box, to the written precision.
        let r = rows.iter().find(|r| r[0] == "0" && r[2] == "Car").unwrap();
        let v: Vec<f64> = r[6..17].iter().map(|x| x.parse().unwrap()).collect();
        for (k, want) in [
            (0, d[2]),
            (1, d[3]),
            (2, d[4]),
            (3, d[5]),
            (4, d[7]),
            (5, d[8]),
            (6, d[9]),
            (7, d[10]),
            (8, d[11]),
            (9, d[12]),
            (10, d[13]),
        ] {
            assert!((v[k] - want).abs() < 1e-4, "{seq} column {k}: {} vs {want}", v[k]);
        }
    }
}

#[test]
fn calibration_projects_label_boxes_onto_their_2d_boxes() {
    let Some(data) = common::shared_data() else { return };
    let root = KittiRoot::new(data.join("kitti"), "pointrcnn");
    for seq in ["0001", "0008"] {
        let calib = cbmot::data::kitti::read_calib(&root.calib_file(seq)).unwrap();
        // KITTI's 2D label boxes are the projections of the 3D boxes into image 2, clipped.
        let mut err: Vec<f64> = read_labels(&root.label_file(seq))
            .unwrap()
            .iter()
            .filter(|l| l.kind == "Car" && l.truncated == 0 && l.occluded == 0)
            .filter_map(|l| {
                let b = calib.box_2d(2, &l.cam, 1242.0, 375.0)?;
                Some((0..4).map(|k| (b[k] - l.bbox2d[k]).abs()).fold(0.0, f64::max))
            })
            .collect();
        assert!(err.len() > 50, "{seq}: {} boxes", err.len());
        err.sort_by(f64::total_cmp);
        let median = err[err.len() / 2];
        eprintln!("{seq}: {} boxes, median worst-side error {median:.2} px", err.len());
        assert!(median < 3.0, "{seq}: median corner error {median:.2} px");
    }
}
