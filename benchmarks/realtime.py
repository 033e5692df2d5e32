"""The whole online system end to end against real time: decode to written tracks, every module on.

Usage::

    python benchmarks/realtime.py [--frames 300] [--clips 1080p,4k] [--network-only]

Renders a 1080p ``dronecrowd-like`` and a 4K ``upcount-like`` clip (seed 4242, a flight no
setting was chosen on), runs ``crowdtrack track`` on each video (CMC, the altitude-aware gate from
its telemetry, the crop classifier, the correlation filters, the default lag), and prints the
frames per second end to end and the milliseconds per frame of each stage from its
``summary.json``, with the machine's load and steal time over the run. The targets are 25 fps at
1080p and 8 fps at 4K on two cores.

``--network-only`` also times the localiser's network alone on a 1920 x 1088 input, in the forms
this CPU offers: the shipped fp32 inference model, int8 (PyTorch's x86 backend, FX graph mode,
calibrated on the clip's frames) and bf16 (weights and input), so the floor the arithmetic sets
is visible beside the end-to-end numbers.
"""

from __future__ import annotations

import argparse
import copy
import json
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

from crowdtrack.sim.clip import simulate_clip
from crowdtrack.sim.config import load_preset

CLIPS = {"1080p": "dronecrowd-like", "4k": "upcount-like"}


def cpu_times() -> tuple[int, int]:
    """(total, steal) jiffies of all CPUs so far."""
    fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    return sum(fields), fields[7] if len(fields) > 7 else 0


def track(clip: Path, name: str, out: Path) -> dict:
    """Run ``crowdtrack track`` on the clip's video; return its summary."""
    command = [sys.executable, "-c", "from crowdtrack.cli.app import app; app()", "track", str(clip / f"{name}.mp4"),
               "--telemetry", str(clip / "telemetry.csv"), "--out", str(out), "--no-report"]
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return json.loads((out / "summary.json").read_text())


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
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--clips", default="1080p,4k")
    parser.add_argument("--network-only", action="store_true")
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
            load0, (total0, steal0) = os.getloadavg()[0], cpu_times()
            summary = track(clip, config.name, Path(tmp) / f"{key}-run")
            total1, steal1 = cpu_times()
            stages = ", ".join(f"{k} {v:.1f}" for k, v in summary["ms_per_frame"].items())
            print(f"{key} ({summary['frame_size'][0]} x {summary['frame_size'][1]}, {summary['frames_tracked']} "
                  f"frames): {summary['fps']:.2f} fps end to end; ms per frame: {stages}; load average "
                  f"{load0:.1f} -> {os.getloadavg()[0]:.1f}, "
                  f"steal {100 * (steal1 - steal0) / max(total1 - total0, 1):.1f} %")
            if args.network_only and key == "1080p":
                from crowdtrack.io.video import read_frames

                frames = [f for _, f in zip(range(4), read_frames(clip / f"{config.name}.mp4"), strict=False)]
                for form, ms in network_only(frames).items():
                    print(f"  localiser network alone, 1920 x 1088, {torch.get_num_threads()} threads, {form}: "
                          f"{ms:.0f} ms")


if __name__ == "__main__":
    main()
