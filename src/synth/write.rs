//! Writes a generated dataset as a nuScenes dataroot the official devkit loads.

use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use super::scene::{token, Det, SynthScene};
use super::{generate_scene, SynthConfig};
use crate::data::atomic::{stage, OutputSet};
use crate::data::results::{write_results, Meta};
use crate::data::Result;

/// A 1×1 greyscale PNG: the devkit insists that the map file exists, and never reads it.
const PLACEHOLDER_PNG: [u8; 67] = [
    137, 80, 78, 71, 13, 10, 26, 10, 0, 0, 0, 13, 73, 72, 68, 82, 0, 0, 0, 1, 0, 0, 0, 1, 8, 0, 0, 0, 0, 58, 126, 155,
    85, 0, 0, 0, 10, 73, 68, 65, 84, 120, 156, 99, 96, 0, 0, 0, 2, 0, 1, 72, 175, 164, 113, 0, 0, 0, 0, 73, 69, 78, 68,
    174, 66, 96, 130,
];

const CATEGORIES: [&str; 11] = [
    "vehicle.car",
    "vehicle.truck",
    "vehicle.bus.rigid",
    "vehicle.trailer",
    "vehicle.bicycle",
    "vehicle.motorcycle",
    "human.pedestrian.adult",
    "human.pedestrian.child",
    "movable_object.barrier",
    "movable_object.trafficcone",
    "static_object.bicycle_rack",
];

/// What was generated.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub scenes: usize,
    pub frames: usize,
    pub annotations: usize,
    pub detections: usize,
    pub camera_boxes: usize,
}

#[derive(Serialize)]
struct Info<'a> {
    version: &'a str,
    split: &'a str,
    /// The same split under the key the golden datasets use.
    eval_set: &'a str,
    scenes: Vec<&'a str>,
    generator: &'a SynthConfig,
}

struct Globals {
    log: String,
    map: String,
    sensor: String,
    calib: String,
    categories: Vec<String>,
    /// With sensors: each camera's sensor and calibrated_sensor tokens.
    cameras: Vec<(String, String)>,
    sensors: Option<super::sensors::SensorSpec>,
}

/// A token derived from another and a name (a camera's sample_data of a sample): no random
/// stream is drawn, so the rest of a dataset does not change with its sensors.
fn derived(token: &str, name: &str) -> String {
    blake3::hash(format!("{token}/{name}").as_bytes()).to_hex()[..32].to_string()
}

fn tables<W: std::io::Write + ?Sized>(w: &mut W, items: impl Iterator<Item = impl Serialize>) -> std::io::Result<()> {
    w.write_all(b"[")?;
    for (i, it) in items.enumerate() {
        if i > 0 {
            w.write_all(b",\n")?;
        }
        serde_json::to_writer(&mut *w, &it)?;
    }
    w.write_all(b"]\n")
}

fn write_table<T: Serialize>(out: &Out, dir: &Path, name: &str, items: impl Iterator<Item = T>) -> Result<()> {
    out.write(&dir.join(format!("{name}.json")), |w| tables(w, items))
}

/// The dataroot's files, written in parallel and landing together, or none of them (issue 28,
/// class 4: a synth that failed half-way left half a dataroot).
#[derive(Default)]
struct Out(std::sync::Mutex<OutputSet>);

impl Out {
    fn set(&self) -> std::sync::MutexGuard<'_, OutputSet> {
        self.0.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn write(&self, path: &Path, f: impl FnOnce(&mut dyn std::io::Write) -> std::io::Result<()>) -> Result<()> {
        let file = stage(path, f)?;
        self.set().add(file)
    }

    fn dir(&self, dir: &Path) -> Result<()> {
        self.set().create_dir(dir)
    }
}

#[derive(Serialize)]
struct DetOut<'a> {
    sample_token: &'a str,
    translation: [f64; 3],
    size: [f64; 3],
    rotation: [f64; 4],
    velocity: [f64; 2],
    detection_name: &'a str,
    detection_score: f64,
    attribute_name: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    tracking_name: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    tracking_score: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    tracking_id: Option<u64>,
}

fn det_out<'a>(tok: &'a str, d: &'a Det, cam_id: Option<u64>) -> DetOut<'a> {
    DetOut {
        sample_token: tok,
        translation: d.translation,
        size: d.size,
        rotation: d.rotation,
        velocity: d.velocity,
        detection_name: d.class.name(),
        detection_score: d.score,
        attribute_name: d.attribute,
        tracking_name: cam_id.map(|_| d.class.name()),
        tracking_score: cam_id.map(|_| d.score),
        tracking_id: cam_id,
    }
}

/// Refuses, before anything lands, sensor files under `dir` that this synth does not write
/// (issue 28: a synth over an earlier one of another seed left its 120 LIDAR files beside the
/// new tables, and with `--sensors none` the tables named files of the old scenes). A synth
/// replaces its own files and deletes none: the user removes them.
fn no_stale_sensor_files(set: &crate::data::atomic::OutputSet, dir: &Path) -> Result<()> {
    fn walk(p: &Path, set: &crate::data::atomic::OutputSet, stale: &mut Vec<std::path::PathBuf>, n: &mut usize) {
        let Ok(entries) = std::fs::read_dir(p) else { return };
        for e in entries.flatten() {
            let path = e.path();
            match e.file_type() {
                Ok(t) if t.is_dir() => walk(&path, set, stale, n),
                // Temporary files: the set's own, staged beside their targets, or another run's.
                _ if e.file_name().to_string_lossy().starts_with('.') => {}
                Ok(_) if !set.holds(&path) => {
                    *n += 1;
                    if stale.len() < 3 {
                        stale.push(path);
                    }
                }
                _ => {}
            }
        }
    }
    let (mut stale, mut n) = (Vec::new(), 0usize);
    for sub in ["samples", "sweeps"] {
        walk(&dir.join(sub), set, &mut stale, &mut n);
    }
    if n == 0 {
        return Ok(());
    }
    let shown: Vec<String> = stale.iter().map(|p| p.display().to_string()).collect();
    let more = if n > stale.len() { format!(" and {} more", n - stale.len()) } else { String::new() };
    Err(crate::data::Error::file(
        dir,
        format!(
            "holds {n} sensor files this synth does not write ({}{more}), from an earlier dataset: remove samples/ and sweeps/, or write elsewhere",
            shown.join(", ")
        ),
    ))
}

/// Generates and writes a dataset into `dir`.
pub fn write_dataroot(dir: &Path, cfg: &SynthConfig) -> Result<Summary> {
    let scenes: Vec<SynthScene> = (0..cfg.scenes).into_par_iter().map(|k| generate_scene(cfg, k)).collect();
    let g = Globals::new(cfg.seed, cfg.sensors.spec());
    let tdir = dir.join(&cfg.version);
    let out = &Out::default();
    out.dir(&tdir)?;
    let mdir = dir.join("maps");
    out.dir(&mdir)?;
    out.write(&mdir.join("synthetic.png"), |w| w.write_all(&PLACEHOLDER_PNG))?;
    write_static_tables(out, &tdir, &g)?;
    write_scene_tables(out, &tdir, &scenes, &g)?;
    let names: Vec<&str> = scenes.iter().map(|s| s.name.as_str()).collect();
    out.write(&tdir.join("splits.json"), |w| {
        serde_json::to_writer(&mut *w, &serde_json::json!({ cfg.split.clone(): names }))?;
        w.write_all(b"\n")
    })?;
    write_large_files(out, dir, &tdir, &scenes)?;
    if let Some(spec) = &g.sensors {
        let n = cfg.sensor_scenes.unwrap_or(scenes.len()).min(scenes.len());
        write_sensor_files(out, dir, &scenes[..n], spec)?;
    }
    write_frames_and_info(out, dir, cfg, &scenes, names)?;
    no_stale_sensor_files(&out.set(), dir)?;
    std::mem::take(&mut *out.set()).commit()?;
    Ok(Summary {
        scenes: scenes.len(),
        frames: scenes.iter().map(|s| s.samples.len()).sum(),
        annotations: scenes.iter().flat_map(|s| &s.samples).map(|x| x.anns.len()).sum(),
        detections: scenes.iter().flat_map(|s| &s.samples).map(|x| x.dets.len()).sum(),
        camera_boxes: scenes.iter().flat_map(|s| &s.samples).map(|x| x.cams.len()).sum(),
    })
}

impl Globals {
    /// The tokens every scene shares, from their own seeded stream.
    fn new(seed: u64, sensors: Option<super::sensors::SensorSpec>) -> Globals {
        let mut grng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_CB30_7000_0001);
        let (log, map, sensor, calib) = (token(&mut grng), token(&mut grng), token(&mut grng), token(&mut grng));
        let cameras = match sensors {
            Some(_) => {
                super::sensors::CAMERAS.iter().map(|(ch, _)| (derived(&sensor, ch), derived(&calib, ch))).collect()
            }
            None => Vec::new(),
        };
        Globals {
            log,
            map,
            sensor,
            calib,
            categories: CATEGORIES.iter().map(|_| token(&mut grng)).collect(),
            cameras,
            sensors,
        }
    }

    fn category(&self, name: &str) -> &str {
        let k = CATEGORIES.iter().position(|c| *c == name).expect("generator uses known categories");
        &self.categories[k]
    }
}

/// The tables that do not depend on the scenes: categories, the sensor, the log and the map.
fn write_static_tables(out: &Out, tdir: &Path, g: &Globals) -> Result<()> {
    use serde_json::json;
    write_table(out, tdir, "attribute", std::iter::empty::<()>())?;
    write_table(out, tdir, "visibility", std::iter::empty::<()>())?;
    write_table(
        out,
        tdir,
        "category",
        CATEGORIES
            .iter()
            .enumerate()
            .map(|(i, c)| json!({"token": g.categories[i], "name": c, "description": "synthetic", "index": i})),
    )?;
    use super::sensors::{camera_mount, intrinsic, CAMERAS, LIDAR_MOUNT};
    let cams = || g.cameras.iter().zip(CAMERAS);
    write_table(
        out,
        tdir,
        "sensor",
        std::iter::once(json!({"token": g.sensor, "channel": "LIDAR_TOP", "modality": "lidar"}))
            .chain(cams().map(|((s, _), (ch, _))| json!({"token": s, "channel": ch, "modality": "camera"}))),
    )?;
    write_table(
        out,
        tdir,
        "calibrated_sensor",
        std::iter::once(
            json!({"token": g.calib, "sensor_token": g.sensor, "translation": LIDAR_MOUNT, "rotation": [1.0, 0.0, 0.0, 0.0], "camera_intrinsic": []}),
        )
        .chain(cams().map(|((s, c), (_, yaw))| {
            let (rotation, translation) = camera_mount(yaw);
            let k = intrinsic(g.sensors.as_ref().expect("cameras with sensors"));
            json!({"token": c, "sensor_token": s, "translation": translation, "rotation": rotation, "camera_intrinsic": k})
        })),
    )?;
    write_table(
        out,
        tdir,
        "log",
        std::iter::once(
            json!({"token": g.log, "logfile": "synthetic-log", "vehicle": "synth", "date_captured": "2018-08-01", "location": "synthetic"}),
        ),
    )?;
    write_table(
        out,
        tdir,
        "map",
        std::iter::once(
            json!({"token": g.map, "log_tokens": [g.log], "category": "semantic_prior", "filename": "maps/synthetic.png"}),
        ),
    )?;
    Ok(())
}

/// The per-scene tables: scenes, samples, sample data, ego poses and instances.
fn write_scene_tables(out: &Out, tdir: &Path, scenes: &[SynthScene], g: &Globals) -> Result<()> {
    use serde_json::json;
    write_table(
        out,
        tdir,
        "scene",
        scenes.iter().map(|s| {
            json!({"token": s.token, "log_token": g.log, "nbr_samples": s.samples.len(),
                "first_sample_token": s.samples[0].token, "last_sample_token": s.samples[s.samples.len() - 1].token,
                "name": s.name, "description": "synthetic scene"})
        }),
    )?;
    let prev_next = |s: &SynthScene, i: usize, f: &dyn Fn(usize) -> String| -> (String, String) {
        (if i > 0 { f(i - 1) } else { String::new() }, if i + 1 < s.samples.len() { f(i + 1) } else { String::new() })
    };
    write_table(
        out,
        tdir,
        "sample",
        scenes.iter().flat_map(|s| {
            s.samples.iter().enumerate().map(move |(i, x)| {
                let (p, n) = prev_next(s, i, &|k| s.samples[k].token.clone());
                json!({"token": x.token, "timestamp": x.timestamp, "prev": p, "next": n, "scene_token": s.token})
            })
        }),
    )?;
    let calib = g.calib.as_str();
    let size = g.sensors.map_or((0, 0), |s| s.image);
    // Each camera's key-frame image of sample i of a scene.
    let camera_rows = |s: &SynthScene, i: usize| -> Vec<serde_json::Value> {
        let x = &s.samples[i];
        let tok = |k: usize, ch: &str| derived(&s.samples[k].sd_token, ch);
        g.cameras
            .iter()
            .zip(super::sensors::CAMERAS)
            .map(|((_, c), (ch, _))| {
                let (p, n) = prev_next(s, i, &|k| tok(k, ch));
                json!({"token": tok(i, ch), "sample_token": x.token, "ego_pose_token": x.ego_token,
                    "calibrated_sensor_token": c, "timestamp": x.timestamp, "fileformat": "jpg", "is_key_frame": true,
                    "height": size.1, "width": size.0, "filename": format!("samples/{ch}/{}.jpg", tok(i, ch)), "prev": p, "next": n})
            })
            .collect()
    };
    write_table(
        out,
        tdir,
        "sample_data",
        scenes.iter().flat_map(|s| {
            s.samples.iter().enumerate().flat_map(move |(i, x)| {
                let (p, n) = prev_next(s, i, &|k| s.samples[k].sd_token.clone());
                std::iter::once(json!({"token": x.sd_token, "sample_token": x.token, "ego_pose_token": x.ego_token,
                    "calibrated_sensor_token": calib, "timestamp": x.timestamp, "fileformat": "pcd", "is_key_frame": true,
                    "height": 0, "width": 0, "filename": format!("samples/LIDAR_TOP/{}.pcd.bin", x.sd_token), "prev": p, "next": n}))
                .chain(camera_rows(s, i))
            })
        }),
    )?;
    write_table(
        out,
        tdir,
        "ego_pose",
        scenes.iter().flat_map(|s| {
            s.samples.iter().map(|x| {
                json!({"token": x.ego_token, "timestamp": x.timestamp, "translation": x.ego,
                    "rotation": crate::geometry::yaw_quat(x.ego_yaw)})
            })
        }),
    )?;
    write_table(
        out,
        tdir,
        "instance",
        scenes.iter().flat_map(|s| {
            s.instances.iter().map(|i| {
                json!({"token": i.token, "category_token": g.category(i.category), "nbr_annotations": i.n_anns,
                    "first_annotation_token": i.first_ann, "last_annotation_token": i.last_ann})
            })
        }),
    )?;
    Ok(())
}

#[derive(Serialize)]
struct AnnOut<'a> {
    token: &'a str,
    sample_token: &'a str,
    instance_token: &'a str,
    attribute_tokens: [(); 0],
    translation: [f64; 3],
    size: [f64; 3],
    rotation: [f64; 4],
    prev: &'a str,
    next: &'a str,
    num_lidar_pts: i64,
    num_radar_pts: i64,
}

/// The three large files (annotations, detections, camera tracklets), written concurrently.
fn write_large_files(out: &Out, dir: &Path, tdir: &Path, scenes: &[SynthScene]) -> Result<()> {
    // The three large files are independent: write them concurrently.
    let (r_ann, (r_det, r_cam)) = rayon::join(
        || -> Result<()> {
            write_table(
                out,
                tdir,
                "sample_annotation",
                scenes.iter().flat_map(|s| {
                    s.samples.iter().flat_map(move |x| {
                        x.anns.iter().map(move |a| AnnOut {
                            token: &a.token,
                            sample_token: &x.token,
                            instance_token: &s.instances[a.instance].token,
                            attribute_tokens: [],
                            translation: a.translation,
                            size: a.size,
                            rotation: a.rotation,
                            prev: &a.prev,
                            next: &a.next,
                            num_lidar_pts: a.num_lidar_pts,
                            num_radar_pts: a.num_radar_pts,
                        })
                    })
                }),
            )?;
            Ok(())
        },
        || {
            rayon::join(
                || {
                    out.write(&dir.join("detections.json"), |w| {
                        write_results(
                            w,
                            scenes.iter().flat_map(|s| {
                                s.samples
                                    .iter()
                                    .map(|x| (x.token.as_str(), x.dets.iter().map(|d| det_out(&x.token, d, None))))
                            }),
                            &Meta::lidar(false),
                        )
                    })
                },
                || {
                    let cam_meta = Meta {
                        use_camera: true,
                        use_lidar: false,
                        use_radar: false,
                        use_map: false,
                        use_external: false,
                    };
                    out.write(&dir.join("camera_tracks.json"), |w| {
                        write_results(
                            w,
                            scenes.iter().flat_map(|s| {
                                s.samples.iter().map(|x| {
                                    (x.token.as_str(), x.cams.iter().map(|c| det_out(&x.token, &c.det, Some(c.id))))
                                })
                            }),
                            &cam_meta,
                        )
                    })
                },
            )
        },
    );
    r_ann?;
    r_det?;
    r_cam?;
    Ok(())
}

/// Each sample's LIDAR sweep and camera images, the files the sample_data rows name, written
/// in parallel.
fn write_sensor_files(out: &Out, dir: &Path, scenes: &[SynthScene], spec: &super::sensors::SensorSpec) -> Result<()> {
    use super::sensors::{camera_image, lidar_sweep, CAMERAS};
    for ch in std::iter::once("LIDAR_TOP").chain(CAMERAS.iter().map(|c| c.0)) {
        out.dir(&dir.join("samples").join(ch))?;
    }
    let samples: Vec<&super::scene::Sample> = scenes.iter().flat_map(|s| &s.samples).collect();
    samples.par_iter().try_for_each(|x| -> Result<()> {
        let pts = lidar_sweep(x, spec);
        out.write(&dir.join(format!("samples/LIDAR_TOP/{}.pcd.bin", x.sd_token)), |w| w.write_all(&pts))?;
        for (ch, yaw) in CAMERAS {
            let px = camera_image(x, yaw, spec);
            let mut jpg = Vec::new();
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpg, 80)
                .encode(&px, spec.image.0, spec.image.1, image::ExtendedColorType::Rgb8)
                .map_err(|e| crate::data::Error::file(dir, format!("encoding a camera image: {e}")))?;
            let path = dir.join(format!("samples/{ch}/{}.jpg", derived(&x.sd_token, ch)));
            out.write(&path, |w| w.write_all(&jpg))?;
        }
        Ok(())
    })
}

/// The frames file and `synth_info.json`.
fn write_frames_and_info(
    out: &Out,
    dir: &Path,
    cfg: &SynthConfig,
    scenes: &[SynthScene],
    names: Vec<&str>,
) -> Result<()> {
    use serde_json::json;
    out.write(&dir.join("frames.json"), |w| {
        w.write_all(b"{\"frames\": [")?;
        let mut first_item = true;
        for s in scenes {
            for (i, x) in s.samples.iter().enumerate() {
                if !first_item {
                    w.write_all(b", ")?;
                }
                first_item = false;
                serde_json::to_writer(
                    &mut *w,
                    &json!({"token": x.token, "timestamp": (x.timestamp as f64) * 1e-6, "first": i == 0}),
                )?;
            }
        }
        w.write_all(b"]}\n")
    })?;
    out.write(&dir.join("synth_info.json"), |w| {
        serde_json::to_writer_pretty(
            &mut *w,
            &Info { version: &cfg.version, split: &cfg.split, eval_set: &cfg.split, scenes: names, generator: cfg },
        )?;
        w.write_all(b"\n")
    })?;

    Ok(())
}
