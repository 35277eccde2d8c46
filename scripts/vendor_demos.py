#!/usr/bin/env python3
"""Builds the demo programs of the vendor's SDHLibrary-CPP 0.0.2.10 from a checkout of its
public source and runs each of them, unchanged, against `liftcell sdh-emulator`.

    scripts/vendor_demos.py SDHLIB_SOURCE [--build DIR] [--only NAME ...]

SDHLIB_SOURCE is a checkout of the library (it is not part of this repository and nothing is
fetched here). The build copies it to DIR/src (default target/sdhlib), makes there the one
local fix a modern g++ needs, and builds the demos with cmake. Needs cmake, g++ and Debian's
libboost-dev, libboost-system-dev and libboost-thread-dev; root, because the demos run in a
network namespace of their own (see docs/sdh_protocol.md §5: `demo-dsa-simple` has its
controller's address compiled in, so that address is put on the namespace's loopback).

Every demo gets a freshly started emulator (`scenes/courgette_sim.ron`, real time). A demo
passes when it reaches its normal end: exit status 0 and no exception reported. The demos that
loop until interrupted (`demo-dsa -f -r 30`, `demo-dsa-simple`) pass when they have read
frames for a few seconds without an error. `demo-contact-grasping` waits for a person to
press the pads: the script presses them through the emulator's world port.
Exit status 0 when every demo passed.
"""
import argparse
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LIFTCELL = ROOT / "target" / "release" / "liftcell"
SCENE = ROOT / "scenes" / "courgette_sim.ron"
# The address demo-dsa-simple has compiled in.
DSA_SIMPLE_ADDRESS = "192.168.100.200"
HAND, TACTILE, WORLD = 23, 13000, 2324
NETNS_MARK = "LIFTCELL_VENDOR_DEMOS_NETNS"

# The one fix SDHLibrary-CPP 0.0.2.10 needs for a modern g++ (two-phase lookup): sdh/dbg.h
# uses an operator<< for std::vector before it is declared.
DBG_FIX = "template<typename T> std::ostream& operator<<(std::ostream&, std::vector<T> const&);"

COURGETTE = {
    "food": "courgette",
    "shape": {"Capsule": {"radius_m": 0.025, "length_m": 0.235}},
    "mass_kg": 0.318,
    "friction": 0.6,
    "compliance": {"stiffness_n_per_m": 4000.0, "damping_ratio": 1.0},
    "damage_pressure_kpa": 60.0,
}


def build(source: Path, build_dir: Path) -> Path:
    src = build_dir / "src"
    if not (src / "CMakeLists.txt").exists():
        if not (source / "sdh" / "sdh.cpp").exists():
            sys.exit(f"{source}: not a checkout of SDHLibrary-CPP (no sdh/sdh.cpp)")
        shutil.copytree(source, src, ignore=shutil.ignore_patterns(".git", "doc", "vcc"))
    dbg = src / "sdh" / "dbg.h"
    text = dbg.read_text(encoding="latin-1")
    if DBG_FIX not in text:
        text = text.replace("#include <iostream>", "#include <vector>\n#include <iostream>", 1)
        text = text.replace("NAMESPACE_SDH_START", "NAMESPACE_SDH_START\n" + DBG_FIX, 1)
        dbg.write_text(text, encoding="latin-1")
    out = build_dir / "build"
    out.mkdir(parents=True, exist_ok=True)
    # The library's CMakeLists asks for CMake 2.6, whose old if() rule does not read
    # `if(TRUE)`: without the newer policy demo-contact-grasping is silently left out.
    for step in (["cmake", str(src), "-DBUILD_DEMOS=ON", "-DCMAKE_BUILD_TYPE=Release", "-DCMAKE_POLICY_DEFAULT_CMP0012=NEW"], ["make", f"-j{os.cpu_count() or 2}"]):
        done = subprocess.run(step, cwd=out, capture_output=True, text=True)
        if done.returncode != 0:
            sys.exit(f"{' '.join(step[:1])} failed in {out}:\n{done.stdout[-3000:]}{done.stderr[-3000:]}")
    if not (out / "demo-contact-grasping").exists():
        sys.exit(f"{out}: demo-contact-grasping was not built (Boost's system and thread libraries missing?)")
    return out


class Emulator:
    def __init__(self, offset: int = 0):
        self.ports = (HAND + offset, TACTILE + offset, WORLD + offset)
        self.log = open(f"/tmp/liftcell-vendor-emulator-{offset}.log", "w")
        self.proc = subprocess.Popen(
            [str(LIFTCELL), "sdh-emulator", "--scene", str(SCENE), "--port-hand", str(self.ports[0]), "--port-tactile", str(self.ports[1]), "--port-world", str(self.ports[2])],
            stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.time() + 60
        while True:
            try:
                self.world = socket.create_connection(("127.0.0.1", self.ports[2]), timeout=5)
                break
            except OSError:
                if self.proc.poll() is not None or time.time() > deadline:
                    raise RuntimeError(f"the emulator did not start: see {self.log.name}")
                time.sleep(0.1)
        self.reader = self.world.makefile("r")

    def call(self, request):
        self.world.sendall((json.dumps(request) + "\n").encode())
        reply = json.loads(self.reader.readline())
        if isinstance(reply, dict) and reply.get("ok") is False:
            raise RuntimeError(f"world port refused {request}: {reply.get('error')}")
        return reply

    def stop(self):
        self.world.close()
        self.proc.terminate()
        self.proc.wait(timeout=10)
        self.log.close()


def forward(listen_address: str, port: int, to_port: int):
    """A TCP forwarder from listen_address:port to 127.0.0.1:to_port (inside the namespace)."""
    server = socket.create_server((listen_address, port))

    def pipe(a, b):
        try:
            while data := a.recv(65536):
                b.sendall(data)
        except OSError:
            pass
        finally:
            for s in (a, b):
                try:
                    s.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass

    def serve():
        while True:
            client, _ = server.accept()
            upstream = socket.create_connection(("127.0.0.1", to_port))
            threading.Thread(target=pipe, args=(client, upstream), daemon=True).start()
            threading.Thread(target=pipe, args=(upstream, client), daemon=True).start()

    threading.Thread(target=serve, daemon=True).start()


def run_demo(bin_dir: Path, name: str, args, seconds=None, timeout=180, cwd=None):
    """Runs a demo to its end (or for `seconds`, then interrupts it); returns (rc, output)."""
    proc = subprocess.Popen([str(bin_dir / name), *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, cwd=cwd, text=True, errors="replace")
    try:
        out, _ = proc.communicate(timeout=seconds if seconds else timeout)
        return proc.returncode, out
    except subprocess.TimeoutExpired:
        proc.send_signal(2)
        try:
            out, _ = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
        return ("interrupted" if seconds else "timeout"), out


EXCEPTION = re.compile(r"exception|Caught", re.IGNORECASE)


def finite(rc, out):
    if rc != 0:
        return False, f"exit {rc}: {last_lines(out)}"
    if EXCEPTION.search(out):
        return False, last_lines(out)
    return True, last_lines(out, 1)


def streaming(rc, out, least):
    if rc != "interrupted":
        return False, f"ended by itself ({rc}): {last_lines(out)}"
    counts = [(int(f), int(e)) for f, e in re.findall(r"nb_frames=(\d+) nb_errors=(\d+)", out)]
    if not counts:
        return False, f"no frame: {last_lines(out)}"
    frames, errors = counts[-1]
    if errors or EXCEPTION.search(out) or frames < least:
        return False, f"{frames} frames, {errors} errors: {last_lines(out)}"
    return True, f"{frames} frames, 0 errors"


def last_lines(out, n=3):
    lines = [l for l in out.strip().splitlines() if l.strip()]
    return " | ".join(lines[-n:])


def contact_grasping(bin_dir: Path):
    """The demo asks a person to press a pad, grasps with fingers 1 and 3 until each pad
    reads 5 N, and stops when the middle finger's pads are pressed. Here a courgette is put
    between the open fingers, pad 1 is pressed to start and pad 3 to stop."""
    emu = Emulator()
    try:
        proc = subprocess.Popen([str(bin_dir / "demo-contact-grasping"), f"--tcp=127.0.0.1:{HAND}", f"--dsa_tcp=127.0.0.1:{TACTILE}"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        out = []
        # Its prompts end without a newline: read whatever comes.
        threading.Thread(target=lambda: out.extend(c.decode(errors="replace") for c in iter(lambda: os.read(proc.stdout.fileno(), 4096), b"")), daemon=True).start()

        def wait_for(text, limit=60):
            deadline = time.time() + limit
            while text not in "".join(out):
                if proc.poll() is not None or time.time() > deadline:
                    raise RuntimeError(f"never printed {text!r}: {''.join(out)[-500:]}")
                time.sleep(0.05)

        wait_for("Press any tactile sensor")
        emu.call({"place": COURGETTE})
        emu.call({"press": {"pad": 1, "force_n": 10.0}})
        wait_for("contact detected")
        emu.call({"press": {"pad": 1, "force_n": 0.0}})
        time.sleep(6.0)
        status = emu.call("status")
        squeeze = (status["pad_force_n"][1], status["pad_force_n"][5])
        emu.call({"press": {"pad": 3, "force_n": 10.0}})
        rc = proc.wait(timeout=60)
        time.sleep(0.2)
        text = "".join(out)
        ok, detail = finite(rc, text)
        if ok and "Contact on middle finger detected" not in text:
            ok, detail = False, f"did not stop on the middle finger: {last_lines(text)}"
        if ok and min(squeeze) < 1.0:
            ok, detail = False, f"the fingertips did not squeeze the courgette: {squeeze}"
        return ok, f"{detail}; fingertip forces before the stop {squeeze[0]:.1f} N, {squeeze[1]:.1f} N" if ok else detail
    finally:
        emu.stop()


def cases(bin_dir: Path):
    hand = [f"--tcp=127.0.0.1:{HAND}"]
    dsa = [f"--dsa_tcp=127.0.0.1:{TACTILE}"]
    for name in ["demo-simple", "demo-simple2", "demo-simple3", "demo-simple-withtiming", "demo-GetAxisActualAngle", "demo-GetFingerXYZ", "demo-radians", "demo-velocity-acceleration", "demo-temperature", "demo-griphand"]:
        yield name, lambda name=name: finite(*run_demo(bin_dir, name, hand))
    yield "demo-dsa -S -C -M 0..5", lambda: finite(*run_demo(bin_dir, "demo-dsa", dsa + ["-S", "-C"] + [f"-M{i}" for i in range(6)]))
    yield "demo-dsa -f", lambda: finite(*run_demo(bin_dir, "demo-dsa", dsa + ["-f"]))
    yield "demo-dsa -f -r 30 (5 s)", lambda: streaming(*run_demo(bin_dir, "demo-dsa", dsa + ["-f", "-r", "30"], seconds=5), least=60)
    yield "demo-dsa-simple (5 s)", lambda: streaming(*run_demo(bin_dir, "demo-dsa-simple", [], seconds=5, cwd="/tmp"), least=10)
    yield "demo-contact-grasping", lambda: contact_grasping(bin_dir)


def inside(bin_dir: Path, only):
    subprocess.run(["ip", "link", "set", "lo", "up"], check=True)
    subprocess.run(["ip", "addr", "add", f"{DSA_SIMPLE_ADDRESS}/32", "dev", "lo"], check=True)
    forward(DSA_SIMPLE_ADDRESS, TACTILE, TACTILE)
    results = []
    for name, case in cases(bin_dir):
        if only and not any(o in name for o in only):
            continue
        start = time.time()
        if name == "demo-contact-grasping":
            try:
                ok, detail = case()
            except Exception as e:  # a demo that hangs or dies is a failure, not a crash
                ok, detail = False, str(e)
        else:
            emu = Emulator()
            try:
                ok, detail = case()
            except Exception as e:
                ok, detail = False, str(e)
            finally:
                emu.stop()
        results.append((name, ok, time.time() - start, detail))
        print(f"{'ok  ' if ok else 'FAIL'} {name:28} {time.time() - start:5.1f} s  {detail}", flush=True)
    failed = [r for r in results if not r[1]]
    print(f"\n{len(results) - len(failed)} of {len(results)} vendor demos reached their normal end")
    return 1 if failed else 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("source", type=Path, help="a checkout of SDHLibrary-CPP 0.0.2.10")
    ap.add_argument("--build", type=Path, default=ROOT / "target" / "sdhlib", help="where to copy and build it")
    ap.add_argument("--only", nargs="*", default=[], help="run only the demos whose names contain one of these")
    a = ap.parse_args()
    if os.environ.get(NETNS_MARK):
        sys.exit(inside(a.build / "build", a.only))
    if os.geteuid() != 0:
        sys.exit("run as root: the demos run in a network namespace of their own")
    bin_dir = build(a.source.resolve(), a.build.resolve())
    if not LIFTCELL.exists():
        subprocess.run(["cargo", "build", "--release", "-p", "liftcell"], cwd=ROOT, check=True)
    env = dict(os.environ, **{NETNS_MARK: "1"})
    args = [sys.executable, __file__, str(a.source), "--build", str(a.build.resolve())] + (["--only", *a.only] if a.only else [])
    sys.exit(subprocess.run(["unshare", "-n", *args], env=env).returncode)


if __name__ == "__main__":
    main()
