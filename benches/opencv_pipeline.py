"""The thesis's OpenCV pipeline on the same depth pair, for the README's speed comparison.

    cargo run --release -- render scenes/lettuce_sim.ron --out /tmp/frames
    pip install opencv-python-headless numpy
    python3 benches/opencv_pipeline.py /tmp/frames

Times, on one thread, the image-processing steps of docs/design.md §3 as OpenCV does them:
difference (invalid pixels give 0), threshold at 15 mm, opening 2x2 x 5, external contours
with the area filter, moments (centre) and PCA of the blob. The axis/width marching and the
deprojection (cheap, pure arithmetic) are left out, so OpenCV is favoured if anything.
"""
import sys
import time

import cv2
import numpy as np

cv2.setNumThreads(1)
folder = sys.argv[1] if len(sys.argv) > 1 else "/tmp/frames"
ref = cv2.imread(f"{folder}/reference.png", cv2.IMREAD_UNCHANGED).astype(np.int32)
obj = cv2.imread(f"{folder}/object.png", cv2.IMREAD_UNCHANGED).astype(np.int32)
kernel = np.ones((2, 2), np.uint8)


def pipeline():
    valid = (ref > 0) & (obj > 0)
    diff = np.where(valid, np.clip(ref - obj, 0, None), 0).astype(np.uint16)
    mask = (diff > 15).astype(np.uint8) * 255
    opened = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel, iterations=5)
    contours, _ = cv2.findContours(opened, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    out = []
    for c in contours:
        area = cv2.contourArea(c)
        if 500 <= area <= 1e5:
            blob = np.zeros_like(opened)
            cv2.drawContours(blob, [c], -1, 255, cv2.FILLED)
            m = cv2.moments(blob, binaryImage=True)
            ys, xs = np.nonzero(blob)
            mean, vecs = cv2.PCACompute(np.stack([xs, ys], 1).astype(np.float64), mean=None)
            out.append((m["m10"] / m["m00"], m["m01"] / m["m00"], vecs[0]))
    return out


for _ in range(20):
    pipeline()
n = 300
t = time.perf_counter()
for _ in range(n):
    result = pipeline()
dt = (time.perf_counter() - t) / n
print(f"OpenCV {cv2.__version__}, one thread: {dt * 1e3:.2f} ms per 640x480 pair ({len(result)} object)")
