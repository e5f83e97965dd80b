"""A tiny image codec for map files: PGM and PNG, standard library + numpy only.

Reading covers what map images use in practice:

* PGM ``P5`` (binary) and ``P2`` (ASCII), ``#`` comments anywhere in the
  header, ``maxval`` up to 65535 (two bytes per sample, big-endian, in P5);
* PNG without interlacing, colour types 0 (gray), 2 (RGB), 3 (palette, with
  ``tRNS`` transparency), 4 (gray + alpha) and 6 (RGBA), every bit depth the
  PNG specification allows for the colour type (1/2/4/8/16), all five
  scanline filters, ``tRNS`` colour keys for gray and RGB images. Chunk CRCs
  are checked; ancillary chunks (``gAMA``, ``pHYs``, ``tEXt``, ...) are
  ignored.

Writing is limited to 8-bit grayscale (what map files need) and is
byte-for-byte deterministic: fixed zlib level, filter type 0, no timestamps
or text chunks.

Every problem with a file raises :class:`~mcdwa.maps.grid.MapError` with a message
that starts with the file name.
"""

from __future__ import annotations

import os
import re
import struct
import zlib
from pathlib import Path
from types import MappingProxyType

import numpy as np

from mcdwa.maps.grid import MAX_CELLS, MapError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
ZLIB_LEVEL = 9  # fixed so that written files are reproducible

# colour type -> (samples per pixel, allowed bit depths), PNG spec table 11.1
_PNG_COLOR_TYPES = MappingProxyType({
    0: (1, (1, 2, 4, 8, 16)),
    2: (3, (8, 16)),
    3: (1, (1, 2, 4, 8)),
    4: (2, (8, 16)),
    6: (4, (8, 16)),
})
_PNM_WHITESPACE = b" \t\n\r\v\f"
_PNM_COMMENT = re.compile(rb"#[^\n\r]*")


def read_image(path: str | os.PathLike, *, max_pixels: int = MAX_CELLS) -> np.ndarray:
    """Decode a PGM (P2/P5) or PNG file.

    The format is recognised from the file's magic bytes, not its name.

    Parameters
    ----------
    path : str or path-like
        Image file.
    max_pixels : int
        Images with more pixels are refused before their data is decoded.

    Returns
    -------
    image : ndarray of shape (H, W, C), float64 in [0, 1]
        Row 0 is the image's top row, as stored in the file. ``C`` is 1 (gray),
        2 (gray + alpha), 3 (RGB) or 4 (RGBA); alpha 1 means opaque. Palette
        images are expanded to RGB (RGBA when they carry ``tRNS``), images with
        a ``tRNS`` colour key get an alpha channel that is 0 on the key colour.

    Raises
    ------
    MapError
        The file is missing or unreadable, is neither PNG nor PGM, or is
        malformed, truncated or unsupported (e.g. an interlaced PNG).
    """
    source = str(path)
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise MapError(f"{source}: image file not found") from None
    except OSError as exc:
        raise MapError(f"{source}: cannot read image file ({exc.strerror or exc})") from None
    if data.startswith(PNG_SIGNATURE):
        return _decode_png(data, source, max_pixels)
    if data[:2] in (b"P5", b"P2"):
        return _decode_pgm(data, source, max_pixels)
    raise MapError(f"{source}: not a PNG or PGM (P2/P5) image: the file starts with "
                   f"{data[:8]!r}")


def decode_png(data: bytes, *, source: str = "<bytes>", max_pixels: int = MAX_CELLS) -> np.ndarray:
    """Decode PNG bytes into an (H, W, C) float array (the formats :func:`read_image` reads).

    ``source`` names the data in error messages; images over ``max_pixels`` are refused
    from their header, before decompression.
    """
    return _decode_png(data, source, max_pixels)


def write_png(path: str | os.PathLike, array: np.ndarray) -> Path:
    """Write an 8-bit grayscale PNG with deterministic bytes.

    Parameters
    ----------
    path : str or path-like
        Output file (overwritten).
    array : ndarray of shape (H, W), uint8
        Gray values; row 0 becomes the image's top row.

    Returns
    -------
    path : Path
        The written file.
    """
    pixels = _check_gray_u8(array)
    height, width = pixels.shape
    scanlines = np.zeros((height, width + 1), dtype=np.uint8)  # column 0: filter type 0 (None)
    scanlines[:, 1:] = pixels
    header = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    data = b"".join([
        PNG_SIGNATURE,
        _png_chunk(b"IHDR", header),
        _png_chunk(b"IDAT", zlib.compress(scanlines.tobytes(), ZLIB_LEVEL)),
        _png_chunk(b"IEND", b""),
    ])
    path = Path(path)
    path.write_bytes(data)
    return path


def write_pgm(path: str | os.PathLike, array: np.ndarray) -> Path:
    """Write an 8-bit binary PGM (P5, maxval 255).

    Parameters
    ----------
    path : str or path-like
        Output file (overwritten).
    array : ndarray of shape (H, W), uint8
        Gray values; row 0 becomes the image's top row.

    Returns
    -------
    path : Path
        The written file.
    """
    pixels = _check_gray_u8(array)
    height, width = pixels.shape
    path = Path(path)
    path.write_bytes(b"P5\n%d %d\n255\n" % (width, height) + pixels.tobytes())
    return path


# ---------------------------------------------------------------------- PGM
def _decode_pgm(data: bytes, source: str, max_pixels: int) -> np.ndarray:
    """Decode P5 / P2 bytes into an (H, W, 1) float array."""
    magic = data[:2]
    if len(data) < 3 or (data[2] not in _PNM_WHITESPACE and data[2] != ord("#")):
        raise MapError(f"{source}: malformed PGM header: no whitespace after {magic.decode()}")
    pos = 2
    fields = []
    for name in ("width", "height", "maxval"):
        value, pos = _pnm_header_int(data, pos, name, source)
        fields.append(value)
    width, height, maxval = fields
    if width < 1 or height < 1:
        raise MapError(f"{source}: PGM size {width} x {height} is empty")
    if not 1 <= maxval <= 65535:
        raise MapError(f"{source}: PGM maxval {maxval} is outside 1..65535")
    _check_pixel_count(width, height, max_pixels, source)
    count = width * height
    if magic == b"P5":
        if pos >= len(data) or data[pos] not in _PNM_WHITESPACE:
            raise MapError(f"{source}: truncated PGM: no whitespace byte after maxval")
        pos += 1  # exactly one whitespace byte separates the header from the samples
        sample_bytes = 1 if maxval < 256 else 2
        need = count * sample_bytes
        raw = data[pos:pos + need]
        if len(raw) < need:
            raise MapError(f"{source}: truncated PGM: {need} bytes of pixel data expected, "
                           f"{len(raw)} found")
        samples = np.frombuffer(raw, dtype=np.uint8 if sample_bytes == 1 else ">u2")
    else:
        tokens = _PNM_COMMENT.sub(b" ", data[pos:]).split()
        if len(tokens) < count:
            raise MapError(f"{source}: truncated PGM: {count} samples expected, "
                           f"{len(tokens)} found")
        tokens = tokens[:count]
        bad = next((t for t in tokens if not (t.isdigit() and len(t) <= 9)), None)
        if bad is not None:
            problem = "is too large" if bad.isdigit() else "is not a non-negative integer"
            raise MapError(f"{source}: PGM sample {bad[:20].decode('latin-1')!r} {problem}")
        samples = np.array(tokens).astype(np.int64)
    if samples.max() > maxval:
        raise MapError(f"{source}: PGM sample {int(samples.max())} exceeds maxval {maxval}")
    return (samples.astype(np.float64) / maxval).reshape(height, width, 1)


def _pnm_header_int(data: bytes, pos: int, name: str, source: str) -> tuple[int, int]:
    """Read one decimal header field, skipping whitespace and ``#`` comments before it."""
    size = len(data)
    while pos < size:
        if data[pos] in _PNM_WHITESPACE:
            pos += 1
        elif data[pos] == ord("#"):
            while pos < size and data[pos] not in b"\n\r":
                pos += 1
        else:
            break
    start = pos
    while pos < size and 48 <= data[pos] <= 57:  # ASCII digits
        pos += 1
    if pos == start:
        if pos >= size:
            raise MapError(f"{source}: truncated PGM header: missing {name}")
        raise MapError(f"{source}: malformed PGM header: expected {name}, "
                       f"found {data[pos:pos + 10]!r}")
    if pos < size and data[pos] not in _PNM_WHITESPACE and data[pos] != ord("#"):
        raise MapError(f"{source}: malformed PGM header: {name} "
                       f"{data[start:pos + 1].decode('latin-1')!r} is not an integer")
    if pos - start > 9:
        raise MapError(f"{source}: PGM {name} {data[start:pos].decode()} is too large")
    return int(data[start:pos]), pos


# ---------------------------------------------------------------------- PNG
def _decode_png(data: bytes, source: str, max_pixels: int) -> np.ndarray:
    """Decode PNG bytes into an (H, W, C) float array."""
    header = None
    palette = None
    transparency = None
    idat: list[bytes] = []
    pos = len(PNG_SIGNATURE)
    while True:
        if pos + 8 > len(data):
            raise MapError(f"{source}: truncated PNG: the file ends before the IEND chunk")
        length, chunk_type = struct.unpack(">I4s", data[pos:pos + 8])
        name = chunk_type.decode("latin-1")
        if not chunk_type.isalpha():
            raise MapError(f"{source}: corrupt PNG: invalid chunk type {chunk_type!r}")
        end = pos + 12 + length
        if end > len(data):
            raise MapError(f"{source}: truncated PNG: chunk {name} needs {length} bytes, "
                           f"only {max(len(data) - pos - 12, 0)} left")
        body = data[pos + 8:pos + 8 + length]
        (crc,) = struct.unpack(">I", data[end - 4:end])
        if zlib.crc32(chunk_type + body) != crc:
            raise MapError(f"{source}: corrupt PNG: CRC mismatch in chunk {name}")
        pos = end
        if header is None and chunk_type != b"IHDR":
            raise MapError(f"{source}: corrupt PNG: first chunk is {name}, not IHDR")
        if chunk_type == b"IHDR":
            if header is not None:
                raise MapError(f"{source}: corrupt PNG: duplicate IHDR chunk")
            header = _parse_ihdr(body, source, max_pixels)
        elif chunk_type == b"PLTE":
            if length == 0 or length % 3 or length > 768:
                raise MapError(f"{source}: corrupt PNG: PLTE chunk of {length} bytes")
            palette = np.frombuffer(body, dtype=np.uint8).reshape(-1, 3)
        elif chunk_type == b"tRNS":
            transparency = body
        elif chunk_type == b"IDAT":
            idat.append(body)
        elif chunk_type == b"IEND":
            break
        elif not chunk_type[0] & 0x20:  # upper-case first letter: critical chunk
            raise MapError(f"{source}: unsupported critical PNG chunk {name}")
    width, height, depth, color_type = header
    if not idat:
        raise MapError(f"{source}: corrupt PNG: no IDAT chunk")
    if color_type == 3 and palette is None:
        raise MapError(f"{source}: corrupt PNG: palette image without PLTE chunk")

    channels = _PNG_COLOR_TYPES[color_type][0]
    bits_per_pixel = channels * depth
    row_bytes = (width * bits_per_pixel + 7) // 8
    expected = height * (row_bytes + 1)
    try:
        raw = zlib.decompressobj().decompress(b"".join(idat), expected)
    except zlib.error as exc:
        raise MapError(f"{source}: corrupt PNG image data ({exc})") from None
    if len(raw) < expected:
        raise MapError(f"{source}: truncated PNG image data: {expected} bytes expected, "
                       f"{len(raw)} decoded")
    scanlines = _unfilter(raw, height, row_bytes, max(1, bits_per_pixel // 8), source)
    samples = _unpack_samples(scanlines, width, channels, depth)  # (H, W, channels) ints
    return _to_float(samples, depth, color_type, palette, transparency, source)


def _parse_ihdr(body: bytes, source: str, max_pixels: int) -> tuple[int, int, int, int]:
    """Validate IHDR; returns (width, height, bit depth, colour type)."""
    if len(body) != 13:
        raise MapError(f"{source}: corrupt PNG: IHDR chunk of {len(body)} bytes, expected 13")
    width, height, depth, color_type, compression, filter_method, interlace = struct.unpack(
        ">IIBBBBB", body)
    if width == 0 or height == 0:
        raise MapError(f"{source}: PNG size {width} x {height} is empty")
    if color_type not in _PNG_COLOR_TYPES:
        raise MapError(f"{source}: invalid PNG colour type {color_type}")
    if depth not in _PNG_COLOR_TYPES[color_type][1]:
        raise MapError(f"{source}: invalid PNG bit depth {depth} for colour type {color_type}")
    if compression != 0 or filter_method != 0:
        raise MapError(f"{source}: unsupported PNG compression/filter method "
                       f"{compression}/{filter_method}")
    if interlace == 1:
        raise MapError(f"{source}: interlaced (Adam7) PNG is not supported; "
                       "save the image without interlacing")
    if interlace != 0:
        raise MapError(f"{source}: invalid PNG interlace method {interlace}")
    _check_pixel_count(width, height, max_pixels, source)
    return width, height, depth, color_type


def _unfilter(raw: bytes, height: int, row_bytes: int, bpp: int, source: str) -> np.ndarray:
    """Undo the per-scanline PNG filters.

    Parameters
    ----------
    raw : bytes
        Decompressed image data, at least ``height * (row_bytes + 1)`` bytes.
    bpp : int
        Bytes per complete pixel, at least 1 (the filters' left-neighbour distance).

    Returns
    -------
    scanlines : ndarray of shape (height, row_bytes), uint8
    """
    rows = np.frombuffer(raw, dtype=np.uint8, count=height * (row_bytes + 1))
    rows = rows.reshape(height, row_bytes + 1)
    filters = rows[:, 0]
    if filters.max() > 4:
        bad_row = int(np.argmax(filters > 4))
        raise MapError(f"{source}: corrupt PNG: invalid filter type {int(filters[bad_row])} "
                       f"on row {bad_row}")
    out = np.empty((height, row_bytes), dtype=np.uint8)
    previous = np.zeros(row_bytes, dtype=np.uint8)
    for r in range(height):
        line = rows[r, 1:]
        kind = filters[r]
        if kind == 0:  # None
            current = line
        elif kind == 1:  # Sub: running sum of bytes bpp apart (uint8 wraps mod 256)
            current = np.cumsum(line.reshape(-1, bpp), axis=0, dtype=np.uint8).reshape(-1)
        elif kind == 2:  # Up
            current = line + previous
        elif kind == 3:  # Average
            current = _undo_average(line, previous, bpp)
        else:  # Paeth
            current = _undo_paeth(line, previous, bpp)
        out[r] = current
        previous = out[r]
    return out


def _undo_average(line: np.ndarray, previous: np.ndarray, bpp: int) -> np.ndarray:
    """Average filter: x = f + floor((left + up) / 2), sequential along the row."""
    cur = bytearray(line.tobytes())
    up = previous.tobytes()
    for i in range(min(bpp, len(cur))):
        cur[i] = (cur[i] + (up[i] >> 1)) & 0xFF
    for i in range(bpp, len(cur)):
        cur[i] = (cur[i] + ((cur[i - bpp] + up[i]) >> 1)) & 0xFF
    return np.frombuffer(bytes(cur), dtype=np.uint8)


def _undo_paeth(line: np.ndarray, previous: np.ndarray, bpp: int) -> np.ndarray:
    """Paeth filter: x = f + the neighbour (left, up, up-left) closest to left + up - up-left."""
    cur = bytearray(line.tobytes())
    up = previous.tobytes()
    for i in range(min(bpp, len(cur))):  # no left neighbours: the predictor is `up`
        cur[i] = (cur[i] + up[i]) & 0xFF
    for i in range(bpp, len(cur)):
        a, b, c = cur[i - bpp], up[i], up[i - bpp]
        pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
        if pa <= pb and pa <= pc:
            predictor = a
        elif pb <= pc:
            predictor = b
        else:
            predictor = c
        cur[i] = (cur[i] + predictor) & 0xFF
    return np.frombuffer(bytes(cur), dtype=np.uint8)


def _unpack_samples(scanlines: np.ndarray, width: int, channels: int,
                    depth: int) -> np.ndarray:
    """Split scanline bytes into samples, ndarray of shape (H, W, channels), integers."""
    height = scanlines.shape[0]
    if depth == 8:
        samples = scanlines
    elif depth == 16:
        samples = scanlines.view(">u2")
    else:  # 1, 2 or 4 bits, most significant bits first; rows are padded to whole bytes
        shifts = np.arange(8 - depth, -1, -depth, dtype=np.uint8)
        samples = (scanlines[:, :, None] >> shifts) & ((1 << depth) - 1)
        samples = samples.reshape(height, -1)[:, :width * channels]
    return samples.reshape(height, width, channels)


def _to_float(samples: np.ndarray, depth: int, color_type: int, palette: np.ndarray | None,
              transparency: bytes | None, source: str) -> np.ndarray:
    """Expand palettes / colour keys and scale samples to [0, 1]."""
    if color_type == 3:
        index = samples[:, :, 0]
        if int(index.max()) >= len(palette):
            raise MapError(f"{source}: corrupt PNG: palette index {int(index.max())} but only "
                           f"{len(palette)} palette entries")
        if transparency is None:
            return palette[index].astype(np.float64) / 255.0
        if len(transparency) > len(palette):
            raise MapError(f"{source}: corrupt PNG: tRNS has {len(transparency)} entries, "
                           f"palette only {len(palette)}")
        alpha = np.full(len(palette), 255, dtype=np.uint8)
        alpha[:len(transparency)] = np.frombuffer(transparency, dtype=np.uint8)
        rgba = np.concatenate([palette, alpha[:, None]], axis=1)
        return rgba[index].astype(np.float64) / 255.0
    max_value = float((1 << depth) - 1)
    image = samples.astype(np.float64) / max_value
    key_size = {0: 2, 2: 6}.get(color_type)
    if transparency is not None and key_size is not None:  # colour-key transparency
        if len(transparency) != key_size:
            raise MapError(f"{source}: corrupt PNG: tRNS chunk of {len(transparency)} bytes "
                           f"for colour type {color_type}, expected {key_size}")
        key = np.array(struct.unpack(f">{key_size // 2}H", transparency))
        opaque = np.any(samples != key, axis=2)
        image = np.concatenate([image, opaque[:, :, None].astype(np.float64)], axis=2)
    return image


def _png_chunk(chunk_type: bytes, body: bytes) -> bytes:
    """Length + type + body + CRC."""
    return (struct.pack(">I", len(body)) + chunk_type + body
            + struct.pack(">I", zlib.crc32(chunk_type + body)))


# ------------------------------------------------------------------ helpers
def _check_pixel_count(width: int, height: int, max_pixels: int, source: str) -> None:
    if width * height > max_pixels:
        raise MapError(f"{source}: image of {width} x {height} pixels exceeds the limit of "
                       f"{max_pixels} pixels")


def _check_gray_u8(array: np.ndarray) -> np.ndarray:
    pixels = np.asarray(array)
    if pixels.dtype != np.uint8 or pixels.ndim != 2 or 0 in pixels.shape:
        raise ValueError("image must be a non-empty (H, W) uint8 array, got "
                         f"{pixels.dtype} array of shape {pixels.shape}")
    return np.ascontiguousarray(pixels)
