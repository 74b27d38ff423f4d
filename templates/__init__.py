"""Jinja2 templates and the shared C runtime sources, installed as ``modeler.templates``."""
