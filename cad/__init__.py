"""flatcad's exact CAD / quantifier-elimination engine (no web or model dependencies)."""
