"""Names, chunk shapes and codecs of the store format (v1).

On disk (a zarr v3 directory store)::

    STORE/                         root group; attributes["fdtools"]: format, version, datasets, provenance
      <dataset>/                   one group per dataset; attributes["fdtools"]: kind, fps, units, ...
        frames        (N, C) float32   all frames of all sequences, chunked along time
        audio         (S,)   float32   mono 16 kHz PCM of all sequences
        timestamps    (N,)   float64   source time of each frame in seconds (NaN where unknown)
        valid         (N,)   uint8     1 where the frame holds source data, 0 where ingest filled it
                                       (tracking loss, a frame missing inside a sequence); see
                                       the sequence notes ("filled_frames") for how it was filled
        checksums/<a> (n_chunks,) uint32   CRC-32C of each chunk of array <a> (frames, audio,
                                       timestamps, valid): of the chunk's logical rows, as
                                       little-endian bytes, whatever codec or storage holds them
        sequences/    one 1-D array per column of the sequence table (n_seq rows)
        templates     (n_subj, V, 3) float32   per-subject neutral templates (vertex datasets)
        faces         (F, 3) int32             triangles (vertex datasets)
        regions/<r>   (k,) int64               vertex index sets (vertex datasets)
        stats/<s>     (C,) float64             exact per-channel mean, std, min, max
        stats_displacement/<s>                 the same over frames - template (vertex datasets)
        features/<key>/{data (M, D) float32, offsets (n_seq + 1) int64, names (n_seq,) str}

Frame i of a sequence is aligned to audio time i / fps, i.e. sample round(i * 16000 / fps).
"""

from __future__ import annotations

FORMAT_NAME = "fdtools-store"
DATASET_FORMAT_NAME = "fdtools-dataset"
FORMAT_VERSION = 1
ATTRS_KEY = "fdtools"
AUDIO_SAMPLE_RATE = 16_000

FRAMES = "frames"
AUDIO = "audio"
TIMESTAMPS = "timestamps"
VALID = "valid"
CHECKSUMS = "checksums"
CHECKSUMMED = (FRAMES, AUDIO, TIMESTAMPS, VALID)  # every bulk array carries per-chunk checksums
CHECKSUM_ALGORITHM = "crc32c"
SEQUENCES = "sequences"
TEMPLATES = "templates"
FACES = "faces"
REGIONS = "regions"
STATS = "stats"
STATS_DISPLACEMENT = "stats_displacement"
FEATURES = "features"
STAT_NAMES = ("mean", "std", "min", "max")

STRING_COLUMNS = ("name", "subject", "sentence", "labels", "source_file", "source_sha256", "audio_file", "notes")
INT_COLUMNS = ("frame_offset", "frame_count", "audio_offset", "audio_count", "audio_source_rate")
FLOAT_COLUMNS = ("fps",)
TABLE_COLUMNS = STRING_COLUMNS + INT_COLUMNS + FLOAT_COLUMNS
JSON_COLUMNS = ("labels", "notes")

# Target chunk sizes: ~32 MiB of frames, 8 s of audio. A local window read copies only its rows out of
# each chunk file, so larger chunks cost it nothing and save file opens: at BIWI size (119 frames per
# chunk) random 2 s windows read faster than per-sequence .npy memory maps, warm and cold, where 4 MiB
# chunks did not (docs/benchmarks.md). Remote reads fetch whole chunks, which bounds the size.
FRAME_CHUNK_BYTES = 32 << 20
AUDIO_CHUNK_SAMPLES = 8 * AUDIO_SAMPLE_RATE
MAX_FRAME_CHUNK_ROWS = 8192


def frame_chunk_rows(n_channels: int) -> int:
    """Rows per frames chunk: about 32 MiB, at least one frame, at most 8192."""
    return max(1, min(MAX_FRAME_CHUNK_ROWS, FRAME_CHUNK_BYTES // (4 * max(1, n_channels))))


def default_compressors():
    """No compression: float mesh and audio data shrink by only ~5 % under Blosc/Zstd (measured in
    benchmarks/bench_store.py) while compression halves write and window-read throughput."""
    return None
