//! The KITTI readers on the licensed real data (../shared/data/kitti, read in place), against
//! the per-sequence counts in ../shared/data/README.md.

mod common;

use cbmot::data::kitti::{read_labels, KittiRoot};
use cbmot::data::results::ScoreTransform;
use cbmot::detections::Class;

#[test]
fn kitti_sequences_read_with_the_documented_counts() {
    let Some(data) = common::shared_data() else { return };
    let root = KittiRoot { root: data.join("kitti"), detector: "pointrcnn".into() };
    assert!(root.root.is_dir(), "missing {}", root.root.display());
    let val = root.sequences("val").unwrap();
    assert_eq!(val, ["0001", "0006", "0008", "0010", "0012", "0013", "0014", "0015", "0016", "0018", "0019"]);
    assert_eq!(root.sequences("train").unwrap().len(), 10);
    // seq, frames, Car GT, Van GT, Pedestrian GT, DontCare, det Car, det Pedestrian, det Cyclist
    for (seq, frames, car, van, ped, dc, dcar, dped, dcyc) in [
        ("0001", 447, 2681, 140, 112, 1241, 4418, 983, 189),
        ("0012", 78, 144, 0, 64, 105, 248, 81, 56),
        ("0013", 340, 55, 69, 929, 935, 1147, 2043, 921),
    ] {
        let f = root.frames(&[seq.to_string()], ScoreTransform::Sigmoid).unwrap();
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
