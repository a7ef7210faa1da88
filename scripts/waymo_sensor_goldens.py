#!/usr/bin/env python3
"""Regenerates tests/golden/waymo_sensors/: a one-frame Waymo segment built with the OFFICIAL
protos (waymo-open-dataset 1.6.7) and written with TensorFlow's TFRecord writer, and what the
official code makes of it:

- points.json: `frame_utils.convert_range_image_to_point_cloud(..., ri_index=0,
  keep_polar_features=True)` for every laser, concatenated in the official order (lasers by
  name), as [x, y, z, intensity] in the vehicle frame;
- projections.json: `py_camera_model_ops.world_to_image` (the official camera model) of a few
  world points into each camera, as [u, v, ok].

The frame has a TOP laser with evenly spaced beams (no beam_inclinations) and per-pixel poses
that differ from the frame's pose (as a moving car's do), a FRONT laser with listed beam
inclinations and a pitched, turned extrinsic, pixels without a return (range -1 and 0), and two
cameras (global shutter, no distortion: cbmot's pinhole models no distortion). Never run in CI:

    /tmp/wv/bin/python scripts/waymo_sensor_goldens.py tests/golden/waymo_sensors

(the throwaway venv of scripts/waymo_goldens.py). The official frame_utils parses with
`ParseFromString(bytearray(...))`, which the venv's compiled protobuf refuses: the pure-Python
protobuf implementation is selected below, which takes it.
"""
import json
import math
import os
import sys
import zlib

os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
os.environ["PROTOCOL_BUFFERS_PYTHON_IMPLEMENTATION"] = "python"
import numpy as np  # noqa: E402
import tensorflow as tf  # noqa: E402
from waymo_open_dataset import dataset_pb2  # noqa: E402
from waymo_open_dataset.utils import frame_utils  # noqa: E402
from waymo_open_dataset.wdl_limited.camera.ops import py_camera_model_ops  # noqa: E402


def rot(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def transform(r, t):
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = t
    return m.reshape(-1).tolist()


def matrix_float(a):
    m = dataset_pb2.MatrixFloat()
    m.data.extend(a.reshape(-1).astype(np.float32).tolist())
    m.shape.dims.extend(a.shape)
    return zlib.compress(m.SerializeToString())


def matrix_int32(a):
    m = dataset_pb2.MatrixInt32()
    m.data.extend(a.reshape(-1).astype(np.int32).tolist())
    m.shape.dims.extend(a.shape)
    return zlib.compress(m.SerializeToString())


def range_image(rng, h, w):
    r = rng.uniform(1.0, 75.0, size=(h, w))
    r[rng.random((h, w)) < 0.15] = -1.0
    r[rng.random((h, w)) < 0.05] = 0.0
    ch = np.zeros((h, w, 4))
    ch[..., 0] = r
    ch[..., 1] = rng.uniform(0.0, 1.5, size=(h, w))
    ch[..., 2] = rng.uniform(0.0, 0.3, size=(h, w))
    return ch


def build():
    rng = np.random.default_rng(20261224)
    frame = dataset_pb2.Frame()
    frame.context.name = "goldens_0000_000_0000_000"
    frame.timestamp_micros = 1_550_000_000_000_000
    pose_yaw, pose_t = 0.7, np.array([120.0, -40.0, 2.5])
    frame.pose.transform.extend(transform(rot(0.01, -0.02, pose_yaw), pose_t))

    # TOP: 8 evenly spaced beams, 64 columns, a small yaw and offset on the roof.
    top = frame.context.laser_calibrations.add()
    top.name = dataset_pb2.LaserName.TOP
    top.beam_inclination_min, top.beam_inclination_max = -0.31, 0.04
    top.extrinsic.transform.extend(transform(rot(0.0, 0.0, 0.0218), [1.43, 0.0, 2.184]))
    h, w = 8, 64
    laser = frame.lasers.add()
    laser.name = dataset_pb2.LaserName.TOP
    laser.ri_return1.range_image_compressed = matrix_float(range_image(rng, h, w))
    laser.ri_return1.camera_projection_compressed = matrix_int32(np.zeros((h, w, 6)))
    # Per-pixel poses: the car moved during the sweep (yaw and position change by column).
    pp = np.zeros((h, w, 6))
    for c in range(w):
        frac = c / (w - 1) - 0.5
        pp[:, c, 0] = 0.01 + 0.002 * frac
        pp[:, c, 1] = -0.02
        pp[:, c, 2] = pose_yaw + 0.01 * frac
        pp[:, c, 3:] = pose_t + np.array([0.8, 0.3, 0.0]) * frac
    laser.ri_return1.range_image_pose_compressed = matrix_float(pp)
    laser.ri_return2.range_image_compressed = matrix_float(range_image(rng, h, w))
    laser.ri_return2.camera_projection_compressed = matrix_int32(np.zeros((h, w, 6)))

    # FRONT: 4 listed beams (lowest first), 16 columns, pitched down and turned.
    front = frame.context.laser_calibrations.add()
    front.name = dataset_pb2.LaserName.FRONT
    front.beam_inclinations.extend([-1.2, -0.6, -0.2, 0.3])
    front.beam_inclination_min, front.beam_inclination_max = -1.2, 0.3
    front.extrinsic.transform.extend(transform(rot(0.05, 0.3, 0.1), [4.07, -0.02, 0.69]))
    h, w = 4, 16
    laser = frame.lasers.add()
    laser.name = dataset_pb2.LaserName.FRONT
    laser.ri_return1.range_image_compressed = matrix_float(range_image(rng, h, w))
    laser.ri_return1.camera_projection_compressed = matrix_int32(np.zeros((h, w, 6)))
    laser.ri_return2.range_image_compressed = matrix_float(range_image(rng, h, w))
    laser.ri_return2.camera_projection_compressed = matrix_int32(np.zeros((h, w, 6)))

    # Two cameras: FRONT ahead, SIDE_LEFT turned 90° left and tilted down.
    cams = [(dataset_pb2.CameraName.FRONT, rot(0.0, 0.05, 0.01), [1.5, -0.1, 2.1], 1920, 1280, 2055.0),
            (dataset_pb2.CameraName.SIDE_LEFT, rot(0.02, 0.1, 1.6), [1.1, 1.0, 2.0], 1920, 886, 2040.0)]
    for name, r, t, width, height, f in cams:
        c = frame.context.camera_calibrations.add()
        c.name = name
        c.intrinsic.extend([f, f * 1.001, width / 2 + 7.5, height / 2 - 4.25, 0, 0, 0, 0, 0])
        c.extrinsic.transform.extend(transform(r, t))
        c.width, c.height = width, height
        c.rolling_shutter_direction = dataset_pb2.CameraCalibration.GLOBAL_SHUTTER
        img = frame.images.add()
        img.name = name
        # A minimal JPEG header is enough: cbmot passes the bytes through.
        img.image = b"\xff\xd8\xff\xe0" + bytes(16) + b"\xff\xd9"
        img.pose.transform.extend(frame.pose.transform)
    return frame


def main(out):
    os.makedirs(out, exist_ok=True)
    frame = build()
    with tf.io.TFRecordWriter(os.path.join(out, "segment.tfrecord")) as wr:
        wr.write(frame.SerializeToString())
    # Read back from the file, as a user of the official code would.
    data = next(iter(tf.data.TFRecordDataset(os.path.join(out, "segment.tfrecord"))))
    frame = dataset_pb2.Frame()
    frame.ParseFromString(data.numpy())
    ri, cp, _, top_pose = frame_utils.parse_range_image_and_camera_projection(frame)
    pts, _ = frame_utils.convert_range_image_to_point_cloud(frame, ri, cp, top_pose, ri_index=0,
                                                            keep_polar_features=True)
    lasers = sorted(c.name for c in frame.context.laser_calibrations)
    points = np.concatenate(pts, axis=0)
    # keep_polar_features: range, intensity, elongation, x, y, z.
    rows = [[float(p[3]), float(p[4]), float(p[5]), float(p[1])] for p in points]
    with open(os.path.join(out, "points.json"), "w") as f:
        json.dump({"lasers": [dataset_pb2.LaserName.Name.Name(n) for n in lasers],
                   "per_laser": [int(len(p)) for p in pts], "points": rows}, f)
        f.write("\n")
    # World points ahead of and left of the car, projected by the official camera model.
    pose = np.array(frame.pose.transform).reshape(4, 4)
    vehicle = np.array([[20.0, 1.0, 1.0], [12.0, -3.0, 0.0], [30.0, 4.0, 3.0],
                        [3.0, 15.0, 0.5], [-2.0, 9.0, 1.5], [5.0, 20.0, -1.0]])
    world = (pose[:3, :3] @ vehicle.T).T + pose[:3, 3]
    out_cams = []
    for c, img in zip(frame.context.camera_calibrations, frame.images):
        meta = tf.constant([c.width, c.height, c.rolling_shutter_direction], dtype=tf.int32)
        image_meta = list(img.pose.transform) + [0.0] * 6 + [0.0, 0.0, 0.0, 0.0]
        uv = py_camera_model_ops.world_to_image(
            tf.reshape(tf.constant(list(c.extrinsic.transform), dtype=tf.float64), [4, 4]),
            tf.constant(list(c.intrinsic), dtype=tf.float64), meta,
            tf.constant(image_meta, dtype=tf.float64), tf.constant(world, dtype=tf.float64)).numpy()
        out_cams.append({"camera": dataset_pb2.CameraName.Name.Name(c.name),
                         "uv_ok": uv.tolist()})
    with open(os.path.join(out, "projections.json"), "w") as f:
        json.dump({"world_points": world.tolist(), "cameras": out_cams}, f)
        f.write("\n")
    print(f"{len(rows)} points ({[len(p) for p in pts]}), {len(out_cams)} cameras -> {out}")


if __name__ == "__main__":
    main(sys.argv[1])
