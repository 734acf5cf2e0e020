"""Pure geometry for procedural generation (numpy, shapely, scipy, manifold3d); see
docs/generation.md.

- `polygon`: 2-D outline helpers (orientation: CCW seen from above = right-hand rule about +Y)
- `fitting`: rectangle (rotating calipers), direct least-squares ellipse, freeform outline from
  corner/line/curve labels, fallback corner finder
- `strokes`: top outline / downward strokes / facade tilts / roof profile directions
- `csg`: manifold3d helpers and Manifold -> engine Mesh with a material per face
- `facade`: the CGA-like facade split grammar (floors, tiles, windows, doors, sills)
- `roofs`, `stairs`: roof solids and switchback stairs
- `synth`: synthetic noisy strokes for tests and benchmarks
"""
