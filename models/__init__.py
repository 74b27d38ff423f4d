"""The shipped model files and their data, installed as ``modeler.models``."""
