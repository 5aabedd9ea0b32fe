"""`visswarm-fly observe`: draw one observation image (spec section 2) to a PNG.

Neighbour centres come in the observer's local frame L (m, x forward, z up) from the
command line (`--neighbour X Y Z`, repeatable) and/or a file (`--file`: CSV with one
`x,y,z` row per neighbour, header optional, or YAML: a list of [x, y, z] or a mapping
with a `neighbours` list). The picture has elevation θ on the vertical axis (+90° at the
top, -90° at the bottom) and azimuth φ on the horizontal axis (0° to 360°), in degrees.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

from visswarm_fly.errors import InputError, quoted

DEFAULT_OUT = Path("runs") / "observation.png"  # runs/ holds every output (not in git)
MAX_COORDINATE_M = 1e6  # the mission files' bound on every number


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--neighbour",
        nargs=3,
        type=float,
        action="append",
        default=[],
        metavar=("X", "Y", "Z"),
        help="a neighbour centre in the observer's local frame, m (repeatable); at least two "
        "radii from the observer (their spheres may not overlap, as in a mission's start)",
    )
    parser.add_argument(
        "--file", type=Path, help="neighbour centres from a CSV (x,y,z rows) or YAML file"
    )
    parser.add_argument("--radius", type=float, default=0.5, help="sphere radius, m (0.5)")
    parser.add_argument(
        "--resolution",
        nargs=2,
        type=int,
        default=[181, 360],
        metavar=("H", "W"),
        help="image rows and columns (181 360)",
    )
    parser.add_argument(
        "-o", "--out", type=Path, default=None,
        help=f"PNG to write (default {DEFAULT_OUT}, the folder is made if missing)",
    )  # fmt: skip
    parser.add_argument("--title", help="figure title (default: a summary of the inputs)")


def read_positions(path: Path) -> list[tuple[float, float, float]]:
    """Neighbour centres from a CSV or YAML file; InputError naming the file and the row."""
    from visswarm_fly.yaml_file import read_text

    text = read_text(path)  # bounded size, UTF-8, one-line errors
    if path.suffix.lower() in (".yaml", ".yml"):
        return _positions_from_yaml(path, text)
    if path.suffix.lower() in (".csv", ".txt"):
        return _positions_from_csv(path, text)
    raise InputError(f"{path}: format: expected a .csv or .yaml file")


def _positions_from_csv(path: Path, text: str) -> list[tuple[float, float, float]]:
    rows = [row for row in csv.reader(text.splitlines()) if row and "".join(row).strip()]
    if rows and rows[0] and rows[0][0].strip().lower() in ("x", "# x", "#x"):
        rows = rows[1:]
    return [_as_position(path, f"row {n}", row) for n, row in enumerate(rows, start=1)]


def _positions_from_yaml(path: Path, text: str) -> list[tuple[float, float, float]]:
    from visswarm_fly.yaml_file import parse_yaml

    data = parse_yaml(text, str(path))  # bounded depth, aliases; keys are names
    if isinstance(data, dict):
        if set(data) != {"neighbours"}:
            keys = quoted(sorted(map(str, data)))
            raise InputError(f"{path}: keys: expected only `neighbours`, got {keys}")
        data = data["neighbours"]
    if not isinstance(data, list):
        raise InputError(f"{path}: neighbours: expected a list of [x, y, z]")
    return [_as_position(path, f"neighbours[{n}]", item) for n, item in enumerate(data)]


def _as_position(path: Path, field: str, item: object) -> tuple[float, float, float]:
    if not isinstance(item, list | tuple) or len(item) != 3:
        raise InputError(f"{path}: {field}: expected three numbers x, y, z")
    try:
        x, y, z = (float(v) for v in item)
    except (TypeError, ValueError):
        raise InputError(
            f"{path}: {field}: expected three numbers x, y, z, got {quoted(item)}"
        ) from None
    if not all(math.isfinite(v) and abs(v) <= MAX_COORDINATE_M for v in (x, y, z)):
        raise InputError(f"{path}: {field}: coordinates must be finite, at most 1e6 m in size")
    return x, y, z


def check_arguments(args: argparse.Namespace) -> list[tuple[float, float, float]]:
    """All neighbour centres, after checking every argument (InputError on a bad one)."""
    positions = [(float(x), float(y), float(z)) for x, y, z in args.neighbour]
    if not all(math.isfinite(v) and abs(v) <= MAX_COORDINATE_M for p in positions for v in p):
        raise InputError("--neighbour: coordinates must be finite, at most 1e6 m in size")
    if args.file is not None:
        positions += read_positions(args.file)
    if not positions:
        raise InputError("--neighbour: give at least one neighbour (or --file)")
    if not (math.isfinite(args.radius) and 0.0 < args.radius <= MAX_COORDINATE_M):
        raise InputError(f"--radius: must be a positive number of metres, got {args.radius}")
    for k, p in enumerate(positions):  # spheres of one radius overlap closer than 2 radii
        if math.hypot(*p) < 2.0 * args.radius:
            where = f"--neighbour {' '.join(f'{c:g}' for c in p)}"
            if k >= len(args.neighbour):
                where = f"{args.file}: neighbour {k - len(args.neighbour) + 1}"
            raise InputError(
                f"{where}: {math.hypot(*p):.3g} m from the observer, closer than two radii "
                f"({2.0 * args.radius:g} m, --radius {args.radius:g}): the spheres overlap"
            )
    h, w = args.resolution
    if h < 2 or w < 2 or h * w > 10_000_000:
        raise InputError(f"--resolution: need H >= 2, W >= 2 and H*W <= 1e7, got {h} {w}")
    from visswarm_fly.arguments import output_file

    if args.out is None:
        args.out = DEFAULT_OUT
        output_file(args.out, "--out", create_parent=True)
    if args.out.suffix.lower() != ".png":
        raise InputError(f"--out: {args.out}: must end in .png")
    if not args.out.parent.is_dir():
        raise InputError(f"--out: {args.out}: folder {args.out.parent} does not exist")
    output_file(args.out, "--out")
    return positions


def run(args: argparse.Namespace) -> int:
    positions = check_arguments(args)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from visswarm_fly.core import render_observation
    from visswarm_fly.core.frames import cartesian_to_spherical

    h, w = args.resolution
    centres = np.array(positions, dtype=np.float64)
    image = render_observation(centres, radius=args.radius, resolution=(h, w))

    # Pixel centres sit at φ = 360 c/w and θ = 90 - 180 r/(h-1) degrees.
    half_col, half_row = 180.0 / w, 90.0 / (h - 1)
    fig, ax = plt.subplots(figsize=(10, 5.4), dpi=110)
    ax.imshow(
        image,
        cmap="Greys",
        vmin=0,
        vmax=1,
        interpolation="nearest",
        extent=(-half_col, 360 - half_col, -90 - half_row, 90 + half_row),
        aspect="equal",
    )
    spherical = cartesian_to_spherical(centres)
    for (x, y, z), (dist, theta, phi) in zip(positions, spherical, strict=True):
        if dist == 0.0:
            continue
        th, ph = np.degrees(theta), np.degrees(phi)
        ax.plot(ph, th, "+", color="tab:red", markersize=7)
        ax.annotate(
            f"[{x:g}, {y:g}, {z:g}]  {dist:.2f} m",
            (ph, th),
            textcoords="offset points",
            xytext=(6, 6),
            fontsize=8,
            color="tab:red",
            bbox={"boxstyle": "round,pad=0.2", "facecolor": "white", "alpha": 0.8, "lw": 0},
        )
    ax.set_xlim(-half_col, 360 - half_col)
    ax.set_ylim(-90 - half_row, 90 + half_row)
    ax.set_xticks(range(0, 361, 45))
    ax.set_yticks(range(-90, 91, 30))
    ax.set_xlabel("azimuth φ (deg, 0 = +x of L, counter-clockwise)")
    ax.set_ylabel("elevation θ (deg)")
    ax.grid(color="tab:blue", alpha=0.15)
    title = args.title or (
        f"observation: {len(positions)} neighbour(s), R = {args.radius:g} m, {h}×{w} pixels, "
        f"{int(image.sum())} lit"
    )
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(args.out)
    plt.close(fig)
    print(f"wrote {args.out}")
    return 0
