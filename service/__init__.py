"""HTTP service of flatcad: FastAPI application at ``service.app:app``."""
