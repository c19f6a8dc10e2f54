#!/usr/bin/python3
"""Writes the small ONNX models the `duet pose` tests run through OpenCV's DNN module (no pose
model's weights are reachable here). They test the plumbing, not pose estimation:

- keypoints.onnx: input 1x3x64x80 (RGB, 0..1), output 1x17x64x80 heatmaps: heatmap j is the red
  channel inside cell j of a 5x4 grid of 16x16 cells (COCO keypoint j drawn as a dot in its
  cell is found there);
- lift.onnx: input 1x9x17x2 (9 frames of 2-D keypoints), output 1x1x17x3: the centre frame's
  (x, y) with z = 0.5 x.

Usage: /usr/bin/python3 scripts/make_pose_fixtures.py tests/data/pose
"""
import os, sys
import torch
from torch import nn


class Keypoints(nn.Module):
    """A 1x1 convolution copies the red channel into 17 heatmaps; a constant offset leaves heatmap
    j only cell j (OpenCV 4.6 cannot run a product with a spatial constant after a convolution)."""
    def __init__(self):
        super().__init__()
        self.red = nn.Conv2d(3, 17, 1, bias=False)
        with torch.no_grad():
            self.red.weight[:] = 0
            self.red.weight[:, 0] = 1.0
        mask = torch.zeros(1, 17, 64, 80)
        for j in range(17):
            r, c = divmod(j, 5)
            mask[0, j, r * 16:(r + 1) * 16, c * 16:(c + 1) * 16] = 1
        self.register_buffer("outside", 10.0 * (1 - mask))

    def forward(self, x):
        return torch.relu(self.red(x) - self.outside)


class Lift(nn.Module):
    """A fixed linear map of the 9 x 17 x 2 window: the centre frame's (x, y, 0.5 x)."""
    def __init__(self):
        super().__init__()
        self.map = nn.Linear(9 * 17 * 2, 17 * 3, bias=False)
        w = torch.zeros(17 * 3, 9 * 17 * 2)
        for j in range(17):
            xi, yi = (4 * 17 + j) * 2, (4 * 17 + j) * 2 + 1
            w[3 * j, xi] = 1.0
            w[3 * j + 1, yi] = 1.0
            w[3 * j + 2, xi] = 0.5
        with torch.no_grad():
            self.map.weight[:] = w

    def forward(self, x):  # 1 x 9 x 17 x 2
        return self.map(x.reshape(1, 9 * 17 * 2)).reshape(1, 1, 17, 3)


out = sys.argv[1] if len(sys.argv) > 1 else "tests/data/pose"
os.makedirs(out, exist_ok=True)
torch.onnx.export(Keypoints().eval(), torch.zeros(1, 3, 64, 80), os.path.join(out, "keypoints.onnx"), opset_version=11,
                  input_names=["image"], output_names=["heatmaps"])
torch.onnx.export(Lift().eval(), torch.zeros(1, 9, 17, 2), os.path.join(out, "lift.onnx"), opset_version=11,
                  input_names=["keypoints2d"], output_names=["keypoints3d"])
print("wrote", out)
