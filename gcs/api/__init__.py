"""HTTP adapter of the station: FastAPI routes and their pydantic models."""
