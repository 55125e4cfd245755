"""``mech2ep predict`` and ``predict_to_store``: every input kind, the store written, the errors."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from cli_run import mech2ep_in_process
from mech2ep.data import StoreWriter, export_vtu, open_store
from mech2ep.data.export import vertex_grid
from mech2ep.errors import Mech2epError
from mech2ep.nn.checkpoint import load, save_checkpoint
from mech2ep.nn.inputs import _natural_key, read_motion
from mech2ep.nn.model import Mech2epModel, ModelConfig
from mech2ep.nn.network import SIZES
from mech2ep.nn.predict import predict_to_store

FRAMES, SIDE, DP, DT = 8, 10, 2.0, 5.0  # 1000 points, 18 mm across, frames 5 ms apart
WINDOW = 6


def motion() -> NDArray[np.float32]:
    """(FRAMES, SIDE³, 3) positions, mm: a lattice contracting and twisting over the frames."""
    axis = DP * np.arange(SIDE)
    x = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    frames = []
    for k in range(FRAMES):
        s = 0.02 * k
        d = np.stack([-s * x[:, 1], s * x[:, 0], -0.5 * s * x[:, 2]], axis=1)
        frames.append(x + d + 0.05 * np.sin(x / 3.0 + k))
    return np.stack(frames).astype(np.float32)


def truth() -> NDArray[np.float64]:
    """(FRAMES, N) ground-truth voltage: a ramp along x moving with the frames."""
    x = motion()[0]
    return np.stack([np.clip(x[:, 0] / 18.0 + 0.1 * k - 0.4, 0, 1) for k in range(FRAMES)])


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The same motion as a store, an NPZ, a VTU directory and a PVD; a tiny checkpoint."""
    root = tmp_path_factory.mktemp("predict")
    x = motion()
    n = x.shape[1]
    model = Mech2epModel(ModelConfig(network=SIZES["tiny"], voxel_size=3.0))
    checkpoint = save_checkpoint(root / "m.pt", model)

    store = root / "sim.zarr"
    reference = {
        "positions": x[0],
        "fiber": np.tile([0.0, 0.6, 0.8], (n, 1)),
        "sheet": np.tile([1.0, 0.0, 0.0], (n, 1)),
        "scar": np.arange(n) % 7 == 0,
        "region": (np.arange(n) % 4).astype(np.uint8),
    }
    attrs = {"config": {"ep": {"model": "AP"}}, "seed": 3}
    with StoreWriter(store, reference, FRAMES, attrs, with_positions=True) as writer:
        for k in range(FRAMES):
            writer.frame(k, DT * k, truth()[k], x[k])

    npz = root / "motion.npz"
    np.savez(npz, positions=x, time=DT * np.arange(FRAMES))
    vtu = root / "vtu"
    vtu.mkdir()
    for k in range(FRAMES):
        vertex_grid(x[k], {}).save(vtu / f"beat_{k}.vtu")
    pvd = export_vtu(store, root / "export")
    return {"model": checkpoint, "store": store, "npz": npz, "vtu": vtu, "pvd": pvd, "root": root}


@pytest.fixture(scope="module")
def predictions(files: dict[str, Path]) -> dict[str, Path]:
    """PRED.zarr for each input kind."""
    return {
        kind: predict_to_store(files["model"], files[kind], files["root"] / f"pred_{kind}.zarr")
        for kind in ("store", "npz", "vtu", "pvd")
    }


def test_every_input_kind_gives_the_direct_prediction(
    files: dict[str, Path], predictions: dict[str, Path]
) -> None:
    seen: list[tuple[int, int]] = []
    direct = load(files["model"]).predict(
        motion(), batch_size=2, progress=lambda done, total: seen.append((done, total))
    )
    assert np.isnan(direct[: WINDOW - 1]).all() and np.isfinite(direct[WINDOW - 1 :]).all()
    assert seen == [(0, 3), (2, 3), (3, 3)]  # frames predicted of FRAMES − WINDOW + 1
    for kind, path in predictions.items():
        pred = open_store(path).frames_array("voltage_pred")
        assert pred.dtype == np.float32 and pred.shape == direct.shape, kind
        assert np.isnan(pred[: WINDOW - 1]).all(), kind
        assert np.isfinite(pred[WINDOW - 1 :]).all(), kind
        np.testing.assert_allclose(pred, direct, atol=1e-6, err_msg=kind)


def test_prediction_store_keeps_the_input_frames(
    files: dict[str, Path], predictions: dict[str, Path]
) -> None:
    x = motion()
    source = open_store(files["store"])
    for kind, path in predictions.items():
        pred = open_store(path)
        np.testing.assert_array_equal(pred.positions(), x, err_msg=kind)
        assert pred.attrs["kind"] == "prediction"
        assert pred.attrs["model"] == str(files["model"])
        assert pred.attrs["model_config"]["window"] == WINDOW
        assert pred.attrs["version"] and pred.attrs["predict_wall_s"] >= 0
        expected_time = np.arange(FRAMES) * (1.0 if kind == "vtu" else DT)
        np.testing.assert_array_equal(pred.time, expected_time, err_msg=kind)
        assert pred.attrs["time_is_frame_index"] is (kind == "vtu")
        if kind == "store":
            for name in ("positions", "fiber", "sheet", "scar", "region"):
                np.testing.assert_array_equal(pred.reference(name), source.reference(name))
            np.testing.assert_array_equal(pred.voltage(), source.voltage())
            assert pred.attrs["ground_truth"] is True
            assert pred.attrs["config"] == {"ep": {"model": "AP"}} and pred.attrs["seed"] == 3
            v = pred.frames_array("voltage_pred")[WINDOW - 1 :]
            mae = np.mean(np.abs(v - source.voltage()[WINDOW - 1 :].astype(np.float32)))
            assert pred.attrs["mae"] == pytest.approx(float(mae), rel=1e-6)
        else:
            np.testing.assert_array_equal(pred.reference("positions"), x[0])
            assert (pred.reference("region") == 255).all() and not pred.reference("scar").any()
            assert (pred.reference("fiber") == 0).all()
            assert np.isnan(pred.voltage().astype(np.float32)).all()
            assert pred.attrs["ground_truth"] is False and "mae" not in pred.attrs


def test_no_temporary_is_left_and_the_frame_array_is_named(
    files: dict[str, Path], predictions: dict[str, Path]
) -> None:
    assert not [p.name for p in files["root"].iterdir() if p.name.startswith(".")]
    with pytest.raises(Mech2epError, match="no array frames/nope"):
        open_store(predictions["npz"]).frames_array("nope")


def test_vtu_files_are_read_in_natural_order(tmp_path: Path) -> None:
    names = ["f10.vtu", "f2.vtu", "f1.vtu", "f9.vtu", "f11.vtu", "f3.vtu"]
    assert sorted(names, key=_natural_key) == [f"f{k}.vtu" for k in (1, 2, 3, 9, 10, 11)]
    x = motion()
    for k, name in enumerate(sorted(names, key=_natural_key)):
        vertex_grid(x[k], {}).save(tmp_path / name)
    np.testing.assert_array_equal(read_motion(tmp_path).positions, x[:6])


def test_time_must_increase(tmp_path: Path) -> None:
    npz = tmp_path / "t.npz"
    np.savez(npz, positions=motion(), time=[0, 1, 2, 2, 3, 4, 5, 6])
    with pytest.raises(Mech2epError, match="not strictly increasing"):
        read_motion(npz)


def test_too_large_extent_looks_like_micrometres(tmp_path: Path) -> None:
    npz = tmp_path / "um.npz"
    np.savez(npz, positions=motion() * 1000.0)
    with pytest.raises(Mech2epError, match="µm"):
        read_motion(npz)


def _bad_inputs(root: Path, files: dict[str, Path]) -> dict[str, tuple[list[str], str]]:
    """Case → (predict arguments, expected part of the message); files written here."""
    x = motion()
    np.savez(root / "no_positions.npz", pos=x)
    np.savez(root / "five.npz", positions=x[:5])
    nan = x.copy()
    nan[3, 17, 1] = np.nan
    np.savez(root / "nan.npz", positions=nan)
    np.savez(root / "metres.npz", positions=x / 1000.0)
    varying = root / "varying"
    varying.mkdir()
    for k in range(FRAMES):
        points = x[k] if k != 4 else x[k, :-10]
        vertex_grid(points, {}).save(varying / f"frame_{k}.vtu")
    (root / "not_a_model.pt").write_bytes(b"hello, I am not a checkpoint")
    old = root / "old.zarr"
    old.mkdir()
    (old / "keep.txt").write_text("old")
    model = str(files["model"])
    return {
        "missing": ([model, str(root / "nowhere.npz")], "no such file or directory"),
        "no positions": ([model, str(root / "no_positions.npz")], "no array 'positions'"),
        "five frames": ([model, str(root / "five.npz")], "5 frames; prediction needs at least 6"),
        "varying points": ([model, str(varying)], "the same points in every frame"),
        "nan": ([model, str(root / "nan.npz")], "frame 3 has non-finite positions"),
        "metres": ([model, str(root / "metres.npz")], "look like metres"),
        "not a checkpoint": ([str(root / "not_a_model.pt"), str(files["npz"])], "checkpoint"),
        "existing out": ([model, str(files["npz"]), str(old)], "exists; choose another --out"),
        "unknown kind": ([model, str(files["model"])], "unknown input kind"),
    }


#: A good run, started beside the bad ones: (arguments, expected part of the summary line).
GOOD = "good"


@pytest.fixture(scope="module")
def cli_runs(
    files: dict[str, Path], tmp_path_factory: pytest.TempPathFactory
) -> dict[str, tuple[subprocess.CompletedProcess[str], str, Path]]:
    """Every bad-input case run through the console entry point, in this process."""
    root = tmp_path_factory.mktemp("bad")
    cases = _bad_inputs(root, files)
    cases[GOOD] = ([str(files["model"]), str(files["store"])], f"{FRAMES} frames × {SIDE**3}")
    outs, commands = {}, []
    for case, (args, _) in cases.items():
        out = args[2] if len(args) > 2 else str(root / f"{case.replace(' ', '_')}.zarr")
        outs[case] = Path(out)
        commands.append(["predict", "--model", args[0], "--input", args[1], "--out", out])
    done = [mech2ep_in_process(*command) for command in commands]
    return {
        case: (result, cases[case][1], outs[case]) for case, result in zip(cases, done, strict=True)
    }


@pytest.mark.parametrize(
    "case",
    [
        "missing",
        "no positions",
        "five frames",
        "varying points",
        "nan",
        "metres",
        "not a checkpoint",
        "existing out",
        "unknown kind",
    ],
)
def test_bad_input_is_one_line_error(
    cli_runs: dict[str, tuple[subprocess.CompletedProcess[str], str, Path]], case: str
) -> None:
    result, message, out = cli_runs[case]
    assert result.returncode == 1, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), result.stderr
    assert message in lines[0]
    assert "Traceback" not in result.stderr
    if case == "existing out":
        assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]  # the old one intact
        assert not [p for p in out.parent.iterdir() if p.name.startswith(".old.zarr")]
    else:
        assert not out.exists()


def test_cli_summary_and_overwrite(
    cli_runs: dict[str, tuple[subprocess.CompletedProcess[str], str, Path]], files: dict[str, Path]
) -> None:
    result, summary, out = cli_runs[GOOD]
    assert result.returncode == 0, result.stderr
    assert summary in result.stdout and "MAE" in result.stdout
    assert open_store(out).attrs["ground_truth"] is True
    again = predict_to_store(files["model"], files["npz"], out, overwrite=True)
    assert open_store(again).attrs["ground_truth"] is False  # replaced: no ground truth now
    assert not [p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}")]


def test_export_carries_the_prediction_to_paraview(
    predictions: dict[str, Path], tmp_path: Path
) -> None:
    import pyvista as pv

    pred = open_store(predictions["store"])
    export_vtu(pred, tmp_path / "vtu")
    frames = sorted((tmp_path / "vtu").glob("*.vtu"))
    assert len(frames) == FRAMES
    last = pv.read(frames[-1])
    np.testing.assert_array_equal(
        last.point_data["voltage_pred"], pred.frames_array("voltage_pred", -1)
    )
    assert np.isnan(pv.read(frames[0]).point_data["voltage_pred"]).all()


def test_prediction_figure_with_and_without_ground_truth(
    predictions: dict[str, Path], tmp_path: Path
) -> None:
    import imageio.v3 as iio

    from mech2ep.analysis.prediction import frame_errors, render_prediction

    store = open_store(predictions["store"])
    errors = frame_errors(store)
    assert np.isnan(errors[: WINDOW - 1]).all()
    assert errors[WINDOW - 1 :] == pytest.approx(
        np.abs(
            store.frames_array("voltage_pred")[WINDOW - 1 :]
            - store.voltage()[WINDOW - 1 :].astype(np.float64)
        ).mean(axis=1)
    )
    with_truth = iio.imread(render_prediction(store, tmp_path / "a.png", panels=2))
    without = iio.imread(render_prediction(predictions["npz"], tmp_path / "b.png", panels=2))
    # truth and |difference| columns beside the prediction, and the error plot below
    assert with_truth.shape[1] > 2 * without.shape[1]
    assert with_truth.shape[0] > without.shape[0]
    assert with_truth.std() > 0 and without.std() > 0
    with pytest.raises(Mech2epError, match="PNG"):
        render_prediction(store, tmp_path / "c.jpg")


def test_comparison_video_puts_truth_beside_prediction(
    predictions: dict[str, Path], tmp_path: Path
) -> None:
    """Truth | prediction: twice the width of one view, every frame; the left half is the
    store's own video of the true voltage, frame for frame."""
    import imageio.v2 as imageio

    from mech2ep.analysis.frames import write_video

    size = (160, 120)
    both = write_video(predictions["store"], tmp_path / "both.mp4", window_size=size, compare=True)
    alone = write_video(predictions["store"], tmp_path / "truth.mp4", window_size=size)
    with imageio.get_reader(both) as a, imageio.get_reader(alone) as b:
        pairs = list(zip(a, b, strict=True))
    assert len(pairs) == FRAMES
    width = pairs[0][1].shape[1]
    for left_right, truth in pairs:
        assert left_right.shape[1] == 2 * width
        # the same picture up to the codec's error and the caption's "true: " prefix
        diff = np.abs(left_right[:, :width].astype(int) - truth.astype(int))
        assert np.mean(diff > 40) < 0.1
    # the right half shows something else (the untrained model's prediction) once predicted
    last = pairs[-1][0].astype(int)
    rows = slice(last.shape[0] // 4, 3 * last.shape[0] // 4)  # the heart, below the caption
    assert np.mean(np.abs(last[rows, :width] - last[rows, width:]) > 40) > 0.01
    with pytest.raises(Mech2epError, match="voltage_pred"):
        write_video(
            open_store(predictions["npz"]).where,
            tmp_path / "x.mp4",
            compare=False,
            field="voltage_pred_missing",
        )


def test_cli_mp4_draws_the_lit_surface_or_the_particles(
    files: dict[str, Path], predictions: dict[str, Path], tmp_path: Path
) -> None:
    """--mp4 draws truth beside prediction on the lit surface at every predicted frame by
    default, the prediction alone without the input's voltage; --style particles keeps the
    particle video of every frame; another style is a one-line error before predicting."""
    import imageio.v2 as imageio

    from mech2ep.analysis.prediction import write_prediction_video

    def frames(path: Path) -> list[NDArray[np.uint8]]:
        with imageio.get_reader(path) as reader:
            return [np.asarray(f) for f in reader]

    model, store = str(files["model"]), str(files["store"])
    runs = {}
    for style in ("surface", "particles"):
        out, mp4 = tmp_path / f"{style}.zarr", tmp_path / f"{style}.mp4"
        result = mech2ep_in_process(
            "predict", "--model", model, "--input", store, "--out", str(out), "--mp4", str(mp4),
            *(["--style", style] if style != "surface" else []),
        )  # fmt: skip
        assert result.returncode == 0, result.stderr
        assert f"wrote {mp4}" in result.stdout
        runs[style] = frames(mp4)
    surface, particles = runs["surface"], runs["particles"]
    assert len(surface) == FRAMES - WINDOW + 1 and len(particles) == FRAMES
    assert particles[0].shape == (720, 2 * 960, 3)  # truth | prediction, the particle window
    alone = frames(write_prediction_video(predictions["npz"], tmp_path / "alone.mp4"))
    assert len(alone) == len(surface)
    assert surface[0].shape[1] - alone[0].shape[1] >= 3 * 320  # a second panel of 3 views
    bad = mech2ep_in_process(
        "predict", "--model", model, "--input", store, "--out", str(tmp_path / "x.zarr"),
        "--mp4", str(tmp_path / "x.mp4"), "--style", "flat",
    )  # fmt: skip
    assert bad.returncode == 1
    assert bad.stderr.strip().splitlines() == ["error: --style flat: choose surface or particles"]
    assert not (tmp_path / "x.zarr").exists() and not (tmp_path / "x.mp4").exists()


def test_activation_maps_figure(predictions: dict[str, Path], tmp_path: Path) -> None:
    import imageio.v3 as iio

    from mech2ep.analysis.prediction import render_activation_maps

    picture = iio.imread(render_activation_maps(predictions["store"], tmp_path / "act.png"))
    assert picture.ndim == 3 and picture.std() > 0
    with pytest.raises(Mech2epError, match="no true voltage"):
        render_activation_maps(predictions["npz"], tmp_path / "b.png")


def test_a_rate_model_divides_by_the_frame_interval(files: dict[str, Path], tmp_path: Path) -> None:
    # rates × 20 ms over a scale s equal plain displacements over the scale s·DT/20: same output
    rated = Mech2epModel(ModelConfig(network=SIZES["tiny"], voxel_size=3.0, rate=True))
    plain = Mech2epModel(
        ModelConfig(network=SIZES["tiny"], voxel_size=3.0, feature_scale=DT / 20.0)
    )
    plain.load_state_dict(rated.state_dict())
    times = DT * np.arange(FRAMES)
    np.testing.assert_allclose(
        rated.predict(motion(), time=times), plain.predict(motion()), atol=1e-6
    )
    with pytest.raises(ValueError, match="give the frame times"):
        rated.predict(motion())
    checkpoint = save_checkpoint(tmp_path / "rate.pt", rated)
    out = predict_to_store(checkpoint, files["store"], tmp_path / "p.zarr")
    np.testing.assert_allclose(
        open_store(out).frames_array("voltage_pred"), rated.predict(motion(), time=times),
        atol=1e-6,
    )  # fmt: skip
    with pytest.raises(Mech2epError, match=r"no frame times.*displacement rates"):
        predict_to_store(checkpoint, files["vtu"], tmp_path / "q.zarr")
