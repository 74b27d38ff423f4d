"""Flexible bodies: FE beam models, component mode synthesis and SID (Standard Input Data).

Pure numerics (NumPy/SciPy); the symbolic side consumes :class:`SID` objects.
"""
from .cms import CMSError, sid_from_fe
from .fe_beam import BeamElement, BeamSection, assemble, straight_beam
from .fe_io import FEFileError, read_fe_model, write_fe_model
from .nodes import FEModel, NodeTable
from .report import sid_report
from .sid import SID, InterfaceNode, SIDError
from .sid_io import FORMAT_VERSION, load_sid, save_sid

__all__ = ["BeamElement", "BeamSection", "CMSError", "FEFileError", "FEModel", "FORMAT_VERSION",
           "InterfaceNode", "NodeTable", "SID", "SIDError", "assemble", "load_sid",
           "read_fe_model", "save_sid", "sid_from_fe", "sid_report", "straight_beam",
           "write_fe_model"]
