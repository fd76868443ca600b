"""The README's main job on the embedded default: render a small CAMERA-style dataset with the
procedural meshes and backgrounds, check it, and write its preview sheet.

    python scripts/demo.py --out out/demo
"""

import argparse
import os
import sys

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

from datagen.cli import main as datagen  # noqa: E402


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="out/demo")
    p.add_argument("--scenes", type=int, default=6)
    args = p.parse_args(argv)
    data = os.path.join(args.out, "data", "val")
    steps = [
        ["render", "--scenes", str(args.scenes), "--out", data, "--workers", "2"],
        ["verify", data],
        ["preview", data, "--out", os.path.join(args.out, "preview.png")],
    ]
    for step in steps:
        print("$ datagen " + " ".join(step), flush=True)
        code = datagen(step)
        if code:
            return code
    print(f"demo: dataset in {data}, preview sheet {os.path.join(args.out, 'preview.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
