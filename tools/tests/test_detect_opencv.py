"""Oracle test: windcap's Shi-Tomasi selection picks the points OpenCV's goodFeaturesToTrack
picks on the same frame, mask and settings (Scharr gradients, `gradientSize=-1`)."""

import json

import cv2
import numpy as np


def test_candidates_match_opencv_good_features(small_shot):
    tracks = json.loads((small_shot / "track" / "tracks.json").read_text())
    ours = np.array([f["positions"][0] for f in tracks["features"]])
    bgr = cv2.imread(str(small_shot / "synth" / "frames" / "frame.0000.png"))
    rgb = bgr[:, :, ::-1].astype(np.float32) / 255.0
    luma = (0.2126 * rgb[:, :, 0] + 0.7152 * rgb[:, :, 1] + 0.0722 * rgb[:, :, 2]).astype(np.float32)
    mask = cv2.imread(str(small_shot / "mask" / "masks" / "frame.1001.png"), cv2.IMREAD_GRAYSCALE)
    # The track fixture asks for 20 features: 8 candidates each, a third of 15 px apart.
    theirs = cv2.goodFeaturesToTrack(luma, 160, 0.01, 0.34 * 15, mask=mask, blockSize=3, gradientSize=-1)
    theirs = theirs.reshape(-1, 2)
    d = np.sqrt(((ours[:, None, :] - theirs[None, :, :]) ** 2).sum(-1))
    ours_matched = (d.min(axis=1) < 0.5).mean()
    theirs_matched = (d.min(axis=0) < 0.5).mean()
    print(f"{len(ours)} windcap candidates, {len(theirs)} OpenCV corners; matched {ours_matched:.3f} / {theirs_matched:.3f}")
    assert len(ours) >= 100
    # windcap drops the few candidates whose window cannot serve as a refinement template.
    assert ours_matched >= 0.98
    assert theirs_matched >= 0.9
