"""The thesis's vision pipeline on depth images from any camera driver (pyrealsense2, a ROS
node): ``measure(reference, object, intrinsics)`` gives what ``liftcell vision`` prints."""

from __future__ import annotations

import json
from typing import Optional, Sequence, Union

import numpy as np

from . import _liftcell


def measure(reference: np.ndarray, object: np.ndarray, intrinsics: Union[Sequence[float], dict], params: Optional[dict] = None) -> list:
    """The objects on the support, largest first, each a dict of ``center_px``, ``angle_rad``,
    ``l_a_mm``, ``w_a_mm``, ``w_b_mm``, ``w_c_mm``, ``h_a_mm``, ``h_b_mm``, ``h_c_mm``,
    ``area_px`` and ``points`` (the axis ends and b, c). ``reference`` (the support alone) and
    ``object`` are 2-D depth images in mm (any integer dtype that fits ``uint16``; 0 = no
    reading); ``intrinsics`` is ``(fx, fy, cx, cy)`` in pixels or a dict of them; ``params``
    overrides the pipeline's parameters (``threshold_mm``, ``kernel_px``, …). Raises
    ``ValueError`` when nothing can be measured, with the reason."""
    r, o = (np.asarray(a) for a in (reference, object))
    if r.ndim != 2 or r.shape != o.shape:
        raise ValueError(f"expected two 2-D depth images of one size, got {r.shape} and {o.shape}")
    for name, a in (("reference", r), ("object", o)):
        if a.dtype.kind not in "ui" or (a.size and (a.min() < 0 or a.max() > 65535)):
            raise ValueError(f"{name}: expected depths in mm as unsigned 16-bit integers, got dtype {a.dtype}")
    if isinstance(intrinsics, dict):
        intrinsics = (intrinsics["fx"], intrinsics["fy"], intrinsics["cx"], intrinsics["cy"])
    k = tuple(float(v) for v in intrinsics)
    h, w = r.shape
    raw = lambda a: np.ascontiguousarray(a, dtype="<u2").tobytes()  # noqa: E731
    return json.loads(_liftcell.measure(raw(r), raw(o), w, h, k, json.dumps(params) if params else None))
