import pytest
import torch
from svn_helpers import images, tiny_config

from simnav.perception.stereovoxelnet import build_model

LEVEL_WEIGHTS = (0.30, 0.27, 0.23, 0.20)


def soft_iou_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    inter = (pred * target).sum()
    return 1 - (inter + 1) / ((pred + target - pred * target).sum() + 1)


@pytest.mark.parametrize("encoder_norm", ["none", "batch"])
def test_tiny_network_trains_on_a_fixed_target(encoder_norm):
    torch.manual_seed(0)
    model = build_model(tiny_config(decoder="dense", encoder_norm=encoder_norm), seed=0).train()
    left, right = images(batch=2, seed=1)
    gen = torch.Generator().manual_seed(2)
    fine = torch.zeros(2, 64, 64, 64)
    fine[:, 20:44, 30:60, 10:12] = 1.0  # a wall
    fine[0, 5:15, 40:60, 30:40] = (torch.rand(10, 20, 10, generator=gen) < 0.5).float()
    targets = [torch.nn.functional.max_pool3d(fine.unsqueeze(1), k).squeeze(1) for k in (8, 4, 2)] + [fine]
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    losses = []
    for _ in range(6):
        out = model(left, right)
        loss = sum(w * soft_iou_loss(p, t) for w, p, t in zip(LEVEL_WEIGHTS, out.probabilities, targets,
                                                                  strict=True))
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < losses[0] - 0.05, losses
