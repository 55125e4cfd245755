"""bfloat16 autocast in training: only where the device computes it natively, float32
elsewhere, the precision each epoch ran at recorded in its history."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from mech2ep.nn import distributed, training
from mech2ep.nn.training import TrainConfig, train


def _config(wave_data: Path, out: Path, **extra: object) -> TrainConfig:
    settings = {"data": [str(wave_data)], "out": str(out), "epochs": 1, "batch_size": 2,
                "samples_per_epoch": 2, "backend": "dense", **extra}  # fmt: skip
    return TrainConfig.model_validate(settings)


@pytest.mark.parametrize("native", [True, False], ids=["bf16-cpu", "no-bf16-cpu"])
def test_bf16_only_where_the_cpu_has_it(
    wave_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, native: bool
) -> None:
    monkeypatch.setattr(training, "bf16_native", lambda device: native)
    seen: list[torch.dtype] = []
    real = torch.nn.functional.conv3d

    def recording(x: torch.Tensor, *args: object, **kwargs: object) -> torch.Tensor:
        out = real(x, *args, **kwargs)  # type: ignore[arg-type]
        seen.append(out.dtype)
        return out

    monkeypatch.setattr(torch.nn.functional, "conv3d", recording)
    history = train(_config(wave_data, tmp_path / "run"))
    expected = torch.bfloat16 if native else torch.float32
    assert seen and set(seen) == {expected}
    assert history[0]["precision"] == ("bfloat16" if native else "float32")
    assert torch.isfinite(torch.tensor(history[0]["train_loss"]))


def test_amp_off_keeps_float32_on_any_cpu(
    wave_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(training, "bf16_native", lambda device: True)
    history = train(_config(wave_data, tmp_path / "run", amp=False))
    assert history[0]["precision"] == "float32"


def test_native_bf16_follows_the_cpus_flags(monkeypatch: pytest.MonkeyPatch) -> None:
    cpu = torch.device("cpu")
    for avx512_bf16, amx, expected in ((True, False, True), (False, True, True),
                                       (False, False, False)):  # fmt: skip
        monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda v=avx512_bf16: v)
        monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda v=amx: v)
        assert distributed.bf16_native(cpu) is expected
    assert distributed.bf16_native(torch.device("cuda")) is True
