#!/usr/bin/env python3
"""Writes a tprobe scene (JSON) for ../shared/data/classroom from its Mitsuba scene_v3.xml.

The classroom is not ours to ship, so benchmarks build its scene file at run time:
  python3 bench/classroom_scene.py DATA_DIR OUT.json [ENVMAP] [--room]
--room holds the probes inside the room (probes.bounds = the bounds of its walls): by default the
bounds are the geometry's, and the classroom's floor is a 221 m square, so most probes stand outdoors.
Materials: diffuse reflectance (constant or bitmap); plastic/roughplastic use their diffuse part;
conductors become a grey 0.5 diffuse (tprobe is diffuse-only). The scene's own environment map is
not in the data set; the venice_sunset map stands in (the data README says to substitute one).
"""
import json
import os
import sys
import xml.etree.ElementTree as ET


def rgb(node, name):
    for r in node.iter("rgb"):
        if r.get("name") == name:
            return [float(x) for x in r.get("value").replace(",", " ").split()]
    return None


def wall_bounds(objects):
    """Bounds of the WallsBSDF objects' vertices, transforms applied (row-major 4x4)."""
    lo, hi = [1e30] * 3, [-1e30] * 3
    for o in objects:
        if o["material"] != "WallsBSDF":
            continue
        m = o.get("transform", {}).get("matrix")
        with open(o["file"], errors="replace") as f:
            for line in f:
                t = line.split()
                if not t or t[0] != "v":
                    continue
                p = [float(t[1]), float(t[2]), float(t[3])]
                if m:
                    p = [m[4 * r] * p[0] + m[4 * r + 1] * p[1] + m[4 * r + 2] * p[2] + m[4 * r + 3] for r in range(3)]
                lo = [min(lo[k], p[k]) for k in range(3)]
                hi = [max(hi[k], p[k]) for k in range(3)]
    return lo, hi


def main():
    args = [a for a in sys.argv[1:] if a != "--room"]
    room = "--room" in sys.argv[1:]
    data, out = args[0], args[1]
    envmap = args[2] if len(args) > 2 else os.path.join(data, "..", "envmaps", "venice_sunset_1k.hdr")
    root = ET.parse(os.path.join(data, "scene_v3.xml")).getroot()
    materials = {}
    for b in root.findall("bsdf"):
        name, two_sided, inner = b.get("id"), b.get("type") == "twosided", b
        if two_sided:
            inner = b.find("bsdf")
        kind = inner.get("type")
        m = {"two_sided": two_sided}
        tex = inner.find("texture")
        if tex is not None:
            for s in tex.iter("string"):
                if s.get("name") == "filename":
                    m["albedo_texture"] = os.path.abspath(os.path.join(data, s.get("value")))
            m["albedo"] = 1.0
        elif kind in ("diffuse",):
            m["albedo"] = rgb(inner, "reflectance") or [0.5, 0.5, 0.5]
        elif kind in ("plastic", "roughplastic"):
            m["albedo"] = rgb(inner, "diffuse_reflectance") or [0.5, 0.5, 0.5]
        else:
            m["albedo"] = 0.5
        if isinstance(m["albedo"], list):
            m["albedo"] = [min(1.0, max(0.0, a)) for a in m["albedo"]]
        materials[name] = m
    objects = []
    for s in root.findall("shape"):
        fn = [x.get("value") for x in s.findall("string") if x.get("name") == "filename"][0]
        ref = s.find("ref").get("id")
        mat = s.find("transform/matrix")
        o = {"type": "obj", "name": s.get("id"), "file": os.path.abspath(os.path.join(data, fn)), "material": ref}
        if mat is not None:
            vals = [float(v) for v in mat.get("value").split()]
            if vals != [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]:
                o["transform"] = {"matrix": vals}
        objects.append(o)
    scene = {
        "version": 1,
        "description": "Japanese Classroom by NovaZeeke (CC-BY 3.0), converted from scene_v3.xml by bench/classroom_scene.py",
        "materials": materials,
        "objects": objects,
        "environment": {"type": "map", "file": os.path.abspath(envmap), "rotation_deg": -5},
        "probes": {"spacing": 0.25, "band": 1.0},
        "bake": {"rays": 256, "bounces": 4, "seed": 1},
    }
    if room:
        lo, hi = wall_bounds(objects)
        scene["probes"]["bounds"] = {"min": lo, "max": hi}
        scene["description"] += "; probes inside the room's walls"
    with open(out, "w") as f:
        json.dump(scene, f, indent=1)


if __name__ == "__main__":
    main()
