#!/usr/bin/env python3
"""Writes a walk-through for relume-player --trajectory: N frames of one still
light while the camera circles a point, looking across the circle.

  tools/walks/orbit_walk.py OUT.json --center X,Y,Z --radius R [--frames N]
      [--look-down D] [--fov DEG] --light X,Y,Z [--intensity I]

Frame i's eye is center + R (cos a, 0, sin a), a = 2 pi i / N; it looks at
the point opposite, center - R (cos a, 0, sin a), lowered by D (scene units:
Y is up, as in glTF). The light stays at --light with --intensity W/sr."""
import argparse
import json
import math


def vec3(text):
    values = [float(v) for v in text.split(",")]
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError("expected x,y,z, got %r" % text)
    return values


parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("out")
parser.add_argument("--center", type=vec3, required=True)
parser.add_argument("--radius", type=float, required=True)
parser.add_argument("--frames", type=int, default=60)
parser.add_argument("--look-down", type=float, default=0.0)
parser.add_argument("--fov", type=float, default=70.0)
parser.add_argument("--light", type=vec3, required=True)
parser.add_argument("--intensity", type=float, default=1.0)
args = parser.parse_args()
if args.frames < 1 or not args.radius > 0:
    parser.error("--frames must be at least 1 and --radius above 0")
cx, cy, cz = args.center
frames = []
for i in range(args.frames):
    a = 2.0 * math.pi * i / args.frames
    dx, dz = args.radius * math.cos(a), args.radius * math.sin(a)
    camera = "eye=%.6g,%.6g,%.6g target=%.6g,%.6g,%.6g fov=%g" % (
        cx + dx, cy, cz + dz, cx - dx, cy - args.look_down, cz - dz, args.fov)
    frames.append({"pos": args.light, "intensity": args.intensity, "camera": camera})
with open(args.out, "w") as out:
    json.dump({"frames": frames}, out, indent=1)
print("%s: %d frames" % (args.out, len(frames)))
