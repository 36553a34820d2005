"""Flat-system models and the builder of control-point constraint systems (depends on bezier and cad)."""
