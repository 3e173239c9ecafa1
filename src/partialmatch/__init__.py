"""partialmatch: non-rigid partial shape matching with intrinsic neural fields.

Pipeline (data flows one way):
    io / mesh -> geometry (operators) -> descriptors / network (features)
    -> anchors -> fields -> matching (regions, maps) -> metrics

Reference: Bensaïd, Rotstein, Goldenstein, Kimmel, "Partial Matching of Nonrigid
Shapes by Learning Piecewise Smooth Functions".
"""

from partialmatch.errors import PartialMatchError, MeshError, CorrespondenceError

__version__ = "0.1.0"

__all__ = ["Mesh", "PartialMatchError", "MeshError", "CorrespondenceError", "__version__"]


def __getattr__(name: str):
    # ``Mesh`` is imported on first use, so that importing the package (the
    # ``partialmatch`` command does) loads no numpy before partialmatch.threads runs
    if name == "Mesh":
        from partialmatch.mesh import Mesh

        return Mesh
    raise AttributeError(f"module 'partialmatch' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | {"Mesh"})
