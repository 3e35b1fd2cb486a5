"""BiSeNetV2 (Yu et al., "BiSeNet V2: Bilateral Network with Guided Aggregation for Real-time
Semantic Segmentation", IJCV 2021), written from the paper's description.

Structure (strides relative to the input):
  detail branch    S1..S3 of 3x3 conv-BN-ReLU, wide and shallow, output at 1/8
  semantic branch  stem (1/4) -> gather-and-expand layers S3 (1/8), S4 (1/16), S5 (1/32)
                   -> context embedding (global average pool + 1x1 conv, added back)
  aggregation      bilateral guided aggregation (BGA): each branch gates the other
  head             3x3 conv-BN-ReLU, dropout, 1x1 conv to the classes, bilinear x8
  boosters         auxiliary heads on the stem, S3, S4 and S5 outputs (training only)

`width` multiplies every channel count so the network fits a small CPU budget; width=1.0 gives
the paper's channel counts (detail 64/64/128, semantic 16/32/64/128, lambda = 1/4).
The forward pass takes a normalised image (N, 3, H, W) with H, W multiples of 32 and returns
logits at the input resolution. Only ops OpenCV 4.6's DNN importer understands are used.
"""
import torch
import torch.nn as nn
import torch.nn.functional as F


def _ch(c, width):
    return max(8, int(round(c * width / 8.0)) * 8)


class ConvBNReLU(nn.Sequential):
    def __init__(self, cin, cout, k=3, stride=1, groups=1, relu=True):
        layers = [nn.Conv2d(cin, cout, k, stride, k // 2, groups=groups, bias=False),
                  nn.BatchNorm2d(cout)]
        if relu:
            layers.append(nn.ReLU(inplace=True))
        super().__init__(*layers)


class DetailBranch(nn.Module):
    def __init__(self, width):
        super().__init__()
        c1, c3 = _ch(64, width), _ch(128, width)
        self.s1 = nn.Sequential(ConvBNReLU(3, c1, stride=2), ConvBNReLU(c1, c1))
        self.s2 = nn.Sequential(ConvBNReLU(c1, c1, stride=2), ConvBNReLU(c1, c1),
                                ConvBNReLU(c1, c1))
        self.s3 = nn.Sequential(ConvBNReLU(c1, c3, stride=2), ConvBNReLU(c3, c3),
                                ConvBNReLU(c3, c3))
        self.out_channels = c3

    def forward(self, x):
        return self.s3(self.s2(self.s1(x)))


class StemBlock(nn.Module):
    """Two downsampling paths (strided conv, max pool) concatenated and fused: 1/4."""

    def __init__(self, cout):
        super().__init__()
        self.conv = ConvBNReLU(3, cout, stride=2)
        self.left = nn.Sequential(ConvBNReLU(cout, cout // 2, k=1),
                                  ConvBNReLU(cout // 2, cout, stride=2))
        self.right = nn.MaxPool2d(3, 2, 1)
        self.fuse = ConvBNReLU(2 * cout, cout)

    def forward(self, x):
        x = self.conv(x)
        return self.fuse(torch.cat([self.left(x), self.right(x)], dim=1))


class GatherExpand(nn.Module):
    """Gather-and-expand layer: 3x3 conv gathers, depthwise conv expands by 6 per channel,
    1x1 projects back; stride 2 adds a second depthwise conv and a separable shortcut."""

    def __init__(self, cin, cout, stride=1, expand=6):
        super().__init__()
        mid = cin * expand
        self.conv1 = ConvBNReLU(cin, cin)
        if stride == 1:
            self.dw = nn.Sequential(nn.Conv2d(cin, mid, 3, 1, 1, groups=cin, bias=False),
                                    nn.BatchNorm2d(mid))
            self.shortcut = None
        else:
            self.dw = nn.Sequential(nn.Conv2d(cin, mid, 3, 2, 1, groups=cin, bias=False),
                                    nn.BatchNorm2d(mid),
                                    nn.Conv2d(mid, mid, 3, 1, 1, groups=mid, bias=False),
                                    nn.BatchNorm2d(mid))
            self.shortcut = nn.Sequential(
                nn.Conv2d(cin, cin, 3, 2, 1, groups=cin, bias=False), nn.BatchNorm2d(cin),
                nn.Conv2d(cin, cout, 1, bias=False), nn.BatchNorm2d(cout))
        self.project = nn.Sequential(nn.Conv2d(mid, cout, 1, bias=False), nn.BatchNorm2d(cout))
        self.relu = nn.ReLU(inplace=True)

    def forward(self, x):
        y = self.project(self.dw(self.conv1(x)))
        return self.relu(y + (x if self.shortcut is None else self.shortcut(x)))


class ContextEmbedding(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.pool = nn.AdaptiveAvgPool2d(1)
        self.bn = nn.BatchNorm2d(c)
        self.gap_conv = ConvBNReLU(c, c, k=1)
        self.conv = nn.Conv2d(c, c, 3, 1, 1)

    def forward(self, x):
        g = self.gap_conv(self.bn(self.pool(x)))
        # Explicit broadcast: the importer handles same-shape Add more robustly.
        return self.conv(x + g.expand_as(x))


class SemanticBranch(nn.Module):
    def __init__(self, width):
        super().__init__()
        c1, c3, c4, c5 = (_ch(16, width), _ch(32, width), _ch(64, width), _ch(128, width))
        self.stem = StemBlock(c1)
        self.s3 = nn.Sequential(GatherExpand(c1, c3, 2), GatherExpand(c3, c3))
        self.s4 = nn.Sequential(GatherExpand(c3, c4, 2), GatherExpand(c4, c4))
        self.s5 = nn.Sequential(GatherExpand(c4, c5, 2), GatherExpand(c5, c5),
                                GatherExpand(c5, c5), GatherExpand(c5, c5))
        self.ce = ContextEmbedding(c5)
        self.channels = (c1, c3, c4, c5)

    def forward(self, x):
        x2 = self.stem(x)
        x3 = self.s3(x2)
        x4 = self.s4(x3)
        x5 = self.s5(x4)
        return self.ce(x5), (x2, x3, x4, x5)


class BilateralGuidedAggregation(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.detail_keep = nn.Sequential(nn.Conv2d(c, c, 3, 1, 1, groups=c, bias=False),
                                         nn.BatchNorm2d(c), nn.Conv2d(c, c, 1, bias=False))
        self.detail_down = nn.Sequential(nn.Conv2d(c, c, 3, 2, 1, bias=False),
                                         nn.BatchNorm2d(c), nn.AvgPool2d(3, 2, 1))
        self.semantic_keep = nn.Sequential(nn.Conv2d(c, c, 3, 1, 1, groups=c, bias=False),
                                           nn.BatchNorm2d(c), nn.Conv2d(c, c, 1, bias=False))
        self.semantic_up = nn.Sequential(nn.Conv2d(c, c, 3, 1, 1, bias=False),
                                         nn.BatchNorm2d(c))
        self.fuse = ConvBNReLU(c, c)

    def forward(self, detail, semantic):
        up = F.interpolate(self.semantic_up(semantic), scale_factor=4.0, mode="bilinear",
                           align_corners=False)
        left = self.detail_keep(detail) * torch.sigmoid(up)
        right = self.detail_down(detail) * torch.sigmoid(self.semantic_keep(semantic))
        right = F.interpolate(right, scale_factor=4.0, mode="bilinear", align_corners=False)
        return self.fuse(left + right)


class SegHead(nn.Module):
    def __init__(self, cin, mid, num_classes, upscale, dropout=0.1):
        super().__init__()
        self.conv = ConvBNReLU(cin, mid)
        self.drop = nn.Dropout(dropout)
        self.cls = nn.Conv2d(mid, num_classes, 1)
        self.upscale = float(upscale)

    def forward(self, x):
        x = self.cls(self.drop(self.conv(x)))
        return F.interpolate(x, scale_factor=self.upscale, mode="bilinear", align_corners=False)


class BiSeNetV2(nn.Module):
    def __init__(self, num_classes=11, width=0.5, boosters=True):
        super().__init__()
        self.num_classes = num_classes
        self.width = width
        self.detail = DetailBranch(width)
        self.semantic = SemanticBranch(width)
        c = self.detail.out_channels
        assert self.semantic.channels[-1] == c, "branches must meet with equal channels"
        self.bga = BilateralGuidedAggregation(c)
        mid = _ch(256, width)
        self.head = SegHead(c, mid, num_classes, 8)
        self.boosters = nn.ModuleList(
            [SegHead(ch, _ch(64, width), num_classes, s)
             for ch, s in zip(self.semantic.channels, (4, 8, 16, 32))]) if boosters else None

    def forward(self, x):
        d = self.detail(x)
        s, stages = self.semantic(x)
        out = self.head(self.bga(d, s))
        if self.training and self.boosters is not None:
            return out, [b(f) for b, f in zip(self.boosters, stages)]
        return out


# Input normalisation shared by training, export and the C++ runner (Config::mean_bgr, scale):
# x = (BGR - MEAN_BGR) * SCALE, one scale for all channels so cv::dnn::blobFromImage can do it.
MEAN_BGR = (103.53, 116.28, 123.675)
SCALE = 1.0 / 57.6
