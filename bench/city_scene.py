#!/usr/bin/env python3
"""Writes a generated city for scale runs (docs/cluster.md, bench/scale.sh): a square ground of
`--size` metres with a regular grid of box buildings (heights from a fixed pseudo-random sequence,
so the scene is the same on every run), under sun and sky. One-sided geometry: the ground faces up,
the buildings are closed boxes facing out, so every candidate under the ground or inside a
building is invalid. The probe count follows the surface area over spacing squared:
    python3 bench/city_scene.py city.json --size 1000 --spacing 1.0
"""
import argparse
import json


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out")
    ap.add_argument("--size", type=float, default=1000.0, help="side of the ground, metres")
    ap.add_argument("--block", type=float, default=40.0, help="building pitch, metres")
    ap.add_argument("--spacing", type=float, default=2.0, help="probe spacing, metres")
    a = ap.parse_args()
    half = a.size / 2
    objects = [{"type": "quad", "name": "ground", "corner": [-half, 0, half], "u": [a.size, 0, 0], "v": [0, 0, -a.size],
                "material": "ground"}]
    n = int(a.size // a.block)
    state = 12345
    for i in range(n):
        for j in range(n):
            state = (state * 1103515245 + 12345) % (1 << 31)
            height = 6 + (state >> 8) % 60
            x0 = -half + i * a.block + a.block * 0.2
            z0 = -half + j * a.block + a.block * 0.2
            w = a.block * 0.6
            objects.append({"type": "box", "name": f"b{i}_{j}", "min": [x0, 0, z0], "max": [x0 + w, height, z0 + w],
                            "material": "building"})
    scene = {
        "version": 1,
        "description": f"A generated city: {a.size:g} m ground, {n * n} box buildings on a {a.block:g} m pitch; metres.",
        "materials": {"ground": {"albedo": [0.3, 0.3, 0.28]}, "building": {"albedo": [0.6, 0.58, 0.55]}},
        "objects": objects,
        "lights": [{"type": "directional", "direction": [0.3, -0.8, -0.52], "irradiance": [95, 90, 80], "angular_radius_deg": 0.27}],
        "environment": {"type": "sky", "zenith": [2.5, 4.5, 9.0], "horizon": [9.0, 10.0, 11.0], "ground": [1.5, 1.4, 1.2]},
        "probes": {"spacing": a.spacing, "band": 0.75, "bounds": {"min": [-half, -1, -half], "max": [half, 80, half]}},
        "bake": {"rays": 8, "bounces": 1, "seed": 1},
    }
    with open(a.out, "w") as f:
        json.dump(scene, f, indent=1)


if __name__ == "__main__":
    main()
