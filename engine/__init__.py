"""The engine: world, systems glue, plug-in API, recognition, geometry, input."""
