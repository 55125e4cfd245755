"""The sparse ResUNet: voxelisation, network, training and prediction (needs torch and ocnn).

Python API mirroring the CLI::

    from mech2ep import nn
    history = nn.train(nn.TrainConfig(data=["dataset/"], out="run", size="tiny", epochs=4))
    model = nn.load("run/best.pt")
    voltage = model.predict(positions)   # (T, N, 3) mm → (T, N), NaN before the 6th frame
"""

try:
    from mech2ep.nn.checkpoint import load, save_checkpoint
    from mech2ep.nn.model import Mech2epModel, ModelConfig
    from mech2ep.nn.network import SIZES, NetworkConfig, ResUNet, network_config
    from mech2ep.nn.predict import predict_to_store
    from mech2ep.nn.training import TrainConfig, train
    from mech2ep.nn.voxel import Voxels, voxelise
except ModuleNotFoundError as _missing:  # PyTorch, ocnn, ...: say which extra to install
    from mech2ep.errors import missing_extra as _missing_extra

    _line = _missing_extra(_missing, "mech2ep.nn")
    if _line is None:
        raise
    raise ModuleNotFoundError(_line, name=_missing.name) from _missing

__all__ = [
    "SIZES",
    "Mech2epModel",
    "ModelConfig",
    "NetworkConfig",
    "ResUNet",
    "TrainConfig",
    "Voxels",
    "load",
    "network_config",
    "predict_to_store",
    "save_checkpoint",
    "train",
    "voxelise",
]
