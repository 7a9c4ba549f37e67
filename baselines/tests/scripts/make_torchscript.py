"""Writes the TorchScript modules the rb2-baselines tests load (run by the tests with the
workspace's .venv python; see scripts/setup.sh). Usage: make_torchscript.py OUT_DIR

closed.pt   closed loop, recurrent: joints + 0.01 * (calls since reset), exports reset()
open.pt     open loop: a [1, 5, 7] plan, row t = joints + 0.001 * (t + 1) + mean(image)
bad_arity.pt      forward(image) only: wrong signature
bad_shape.pt      returns [1, 5]: wrong output shape
"""

import sys
from pathlib import Path

import torch


class Closed(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.calls = 0

    @torch.jit.export
    def reset(self):
        self.calls = 0

    def forward(self, image: torch.Tensor, joints: torch.Tensor) -> torch.Tensor:
        self.calls += 1
        return joints + 0.01 * self.calls


class Open(torch.nn.Module):
    def forward(self, image: torch.Tensor, joints: torch.Tensor) -> torch.Tensor:
        steps = torch.arange(1, 6, dtype=torch.float32).reshape(1, 5, 1) * 0.001
        return joints.reshape(1, 1, 7) + steps + image.mean()


class BadArity(torch.nn.Module):
    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return image.mean().reshape(1, 1).repeat(1, 7)


class BadShape(torch.nn.Module):
    def forward(self, image: torch.Tensor, joints: torch.Tensor) -> torch.Tensor:
        return joints[:, :5]


def main() -> None:
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    for name, module in [
        ("closed", Closed()),
        ("open", Open()),
        ("bad_arity", BadArity()),
        ("bad_shape", BadShape()),
    ]:
        torch.jit.script(module).save(str(out / f"{name}.pt"))


if __name__ == "__main__":
    main()
