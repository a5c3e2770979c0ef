"""Blendshape bases: a neutral mesh plus named delta shapes, read from rig files, evaluated and solved for.

* :mod:`.model` - :class:`BlendshapeBasis` (evaluate, regions) and the name binding of rig channels to shapes.
* :mod:`.readers` - npz of sparse deltas, a folder of OBJ/PLY shapes, glTF/GLB morph targets, USD BlendShapes.
* :mod:`.storage` - a basis as a store dataset, and the reference a rig or mesh dataset keeps of it.
* :mod:`.solve` - mesh to rig: bounded least squares in [0, 1] with regularisation, smoothing and pair terms.
"""

from fdtools.basis.model import BlendshapeBasis, ChannelBinding, arkit_channels_of, bind_channels
from fdtools.basis.readers import read_basis
from fdtools.basis.solve import BlendshapeSolver, SolveOptions, box_qp, smooth_box_qp
from fdtools.basis.storage import basis_in_store, basis_reference, write_basis_dataset

__all__ = [
    "BlendshapeBasis",
    "BlendshapeSolver",
    "ChannelBinding",
    "SolveOptions",
    "arkit_channels_of",
    "basis_in_store",
    "basis_reference",
    "bind_channels",
    "box_qp",
    "read_basis",
    "smooth_box_qp",
    "write_basis_dataset",
]
