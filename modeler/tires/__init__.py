"""Tire force elements as pure CasADi expressions (see docs/tire.md)."""
from .tmeasy import (PARAMETER_NAMES, PARAMETER_UNITS, Q_NAMES, TMEASY_215_55_R17,
                     combined_slip_forces, contact_kinematics, load_characteristics,
                     tire_core, tire_wrench, tmeasy_function, tmeasy_loads)

__all__ = ["PARAMETER_NAMES", "PARAMETER_UNITS", "Q_NAMES", "TMEASY_215_55_R17",
           "combined_slip_forces", "contact_kinematics", "load_characteristics", "tire_core",
           "tire_wrench", "tmeasy_function", "tmeasy_loads"]
