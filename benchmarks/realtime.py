"""The whole online system end to end against real time: decode to written tracks, every module on.

Usage::

    python benchmarks/realtime.py [--frames 300] [--clips 1080p,4k] [--scales auto,native] [--stream 30]
                                  [--network-only]

Renders a 1080p ``dronecrowd-like`` and a 4K ``upcount-like`` clip (seed 4242, a flight no
setting was chosen on), runs ``crowdtrack track`` on each video (CMC, the altitude-aware gate from
its telemetry, the crop classifier, the correlation filters, the default lag), and prints the
frames per second end to end and the milliseconds per frame of each stage from its
``summary.json``, the latency from a frame's decoding to its tracks shown (p50, p95), the
localiser's input scale (``--scales auto,native`` runs both, with the tracks' HOTA against the
clip's ground truth, so what shrinking costs is seen beside what it saves), with the machine's
load and steal time over the run. ``--stream 30`` also sends the 1080p clip as a live MPEG-TS stream
over UDP to localhost at 30 fps and follows it (frames skipped, memory over the run). The targets
are 25 fps at 1080p and 8 fps at 4K on two cores.

``--network-only`` also times the localiser's network alone on a 1920 x 1088 input, in the forms
this CPU offers: the shipped fp32 inference model, int8 (PyTorch's x86 backend, FX graph mode,
calibrated on the clip's frames) and bf16 (weights and input), so the floor the arithmetic sets
is visible beside the end-to-end numbers; with ONNX Runtime, OpenVINO (and NNCF) installed, also
those runtimes on the same network exported to ONNX, and OpenCV's DNN module.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the tests' UDP helpers
from long_run import rss_mb  # noqa: E402

from crowdtrack.sim.clip import simulate_clip  # noqa: E402
from crowdtrack.sim.config import load_preset  # noqa: E402
from tests.helpers.udp import udp_port_taken  # noqa: E402

CLIPS = {"1080p": "dronecrowd-like", "4k": "upcount-like"}


def cpu_times() -> tuple[int, int]:
    """(total, steal) jiffies of all CPUs so far."""
    fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    return sum(fields), fields[7] if len(fields) > 7 else 0


def track(clip: Path, name: str, out: Path, scale: str = "auto", weights: str | None = None) -> dict:
    """Run ``crowdtrack track`` on the clip's video; return its summary, with the tracks' HOTA added."""
    from crowdtrack.io.mot import read_mot
    from crowdtrack.metrics.evaluate import evaluate_sequence

    command = [sys.executable, "-c", "from crowdtrack.cli.app import app; app()", "track", str(clip / f"{name}.mp4"),
               "--telemetry", str(clip / "telemetry.csv"), "--out", str(out), "--no-report", "--scale", scale,
               *(["--weights", weights] if weights else [])]
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    summary = json.loads((out / "summary.json").read_text())
    gt = read_mot(clip / "gt" / "gt.txt")
    result = evaluate_sequence(name, gt, read_mot(out / "tracks.txt"), summary["frames"])
    summary["hota"] = result.hota.hota0  # the paper's HOTA, as crowdtrack eval reports it
    return summary


def send_stream(frames: list[np.ndarray], port: int, fps: float, sent: list[int], failed: list[BaseException]) -> None:
    """Send ``frames`` as MPEG-TS (H.264) over UDP to localhost at ``fps``, once the port is listened on;
    ``sent[0]`` counts the frames sent, ``failed`` gets the error that stopped it."""
    import av

    try:
        deadline = time.monotonic() + 60
        while not udp_port_taken(port) and time.monotonic() < deadline:
            time.sleep(0.05)
        h, w = frames[0].shape[:2]
        with av.open(f"udp://127.0.0.1:{port}?pkt_size=1316", mode="w", format="mpegts") as link:
            video = link.add_stream("libx264", rate=round(fps), options={"tune": "zerolatency", "preset": "ultrafast",
                                                                          "g": str(round(fps))})
            video.width, video.height, video.pix_fmt = w, h, "yuv420p"
            start = time.monotonic()
            for k, rgb in enumerate(frames):
                time.sleep(max(0.0, start + k / fps - time.monotonic()))
                frame = av.VideoFrame.from_ndarray(rgb, format="rgb24")
                frame.pts = k
                for packet in video.encode(frame):
                    link.mux(packet)
                sent[0] = k + 1
            for packet in video.encode(None):
                link.mux(packet)
    except BaseException as err:  # noqa: BLE001 (reported by the caller)
        failed.append(err)


def stream(clip: Path, name: str, out: Path, fps: float, seconds: float, port: int = 47213) -> dict:
    """Send the clip's video, for ``seconds``, as a live MPEG-TS stream over UDP to localhost at ``fps`` (PyAV,
    H.264; the sender shares the machine's cores with the tracker) and
    follow it with ``crowdtrack track udp://...``; return its summary with the tracker's memory
    (resident MB, sampled twice a second) and the frames sent."""
    import threading

    import av

    with av.open(str(clip / f"{name}.mp4")) as container:
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
    loop = frames + frames[::-1]  # there and back, so the people walk on without a jump
    frames = [loop[k % len(loop)] for k in range(round(seconds * fps))]
    altitude = float(np.max(np.genfromtxt(clip / "telemetry.csv", delimiter=",", names=True)["alt_m"]))
    # the clip's telemetry is timed for its own 25 fps: the stream's frames get the clip's altitude instead
    command = [sys.executable, "-c", "from crowdtrack.cli.app import app; app()", "track",
               f"udp://127.0.0.1:{port}", "--altitude", f"{altitude:g}", "--out", str(out)]
    tracker = subprocess.Popen(command, stdout=subprocess.DEVNULL)
    memory: list[float] = []
    sent = [0]
    failed: list[BaseException] = []

    sender = threading.Thread(target=send_stream, args=(frames, port, fps, sent, failed), daemon=True)
    sender.start()
    while tracker.poll() is None:
        rss = rss_mb(tracker.pid)
        if not math.isnan(rss):
            memory.append(rss)
        time.sleep(0.5)
    sender.join(timeout=5)
    if failed:
        raise SystemExit(f"the stream sender failed: {failed[0]!r}")
    if tracker.returncode != 0:
        raise SystemExit(f"crowdtrack track on the stream exited {tracker.returncode}")
    summary = json.loads((out / "summary.json").read_text())
    summary["memory_mb"], summary["frames_sent"] = memory, sent[0]
    return summary


def report(key: str, summary: dict, load: tuple[float, float], steal: float) -> None:
    """One run's line: fps end to end, per-stage working ms, latency, scale, HOTA, load and steal."""
    stages = ", ".join(f"{k} {v:.1f}" for k, v in summary["ms_per_frame"].items())
    pipe = summary["pipeline"]
    shown = pipe["latency_ms"]["shown"]
    print(f"{key} ({summary['frame_size'][0]} x {summary['frame_size'][1]}, {summary['frames_processed']} frames, "
          f"localiser input x {pipe['input_scale']:g}, {pipe['localise_workers']} localiser workers x "
          f"{pipe['threads_per_worker']} threads): {summary['fps']:.2f} fps end to end; working ms per frame: "
          f"{stages}; latency decode -> shown p50 {shown['p50']:.0f} ms, p95 {shown['p95']:.0f} ms; queues "
          f"{pipe['queue_depth']['localise']:.2f} / {pipe['queue_depth']['track']:.2f}; HOTA {summary['hota']:.3f}; "
          f"load average {load[0]:.1f} -> {load[1]:.1f}, steal {steal:.1f} %")


def network_only(frames: list[np.ndarray]) -> dict[str, float]:
    """Median ms of the localiser's network on one 1920 x 1088 frame: fp32 (shipped inference form),
    int8 (x86 backend) and bf16."""
    from torch.ao.quantization import get_default_qconfig_mapping
    from torch.ao.quantization.quantize_fx import convert_fx, prepare_fx

    from crowdtrack.io.weights import SHIPPED_LOCALISER, load_localiser
    from crowdtrack.localise.dot_lite import DotLite

    def best_of(fn: object, n: int = 5) -> float:
        fn()  # type: ignore[operator]
        runs = []
        for _ in range(n):
            t0 = time.perf_counter()
            fn()  # type: ignore[operator]
            runs.append(time.perf_counter() - t0)
        return 1e3 * float(np.median(runs))

    class EvalPath(torch.nn.Module):
        """DOT-lite's inference path without the training branches (traceable for quantisation)."""

        def __init__(self, net: DotLite) -> None:
            super().__init__()
            self.net = net

        def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            n = self.net
            x = n.stem(n.space_to_depth(x))
            skips = [x]
            for block in n.down:
                x = block(x)
                skips.append(x)
            for block, skip in zip(n.up, skips[-2::-1], strict=True):
                x = block(torch.cat([F.interpolate(x, scale_factor=2.0, mode="nearest"), skip], dim=1))
            return n.heads[0](x), x

    state = torch.load(SHIPPED_LOCALISER, map_location="cpu", weights_only=True)
    net = DotLite()
    net.load_state_dict(state["model"], strict=False)
    plain = EvalPath(net.eval()).eval()
    frames = [np.pad(f[:1088, :1920], ((0, max(0, 1088 - f.shape[0])), (0, max(0, 1920 - f.shape[1])), (0, 0)))
              for f in frames]  # sides a multiple of 32, as the localiser pads them
    bgr = np.ascontiguousarray(frames[0][..., ::-1])
    x = torch.from_numpy(bgr[..., ::-1].copy()).permute(2, 0, 1)[None].float() / 255.0
    shipped = load_localiser().model
    raw = torch.from_numpy(bgr).permute(2, 0, 1)[None]
    out = {}
    with torch.inference_mode():
        out["fp32 (shipped inference model)"] = best_of(lambda: shipped(raw))
    torch.backends.quantized.engine = "x86"
    prepared = prepare_fx(copy.deepcopy(plain), get_default_qconfig_mapping("x86"), (x,))
    with torch.inference_mode():
        for rgb in frames[:4]:
            prepared(torch.from_numpy(rgb.copy()).permute(2, 0, 1)[None].float() / 255.0)
    quantised = convert_fx(prepared)
    with torch.inference_mode():
        out["int8 (x86 backend)"] = best_of(lambda: quantised(x))
        half = copy.deepcopy(plain).to(torch.bfloat16)
        xb = x.to(torch.bfloat16)
        out["bf16"] = best_of(lambda: half(xb), 1)
    out.update(other_runtimes(plain, x, frames, best_of))
    return out


def other_runtimes(plain: torch.nn.Module, x: torch.Tensor, frames: list[np.ndarray],
                   best_of: object) -> dict[str, float]:
    """The same network exported to ONNX and run by the runtimes that are installed (ONNX Runtime,
    OpenVINO, with NNCF also OpenVINO int8, and OpenCV's DNN module): none of them is a dependency
    of crowdtrack; what is missing is left out."""
    import importlib.util

    out: dict[str, float] = {}
    xn = x.numpy()
    with tempfile.TemporaryDirectory() as tmp:
        onnx = Path(tmp) / "dot-lite.onnx"
        torch.onnx.export(plain, (x,), str(onnx), input_names=["x"], output_names=["logit", "feats"],
                          opset_version=17, dynamo=False)
        threads = torch.get_num_threads()
        if importlib.util.find_spec("onnxruntime"):
            import onnxruntime as ort

            options = ort.SessionOptions()
            options.intra_op_num_threads, options.inter_op_num_threads = threads, 1
            session = ort.InferenceSession(str(onnx), options, providers=["CPUExecutionProvider"])
            out["fp32, ONNX Runtime"] = best_of(lambda: session.run(None, {"x": xn}))  # type: ignore[operator]
        if importlib.util.find_spec("openvino"):
            import openvino as ov

            core = ov.Core()
            model = core.read_model(str(onnx))
            forms = {"fp32, OpenVINO": model}
            if importlib.util.find_spec("nncf"):
                import nncf

                calibration = [(f[..., ::-1].transpose(2, 0, 1)[None] / np.float32(255.0)).astype(np.float32)
                               for f in frames]
                forms["int8, OpenVINO + NNCF (accuracy not checked)"] = nncf.quantize(
                    model, nncf.Dataset(calibration), subset_size=len(calibration))
            for name, form in forms.items():
                request = core.compile_model(form, "CPU", {"INFERENCE_NUM_THREADS": threads,
                                                           "PERFORMANCE_HINT": "LATENCY"}).create_infer_request()
                out[name] = best_of(lambda r=request: r.infer({0: xn}))  # type: ignore[operator]
        import cv2

        net = cv2.dnn.readNetFromONNX(str(onnx))

        def opencv() -> None:
            net.setInput(xn)
            net.forward(["logit", "feats"])

        out["fp32, OpenCV DNN"] = best_of(opencv, 3)  # type: ignore[operator]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--clips", default="1080p,4k")
    parser.add_argument("--network-only", action="store_true")
    parser.add_argument("--scales", default="auto", help="--scale of each run, comma-separated (auto,native)")
    parser.add_argument("--stream", type=float, default=0.0, metavar="FPS",
                        help="also follow the 1080p clip sent as a live UDP stream at this rate")
    parser.add_argument("--stream-seconds", type=float, default=30.0)
    parser.add_argument("--weights", help="crowdtrack track --weights (default: the shipped localiser)")
    args = parser.parse_args()
    print(f"torch {torch.__version__}, {os.cpu_count()} CPUs, "
          f"CPU capability {torch.backends.cpu.get_cpu_capability()}")
    with tempfile.TemporaryDirectory() as tmp:
        for key in args.clips.split(","):
            config, base = load_preset(CLIPS[key])
            config = replace(config, frames=args.frames)
            if key == "4k":  # UP-COUNT-TRACK's footage is 4K; the preset renders 1080p
                config = replace(config, camera=replace(config.camera, width=3840, height=2160))
            clip = simulate_clip(config, 4242, Path(tmp) / key, base)
            if args.stream and key == "1080p":
                summary = stream(clip, config.name, Path(tmp) / "stream-run", args.stream, args.stream_seconds)
                mem = summary["memory_mb"]
                half = mem[len(mem) // 2:] or mem
                shown = summary["pipeline"]["latency_ms"]["shown"]
                print(f"1080p stream at {args.stream:g} fps over UDP: {summary['frames_sent']} frames sent, "
                      f"{summary['frames_processed']} tracked, {summary['dropped_frames']} skipped (stride "
                      f"{summary['skip_stride']} at the end), {summary['fps']:.2f} fps over the run, "
                      f"{summary['pipeline']['fps_while_tracking']:.2f} while tracking; reading behind the camera "
                      f"by up to {summary['source_behind_s']['max']:.1f} s; latency p50 "
                      f"{shown['p50']:.0f} ms, p95 {shown['p95']:.0f} ms; resident memory "
                      f"{min(mem):.0f}-{max(mem):.0f} MB, second half {min(half):.0f}-{max(half):.0f} MB")
            for scale in args.scales.split(","):
                load0, (total0, steal0) = os.getloadavg()[0], cpu_times()
                summary = track(clip, config.name, Path(tmp) / f"{key}-{scale}-run", scale, args.weights)
                total1, steal1 = cpu_times()
                report(f"{key} --scale {scale}", summary, (load0, os.getloadavg()[0]),
                       100 * (steal1 - steal0) / max(total1 - total0, 1))
            if args.network_only and key == "1080p":
                from crowdtrack.io.video import read_frames

                frames = [f for _, f in zip(range(4), read_frames(clip / f"{config.name}.mp4"), strict=False)]
                for form, ms in network_only(frames).items():
                    print(f"  localiser network alone, 1920 x 1088, {torch.get_num_threads()} threads, {form}: "
                          f"{ms:.0f} ms")


if __name__ == "__main__":
    main()
