"""The sequence folder format: layout and format version, named streams, meta.json, folders, reading.

- `layout`: folder and file names (`SequenceLayout`), `FORMAT`, `FORMAT_VERSION`.
- `streams`: the per-frame output streams (`STREAMS`): pattern, encoding, decoding, when written.
- `meta`: building and reading meta.json, the content key of a config.
- `dirs`: writable probe, prepare / resume / overwrite, temp-file cleanup, cache state.
- `reader`: `open_sequence(path)` -> `Sequence` with the camera stored in meta.json.
"""

from synth.sequence.layout import BACK_STREAM_DIR, FORMAT, FORMAT_VERSION, SequenceLayout
from synth.sequence.reader import Sequence, open_sequence
from synth.sequence.streams import INDEX_WIDTH, STREAMS, FrameLayers, Stream, StreamOptions

__all__ = ["BACK_STREAM_DIR", "FORMAT", "FORMAT_VERSION", "INDEX_WIDTH", "STREAMS", "FrameLayers", "Sequence",
           "SequenceLayout", "Stream", "StreamOptions", "open_sequence"]
