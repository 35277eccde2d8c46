"""An independent ROS 2 peer (Eclipse Cyclone DDS) that plays a depth camera driver for the
cell and watches the cell's live topics.

The camera publishes `sensor_msgs/Image` depth frames and their `sensor_msgs/CameraInfo` of
a scene it controls: the empty support (a plane 500 mm away) or a known box lying on it
(140 × 70 mm, 50 mm tall). Like a person at the cell, it changes the scene when the cell says
on `/liftcell/camera_request` what it waits for: the empty support for `reference N`, the
box for `object N`. Frames carry the capture time as their stamp, taken 5 ms before the
peer last looked for a request, so a frame stamped after a request always shows the scene
that request asked for.
"""
import threading
import time

import numpy as np
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

import ros_msgs as m

WIDTH, HEIGHT = 640, 480
FX = FY = 385.0
CX, CY = 320.0, 240.0
# A small sensor for the 1 kHz test (Python serialises a 640 × 480 frame in ~60 ms): the box
# still covers 40 × 20 px.
SMALL = (64, 48, 128.6)
SUPPORT_MM = 500
TOP_MM = 450
BOX_MM = (140.0, 70.0)  # length along the image's x, width along y


def stamp(t):
    sec = int(t)
    return m.Time(sec=sec, nanosec=int((t - sec) * 1e9))


def scene(with_box, dtype="16UC1", geometry=(WIDTH, HEIGHT, FX)):
    """The depth image, mm (16UC1) or m (32FC1)."""
    w, h, f = geometry
    d = np.full((h, w), SUPPORT_MM, dtype=np.float64)
    if with_box:
        lx = BOX_MM[0] * f / TOP_MM
        ly = BOX_MM[1] * f / TOP_MM
        x0, x1 = int(round(w / 2 - lx / 2)), int(round(w / 2 + lx / 2))
        y0, y1 = int(round(h / 2 - ly / 2)), int(round(h / 2 + ly / 2))
        d[y0:y1, x0:x1] = TOP_MM
    if dtype == "32FC1":
        return (d / 1000.0).astype("<f4")
    return d.astype("<u2")


def camera_info(t, width=WIDTH, height=HEIGHT, f=None):
    fx = FX if f is None else f
    cx, cy = width / 2.0, height / 2.0
    return m.CameraInfo(
        header=m.Header(stamp=stamp(t), frame_id="camera_depth_optical_frame"),
        height=height,
        width=width,
        distortion_model="plumb_bob",
        d=[0.0] * 5,
        k=[fx, 0.0, cx, 0.0, fx, cy, 0.0, 0.0, 1.0],
        r=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p=[fx, 0.0, cx, 0.0, 0.0, fx, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    )


def image(t, arr, encoding):
    h, w = arr.shape
    return m.Image(
        header=m.Header(stamp=stamp(t), frame_id="camera_depth_optical_frame"),
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=0,
        step=w * arr.dtype.itemsize,
        data=arr.tobytes(),
    )


class Loop:
    """A background thread running `_run` until `stop`."""

    def _start_thread(self):
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def start(self):
        self.thread.start()
        return self

    def stop(self):
        self._stop.set()
        self.thread.join(timeout=10)


class Camera(Loop):
    """A camera driver on `domain`. `mode` picks what it publishes:

    good (16UC1), small (16UC1 of a 64 × 48 sensor), float (32FC1), rgb8 (a colour encoding), mismatch (CameraInfo of another
    size), zero (all-zero depth), nan (all-NaN 32FC1), noinfo (no CameraInfo), huge (a 100 MB
    image), laggy (frames delivered a second after their capture), and `stop_after`
    requests it falls silent.
    """

    def __init__(self, domain, mode="good", reliable=False, rate_hz=30.0, stop_after=None):
        self.dp = DomainParticipant(domain)
        rel = Policy.Reliability.Reliable(duration(seconds=1)) if reliable else Policy.Reliability.BestEffort
        qos = Qos(rel, Policy.History.KeepLast(1), Policy.Durability.Volatile)
        self.img_w = DataWriter(self.dp, Topic(self.dp, "rt/camera/depth/image_rect_raw", m.Image), qos=qos)
        self.info_w = DataWriter(self.dp, Topic(self.dp, "rt/camera/depth/camera_info", m.CameraInfo), qos=qos)
        req_qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10), Policy.Durability.Volatile)
        self.req_r = DataReader(self.dp, Topic(self.dp, "rt/liftcell/camera_request", m.String), qos=req_qos)
        self.mode, self.rate_hz, self.stop_after = mode, rate_hz, stop_after
        self.with_box = False
        self.requests = []
        self.published = 0
        self._late = []
        self._start_thread()

    def _frame(self, t):
        mode = self.mode
        if mode == "huge":
            # 100 MB declared and sent: 7072 × 7072 px of 16 bits.
            side = 7072
            return image(t, np.zeros((side, side), dtype="<u2"), "16UC1"), camera_info(t, side, side)
        if mode == "nan":
            return image(t, np.full((HEIGHT, WIDTH), np.nan, dtype="<f4"), "32FC1"), camera_info(t)
        if mode == "zero":
            return image(t, np.zeros((HEIGHT, WIDTH), dtype="<u2"), "16UC1"), camera_info(t)
        if mode == "small":
            w, h, f = SMALL
            return image(t, scene(self.with_box, geometry=SMALL), "16UC1"), camera_info(t, w, h, f)
        if mode in ("float",):
            return image(t, scene(self.with_box, "32FC1"), "32FC1"), camera_info(t)
        if mode == "rgb8":
            rgb = np.zeros((HEIGHT, WIDTH, 3), dtype=np.uint8)
            img = image(t, rgb.reshape(HEIGHT, WIDTH * 3), "rgb8")
            img.width, img.step = WIDTH, WIDTH * 3
            return img, camera_info(t)
        info = camera_info(t, WIDTH // 2, HEIGHT // 2) if mode == "mismatch" else camera_info(t)
        return image(t, scene(self.with_box), "16UC1"), (None if mode == "noinfo" else info)

    def _run(self):
        period = 1.0 / self.rate_hz
        next_t = time.monotonic()
        while not self._stop.is_set():
            for s in self.req_r.take(N=16):
                if isinstance(s, m.String):
                    self.requests.append(s.data)
                    self.with_box = s.data.startswith("object")
            looked = time.time()
            if self.stop_after is not None and len(self.requests) >= self.stop_after:
                time.sleep(0.01)
                continue
            img, info = self._frame(looked - 0.005)
            if self.mode == "laggy":
                # Delivered a second late: each frame goes out with the one captured 30 later.
                self._late.append((img, info))
                if len(self._late) < int(self.rate_hz):
                    img = None
                else:
                    img, info = self._late.pop(0)
            if img is not None:
                if info is not None:
                    self.info_w.write(info)
                self.img_w.write(img)
                self.published += 1
            next_t += period
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                next_t = time.monotonic()


class Watcher(Loop):
    """Subscribes to the cell's live topics and keeps what arrives."""

    TOPICS = {
        "joint_states": ("rt/joint_states", m.JointState),
        "arm_joint_states": ("rt/arm/joint_states", m.JointState),
        "episode": ("rt/liftcell/episode", m.String),
        "phase": ("rt/grasp/phase", m.String),
        "grasp_force": ("rt/grasp/grasp_force", m.Float64),
        "pad1": ("rt/tactile/m1_distal", m.UInt16MultiArray),
        "tf": ("rt/tf", m.TFMessage),
        "depth": ("rt/camera/depth/image_raw", m.Image),
    }

    def __init__(self, domain):
        self.dp = DomainParticipant(domain)
        qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1000), Policy.Durability.Volatile)
        self.readers = {k: DataReader(self.dp, Topic(self.dp, t, ty), qos=qos) for k, (t, ty) in self.TOPICS.items()}
        self.got = {k: [] for k in self.TOPICS}
        self._start_thread()

    def stop(self):
        super().stop()
        self._drain()

    def _drain(self):
        for k, r in self.readers.items():
            for s in r.take(N=1000):
                if hasattr(s, "header") or hasattr(s, "data") or hasattr(s, "transforms"):
                    self.got[k].append(s)

    def _run(self):
        while not self._stop.is_set():
            self._drain()
            time.sleep(0.005)
