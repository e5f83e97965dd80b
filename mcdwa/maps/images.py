"""Map image files through Pillow: PGM/PPM, PNG and BMP in, 8-bit gray PNG/PGM out.

Reading (:func:`read_image`, :func:`decode_png`) accepts what Nav2's
``map_server`` (GraphicsMagick) accepts in practice: PGM/PPM/PBM ``P1``-``P6``
(any ``maxval`` up to 65535), PNG of every colour type and bit depth (gray,
gray + alpha, RGB, RGBA, palette; 1/2/4/8/16 bits; interlaced or not;
``tRNS`` palette alpha and colour keys) and BMP. The pixel count is checked
from the header before any pixel data is decoded. Precision: 8-bit data and
16-bit gray keep every bit; Pillow reduces 16-bit gray + alpha, RGB and RGBA
PNGs to their high bytes (GraphicsMagick Q16 would keep 16 bits, so a pixel
within 1/255 of a threshold can be classified differently), and PGMs whose
``maxval`` is neither 255 nor 65535 are rescaled to 8 bits (``maxval`` < 256)
or 16 bits.

Writing (:func:`write_png`, :func:`write_pgm`) is 8-bit grayscale only (what
map files need) with deterministic bytes: fixed zlib level, no timestamps or
text chunks.

Every problem with a file raises :class:`~mcdwa.maps.grid.MapError` whose
message starts with the file name.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from mcdwa.maps.grid import MAX_CELLS, MapError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
READ_FORMATS = ("PNG", "PPM", "BMP")  # Pillow format names; PPM covers PBM/PGM/PPM
ZLIB_LEVEL = 9  # fixed so that written files are reproducible
_SUB_BYTE_GRAY = {"L;2": 85, "L;4": 17}  # Pillow scales 2/4-bit gray to 0..255 by these
_DECODE_ERRORS = (OSError, SyntaxError, ValueError, EOFError, IndexError, MemoryError)


def read_image(path: str | os.PathLike, *, max_pixels: int = MAX_CELLS) -> np.ndarray:
    """Decode a PGM/PPM, PNG or BMP file.

    The format is recognised from the file's contents, not its name.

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
        images are expanded to RGB (RGBA when they carry transparency); images
        with a ``tRNS`` colour key get an alpha channel that is 0 on the key.

    Raises
    ------
    MapError
        The file is missing or unreadable, is not one of the formats above, is
        too large, or is malformed or truncated.
    """
    source = str(path)
    try:
        with open(path, "rb") as handle:  # decoding errors become MapError inside _decode
            return _decode(handle, source, max_pixels, READ_FORMATS)
    except FileNotFoundError:
        raise MapError(f"{source}: image file not found") from None
    except OSError as exc:
        raise MapError(f"{source}: cannot read image file ({exc.strerror or exc})") from None


def decode_png(data: bytes, *, source: str = "<bytes>", max_pixels: int = MAX_CELLS) -> np.ndarray:
    """Decode PNG bytes into an (H, W, C) float array, as :func:`read_image` does.

    Parameters
    ----------
    data : bytes
        A whole PNG file.
    source : str
        Names the data in error messages.
    max_pixels : int
        Images with more pixels are refused from their header, before decompression.

    Returns
    -------
    image : ndarray of shape (H, W, C), float64 in [0, 1]
        See :func:`read_image`.

    Raises
    ------
    MapError
        Not a PNG, too large, malformed or truncated.
    """
    if not data.startswith(PNG_SIGNATURE):
        raise MapError(f"{source}: not a PNG image (bad signature)")
    return _decode(io.BytesIO(data), source, max_pixels, ("PNG",))


def decode_image(data: bytes, *, source: str = "<bytes>",
                 max_pixels: int = MAX_CELLS) -> np.ndarray:
    """Decode PGM/PPM, PNG or BMP bytes (recognised from their contents), as
    :func:`read_image` decodes a file; MapError naming ``source`` otherwise."""
    return _decode(io.BytesIO(data), source, max_pixels, READ_FORMATS)


def write_png(path: str | os.PathLike, array: np.ndarray) -> Path:
    """Write an 8-bit grayscale PNG with deterministic bytes (see :func:`write_pgm`)."""
    return _write_gray(path, array, format="PNG", compress_level=ZLIB_LEVEL)


def write_pgm(path: str | os.PathLike, array: np.ndarray) -> Path:
    """Write an 8-bit binary PGM (``P5``, maxval 255).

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
    return _write_gray(path, array, format="PPM")


def _write_gray(path: str | os.PathLike, array: np.ndarray, **save_options) -> Path:
    path = Path(path)
    Image.fromarray(_check_gray_u8(array)).save(path, **save_options)
    return path


# ------------------------------------------------------------------ helpers
def _decode(handle, source: str, max_pixels: int, formats: tuple[str, ...]) -> np.ndarray:
    """Open lazily, check the size, decode, and convert to floats; Pillow errors -> MapError."""
    try:
        with Image.open(handle, formats=formats) as image:
            width, height = image.size
            if width * height > max_pixels:
                raise MapError(f"{source}: image of {width} x {height} pixels exceeds the limit "
                               f"of {max_pixels} pixels")
            rawmode = image.tile[0].args if image.tile else None
            image.load()
            return _to_float(image, rawmode, source)
    except MapError:
        raise
    except UnidentifiedImageError:
        raise MapError(f"{source}: not a readable {'/'.join(formats)} image (unknown format, "
                       "or a corrupt header)") from None
    except Image.DecompressionBombError as exc:
        raise MapError(f"{source}: image exceeds the limit of {max_pixels} pixels "
                       f"({exc})") from None
    except _DECODE_ERRORS as exc:
        raise MapError(f"{source}: corrupt or truncated image ({exc})") from None


def _to_float(image: Image.Image, rawmode, source: str) -> np.ndarray:
    """A decoded Pillow image -> ndarray of shape (H, W, C), float64 in [0, 1]."""
    key = image.info.get("transparency")
    if image.mode in ("P", "PA"):  # expand the palette (and its tRNS alpha)
        image = image.convert("RGBA" if image.mode == "PA" or key is not None else "RGB")
        key = None
    mode = image.mode
    if mode == "1":
        samples, max_value = np.asarray(image, dtype=np.uint8), 1  # 1-bit: 0 / 1
    elif mode in ("I;16", "I;16B", "I;16L", "I"):  # 16-bit gray (Pillow scales to 0..65535)
        samples, max_value = np.asarray(image).astype(np.uint16), 65535
    elif mode in ("L", "LA", "RGB", "RGBA"):
        samples, max_value = np.asarray(image), 255
        if key is not None and isinstance(key, int) and rawmode in _SUB_BYTE_GRAY:
            key *= _SUB_BYTE_GRAY[rawmode]
        if key is not None and rawmode == "RGB;16B":  # reduced to high bytes, as the samples
            key = tuple(k >> 8 for k in key)
    else:
        raise MapError(f"{source}: unsupported image mode {mode!r} (expected gray, gray + "
                       "alpha, RGB, RGBA or palette)")
    samples = samples.reshape(*samples.shape[:2], -1)
    image_float = samples.astype(np.float64)
    image_float /= max_value
    if key is not None and samples.shape[2] in (1, 3):  # tRNS colour key -> alpha channel
        opaque = np.any(samples != np.reshape(key, -1), axis=2)
        image_float = np.concatenate([image_float, opaque[:, :, None]], axis=2)
    return image_float


def _check_gray_u8(array: np.ndarray) -> np.ndarray:
    pixels = np.asarray(array)
    if pixels.dtype != np.uint8 or pixels.ndim != 2 or 0 in pixels.shape:
        raise ValueError("image must be a non-empty (H, W) uint8 array, got "
                         f"{pixels.dtype} array of shape {pixels.shape}")
    return np.ascontiguousarray(pixels)
