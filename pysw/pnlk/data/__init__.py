"""Data: cloud and mesh readers, resampling, unit-cube normalisation, synthetic shapes, ModelNet40
and the Stanford Bunny scans. numpy only (see docs/data.md for the formats and the datasets).

(This directory also carries the packaged model files, ``*.npz``.)
"""

from __future__ import annotations

from .bunny import bunny_dir, bunny_ground_truth, quaternion_to_matrix, read_bun_conf
from .gt import gt_path_for, read_ground_truth, write_ground_truth
from .modelnet import ModelNet40, ModelNetSample, class_half, shape_names
from .readers import CLOUD_FORMATS, MESH_FORMATS, Mesh, read_cloud, read_mesh
from .sampling import Normalization, normalize_unit_cube, resample, sample_surface
from .synthetic import SHAPES, SyntheticShapes, synthetic_shape

__all__ = [
    "CLOUD_FORMATS",
    "MESH_FORMATS",
    "Mesh",
    "ModelNet40",
    "ModelNetSample",
    "Normalization",
    "SHAPES",
    "SyntheticShapes",
    "bunny_dir",
    "bunny_ground_truth",
    "class_half",
    "gt_path_for",
    "normalize_unit_cube",
    "quaternion_to_matrix",
    "read_bun_conf",
    "read_ground_truth",
    "read_cloud",
    "read_mesh",
    "resample",
    "sample_surface",
    "shape_names",
    "synthetic_shape",
    "write_ground_truth",
]
