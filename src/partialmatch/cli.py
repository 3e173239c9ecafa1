"""The ``partialmatch`` command line.

Every subcommand lives in a ``_cmd_<name>`` function registered in
:func:`build_parser`; project errors become ``error: ...`` on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings

from partialmatch.errors import PartialMatchError


def _cmd_info(args: argparse.Namespace) -> int:
    from partialmatch.io import read_mesh
    from partialmatch.mesh import MeshWarning, n_boundary_loops, non_manifold_edges, total_area, vertex_components

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshWarning)
        mesh = read_mesh(args.mesh)
    k, _ = vertex_components(mesh)
    lo, hi = mesh.vertices.min(0), mesh.vertices.max(0)
    info = {
        "file": str(args.mesh),
        "vertices": mesh.n_verts,
        "faces": mesh.n_faces,
        "original_vertices": mesh.n_original_vertices,
        "components": k,
        "boundary_loops": n_boundary_loops(mesh),
        "non_manifold_edges": int(len(non_manifold_edges(mesh.faces))),
        "area": total_area(mesh),
        "bbox_min": lo.tolist(),
        "bbox_max": hi.tolist(),
        "problems": list(mesh.problems),
    }
    if args.json:
        print(json.dumps(info))
        return 0
    print(f"{info['file']}")
    print(f"  vertices        {info['vertices']}" + (f" (of {info['original_vertices']} in the file)"
                                                      if info["original_vertices"] != info["vertices"] else ""))
    print(f"  faces           {info['faces']}")
    print(f"  components      {info['components']}")
    print(f"  boundary loops  {info['boundary_loops']}")
    print(f"  area            {info['area']:.6g}")
    print(f"  bounding box    [{', '.join(f'{x:.4g}' for x in lo)}] .. [{', '.join(f'{x:.4g}' for x in hi)}]")
    print(f"  problems        {'; '.join(info['problems']) if info['problems'] else 'none'}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from partialmatch import __version__

    p = argparse.ArgumentParser(prog="partialmatch", description="Non-rigid partial shape matching on triangle meshes.")
    p.add_argument("--version", action="version", version=f"partialmatch {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    s = sub.add_parser("info", help="describe a mesh file: size, components, boundaries, area, problems")
    s.add_argument("mesh", help="a .off, .ply or .obj file")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=_cmd_info)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except PartialMatchError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
