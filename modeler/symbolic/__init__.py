"""Symbolic derivation with CasADi SX: kinematics, equations of motion and their analytic
Jacobians, structured by the chain rule through each element's intermediate variables."""
from .derive import KERNEL_OUTPUTS, Derivation, derive, parameter_vector
from .kernelset import KERNEL_ARGS, KernelSet

__all__ = ["KERNEL_ARGS", "KERNEL_OUTPUTS", "Derivation", "KernelSet", "derive",
           "parameter_vector"]
