"""`visswarm-fly observe`: draw one observation image (docs/model.md, section 2) to a PNG.

Neighbour centres come in the observer's local frame L (m, x forward, z up) from the
command line (`--neighbour X Y Z`, repeatable) and/or a file (`--file`: CSV with one
`x,y,z` row per neighbour, header optional, or YAML: a list of [x, y, z] or a mapping
with a `neighbours` list). The picture has elevation θ on the vertical axis (+90° at the
top, -90° at the bottom) and azimuth φ on the horizontal axis (0° to 360°), in degrees.

The world, in the same frame L (the observer at its origin): outsiders (`--outsider X Y Z
R`: a sphere of its own radius) and obstacles (`--cylinder X Y R BOTTOM TOP`, `--box X0 Y0 Z0
X1 Y1 Z1`, `--sphere X Y Z R`). With any of them the picture is the semantic image
(`core.semantic.render_semantic`: each pixel the class of the nearest surface its ray hits)
in colour by class: peers blue, obstacles brown, outsiders magenta (the replay page's
colours); without, the peers' black-and-white image as `core.render_observation` draws it.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path
from typing import TYPE_CHECKING

from visswarm_fly.errors import InputError, quoted

if TYPE_CHECKING:  # numpy: imported by the functions that draw
    import numpy as np
    import numpy.typing as npt

CLASS_COLOURS = ("#ffffff", "#3d8bfd", "#8b5a2b", "#e0169c")  # nothing, peer, obstacle, outsider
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
    world = (
        ("--outsider", ("X", "Y", "Z", "R"), "an outsider's sphere: centre in L and radius, m"),
        ("--cylinder", ("X", "Y", "R", "BOTTOM", "TOP"),
         "a vertical cylinder obstacle: axis at X Y (L), radius, bottom and top z, m"),
        ("--box", ("X0", "Y0", "Z0", "X1", "Y1", "Z1"),
         "an axis-aligned box obstacle: corners in L, m"),
        ("--sphere", ("X", "Y", "Z", "R"), "a sphere obstacle: centre in L and radius, m"),
    )
    for flag, names, text in world:
        parser.add_argument(flag, nargs=len(names), type=float, action="append", default=[],
                            metavar=names, help=f"{text} (repeatable)")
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
    )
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


def any_world(args: argparse.Namespace) -> bool:
    """Whether the command line gives an outsider or an obstacle."""
    return any(getattr(args, f, None) for f in ("outsider", "cylinder", "box", "sphere"))


def _check_world_item(flag: str, v: list[float]) -> None:
    where = f"--{flag} {' '.join(f'{c:g}' for c in v)}"
    if not all(math.isfinite(c) and abs(c) <= MAX_COORDINATE_M for c in v):
        raise InputError(f"{where}: numbers must be finite, at most 1e6 in size")
    if flag in ("outsider", "sphere") and not v[3] > 0.0:
        raise InputError(f"{where}: the radius must be above 0 m")
    if flag == "cylinder" and not (v[2] > 0.0 and v[4] > v[3]):
        raise InputError(f"{where}: the radius must be above 0 m and TOP above BOTTOM")
    if flag == "box" and not all(v[k + 3] > v[k] for k in range(3)):
        raise InputError(f"{where}: every component of X1 Y1 Z1 must be above X0 Y0 Z0's")


def check_arguments(args: argparse.Namespace) -> list[tuple[float, float, float]]:
    """All neighbour centres, after checking every argument (InputError on a bad one)."""
    positions = [(float(x), float(y), float(z)) for x, y, z in args.neighbour]
    if not all(math.isfinite(v) and abs(v) <= MAX_COORDINATE_M for p in positions for v in p):
        raise InputError("--neighbour: coordinates must be finite, at most 1e6 m in size")
    if args.file is not None:
        positions += read_positions(args.file)
    for flag in ("outsider", "cylinder", "box", "sphere"):
        for item in getattr(args, flag):
            _check_world_item(flag, [float(v) for v in item])
    if not positions and not any_world(args):
        raise InputError("--neighbour: give at least one neighbour (or --file, or the world: "
                         "--outsider, --cylinder, --box, --sphere)")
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


def semantic_image(
    args: argparse.Namespace, peers: npt.NDArray[np.float64], resolution: tuple[int, int]
) -> npt.NDArray[np.uint8]:
    """The semantic image (h, w) uint8 class codes of the peers (`peers` (N, 3) in L) and
    the command line's outsiders and obstacles (L, the observer at its origin, heading 0)."""
    import numpy as np

    from visswarm_fly.core.obstacles import ObstacleArrays
    from visswarm_fly.core.semantic import render_semantic

    def rows(flag: str, width: int) -> npt.NDArray[np.float64]:
        return np.array(getattr(args, flag), dtype=np.float64).reshape(-1, width)

    outsiders = rows("outsider", 4)
    obstacles = ObstacleArrays(rows("cylinder", 5), rows("box", 6), rows("sphere", 4))
    return render_semantic(peers, args.radius, np.ascontiguousarray(outsiders[:, :3]),
                           np.ascontiguousarray(outsiders[:, 3]), obstacles,
                           resolution=resolution)


def run(args: argparse.Namespace) -> int:
    positions = check_arguments(args)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from visswarm_fly.core import render_observation
    from visswarm_fly.core.frames import cartesian_to_spherical

    h, w = args.resolution
    centres = np.array(positions, dtype=np.float64).reshape(-1, 3)
    coloured = any_world(args)
    image: npt.NDArray[np.uint8] | npt.NDArray[np.bool_]  # class codes, or lit pixels
    if coloured:
        image = semantic_image(args, centres, (h, w))
    else:
        image = render_observation(centres, radius=args.radius, resolution=(h, w))

    # Pixel centres sit at φ = 360 c/w and θ = 90 - 180 r/(h-1) degrees.
    half_col, half_row = 180.0 / w, 90.0 / (h - 1)
    fig, ax = plt.subplots(figsize=(10, 5.4), dpi=110)
    from matplotlib.colors import ListedColormap

    ax.imshow(
        image,
        cmap=ListedColormap(CLASS_COLOURS) if coloured else "Greys",
        vmin=0,
        vmax=3 if coloured else 1,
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
        f"{int(np.count_nonzero(image))} lit"
    )
    if coloured:
        from matplotlib.patches import Patch

        names = ("peer", "obstacle", "outsider")
        ax.legend(handles=[Patch(color=c, label=n) for c, n in zip(CLASS_COLOURS[1:], names,
                                                                   strict=True)],
                  loc="lower right", fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(args.out)
    plt.close(fig)
    print(f"wrote {args.out}")
    return 0
