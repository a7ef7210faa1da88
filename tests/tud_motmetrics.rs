//! The CLEAR-MOT accumulator against py-motmetrics' own test values on the MOTChallenge
//! TUD-Campus and TUD-Stadtmitte sequences (licensed data in ../shared/data, read in place;
//! golden values from ../shared/data/README.md, py-motmetrics 1.4.0, 2D IoU, 1 − IoU ≤ 0.5).

mod common;

use cbmot::eval::mot::{evaluate_mot_files, MotCounts};

struct Golden {
    idf1: f64,
    idp: f64,
    idr: f64,
    recall: f64,
    precision: f64,
    gt_ids: usize,
    mt: usize,
    pt: usize,
    ml: usize,
    fp: usize,
    fn_: usize,
    ids: usize,
    fm: usize,
    mota: f64,
    motp: f64,
}

fn check(name: &str, c: &MotCounts, g: &Golden) {
    // Counts exactly; ratios to the six decimals the golden table gives.
    assert_eq!(
        (c.gt_ids, c.mt, c.pt, c.ml, c.fp, c.fn_, c.switches, c.frag),
        (g.gt_ids, g.mt, g.pt, g.ml, g.fp, g.fn_, g.ids, g.fm),
        "{name}: GT IDs, MT, PT, ML, FP, FN, IDs, FM"
    );
    for (m, ours, want) in [
        ("IDF1", c.idf1(), g.idf1),
        ("IDP", c.idp(), g.idp),
        ("IDR", c.idr(), g.idr),
        ("recall", c.recall(), g.recall),
        ("precision", c.precision(), g.precision),
        ("MOTA", c.mota(), g.mota),
        ("MOTP", c.motp(), g.motp),
    ] {
        assert!((ours - want).abs() <= 5e-7, "{name} {m}: {ours} vs {want}");
    }
}

#[test]
fn tud_sequences_reproduce_py_motmetrics() {
    let Some(data) = common::shared_data() else { return };
    let dir = data.join("motmetrics-tud");
    let run = |seq: &str| {
        let (g, t) = (dir.join(seq).join("gt.txt"), dir.join(seq).join("test.txt"));
        assert!(g.is_file(), "missing {}", g.display());
        evaluate_mot_files(&g, &t).unwrap()
    };
    let campus = run("TUD-Campus");
    let stadt = run("TUD-Stadtmitte");
    // Supporting counts of the same run: matched pairs, GT and tracker boxes.
    assert_eq!((campus.matches, campus.gt_boxes, campus.pred_boxes), (209, 359, 222));
    assert_eq!((stadt.matches, stadt.gt_boxes, stadt.pred_boxes), (704, 1156, 749));
    check(
        "TUD-Campus",
        &campus,
        &Golden {
            idf1: 0.557659,
            idp: 0.729730,
            idr: 0.451253,
            recall: 0.582173,
            precision: 0.941441,
            gt_ids: 8,
            mt: 1,
            pt: 6,
            ml: 1,
            fp: 13,
            fn_: 150,
            ids: 7,
            fm: 7,
            mota: 0.526462,
            motp: 0.277201,
        },
    );
    check(
        "TUD-Stadtmitte",
        &stadt,
        &Golden {
            idf1: 0.644619,
            idp: 0.819760,
            idr: 0.531142,
            recall: 0.608997,
            precision: 0.939920,
            gt_ids: 10,
            mt: 5,
            pt: 4,
            ml: 1,
            fp: 45,
            fn_: 452,
            ids: 7,
            fm: 6,
            mota: 0.564014,
            motp: 0.345904,
        },
    );
    let mut all = campus.clone();
    all.add(&stadt);
    check(
        "OVERALL",
        &all,
        &Golden {
            idf1: 0.624296,
            idp: 0.799176,
            idr: 0.512211,
            recall: 0.602640,
            precision: 0.940268,
            gt_ids: 18,
            mt: 6,
            pt: 10,
            ml: 2,
            fp: 58,
            fn_: 602,
            ids: 14,
            fm: 13,
            mota: 0.555116,
            motp: 0.330177,
        },
    );
}
