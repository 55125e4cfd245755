"""Processes of a training run: one, or several under torchrun (DistributedDataParallel)."""

from __future__ import annotations

import os

import torch

from mech2ep.errors import Mech2epError

__all__ = ["Distributed", "bf16_native", "device_from_name"]


def bf16_native(device: torch.device) -> bool:
    """Whether ``device`` computes bfloat16 products natively: CUDA, or a CPU with AVX512-BF16
    or AMX (there oneDNN's bf16 convolutions run about 2x its fp32 ones; on other CPUs bf16 is
    emulated and slower)."""
    if device.type == "cuda":
        return True
    cpu = torch.cpu
    return device.type == "cpu" and bool(
        getattr(cpu, "_is_avx512_bf16_supported", lambda: False)()
        or getattr(cpu, "_is_amx_tile_supported", lambda: False)()
    )


def device_from_name(name: str, *, auto: bool = True) -> torch.device:
    """``auto`` (CUDA if present, else the CPU; unless ``auto`` is False), ``cpu``, ``cuda`` or
    ``cuda:K``; a one-line error for anything else or a device that is not there."""
    if auto and name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except (RuntimeError, TypeError):
        raise Mech2epError(f"--device {name!r}: not a torch device (use cpu or cuda)") from None
    if device.type not in ("cpu", "cuda"):
        raise Mech2epError(f"--device {name}: only cpu and cuda are supported")
    if device.type == "cuda" and not torch.cuda.is_available():
        raise Mech2epError(f"--device {name}: no CUDA device is available here; use cpu")
    return device


class Distributed:
    """Rank and world size from torchrun's environment (1 process without torchrun); joins the
    process group (NCCL on CUDA, gloo on the CPU) and sums metrics over the processes."""

    def __init__(self, device: torch.device) -> None:
        self.world = int(os.environ.get("WORLD_SIZE", "1"))
        self.rank = int(os.environ.get("RANK", "0"))
        self.local_rank = int(os.environ.get("LOCAL_RANK", "0"))
        self.device = device
        if self.world > 1:
            import torch.distributed as dist

            if device.type == "cuda":
                self.device = torch.device("cuda", self.local_rank)
                torch.cuda.set_device(self.device)
            if not dist.is_initialized():
                dist.init_process_group("nccl" if device.type == "cuda" else "gloo")

    @property
    def main(self) -> bool:
        return self.rank == 0

    def sum(self, values: list[float]) -> list[float]:
        if self.world == 1:
            return values
        import torch.distributed as dist

        t = torch.tensor(values, dtype=torch.float64, device=self.device)
        dist.all_reduce(t)
        return t.tolist()

    def barrier(self) -> None:
        if self.world > 1:
            import torch.distributed as dist

            dist.barrier()
