"""Pure geometry: rigid transforms, camera models, curves. No I/O, no GL."""
