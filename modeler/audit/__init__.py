"""Jacobian accuracy audits (``modeler audit``): every element's structured Jacobian blocks
against full AD, central finite differences and SymPy, and the cost of the simplified
Jacobian. See docs/audit.md."""
from .checker import (AuditOptions, AuditResult, Check, ElementResult, State, Tolerances, audit,
                      relative_error)
from .instrument import Block, ElementRecord, LawBlock, instrument, instrumented

__all__ = ["AuditOptions", "AuditResult", "Block", "Check", "ElementRecord", "ElementResult",
           "LawBlock", "State", "Tolerances", "audit", "instrument", "instrumented",
           "relative_error"]
