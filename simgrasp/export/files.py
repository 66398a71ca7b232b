"""Byte writers of GraspNet-1Billion's file formats: PNG images, MATLAB meta files, annotation XML, npz.

Every writer returns bytes (deterministic: same arrays, same bytes) for `simgrasp.io.atomic` to write.
Readers are the ones graspnet-baseline and graspnetAPI use: Pillow, `scipy.io.loadmat`, `np.load`, and
graspnetAPI's `xmlReader` (children of each `obj` read by position).
"""

from __future__ import annotations

import io
from xml.etree import ElementTree as ET

import numpy as np

from simgrasp.core.errors import InputError
from simgrasp.core.transforms import mat_to_quat

# scipy.io.savemat stamps the file header with the time; a fixed header keeps the bytes reproducible.
# The header is 116 bytes of text, then subsystem offset, version and endian marks (kept as written).
_MAT_HEADER = b"MATLAB 5.0 MAT-file, written by simgrasp export (graspnet1b)"


def png_bytes(image: np.ndarray) -> bytes:
    """PNG of an (H, W) uint8/uint16 or (H, W, 3) uint8 image (Pillow: 16-bit grey stays 16-bit)."""
    from PIL import Image

    a = np.ascontiguousarray(image)
    if a.dtype not in (np.uint8, np.uint16) or (a.ndim == 3 and (a.shape[2] != 3 or a.dtype != np.uint8)):
        raise InputError(f"png_bytes: image {a.dtype} {a.shape}; use (H, W) uint8/uint16 or (H, W, 3) uint8")
    buf = io.BytesIO()
    Image.fromarray(a).save(buf, format="PNG", compress_level=3)
    return buf.getvalue()


def depth_png(depth_m: np.ndarray, factor_depth: float) -> np.ndarray:
    """(H, W) uint16 depth in units of 1/factor_depth m (GraspNet: millimetres); 0 stays 'no return'."""
    d = np.asarray(depth_m, dtype=np.float64) * factor_depth
    if np.any(d > np.iinfo(np.uint16).max):
        raise InputError(f"depth up to {float(np.max(depth_m)):.2f} m does not fit 16-bit PNG at factor_depth "
                         f"{factor_depth:g}; lower --factor-depth")
    return np.where(np.asarray(depth_m) > 0, np.rint(d), 0).astype(np.uint16)


def label_png(segmentation: np.ndarray, graspnet_ids: np.ndarray) -> np.ndarray:
    """(H, W) label image: GraspNet object id + 1 per pixel, 0 for table and background (uint8 when ids fit)."""
    seg = np.asarray(segmentation)
    lut = np.concatenate([[0], np.asarray(graspnet_ids, dtype=np.int64) + 1])  # seg -1 -> 0
    if seg.size and (seg.max() >= len(graspnet_ids) or seg.min() < -1):
        raise InputError("label_png: segmentation names an object the scene does not have")
    out = lut[seg.astype(np.int64) + 1]
    return out.astype(np.uint8 if lut.max() <= np.iinfo(np.uint8).max else np.uint16)


def meta_mat_bytes(cls_indexes: np.ndarray, poses_camera: np.ndarray, K: np.ndarray, factor_depth: float) -> bytes:
    """meta/NNNN.mat with the dtypes and shapes of GraspNet-1Billion's own frames (graspnet-baseline's
    example meta.mat): `cls_indexes` (1, n) int64 (GraspNet id + 1, the label image's values), `poses`
    (3, 4, n) float32 T_camera_object, `intrinsic_matrix` (3, 3) float64, `factor_depth` (1, 1) float64.

    float32 poses matter: graspnet-baseline's `process_grasp_labels` multiplies them with float32 label
    points in torch, which refuses mixed dtypes. Full-precision poses are in annotations/NNNN.xml."""
    import scipy.io

    poses = np.ascontiguousarray(np.transpose(np.asarray(poses_camera, dtype=np.float64)[:, :3, :4], (1, 2, 0)))
    doc = {"cls_indexes": np.asarray(cls_indexes, dtype=np.int64).reshape(1, -1),
           "poses": poses.astype(np.float32),
           "intrinsic_matrix": np.asarray(K, dtype=np.float64), "factor_depth": np.array([[float(factor_depth)]])}
    buf = io.BytesIO()
    scipy.io.savemat(buf, doc, do_compression=False)
    data = bytearray(buf.getvalue())
    data[:116] = _MAT_HEADER.ljust(116, b" ")
    return bytes(data)


def annotation_xml_bytes(object_ids: list[int], names: list[str], poses_camera: np.ndarray) -> bytes:
    """annotations/NNNN.xml as graspnetAPI reads it: per object `obj_id`, `obj_name`, `obj_path`,
    `pos_in_world`, `ori_in_world` (quaternion wxyz), in this camera's frame, full float precision."""
    top = ET.Element("scene")
    for oid, name, T in zip(object_ids, names, np.asarray(poses_camera, dtype=np.float64)):
        obj = ET.SubElement(top, "obj")
        ET.SubElement(obj, "obj_id").text = str(int(oid))
        ET.SubElement(obj, "obj_name").text = name
        ET.SubElement(obj, "obj_path").text = f"models/{int(oid):03d}/nontextured.ply"
        ET.SubElement(obj, "pos_in_world").text = " ".join(repr(float(x)) for x in T[:3, 3])
        ET.SubElement(obj, "ori_in_world").text = " ".join(repr(float(x)) for x in mat_to_quat(T[:3, :3]))
    ET.indent(top)
    return ET.tostring(top, encoding="utf-8", xml_declaration=True) + b"\n"


def npy_bytes(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.asarray(array), allow_pickle=False)
    return buf.getvalue()
