"""Benchmark the torch hand layer: FK-only and FK + surface vertices for 4096 configurations.

Run: ``python bench/hand_fk.py [--batch 4096] [--repeat 10] [--device cpu] [--dtype float32]``
"""

from __future__ import annotations

import argparse
import time

import torch

from graspforge.hand import HandLayer, load_hand


def _time(fn, repeat: int) -> tuple[float, float]:
    """(min, median) wall time of one call in ms (min is robust to other load on the machine)."""
    fn()
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        if torch.cuda.is_available():
            torch.cuda.synchronize()
        times.append((time.perf_counter() - start) * 1e3)
    times.sort()
    return times[0], times[len(times) // 2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--batch", type=int, default=4096)
    parser.add_argument("--repeat", type=int, default=10)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--dtype", default="float32", choices=["float32", "float64"])
    args = parser.parse_args()
    dtype = getattr(torch, args.dtype)
    hand = load_hand()
    layer = HandLayer(hand).to(device=args.device, dtype=dtype)
    t = torch.zeros(args.batch, 3, device=args.device, dtype=dtype)
    q = torch.randn(args.batch, 4, device=args.device, dtype=dtype)
    theta = torch.rand(args.batch, hand.n_joints, device=args.device, dtype=dtype)
    with torch.no_grad():
        fk = _time(lambda: layer(t, q, theta), args.repeat)
        verts = _time(lambda: layer.vertices(t, q, theta), args.repeat)
    print(f"batch {args.batch}, {args.dtype}, {args.device}, {torch.get_num_threads()} threads, "
          f"{layer.local_vertices.shape[0]} vertices")
    print(f"FK only:        min {fk[0]:8.2f} ms, median {fk[1]:8.2f} ms")
    print(f"FK + vertices:  min {verts[0]:8.2f} ms, median {verts[1]:8.2f} ms (vertices + normals)")


if __name__ == "__main__":
    main()
