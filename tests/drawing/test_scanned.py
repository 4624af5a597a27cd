"""Scanner cleanups on a synthetic scanned sheet: known skew, frame, title block, lamp gradient, show-through."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt
import pytest

from plan2pcd.drawing.cleanup import binarize
from plan2pcd.drawing.scanned import MIN_SKEW_DEG, estimate_skew, find_sheet_layout, flatten_light
from plan2pcd.errors import ParameterError

H, W = 1400, 2000
WALLS = [(200, 200, 1300, 206), (200, 900, 1300, 906), (200, 200, 206, 906), (1294, 200, 1300, 906),
         (700, 200, 706, 906)]  # fmt: skip
FRAME_INSIDE = (44, 44, 1956, 1356)  # a 4 px frame line from 40 to 1959
TITLE = (1500, 1150, 1956, 1356)  # cut off the frame's bottom-right corner by two lines


def sheet() -> npt.NDArray[np.uint8]:
    img = np.full((H, W), 255, np.uint8)
    cv2.rectangle(img, (40, 40), (W - 41, H - 41), 0, 4)
    cv2.line(img, (1500, 1150), (W - 41, 1150), 0, 3)
    cv2.line(img, (1500, 1150), (1500, H - 41), 0, 3)
    for k in range(4):
        cv2.putText(img, f"PROJECT {k} SHEET A{k}", (1520, 1190 + k * 40), cv2.FONT_HERSHEY_SIMPLEX, 0.8, 0, 2)
    for x0, y0, x1, y1 in WALLS:
        cv2.rectangle(img, (x0, y0), (x1, y1), 0, -1)
    return img


def turned(img: npt.NDArray[np.uint8], deg: float) -> npt.NDArray[np.uint8]:
    m = cv2.getRotationMatrix2D((W / 2, H / 2), deg, 1.0)  # anticlockwise as seen
    return np.asarray(cv2.warpAffine(img, m, (W, H), borderValue=255))


def ink(img: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    return np.asarray((img < 128) * 255, dtype=np.uint8)


@pytest.mark.parametrize("deg", [0.0, 1.2, -2.5])
def test_skew_is_found(deg: float) -> None:
    found = estimate_skew(ink(turned(sheet(), deg)))
    if deg == 0.0:
        assert abs(found) < MIN_SKEW_DEG
    else:
        assert found == pytest.approx(deg, abs=0.05)


def test_frame_and_title_block_straight_and_turned() -> None:
    layout = find_sheet_layout(ink(sheet()))
    assert layout.frame_inside is not None and layout.title_block is not None
    inside = np.array(layout.frame_inside) - FRAME_INSIDE
    assert (inside[:2] >= 0).all() and (inside[:2] <= 6).all() and (inside[2:] <= 0).all() and (inside[2:] >= -6).all()
    block = np.array(layout.title_block) - TITLE  # a little larger than the block: its border lines in it
    assert (block[:2] <= 0).all() and (block[:2] >= -6).all() and (block[2:] >= 0).all() and (block[2:] <= 6).all()
    # Turned by 1.2 degrees: the title block's box holds the whole turned block, the frame's box is inside it.
    mask = ink(turned(sheet(), 1.2))
    layout = find_sheet_layout(mask, 1.2)
    assert layout.frame_inside is not None and layout.title_block is not None
    m = cv2.getRotationMatrix2D((W / 2, H / 2), 1.2, 1.0)
    block = np.array([[TITLE[0], TITLE[1], 1], [TITLE[2], TITLE[1], 1], [TITLE[2], TITLE[3], 1],
                      [TITLE[0], TITLE[3], 1]]) @ m.T  # fmt: skip
    x0, y0, x1, y1 = layout.title_block
    assert x0 <= block[:, 0].min() + 3 and y0 <= block[:, 1].min() + 3
    assert x1 >= block[:, 0].max() - 3 and y1 >= block[:, 1].max() - 3
    fx0, fy0, _, fy1 = layout.frame_inside
    assert not mask[fy0 + 3 : fy1 - 3, fx0 + 3 : fx0 + 6].any()  # no frame line inside the crop's left edge
    # A plan without a frame or title block: none found.
    plain = np.full((H, W), 255, np.uint8)
    for x0, y0, x1, y1 in WALLS:
        cv2.rectangle(plain, (x0, y0), (x1, y1), 0, -1)
    assert find_sheet_layout(ink(plain)) == type(layout)(None, None)


def test_flatten_light_evens_out_the_lamp_and_drops_show_through() -> None:
    img = sheet().astype(np.float32)
    truth = img < 128
    ghost = np.full((H, W), 255, np.uint8)  # text from the back of the sheet: mirrored, light
    cv2.putText(ghost, "BACK OF THE SHEET", (300, 600), cv2.FONT_HERSHEY_SIMPLEX, 3.0, 0, 8)
    ghost = ghost[:, ::-1]
    paper = np.linspace(250, 120, W, dtype=np.float32)[None, :]  # the lamp fades to the right
    scanned = np.where(truth, 0.2, np.where(ghost < 128, 0.85, 1.0)) * paper
    ok, jpeg = cv2.imencode(".jpg", scanned.astype(np.uint8), [cv2.IMWRITE_JPEG_QUALITY, 70])
    assert ok
    grey = np.asarray(cv2.imdecode(jpeg, cv2.IMREAD_GRAYSCALE), dtype=np.uint8)
    raw = binarize(grey) > 0
    flat = binarize(flatten_light(grey, 101)) > 0
    assert (raw & ~truth).mean() > 0.1  # Otsu alone takes the dim paper for ink
    assert (flat & ~truth).sum() < 0.02 * truth.sum()  # flattened: hardly any paper or show-through as ink
    assert (flat & truth).sum() > 0.95 * truth.sum()  # and the walls, frame and text kept
    with pytest.raises(ParameterError, match="at least 3 px, got 1"):
        flatten_light(grey, 1)
