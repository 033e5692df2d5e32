"""Follow a live video stream frame by frame: the localiser, camera motion and the tracker on each frame
as it arrives, printing the people in view.

Usage: python examples/live_stream.py [URL]

URL is what a drone's ground station relays (``udp://``, ``rtsp://``, ``srt://``, ...). Without one,
the example streams a short simulated clip to itself over UDP on localhost (H.264 in MPEG-TS at 25
fps, as a relay would) and follows that. A live source never falls behind: when the processing is
slower than the camera, frames are dropped and counted rather than queued.
"""

from __future__ import annotations

import socket
import sys
import tempfile
import threading
import time
from pathlib import Path

import av

import crowdtrack as ct


def send_clip(video: Path, url: str) -> None:
    """Re-stream ``video`` to ``url`` in real time (a stand-in for the drone's relay)."""
    time.sleep(0.5)  # the receiver is listening by then
    with av.open(str(video)) as source, av.open(f"{url}?pkt_size=1316", "w", format="mpegts") as relay:
        frames = source.streams.video[0]
        stream = relay.add_stream("libx264", rate=25, options={"tune": "zerolatency", "preset": "ultrafast",
                                                              "g": "25"})  # a key frame a second, as relays send
        stream.width, stream.height, stream.pix_fmt = frames.width, frames.height, "yuv420p"
        start = time.monotonic()
        for k, frame in enumerate(source.decode(frames)):
            relay.mux(stream.encode(av.VideoFrame.from_ndarray(frame.to_ndarray(format="rgb24"), format="rgb24")))
            time.sleep(max(0.0, start + (k + 1) / 25 - time.monotonic()))
        relay.mux(stream.encode())


def free_udp_url() -> str:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return f"udp://127.0.0.1:{probe.getsockname()[1]}"


def main() -> None:
    localiser = ct.load_localiser()
    tracker = ct.Tracker(ct.preset("crowdtrack").with_modules(ddcf=True))
    motion = ct.CameraMotionEstimator()
    url = sys.argv[1] if len(sys.argv) > 1 else None
    if url is None:
        clip = ct.simulate("tiny", Path(tempfile.mkdtemp(prefix="crowdtrack-example-")), seed=5, frames=150)
        url = free_udp_url()
        threading.Thread(target=send_clip, args=(clip / "tiny.mp4", url), daemon=True).start()
    source = ct.open_source(url, stream_timeout_s=3.0)
    for index, rgb in source:
        found, features = localiser(rgb[..., ::-1].copy())  # the localiser takes BGR, as videos decode
        camera = motion.update(rgb, exclude=found[:, :2])
        warp = camera.warp if camera.ok else None  # the camera's motion since the last frame, if found
        shown = tracker.step(ct.FrameContext.from_localiser(index, rgb, found, features, warp=warp))
        if index % 25 == 0:
            print(f"frame {index}: {len(shown)} people in view, {tracker.next_id - 1} counted so far, "
                  f"{source.dropped} frames dropped")
    print(f"stream ended: {tracker.next_id - 1} people counted, {source.dropped} frames dropped")


if __name__ == "__main__":
    main()
