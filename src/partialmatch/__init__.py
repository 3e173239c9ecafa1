"""partialmatch: non-rigid partial shape matching with intrinsic neural fields.

Pipeline (data flows one way):
    io / mesh -> geometry (operators) -> descriptors / network (features)
    -> anchors -> fields -> matching (regions, maps) -> metrics

Reference: Bensaïd, Rotstein, Goldenstein, Kimmel, "Partial Matching of Nonrigid
Shapes by Learning Piecewise Smooth Functions".
"""

from partialmatch.errors import PartialMatchError, MeshError, CorrespondenceError
from partialmatch.mesh import Mesh

__version__ = "0.1.0"

__all__ = ["Mesh", "PartialMatchError", "MeshError", "CorrespondenceError", "__version__"]
