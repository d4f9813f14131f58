"""The downstream detector: a per-view CenterNet-style head shared across the five views, lifted
to the vehicle frame with each view's calibration and merged by BEV non-maximum suppression.

Conventions (the export's, docs/formats.md): boxes are mmdet3d LiDAR boxes in the vehicle frame,
[x, y, z_bottom, l, w, h, yaw] (m, rad; yaw = Waymo heading about +z from +x); `lidar2cam` maps
the vehicle frame to the OpenCV camera frame (x right, y down, z forward); `cam2img` holds the
view's pinhole intrinsics (px). Per view and per object the head predicts, at the output cell
holding the projection of the box centre: a class heatmap, the sub-cell offset of the projection,
log depth (camera z, normalised to a reference focal length), log size relative to the class mean
and the observation angle alpha = (heading angle in the camera's x-z plane) - (ray angle) as
(sin, cos): the quantity a view's appearance fixes, whatever the object's bearing.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

CLASSES = ("vehicle", "pedestrian", "cyclist")  # bbox_label_3d 0, 1, 2
# Class mean sizes (l, w, h), m: the size regression's origin (log ratio to these).
MEAN_SIZE = np.array([[4.6, 2.0, 1.7], [0.8, 0.8, 1.75], [1.8, 0.7, 1.75]], dtype=np.float32)
# BEV suppression radius per class (m): detections of one object from two views merge.
NMS_RADIUS_M = (1.5, 0.5, 0.75)
STRIDE = 8
F_REF_PX = 200.0
N_OUT = len(CLASSES) + 2 + 1 + 3 + 2  # heatmap, offset, log depth, log size, (sin, cos) alpha


def conv_bn(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout),
                         nn.ReLU(inplace=True))


class Block(nn.Module):
    """A residual pair of 3x3 convolutions."""

    def __init__(self, c: int) -> None:
        super().__init__()
        self.a = conv_bn(c, c)
        self.b = nn.Sequential(nn.Conv2d(c, c, 3, 1, 1, bias=False), nn.BatchNorm2d(c))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(x + self.b(self.a(x)))


class ViewNet(nn.Module):
    """Image (3 channels) + the pixel's ray ((u - c_x)/f_x, (v - c_y)/f_y) → N_OUT maps at 1/8."""

    def __init__(self, width: int = 24) -> None:
        super().__init__()
        w = width
        self.s1 = nn.Sequential(conv_bn(5, w, 2), conv_bn(w, w))  # 1/2
        self.s2 = nn.Sequential(conv_bn(w, 2 * w, 2), Block(2 * w))  # 1/4
        self.s3 = nn.Sequential(conv_bn(2 * w, 3 * w, 2), Block(3 * w))  # 1/8
        self.s4 = nn.Sequential(conv_bn(3 * w, 4 * w, 2), Block(4 * w))  # 1/16
        self.lat = nn.Conv2d(4 * w, 3 * w, 1)
        self.head = nn.Sequential(conv_bn(3 * w, 3 * w), nn.Conv2d(3 * w, N_OUT, 1))
        prior = 0.01
        nn.init.constant_(self.head[1].bias, 0.0)
        with torch.no_grad():
            self.head[1].bias[: len(CLASSES)] = -math.log((1 - prior) / prior)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        c3 = self.s3(self.s2(self.s1(x)))
        c4 = self.s4(c3)
        up = F.interpolate(self.lat(c4), size=c3.shape[-2:], mode="nearest")
        return self.head(c3 + up)


def ray_channels(cam2img: torch.Tensor, h: int, w: int) -> torch.Tensor:
    """(V, 2, h, w): per pixel centre its normalised ray coordinates under each view's K."""
    v, u = torch.meshgrid(torch.arange(h, dtype=torch.float32), torch.arange(w, dtype=torch.float32),
                          indexing="ij")
    fx, fy = cam2img[:, 0, 0].float(), cam2img[:, 1, 1].float()
    cx, cy = cam2img[:, 0, 2].float(), cam2img[:, 1, 2].float()
    ru = (u[None] - cx[:, None, None]) / fx[:, None, None]
    rv = (v[None] - cy[:, None, None]) / fy[:, None, None]
    return torch.stack([ru, rv], 1)


def network_input(img: torch.Tensor, cam2img: torch.Tensor) -> torch.Tensor:
    """img (V, H, W, 3) uint8 RGB → (V, 5, H, W) float: normalised colour and ray channels."""
    x = img.permute(0, 3, 1, 2).float() / 255.0
    x = (x - 0.45) / 0.25
    return torch.cat([x, ray_channels(cam2img, x.shape[2], x.shape[3])], 1)


# ---------------------------------------------------------------------------------------------
# Targets


def box_corners(b: np.ndarray) -> np.ndarray:
    """(8, 3) corners of [x, y, z_bottom, l, w, h, yaw] in the vehicle frame."""
    x, y, z, l, w, h, yaw = b[:7]
    dx = np.array([1, 1, 1, 1, -1, -1, -1, -1]) * l / 2
    dy = np.array([1, -1, 1, -1, 1, -1, 1, -1]) * w / 2
    dz = np.array([0, 0, 1, 1, 0, 0, 1, 1]) * h
    c, s = math.cos(yaw), math.sin(yaw)
    return np.stack([x + c * dx - s * dy, y + s * dx + c * dy, z + dz], 1)


def alpha_of(heading_cam: np.ndarray, centre_cam: np.ndarray) -> float:
    """Observation angle: heading angle in the camera's x-z plane minus the ray's."""
    phi = math.atan2(heading_cam[0], heading_cam[2])
    psi = math.atan2(centre_cam[0], centre_cam[2])
    return wrap(phi - psi)


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def gaussian(hm: np.ndarray, cx: int, cy: int, sigma: float) -> None:
    r = max(1, int(3 * sigma))
    h, w = hm.shape
    y0, y1, x0, x1 = max(0, cy - r), min(h, cy + r + 1), max(0, cx - r), min(w, cx + r + 1)
    if y0 >= y1 or x0 >= x1:
        return
    yy, xx = np.mgrid[y0:y1, x0:x1]
    g = np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * sigma * sigma))
    np.maximum(hm[y0:y1, x0:x1], g, out=hm[y0:y1, x0:x1])


MAX_OBJ = 64


def view_targets(boxes: np.ndarray, labels: np.ndarray, cam2img: np.ndarray, lidar2cam: np.ndarray,
                 h: int, w: int) -> dict[str, np.ndarray]:
    """One view's training targets at stride STRIDE: heatmap (C, h/s, w/s), and per object whose
    centre projects into the view (at most MAX_OBJ, nearest first) its cell index and regression
    targets [off_x, off_y, log depth, log size (3), sin alpha, cos alpha]."""
    oh, ow = h // STRIDE, w // STRIDE
    hm = np.zeros((len(CLASSES), oh, ow), np.float32)
    ind = np.zeros(MAX_OBJ, np.int64)
    reg = np.zeros((MAX_OBJ, 8), np.float32)
    mask = np.zeros(MAX_OBJ, np.float32)
    items = []
    r_cv, t_cv = lidar2cam[:3, :3], lidar2cam[:3, 3]
    fx, fy = cam2img[0, 0], cam2img[1, 1]
    for b, c in zip(boxes, labels):
        centre = np.array([b[0], b[1], b[2] + b[5] / 2])
        pc = r_cv @ centre + t_cv
        if pc[2] < 0.5:
            continue
        u = fx * pc[0] / pc[2] + cam2img[0, 2]
        v = fy * pc[1] / pc[2] + cam2img[1, 2]
        if not (0 <= u < w and 0 <= v < h):
            continue
        corners = box_corners(b) @ r_cv.T + t_cv
        cz = np.maximum(corners[:, 2], 0.1)
        cu, cvv = fx * corners[:, 0] / cz, fy * corners[:, 1] / cz
        size2d = max(2.0, math.sqrt(max(1.0, (cu.max() - cu.min())) * max(1.0, (cvv.max() - cvv.min()))))
        items.append((pc[2], u, v, int(c), b, pc, size2d))
    items.sort(key=lambda t: t[0])
    for k, (z, u, v, c, b, pc, size2d) in enumerate(items[:MAX_OBJ]):
        gx, gy = u / STRIDE, v / STRIDE
        ix, iy = min(ow - 1, int(gx)), min(oh - 1, int(gy))
        gaussian(hm[c], ix, iy, max(0.7, size2d / STRIDE / 6.0))
        heading_v = np.array([math.cos(b[6]), math.sin(b[6]), 0.0])
        a = alpha_of(r_cv @ heading_v, pc)
        ind[k] = iy * ow + ix
        reg[k] = [gx - ix, gy - iy, math.log(z * F_REF_PX / fy), *np.log(b[3:6] / MEAN_SIZE[c]),
                  math.sin(a), math.cos(a)]
        mask[k] = 1.0
    return {"hm": hm, "ind": ind, "reg": reg, "mask": mask}


def focal_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """CenterNet's penalty-reduced focal loss, normalised by the number of objects."""
    p = torch.sigmoid(logits).clamp(1e-4, 1 - 1e-4)
    pos = target.eq(1).float()
    neg = 1 - pos
    pos_loss = torch.log(p) * (1 - p) ** 2 * pos
    neg_loss = torch.log(1 - p) * p ** 2 * (1 - target) ** 4 * neg
    n = pos.sum()
    return -(pos_loss.sum() + neg_loss.sum()) / torch.clamp(n, min=1.0)


def loss_of(out: torch.Tensor, t: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
    """out (V, N_OUT, h, w); targets stacked over the same V views."""
    nc = len(CLASSES)
    l_hm = focal_loss(out[:, :nc], t["hm"])
    v, _, h, w = out.shape
    flat = out[:, nc:].reshape(v, N_OUT - nc, h * w)
    pred = torch.gather(flat, 2, t["ind"][:, None, :].expand(-1, N_OUT - nc, -1)).permute(0, 2, 1)
    m = t["mask"][..., None]
    n = torch.clamp(t["mask"].sum(), min=1.0)
    d = (pred - t["reg"]).abs() * m
    l_off, l_dep = d[..., 0:2].sum() / n, d[..., 2].sum() / n
    l_size, l_rot = d[..., 3:6].sum() / n, d[..., 6:8].sum() / n
    total = l_hm + l_off + l_dep + l_size + l_rot
    parts = {"hm": float(l_hm), "off": float(l_off), "depth": float(l_dep), "size": float(l_size),
             "rot": float(l_rot)}
    return total, parts


# ---------------------------------------------------------------------------------------------
# Decoding and lifting


def decode_view(out: np.ndarray, cam2img: np.ndarray, lidar2cam: np.ndarray, top_k: int = 40,
                min_score: float = 0.05) -> list[tuple[float, int, list[float]]]:
    """One view's maps (N_OUT, h, w) → [(score, class, box)] in the vehicle frame."""
    nc = len(CLASSES)
    hm = 1.0 / (1.0 + np.exp(-out[:nc]))
    t = torch.from_numpy(hm)[None]
    peak = F.max_pool2d(t, 3, 1, 1)[0].numpy()
    hm = np.where(hm == peak, hm, 0.0)
    flat = hm.reshape(-1)
    k = min(top_k, flat.size)
    idx = np.argpartition(-flat, k - 1)[:k]
    idx = idx[np.argsort(-flat[idx], kind="stable")]
    _, h, w = out.shape
    fx, fy, cx, cy = cam2img[0, 0], cam2img[1, 1], cam2img[0, 2], cam2img[1, 2]
    r_cv, t_cv = lidar2cam[:3, :3], lidar2cam[:3, 3]
    dets = []
    for i in idx:
        s = float(flat[i])
        if s < min_score:
            break
        c, rem = divmod(int(i), h * w)
        iy, ix = divmod(rem, w)
        r = out[nc:, iy, ix]
        u, v = (ix + r[0]) * STRIDE, (iy + r[1]) * STRIDE
        z = math.exp(float(r[2])) * fy / F_REF_PX
        pc = np.array([(u - cx) * z / fx, (v - cy) * z / fy, z])
        centre = r_cv.T @ (pc - t_cv)
        size = MEAN_SIZE[c] * np.exp(np.clip(r[3:6], -3, 3))
        a = math.atan2(float(r[6]), float(r[7]))
        phi = a + math.atan2(pc[0], pc[2])
        heading_v = r_cv.T @ np.array([math.sin(phi), 0.0, math.cos(phi)])
        yaw = math.atan2(heading_v[1], heading_v[0])
        box = [float(centre[0]), float(centre[1]), float(centre[2] - size[2] / 2), float(size[0]),
               float(size[1]), float(size[2]), yaw]
        dets.append((s, c, box))
    return dets


def merge_views(dets: list[tuple[float, int, list[float]]], max_boxes: int = 300) -> list[tuple[float, int, list[float]]]:
    """Greedy BEV suppression per class over every view's detections, best first."""
    dets = sorted(dets, key=lambda d: -d[0])
    kept: list[tuple[float, int, list[float]]] = []
    for d in dets:
        r = NMS_RADIUS_M[d[1]]
        if any(k[1] == d[1] and (k[2][0] - d[2][0]) ** 2 + (k[2][1] - d[2][1]) ** 2 < r * r for k in kept):
            continue
        kept.append(d)
        if len(kept) >= max_boxes:
            break
    return kept


def encode_oracle(t: dict[str, np.ndarray], logit: float = 6.0) -> np.ndarray:
    """The maps a perfect head would give for targets `t` (a check of decode + lift)."""
    nc = len(CLASSES)
    _, oh, ow = t["hm"].shape
    out = np.full((N_OUT, oh, ow), -10.0, np.float32)
    for k in range(MAX_OBJ):
        if t["mask"][k] == 0:
            continue
        iy, ix = divmod(int(t["ind"][k]), ow)
        c = int(np.argmax(t["hm"][:, iy, ix]))
        out[c, iy, ix] = logit
        out[nc:, iy, ix] = t["reg"][k]
    return out


def to_results(frames: list[dict[str, Any]], per_frame: list[list[tuple[float, int, list[float]]]]) -> list[dict[str, Any]]:
    """`ringaug export-preds`' JSON form: one result per frame, found by (context_name, timestamp)."""
    res = []
    for f, dets in zip(frames, per_frame):
        res.append({"context_name": f["context_name"], "timestamp": f["timestamp"],
                    "pred_instances_3d": {"bboxes_3d": [d[2] for d in dets],
                                          "scores_3d": [d[0] for d in dets],
                                          "labels_3d": [d[1] for d in dets]}})
    return res
