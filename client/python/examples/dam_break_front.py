#!/usr/bin/python3
"""A third-party client of sphd, written against sphclient only: runs a dam break, follows the
surge front in the streamed frames, and compares it with the scene's own "front" probe.

    dam_break_front.py [--server HOST:PORT] [--scene FILE] [--until S] [--every S] [--png FILE]
                       [--tls-ca PEM] [--token-file FILE]

Prints one line per frame (time, step, front from the frame's positions, front from the
probe) and, with --png, draws the last frame coloured by pressure. Exit 1 with one line when
sphd refuses or cannot be reached.
"""
import argparse
import os
import sys

import numpy as np

import sphclient

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--server", default="127.0.0.1:50051")
    ap.add_argument("--scene", default=os.path.join(REPO, "scenes", "dam_break_2d.json"))
    ap.add_argument("--until", type=float, default=0.5, help="simulated time to reach, s")
    ap.add_argument("--every", type=float, default=0.05, help="a frame every S s")
    ap.add_argument("--png", help="draw the last frame here")
    ap.add_argument("--tls-ca", help="PEM of the CA of sphd's certificate")
    ap.add_argument("--token-file", help="file holding sphd's bearer token")
    args = ap.parse_args()

    try:
        client = sphclient.connect(args.server, root_cert=args.tls_ca, token_file=args.token_file)
        with client, client.create_session(args.scene) as session:
            facts = session.info().facts
            print(f"{session.name}: {facts.num_fluid} fluid and {facts.num_solid} solid particles")
            frame = None
            for frame in session.stream(every_time=args.every, until_time=args.until,
                                        fields=["position", "pressure"]):
                front = frame.position[:, 0].max()
                probe = frame.probes
                from_probe = probe["front"][-1] if "front" in probe.names and len(probe) else np.nan
                print(f"t = {frame.time:.3f} s  step {frame.step:5d}  front {front:.4f} m  "
                      f"probe {from_probe:.4f} m")
            if args.png and frame is not None:
                import matplotlib
                matplotlib.use("Agg")
                ax = sphclient.plot_frame(frame, color_by="pressure")
                ax.figure.savefig(args.png, dpi=100)
                print(f"wrote {args.png}")
    except sphclient.SphError as e:
        print(f"dam_break_front: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
