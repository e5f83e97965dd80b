"""Tests for mcdwa.maps.images and mcdwa.maps.formats.

Fixtures are built in tmp_path, mostly with Pillow; PNG variants Pillow cannot
write (2/4-bit gray, 16-bit colour, interlacing, hand-made corruption) come from
the tiny unfiltered writer :func:`raw_png`. Expected occupancies are worked out
from nav2_map_server's rules in the comments next to each assertion. The real
Nav2 / MovingAI fixtures in ../shared/fixtures are read in place, never copied;
those tests skip when ../shared is absent.
"""

from __future__ import annotations

import io
import math
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
import yaml as pyyaml
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from mcdwa.maps.formats import (
    Scenario,
    load_map,
    load_scenario,
    nav2_occupancy,
    save_map_yaml,
    scenario_to_world,
)
from mcdwa.maps.grid import GridMap, MapError
from mcdwa.maps.images import decode_png, read_image, write_pgm, write_png
from mcdwa.maps.obstacles import MovingObstacle

SHARED_FIXTURES = Path(__file__).resolve().parents[2] / "shared" / "fixtures"


# ============================================================ fixture builders
def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def raw_png(width, height, color_type, depth, rows, *, trns=None, palette=None,
            interlace=0) -> bytes:
    """PNG bytes from packed scanlines, each stored with filter type 0 (None).

    With ``interlace=1`` the ``rows`` are the Adam7 passes' scanlines, in order.
    """
    out = b"\x89PNG\r\n\x1a\n" + _chunk(
        b"IHDR", struct.pack(">IIBBBBB", width, height, depth, color_type, 0, 0, interlace))
    if palette is not None:
        out += _chunk(b"PLTE", bytes(v for rgb in palette for v in rgb))
    if trns is not None:
        out += _chunk(b"tRNS", trns)
    data = b"".join(b"\0" + row for row in rows)
    return out + _chunk(b"IDAT", zlib.compress(data)) + _chunk(b"IEND", b"")


def pack_bits(values, depth: int) -> bytes:
    """One row of sub-byte samples, most significant bits first, zero-padded."""
    bits = "".join(format(v, f"0{depth}b") for v in values)
    bits += "0" * (-len(bits) % 8)
    return bytes(int(bits[i:i + 8], 2) for i in range(0, len(bits), 8))


def u16(*values: int) -> bytes:
    return struct.pack(f">{len(values)}H", *values)


def pil_bytes(image: Image.Image, fmt: str = "PNG", **options) -> bytes:
    buffer = io.BytesIO()
    image.save(buffer, format=fmt, **options)
    return buffer.getvalue()


def pixel_png(pixels) -> bytes:
    """A 2-row PNG (Pillow) whose two rows are both ``pixels`` (N, C) uint8, C = 1..4."""
    pixels = np.asarray(pixels, dtype=np.uint8)
    if pixels.ndim == 1:
        pixels = pixels[:, None]
    rows = np.stack([pixels, pixels])
    return pil_bytes(Image.fromarray(rows[:, :, 0] if rows.shape[2] == 1 else rows))


def palette_png(indices, palette, **options) -> bytes:
    """A palette PNG (Pillow) of ``indices`` (H, W); ``options`` go to ``Image.save``."""
    indices = np.asarray(indices, dtype=np.uint8)
    image = Image.new("P", indices.shape[::-1])
    image.putpalette([v for rgb in palette for v in rgb])
    image.putdata(indices.ravel().tolist())
    return pil_bytes(image, **options)


def write_nav2(tmp_path: Path, image_bytes: bytes, *, image="map.png", mode="trinary",
               negate="0", free="0.196", occupied="0.65", extra="") -> Path:
    """Write an image and a Nav2 map YAML for it; returns the YAML path."""
    (tmp_path / image).parent.mkdir(parents=True, exist_ok=True)
    (tmp_path / image).write_bytes(image_bytes)
    yaml = tmp_path / "map.yaml"
    yaml.write_text(f"image: {image}\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\n"
                    f"negate: {negate}\noccupied_thresh: {occupied}\nfree_thresh: {free}\n"
                    f"mode: {mode}\n{extra}")
    return yaml


def top_row(tmp_path: Path, pixels, **yaml) -> list[int]:
    """Occupancy of the image's top row (= map row H-1) for a 2-row image of ``pixels``."""
    grid = load_map(write_nav2(tmp_path, pixel_png(pixels), **yaml))
    assert np.array_equal(grid.occupancy[0], grid.occupancy[1])
    return grid.occupancy[-1].tolist()


def expect_error(call, path, *fragments) -> str:
    """``call()`` must raise MapError whose message names ``path`` and contains ``fragments``."""
    with pytest.raises(MapError) as info:
        call()
    message = str(info.value)
    assert str(path) in message, message
    for fragment in fragments:
        assert fragment in message, message
    return message


def read_bytes_as_image(tmp_path: Path, data: bytes, name: str = "a.img") -> np.ndarray:
    path = tmp_path / name
    path.write_bytes(data)
    return read_image(path)


# ======================================================================= PGM
def test_pgm_p5_8bit(tmp_path):
    image = read_bytes_as_image(tmp_path, b"P5\n3 2\n255\n" + bytes([0, 128, 255, 1, 2, 3]))
    assert image.shape == (2, 3, 1)
    np.testing.assert_allclose(image[:, :, 0], np.array([[0, 128, 255], [1, 2, 3]]) / 255)


def test_pgm_p2_with_comments_in_header(tmp_path):
    image = read_bytes_as_image(tmp_path, b"P2\n# made by hand\n3 # width\n# height next\n2\n"
                                          b"# maxval\n  1000\n0 500 1000\n 1 2 3\n")
    # maxval 1000 is rescaled to 16 bits: exact to one 16-bit quantum
    np.testing.assert_allclose(image[:, :, 0], np.array([[0, 500, 1000], [1, 2, 3]]) / 1000,
                               atol=0.5 / 65535)


def test_pgm_p5_16bit_big_endian_keeps_16_bits(tmp_path):
    image = read_bytes_as_image(tmp_path, b"P5 2 2 65535\n" + u16(0x0102, 0xFFFF, 0, 0x8000))
    np.testing.assert_array_equal(image[:, :, 0] * 65535, [[258, 65535], [0, 32768]])


@pytest.mark.parametrize(("content", "fragment"), [
    (b"P5\n3 2\n255\n" + bytes(5), "truncated"),
    (b"P2\n2 2\n10\n1 2 3 11\n", "corrupt or truncated"),
    (b"P5\n0 2\n255\n", "not a readable"),
    (b"P5\nabc\n", "corrupt"),
    (b"GIF89a....", "not a readable"),
    (b"", "not a readable"),
])
def test_image_errors_name_the_file(tmp_path, content, fragment):
    path = tmp_path / "bad.pgm"
    path.write_bytes(content)
    expect_error(lambda: read_image(path), path, fragment)


def test_read_image_missing_file(tmp_path):
    path = tmp_path / "nope.png"
    expect_error(lambda: read_image(path), path, "not found")


def test_read_image_pixel_limit_is_checked_before_decoding(tmp_path):
    path = tmp_path / "big.pgm"
    path.write_bytes(b"P5\n100 100\n255\n")  # refused before the (absent) data is read
    expect_error(lambda: read_image(path, max_pixels=9999), path, "exceeds the limit of 9999")
    one_row = raw_png(2000, 2001, 0, 8, [bytes(2000)])  # IHDR says 2001 rows, data has 1
    expect_error(lambda: decode_png(one_row, source="upload", max_pixels=4_000_000),
                 "upload", "2000 x 2001", "exceeds the limit of 4000000")


# ======================================================================= PNG
def test_png_gray8(tmp_path):
    image = read_bytes_as_image(tmp_path, pil_bytes(Image.fromarray(
        np.array([[0, 128, 255], [1, 2, 3]], dtype=np.uint8))))
    assert image.shape == (2, 3, 1)
    np.testing.assert_allclose(image[:, :, 0], np.array([[0, 128, 255], [1, 2, 3]]) / 255)


@pytest.mark.parametrize("depth", [1, 2, 4])
def test_png_gray_sub_byte_depths(tmp_path, depth):
    top = max_value = (1 << depth) - 1
    rows_values = [[0, top, 1, 0, top, 1, 0, top, 1, 0, top], [top] * 11]  # 11 px: padded rows
    data = raw_png(11, 2, 0, depth, [pack_bits(v, depth) for v in rows_values])
    np.testing.assert_allclose(read_bytes_as_image(tmp_path, data)[:, :, 0],
                               np.array(rows_values) / max_value)


def test_png_gray16_keeps_16_bits(tmp_path):
    data = pil_bytes(Image.fromarray(np.array([[0, 0xFFFF], [0x0102, 0x8000]], np.uint16)))
    np.testing.assert_array_equal(read_bytes_as_image(tmp_path, data)[:, :, 0] * 65535,
                                  [[0, 65535], [258, 32768]])


def test_png_rgb_rgba_gray_alpha(tmp_path):
    rgb = np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [10, 20, 30]]], np.uint8)
    np.testing.assert_allclose(read_bytes_as_image(tmp_path, pil_bytes(Image.fromarray(rgb)))
                               * 255, rgb)
    rgba = np.arange(1, 17, dtype=np.uint8).reshape(2, 2, 4)
    np.testing.assert_allclose(read_bytes_as_image(tmp_path, pil_bytes(Image.fromarray(rgba)))
                               * 255, rgba)
    gray_alpha = np.array([[[200, 255], [100, 0]]] * 2, np.uint8)
    image = read_bytes_as_image(tmp_path, pil_bytes(Image.fromarray(gray_alpha, mode="LA")))
    np.testing.assert_allclose(image * 255, gray_alpha)


def test_png_16bit_colour_is_reduced_to_its_high_bytes(tmp_path):
    # Pillow keeps the high byte of 16-bit RGB(A): 0x80FF -> 0x80, 0x0100 -> 0x01
    data = raw_png(1, 2, 6, 16, [u16(0xFFFF, 0x0100, 0x80FF, 0xFFFF)] * 2)
    np.testing.assert_allclose(read_bytes_as_image(tmp_path, data) * 255,
                               [[[255, 1, 128, 255]]] * 2)


def test_png_palette_with_trns(tmp_path):
    palette = [(255, 255, 255), (0, 0, 0), (205, 205, 205)]
    data = palette_png([[0, 1, 2], [2, 1, 0]], palette, transparency=bytes([255, 128]))
    image = read_bytes_as_image(tmp_path, data)  # entry 2 has no tRNS entry: opaque
    assert image.shape == (2, 3, 4)
    np.testing.assert_allclose(image[0] * 255, [[255, 255, 255, 255], [0, 0, 0, 128],
                                                [205, 205, 205, 255]])


@pytest.mark.parametrize("depth", [1, 2, 4])
def test_png_palette_sub_byte(tmp_path, depth):
    palette = [(10 * i, 255 - 16 * i, 3 * i) for i in range(1 << depth)]
    values = [i % (1 << depth) for i in range(7)]
    data = raw_png(7, 2, 3, depth, [pack_bits(values, depth)] * 2, palette=palette)
    image = read_bytes_as_image(tmp_path, data)
    assert image.shape == (2, 7, 3)
    np.testing.assert_allclose(image[1] * 255, [palette[v] for v in values])


def test_png_colour_key_transparency(tmp_path):
    gray = Image.fromarray(np.array([[7, 8, 7]] * 2, np.uint8))
    image = read_bytes_as_image(tmp_path, pil_bytes(gray, transparency=7))
    assert image.shape == (2, 3, 2)
    np.testing.assert_array_equal(image[0, :, 1], [0, 1, 0])
    rgb = Image.fromarray(np.array([[[1, 2, 3], [1, 2, 4]]] * 2, np.uint8))
    image = read_bytes_as_image(tmp_path, pil_bytes(rgb, transparency=(1, 2, 3)))
    np.testing.assert_array_equal(image[:, :, 3], [[0, 1], [0, 1]])
    # 2-bit gray: the key is a raw sample (1 of 0..3), not Pillow's rescaled 85
    image = read_bytes_as_image(tmp_path, raw_png(3, 1, 0, 2, [pack_bits([1, 2, 1], 2)],
                                                  trns=u16(1)))
    np.testing.assert_array_equal(image[0, :, 1], [0, 1, 0])
    # 16-bit gray: compared on all 16 bits
    image = read_bytes_as_image(tmp_path, raw_png(2, 1, 0, 16, [u16(258, 257)], trns=u16(258)))
    np.testing.assert_array_equal(image[0, :, 1], [0, 1])


def test_png_interlaced_is_read(tmp_path):
    # Adam7 on a 2 x 2 image: pass 1 = pixel (0, 0), pass 6 = (1, 0), pass 7 = row 1
    data = raw_png(2, 2, 0, 8, [bytes([10]), bytes([20]), bytes([30, 40])], interlace=1)
    np.testing.assert_array_equal(read_bytes_as_image(tmp_path, data)[:, :, 0] * 255,
                                  [[10, 20], [30, 40]])


@pytest.mark.parametrize("mode", ["L", "RGB", "P", "1"])
def test_bmp_is_read(tmp_path, mode):
    gray = np.array([[0, 255, 255], [255, 0, 255]], np.uint8)
    image = Image.fromarray(gray).convert(mode)
    read = read_bytes_as_image(tmp_path, pil_bytes(image, "BMP"), "a.bmp")
    np.testing.assert_allclose(read.mean(axis=2), gray / 255)


def test_png_errors_name_the_source(tmp_path):
    good = raw_png(2, 2, 0, 8, [bytes(2)] * 2)
    ihdr = struct.pack(">IIBBBBB", 200, 200, 8, 0, 0, 0, 0)
    noise = np.random.default_rng(0).integers(0, 256, (200, 200), dtype=np.uint8)
    noisy = raw_png(200, 200, 0, 8, [row.tobytes() for row in noise])
    cases = [
        (good[:20] + bytes([good[20] ^ 0xFF]) + good[21:], "not a readable"),  # IHDR CRC
        (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", b"not zlib")
         + _chunk(b"IEND", b""), "corrupt or truncated"),
        (noisy[:len(noisy) // 2], "truncated"),  # the file cut in the middle of IDAT
        (raw_png(2, 2, 2, 4, [bytes(1)] * 2), "not a readable"),  # bit depth 4 for RGB
    ]
    for data, fragment in cases:
        path = tmp_path / "bad.png"
        path.write_bytes(data)
        expect_error(lambda: read_image(path), path, fragment)  # noqa: B023
        expect_error(lambda: decode_png(data, source="upload.png"),  # noqa: B023
                     "upload.png", fragment)
    expect_error(lambda: decode_png(b"GIF89a", source="upload.png"), "upload.png", "not a PNG")


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_corrupt_png_fails_only_with_map_error(data):
    """Flip, cut or insert bytes of a valid PNG: the result decodes or raises MapError."""
    good = bytearray(pixel_png([[0, 10, 20], [200, 210, 220], [5, 6, 7]]))
    for _ in range(data.draw(st.integers(1, 4))):
        where = data.draw(st.integers(0, len(good) - 1))
        action = data.draw(st.sampled_from(["flip", "cut", "insert"]))
        if action == "flip":
            good[where] ^= data.draw(st.integers(1, 255))
        elif action == "cut":
            del good[where:]
            if not good:
                good = bytearray(b"\x89")
        else:
            good[where:where] = data.draw(st.binary(min_size=1, max_size=8))
    try:
        image = decode_png(bytes(good), source="fuzz.png")
    except MapError as exc:
        assert str(exc).startswith("fuzz.png:"), exc
    else:
        assert image.ndim == 3 and 0.0 <= image.min() and image.max() <= 1.0


# ===================================================================== writers
def test_write_png_and_pgm_round_trip_and_determinism(tmp_path):
    pixels = np.array([[0, 254, 205], [255, 1, 128]], dtype=np.uint8)
    first = write_png(tmp_path / "a.png", pixels).read_bytes()
    second = write_png(tmp_path / "b.png", pixels.copy()).read_bytes()
    assert first == second
    assert first[:8] == b"\x89PNG\r\n\x1a\n"
    assert first[12:29] == b"IHDR" + struct.pack(">IIBBBBB", 3, 2, 8, 0, 0, 0, 0)
    assert b"tIME" not in first and b"tEXt" not in first
    np.testing.assert_array_equal(np.rint(read_image(tmp_path / "a.png")[:, :, 0] * 255), pixels)
    pgm = write_pgm(tmp_path / "a.pgm", pixels).read_bytes()
    assert pgm == b"P5\n3 2\n255\n" + pixels.tobytes()
    np.testing.assert_array_equal(np.rint(read_image(tmp_path / "a.pgm")[:, :, 0] * 255), pixels)


@pytest.mark.parametrize("array", [np.zeros((2, 2), np.uint16), np.zeros((2, 2, 3), np.uint8),
                                   np.zeros((0, 2), np.uint8)])
def test_writers_reject_non_gray_u8(tmp_path, array):
    with pytest.raises(ValueError, match="uint8"):
        write_png(tmp_path / "a.png", array)
    with pytest.raises(ValueError, match="uint8"):
        write_pgm(tmp_path / "a.pgm", array)


# ================================================================ YAML (PyYAML)
def _nav2_yaml(tmp_path: Path, text: str) -> Path:
    (tmp_path / "map.png").write_bytes(pixel_png([0, 255]))
    yaml = tmp_path / "m.yaml"
    yaml.write_text(text)
    return yaml


def test_yaml_number_forms_that_yaml_cpp_reads(tmp_path):
    # PyYAML's YAML 1.1 floats need a dot and a signed exponent; map_server's yaml-cpp reads
    # all of these as numbers, so we do too
    yaml = _nav2_yaml(tmp_path, "image: map.png\nresolution: 5e-2\norigin: [-.5, 1.5e1, +2.]\n"
                                "negate: 0\noccupied_thresh: 65E-2\nfree_thresh: .196\n")
    grid = load_map(yaml)
    assert grid.resolution == 0.05 and grid.origin == (-0.5, 15.0, 2.0)


@pytest.mark.parametrize(("text", "fragments"), [
    ("image: map.png\nresolution: 0.1\norigin: [0, 0, 0\n", [":4:", "invalid YAML",
                                                              "flow sequence"]),
    ("image: map.png\nimage: other.png\n", [":2:", "duplicate key 'image'"]),
    ("origin: {x: 1, x: 2}\n", [":1:", "duplicate key 'x'"]),
    ("a: 1\n---\nb: 2\n", [":2:", "single document"]),
    ("image: !!python/object:os.system x\n", [":1:", "constructor"]),
    ("a: b: c\n", [":1:", "mapping values are not allowed"]),
    ("[1, 2]\n", ["must be a mapping", "a list"]),
    ("# nothing\n", ["must be a mapping", "empty document"]),
])
def test_yaml_errors_name_file_and_line(tmp_path, text, fragments):
    yaml = _nav2_yaml(tmp_path, text)
    expect_error(lambda: load_map(yaml), yaml, *fragments)


# ============================================================ Nav2 map YAMLs
def test_nav2_row_flip_single_top_left_pixel(tmp_path):
    # 4 x 3 image, white except its top-left pixel: image row 0 is the highest y
    rows = [bytes([0, 255, 255, 255]), bytes([255] * 4), bytes([255] * 4)]
    grid = load_map(write_nav2(tmp_path, raw_png(4, 3, 0, 8, rows)))
    expected = np.zeros((3, 4), dtype=np.int8)
    expected[2, 0] = 100  # occupancy[H-1, 0]
    np.testing.assert_array_equal(grid.occupancy, expected)
    assert grid.resolution == 0.1 and grid.origin == (0.0, 0.0, 0.0)
    assert grid.name == "map" and grid.description == ""
    assert grid.start is None and grid.goal is None and grid.moving_obstacles == ()
    assert grid.blocked[grid.world_to_cell(np.array([0.05, 0.25]))]  # world y near the top


def test_nav2_trinary_map_saver_values(tmp_path):
    # occ = 1 - v/255: 0 -> 1.0 > 0.65 occupied; 254 -> 0.0039 < 0.196 free;
    # 205 -> 50/255 = 0.19608, neither > 0.65 nor < 0.196: unknown
    assert top_row(tmp_path, [0, 254, 205, 255]) == [100, 0, -1, 0]


def test_nav2_trinary_threshold_boundaries_are_strict(tmp_path):
    # negate: occ = shade = v/255 exactly as a double for v = 51 (0.2) and 204 (0.8):
    # 50 -> 0.196 < 0.2 free; 51 -> 0.2 is not < 0.2: unknown; 204 -> 0.8 is not > 0.8:
    # unknown; 205 -> 0.804 > 0.8 occupied
    assert top_row(tmp_path, [50, 51, 204, 205], negate="1", free="0.2",
                   occupied="0.8") == [0, -1, -1, 100]


@pytest.mark.parametrize("negate", ["1", "true", "True", "yes", "2"])
def test_nav2_negate_true_forms(tmp_path, negate):
    # negated: white (shade 1 = occ 1) is occupied, black free, 205 -> occ 0.804 occupied
    assert top_row(tmp_path, [0, 255, 205], negate=negate) == [0, 100, 100]


@pytest.mark.parametrize("negate", ["0", "false", "no"])
def test_nav2_negate_false_forms(tmp_path, negate):
    assert top_row(tmp_path, [0, 255, 205], negate=negate) == [100, 0, -1]


def test_nav2_rgb_uses_channel_mean(tmp_path):
    # shade = mean(R, G, B)/255: red 1/3 -> occ 2/3 > 0.65 occupied; yellow and cyan
    # 2/3 -> occ 1/3 unknown; (200, 250, 255) mean 235 -> occ 20/255 = 0.078 free
    pixels = [[255, 0, 0], [255, 255, 0], [0, 255, 255], [200, 250, 255], [0, 0, 0]]
    assert top_row(tmp_path, pixels) == [100, -1, -1, 0, 100]


def test_nav2_trinary_averages_alpha_in(tmp_path):
    # trinary + alpha: shade = (R + G + B + A) / (4 * 255)
    # white transparent: 765/1020 = 0.75 -> occ 0.25 unknown; black transparent: occ 1
    # occupied; white opaque: free; white alpha 128: 893/1020 -> occ 0.1245 free;
    # black opaque: 255/1020 -> occ 0.75 occupied
    pixels = [[255, 255, 255, 0], [0, 0, 0, 0], [255, 255, 255, 255], [255, 255, 255, 128],
              [0, 0, 0, 255]]
    assert top_row(tmp_path, pixels) == [-1, 100, 0, 0, 100]
    # gray + alpha is the same with R = G = B = gray
    assert top_row(tmp_path, [[255, 0], [0, 0], [255, 255]]) == [-1, 100, 0]


def test_nav2_scale_mode_and_rint_halves_to_even(tmp_path):
    # negate, free 0.1, occupied 0.9: occ = v/255
    # 0 -> free; 255 and 230 (0.902) -> occupied; 127 -> (0.49804-0.1)/0.8*100 = 49.75 -> 50;
    # 51 -> (0.2-0.1)/(0.9-0.1)*100 is exactly 12.5 in doubles, std::rint -> 12 (not 13)
    assert (0.2 - 0.1) / (0.9 - 0.1) * 100.0 == 12.5
    assert top_row(tmp_path, [0, 255, 230, 127, 51], mode="scale", negate="1", free="0.1",
                   occupied="0.9") == [0, 100, 100, 50, 12]


def test_nav2_scale_rint_second_half_case(tmp_path):
    # negate, free 0, occupied 0.64: v = 102 -> occ 0.4 -> 0.4/0.64*100 = 62.5 -> rint 62
    assert (0.4 - 0.0) / (0.64 - 0.0) * 100.0 == 62.5
    assert top_row(tmp_path, [102, 0], mode="SCALE", negate="1", free="0.0",
                   occupied="0.64") == [62, 0]


def test_nav2_scale_mode_alpha_means_unknown(tmp_path):
    # any alpha < 255 -> unknown, even black; alpha is not averaged in: gray 128 opaque
    # -> occ 127/255 = 0.49804 -> (0.49804 - 0.196)/(0.65 - 0.196)*100 = 66.53 -> 67
    pixels = [[255, 255], [255, 254], [0, 0], [128, 255], [0, 255]]
    assert top_row(tmp_path, pixels, mode="scale") == [0, -1, -1, 67, 100]


def test_nav2_raw_mode(tmp_path):
    # raw: round(shade * 255) kept when in 0..100, else unknown; negate is ignored
    expected = [0, 1, 100, -1, -1]
    assert top_row(tmp_path, [0, 1, 100, 101, 255], mode="raw") == expected
    assert top_row(tmp_path, [0, 1, 100, 101, 255], mode="raw", negate="1") == expected
    # alpha plays no part in raw mode; RGB is averaged: (90, 100, 110) -> 100
    assert top_row(tmp_path, [[50, 0], [50, 255]], mode="raw") == [50, 50]
    assert top_row(tmp_path, [[90, 100, 110], [0, 0, 3]], mode="raw") == [100, 1]


def test_nav2_raw_mode_16bit_rounding(tmp_path):
    # shade * 255 = v / 257: 25700 -> 100; 25828 -> 100.498 -> 100; 25829 -> 100.502 -> 101 -> -1
    png = raw_png(3, 2, 0, 16, [u16(25700, 25828, 25829)] * 2)
    grid = load_map(write_nav2(tmp_path, png, mode="raw"))
    assert grid.occupancy[1].tolist() == [100, 100, -1]


def test_nav2_palette_png(tmp_path):
    palette = [(255, 255, 255), (0, 0, 0), (205, 205, 205)]
    rows = [bytes([0, 1, 2])] * 2
    grid = load_map(write_nav2(tmp_path, raw_png(3, 2, 3, 8, rows, palette=palette)))
    assert grid.occupancy[1].tolist() == [0, 100, -1]
    # with tRNS the image has alpha, averaged in (trinary): entry 0 (255*3+255)/1020 = 1 free;
    # entry 1 255/1020 -> occ 0.75 occupied; entry 2 transparent 615/1020 -> occ 0.397 unknown
    png = raw_png(3, 2, 3, 8, rows, palette=palette, trns=bytes([255, 255, 0]))
    grid = load_map(write_nav2(tmp_path, png))
    assert grid.occupancy[1].tolist() == [0, 100, -1]
    # scale mode: entry 2 is not opaque -> unknown regardless of its colour
    grid = load_map(write_nav2(tmp_path, png, mode="scale", free="0.1", occupied="0.15"))
    assert grid.occupancy[1].tolist() == [0, 100, -1]


def test_nav2_pgm_16bit_and_p2_images(tmp_path):
    # 16-bit: 0 -> occ 1 occupied; 65535 -> free; 32768 -> occ 0.49999 unknown
    (tmp_path / "m16.pgm").write_bytes(b"P5\n3 2\n65535\n" + u16(0, 65535, 32768) * 2)
    grid = load_map(write_nav2(tmp_path, (tmp_path / "m16.pgm").read_bytes(), image="m16.pgm"))
    assert grid.occupancy[1].tolist() == [100, 0, -1]
    p2 = b"P2\n# hand written\n3 2\n# comment\n255\n0 254 205\n254 254 0\n"
    grid = load_map(write_nav2(tmp_path, p2, image="sub/m.pgm"))  # relative to the YAML
    np.testing.assert_array_equal(grid.occupancy, [[0, 0, 100], [100, 0, -1]])


def test_nav2_absolute_image_path_mode_default_and_origin(tmp_path):
    image = tmp_path / "elsewhere" / "m.png"
    image.parent.mkdir()
    image.write_bytes(pixel_png([0, 255]))
    yaml = tmp_path / "a.yml"
    yaml.write_text(f"image: '{image}'\nresolution: 0.5\norigin: [1.5, -2.0]\nnegate: 0\n"
                    "occupied_thresh: 0.65\nfree_thresh: 0.196\n")  # no mode: trinary
    grid = load_map(str(yaml))
    assert grid.origin == (1.5, -2.0, 0.0)
    assert grid.resolution == 0.5
    assert grid.bounds == (1.5, -2.0, 2.5, -1.0)
    assert grid.occupancy.tolist() == [[100, 0], [100, 0]]


def test_nav2_project_keys_flow_and_block_styles(tmp_path):
    extra = ("name: 'Corridor # 1'\n"
             "description: \"two movers\\nand a goal\"\n"
             "start: [0.05, 0.05]\n"
             "goal: [0.35, 0.15]\n"
             "moving_obstacles:\n"
             "  - {start: [0.1, 0.1], end: [0.3, 0.1], speed: 0.2, radius: 0.05, phase: 0.5}\n"
             "  - {start: [0, 0], end: [0, 0.1]}\n")
    grid = load_map(write_nav2(tmp_path, pixel_png([255] * 4), extra=extra))
    assert grid.name == "Corridor # 1"
    assert grid.description == "two movers\nand a goal"
    assert grid.start == (0.05, 0.05, 0.0)
    assert grid.goal == (0.35, 0.15)
    assert grid.moving_obstacles == (
        MovingObstacle((0.1, 0.1), (0.3, 0.1), speed=0.2, radius=0.05, phase=0.5),
        MovingObstacle((0.0, 0.0), (0.0, 0.1)))
    yaml = tmp_path / "map.yaml"
    yaml.write_text(yaml.read_text().replace(
        "moving_obstacles:\n  - ", "moving_obstacles: [").replace(
        "}\n  - {", "}, {").replace("0.1]}\n", "0.1]}]\n") + "start2: ignored\n")
    assert load_map(yaml).moving_obstacles == grid.moving_obstacles


def test_nav2_json_map_file(tmp_path):
    (tmp_path / "m.png").write_bytes(pixel_png([0, 255]))
    yaml = tmp_path / "m.yaml"
    yaml.write_text('{"image": "m.png", "resolution": 0.25, "origin": [0, 0, 0.5],'
                    ' "negate": false, "occupied_thresh": 0.65, "free_thresh": 0.196,'
                    ' "start": [0.1, 0.1, 1.5], "moving_obstacles": []}\n')
    grid = load_map(yaml)
    assert grid.origin == (0.0, 0.0, 0.5) and grid.start == (0.1, 0.1, 1.5)
    assert grid.moving_obstacles == ()


BASE_YAML = {"image": "map.png", "resolution": "0.1", "origin": "[0, 0, 0]", "negate": "0",
             "occupied_thresh": "0.65", "free_thresh": "0.196"}


@pytest.mark.parametrize(("changes", "fragments"), [
    ({"image": None}, ["missing required field 'image'"]),
    ({"resolution": None}, ["missing required field 'resolution'"]),
    ({"origin": None}, ["missing required field 'origin'"]),
    ({"negate": None}, ["missing required field 'negate'"]),
    ({"free_thresh": None}, ["missing required field 'free_thresh'"]),
    ({"occupied_thresh": None}, ["missing required field 'occupied_thresh'"]),
    ({"image": "''"}, ["'image'", "non-empty"]),
    ({"image": "missing.png"}, ["'image'", "missing.png", "not found"]),
    ({"resolution": "0"}, ["'resolution'", "> 0"]),
    ({"resolution": "-0.1"}, ["'resolution'", "> 0"]),
    ({"resolution": ".inf"}, ["'resolution'", "finite"]),
    ({"resolution": "fine"}, ["'resolution'", "must be a number"]),
    ({"resolution": "true"}, ["'resolution'", "must be a number"]),
    ({"resolution": "1000"}, ["resolution", "outside"]),  # GridMap's own range check
    ({"origin": "[1]"}, ["'origin'", "[x, y, yaw]"]),
    ({"origin": "[1, 2, 3, 4]"}, ["'origin'"]),
    ({"origin": "[1, x, 3]"}, ["'origin'", "number"]),
    ({"origin": "[1, .nan, 3]"}, ["'origin'", "finite"]),
    ({"origin": "1.0"}, ["'origin'"]),
    ({"free_thresh": "0.7"}, ["'free_thresh'", "'occupied_thresh'"]),
    ({"free_thresh": "0.65"}, ["'free_thresh'", "0 <= free_thresh < occupied_thresh <= 1"]),
    ({"free_thresh": "-0.1"}, ["'free_thresh'"]),
    ({"occupied_thresh": "1.5"}, ["'occupied_thresh'"]),
    ({"mode": "fancy"}, ["'mode'", "fancy"]),
    ({"mode": "1"}, ["'mode'"]),
    ({"negate": "0.5"}, ["'negate'"]),
    ({"negate": "maybe"}, ["'negate'"]),
    ({"start": "[1]"}, ["'start'"]),
    ({"start": "[1, 2, 3, 4]"}, ["'start'"]),
    ({"goal": "[1, 2, 3]"}, ["'goal'", "[x, y]"]),
    ({"goal": "here"}, ["'goal'"]),
    ({"name": "5"}, ["'name'", "string"]),
    ({"description": "[a]"}, ["'description'", "string"]),
    ({"moving_obstacles": "{a: 1}"}, ["'moving_obstacles'", "list"]),
    ({"moving_obstacles": "[1]"}, ["'moving_obstacles[0]'", "mapping"]),
    ({"moving_obstacles": "[{start: [0, 0]}]"}, ["'moving_obstacles[0]'", "missing 'end'"]),
    ({"moving_obstacles": "[{start: [0, 0], end: [1, 1], sped: 1}]"},
     ["'moving_obstacles[0]'", "unknown keys ['sped']"]),
    ({"moving_obstacles": "[{start: [0, 0], end: [1]}]"}, ["'moving_obstacles[0].end'"]),
    ({"moving_obstacles": "[{start: [0, 0], end: [1, 1]}, {start: [0, 0], end: [1, 1], "
                          "radius: 0}]"}, ["'moving_obstacles[1]'", "radius"]),
    ({"moving_obstacles": "[{start: [0, 0], end: [1, 1], speed: x}]"},
     ["'moving_obstacles[0].speed'", "number"]),
])
def test_nav2_yaml_validation_errors_name_file_and_field(tmp_path, changes, fragments):
    (tmp_path / "map.png").write_bytes(pixel_png([0, 255]))
    fields = {**BASE_YAML, **changes}
    yaml = tmp_path / "bad.yaml"
    yaml.write_text("".join(f"{k}: {v}\n" for k, v in fields.items() if v is not None))
    expect_error(lambda: load_map(yaml), yaml, *fragments)


def test_nav2_bad_image_is_reported_with_both_files(tmp_path):
    yaml = write_nav2(tmp_path, b"P5\n3 2\n255\n\x00")  # named .png, really a truncated PGM
    message = expect_error(lambda: load_map(yaml), yaml, "'image' = 'map.png'", "truncated")
    assert str(tmp_path / "map.png") in message


def test_nav2_occupancy_function_directly():
    image = np.array([[[0.0], [1.0]], [[205 / 255], [1.0]]])  # (2, 2, 1), top row first
    np.testing.assert_array_equal(nav2_occupancy(image), [[100, 0], [-1, 0]])
    np.testing.assert_array_equal(nav2_occupancy(image[:, :, 0], negate=True), [[0, 100],
                                                                                [100, 100]])
    with pytest.raises(ValueError, match="mode"):
        nav2_occupancy(image, mode="binary")


# ======================================================= save / load round trip
def _sample_grid() -> GridMap:
    rng = np.random.default_rng(7)
    occupancy = rng.choice(np.array([0, 100, -1], dtype=np.int8), size=(7, 11))
    obstacles = (MovingObstacle((0.1, 0.2), (0.5, 0.25), speed=0.3, radius=0.05, phase=0.25),
                 MovingObstacle((0.3, 0.1), (0.3, 0.1), speed=0.0, radius=0.1))
    return GridMap(occupancy=occupancy, resolution=0.05, origin=(1.5, -2.25, 0.3),
                   name='Ünïcode "map"', description="line one\nline two: with # and \\",
                   start=(1.6, -2.2, math.pi / 2), goal=(1.9, -2.0),
                   moving_obstacles=obstacles)


@pytest.mark.parametrize("image_name", [None, "img.pgm", "sub.png"])
def test_save_load_round_trip(tmp_path, image_name):
    grid = _sample_grid()
    if image_name == "sub.png":
        (tmp_path / "pics").mkdir()
        image_name = "pics/sub.png"
    path = save_map_yaml(grid, tmp_path / "saved.yaml", image_name=image_name)
    loaded = load_map(path)
    np.testing.assert_array_equal(loaded.occupancy, grid.occupancy)
    assert loaded.resolution == grid.resolution and loaded.origin == grid.origin
    assert loaded.name == grid.name and loaded.description == grid.description
    assert loaded.start == grid.start and loaded.goal == grid.goal
    assert loaded.moving_obstacles == grid.moving_obstacles


def test_save_writes_nav2_pixels_and_deterministic_bytes(tmp_path):
    grid = GridMap.from_array(np.array([[0, 20, 21, 64], [65, 100, -1, 0]]), 0.1)
    (tmp_path / "a").mkdir()
    second_dir = tmp_path / "b"
    second_dir.mkdir()
    first = save_map_yaml(grid, tmp_path / "a" / "m.yaml")
    second = save_map_yaml(grid, second_dir / "m.yaml")
    assert first.read_bytes() == second.read_bytes()
    assert (first.parent / "m.png").read_bytes() == (second_dir / "m.png").read_bytes()
    # map_saver trinary: <= rint(0.196*100) = 20 -> 254, >= 65 -> 0, else (and -1) -> 205;
    # image top row = map row H-1
    pixels = np.rint(read_image(first.parent / "m.png")[:, :, 0] * 255)
    np.testing.assert_array_equal(pixels, [[0, 0, 205, 254], [254, 254, 205, 205]])
    np.testing.assert_array_equal(load_map(first).occupancy, [[0, 0, -1, -1], [100, 100, -1, 0]])
    text = first.read_text()
    assert "image: \"m.png\"\nmode: trinary\n" in text
    assert "free_thresh: 0.196\n" in text and "moving_obstacles: []\n" in text
    assert pyyaml.safe_load(text)["origin"] == [0.0, 0.0, 0.0]  # plain PyYAML reads it


def test_save_rejects_bad_names(tmp_path):
    grid = GridMap.from_array(np.zeros((2, 2), dtype=bool), 1.0)
    with pytest.raises(ValueError, match=".yaml"):
        save_map_yaml(grid, tmp_path / "m.json")
    with pytest.raises(ValueError, match="image_name"):
        save_map_yaml(grid, tmp_path / "m.yaml", image_name="m.jpg")
    with pytest.raises(ValueError, match="image_name"):
        save_map_yaml(grid, tmp_path / "m.yaml", image_name=str(tmp_path / "abs.png"))


# ================================================================== load_map
def test_load_map_array_and_bare_image(tmp_path):
    grid = load_map(np.array([[0, 100], [-1, 0]]), resolution=0.5)
    assert grid.resolution == 0.5 and grid.occupancy.tolist() == [[0, 100], [-1, 0]]
    with pytest.raises(MapError, match="resolution"):
        load_map(np.zeros((2, 2)))
    image = tmp_path / "bare.png"
    image.write_bytes(raw_png(2, 2, 0, 8, [bytes([0, 254]), bytes([205, 254])]))
    expect_error(lambda: load_map(image), image, "YAML")
    grid = load_map(image, resolution=0.2)
    assert grid.occupancy.tolist() == [[-1, 0], [100, 0]]  # flipped, 205 stays unknown
    assert grid.name == "bare" and grid.resolution == 0.2


def test_load_map_path_errors(tmp_path):
    missing = tmp_path / "nowhere.yaml"
    expect_error(lambda: load_map(missing), missing, "not found")
    expect_error(lambda: load_map(tmp_path / "x.map"), tmp_path / "x.map", "not found")
    other = tmp_path / "map.txt"
    other.write_text("hello")
    expect_error(lambda: load_map(other), other, "unsupported map file type '.txt'")
    yaml = write_nav2(tmp_path, pixel_png([0, 255]))
    expect_error(lambda: load_map(yaml, resolution=0.5), yaml, "resolution")
    directory = tmp_path / "dir.yaml"
    directory.mkdir()
    expect_error(lambda: load_map(directory), directory, "not a file")
    binary = tmp_path / "bin.yaml"
    binary.write_bytes(b"image: \xff\xfe\n")
    expect_error(lambda: load_map(binary), binary, "UTF-8")
    with pytest.raises(TypeError):
        load_map([[0, 1], [1, 0]], resolution=1.0)


# ==================================================================== MovingAI
SMALL_MAP = ("type octile\n"
             "height 3\n"
             "width 4\n"
             "map\n"
             "@...\n"
             ".GST\n"
             "OW..\n"
             "this trailing junk is ignored, @@@\n"
             "\n")


def test_movingai_map_flip_terrain_and_junk(tmp_path):
    path = tmp_path / "small.map"
    path.write_text(SMALL_MAP)
    grid = load_map(path, resolution=0.5)
    # file row 0 '@...' is the top (map row 2); '.', 'G', 'S' free; '@', 'O', 'T', 'W' blocked
    np.testing.assert_array_equal(grid.occupancy, [[100, 100, 0, 0],
                                                   [0, 0, 0, 100],
                                                   [100, 0, 0, 0]])
    assert grid.name == "small" and grid.origin == (0.0, 0.0, 0.0)
    assert grid.bounds == (0.0, 0.0, 2.0, 1.5)
    assert grid.blocked[grid.world_to_cell(np.array([0.25, 1.25]))]  # the '@', top-left
    assert load_map(path).resolution == 1.0


def test_movingai_crlf_and_blank_lines_in_header(tmp_path):
    path = tmp_path / "crlf.map"
    path.write_bytes(b"type octile\r\n\r\nwidth 2\r\nheight 2\r\nmap\r\n.@\r\n..  \r\n")
    assert load_map(path).occupancy.tolist() == [[0, 0], [0, 100]]


@pytest.mark.parametrize(("text", "fragments"), [
    ("", ["truncated header", "type octile"]),
    ("height 3\nwidth 4\nmap\n", [":1:", "expected 'type octile'"]),
    ("type grid\nheight 3\n", [":1:", "unsupported map type 'grid'"]),
    ("type octile\nwidth 4\nmap\n....\n", ["no 'height' line"]),
    ("type octile\nheight 3\nheight 3\n", [":3:", "expected 'height H'"]),
    ("type octile\nheight x\nwidth 4\nmap\n", [":2:", "positive integer"]),
    ("type octile\nheight 0\nwidth 4\nmap\n", [":2:", "positive integer"]),
    ("type octile\nheight 3\nwidth 4\n", ["truncated header", "'map'"]),
    ("type octile\nheight 3\nwidth 4\nsize 5\nmap\n", [":4:", "found 'size 5'"]),
    ("type octile\nheight 3\nwidth 4\nmap\n....\n....\n", ["expected 3 map rows", "only 2"]),
    ("type octile\nheight 3\nwidth 4\nmap\n....\n...\n....\n", [":6:", "row 2 has 3 char"]),
    ("type octile\nheight 3\nwidth 4\nmap\n....\n....\n..x.\n", [":7:", "'x'", "column 3"]),
    ("type octile\nheight 2\nwidth 2\nmap\n..\n\n", [":6:", "row 2 has 0 char"]),
])
def test_movingai_errors(tmp_path, text, fragments):
    path = tmp_path / "bad.map"
    path.write_text(text)
    expect_error(lambda: load_map(path), path, *fragments)


SMALL_SCEN = ("version 1\n"
              "0\tsmall.map\t4\t3\t0\t0\t3\t2\t3.82842712\n"
              "1\tsmall.map\t4\t3\t2\t1\t1\t1\t1.00000000\n")


def test_scenario_parsing_and_world_conversion(tmp_path):
    (tmp_path / "small.map").write_text(SMALL_MAP)
    path = tmp_path / "small.scen"
    path.write_text(SMALL_SCEN)
    scenarios = load_scenario(path)
    assert scenarios == [Scenario(0, "small.map", 4, 3, (0, 0), (3, 2), 3.82842712),
                         Scenario(1, "small.map", 4, 3, (2, 1), (1, 1), 1.0)]
    grid = load_map(tmp_path / "small.map", resolution=0.5)
    start, goal = scenario_to_world(scenarios[0], grid)
    # (x=0, y=0) is the file's top-left cell: map row 2, col 0 -> centre (0.25, 1.25);
    # (x=3, y=2) is the bottom-right cell: map row 0, col 3 -> centre (1.75, 0.25)
    np.testing.assert_allclose(start, [0.25, 1.25])
    np.testing.assert_allclose(goal, [1.75, 0.25])
    wrong = GridMap.from_array(np.zeros((4, 4), dtype=bool), 1.0, name="square")
    with pytest.raises(MapError, match="4 x 3"):
        scenario_to_world(scenarios[0], wrong)


@pytest.mark.parametrize(("text", "fragments"), [
    ("", ["empty scenario file"]),
    ("0\tsmall.map\t4\t3\t0\t0\t3\t2\t3.8\n", [":1:", "expected 'version 1'"]),
    ("version 2\n", [":1:", "unsupported scenario version '2'"]),
    ("version 1\n0\tsmall.map\t4\t3\t0\t0\t3\n", [":2:", "9 tab-separated fields", "found 7"]),
    ("version 1\n\n0\tsmall.map\t4\t3\t0\tzero\t3\t2\t1\n", [":3:", "integers"]),
    ("version 1\n0\tsmall.map\t4\t3\t4\t0\t3\t2\t1\n", [":2:", "start (4, 0) is outside"]),
    ("version 1\n0\tsmall.map\t4\t3\t0\t0\t3\t3\t1\n", [":2:", "goal (3, 3) is outside"]),
    ("version 1\n0\tsmall.map\t4\t3\t0\t0\t3\t2\tinf\n", [":2:", "optimal length"]),
])
def test_scenario_errors(tmp_path, text, fragments):
    path = tmp_path / "bad.scen"
    path.write_text(text)
    expect_error(lambda: load_scenario(path), path, *fragments)


def test_scenario_missing_file(tmp_path):
    expect_error(lambda: load_scenario(tmp_path / "no.scen"), tmp_path / "no.scen", "not found")


# ============================================= real fixtures in ../shared (read in place)
def _shared(subdir: str) -> Path:
    directory = SHARED_FIXTURES / subdir
    if not directory.is_dir():
        pytest.skip(f"shared fixtures not available ({directory} is absent)")
    return directory


def _expected_testmap(directory: Path) -> np.ndarray:
    # expected_occupancy.txt: 10 x 10, first listed row = the image's bottom row = map row 0
    return np.loadtxt(directory / "expected_occupancy.txt", comments="#", dtype=int)


def test_real_nav2_testmap_png():
    directory = _shared("nav2_testmap")
    grid = load_map(directory / "testmap.yaml")  # image: testmap.png (RGB, filtered)
    np.testing.assert_array_equal(grid.occupancy, _expected_testmap(directory))
    assert grid.resolution == 0.1 and grid.origin == (2.0, 3.0, 1.0)


def test_real_nav2_testmap_pgm(tmp_path):
    directory = _shared("nav2_testmap")
    yaml_text = (directory / "testmap.yaml").read_text()
    assert "testmap.png" in yaml_text
    yaml = tmp_path / "testmap_pgm.yaml"  # same settings, pointing at the fixture's PGM
    yaml.write_text(yaml_text.replace('"testmap.png"', f'"{directory / "testmap.pgm"}"'))
    grid = load_map(yaml)
    np.testing.assert_array_equal(grid.occupancy, _expected_testmap(directory))
    assert grid.resolution == 0.1 and grid.origin == (2.0, 3.0, 1.0)


MOVINGAI_MAPS = ["empty-32-32", "maze-32-32-2", "random-32-32-10", "room-32-32-4"]


@pytest.mark.parametrize("name", MOVINGAI_MAPS)
def test_real_movingai_maps_and_scenarios(name):
    directory = _shared("movingai")
    map_path = directory / f"{name}.map"
    grid = load_map(map_path)
    assert grid.shape == (32, 32) and grid.resolution == 1.0
    rows = map_path.read_text().splitlines()[4:36]
    assert grid.blocked.sum() == sum(row.count(c) for row in rows for c in "@OTW")
    assert grid.blocked[31, 0] == (rows[0][0] in "@OTW")  # file top-left -> map row H-1
    scenarios = load_scenario(directory / f"{name}-random-1.scen")
    assert scenarios
    naive_hits = 0
    for scenario in scenarios:
        assert scenario.map_name == map_path.name
        for point, (x, y) in zip(scenario_to_world(scenario, grid),
                                 (scenario.start, scenario.goal), strict=True):
            row, col = grid.world_to_cell(point)
            assert (row, col) == (31 - y, x)
            assert not grid.blocked[row, col], (scenario, point)
            naive_hits += bool(grid.blocked[y, x])  # what forgetting the flip would check
    assert naive_hits > 0 or grid.blocked.sum() == 0
