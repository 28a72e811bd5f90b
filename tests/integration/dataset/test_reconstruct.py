"""Reconstruction of a small simulator orbit, end to end (pycolmap on the CPU).

One collection is rendered and reconstructed per module (about 20 s on two cores): 20
photos of the ball over half a circle, rendered in-process at known poses.
"""

from __future__ import annotations

import asyncio
import io
import json
import math
import zipfile
from pathlib import Path

import numpy as np
import pycolmap
import pytest
from aiohttp import web
from aiohttp.test_utils import TestClient, TestServer
from plyfile import PlyData

from sketchpilot.cli import main
from sketchpilot.dataset.reconstruct import ReconstructOptions, reconstruct
from sketchpilot.dataset.reconstruct_align import body_rotation, rms_m, umeyama
from sketchpilot.dataset.reconstruct_export import ReconstructionReport
from sketchpilot.dataset.reconstruct_orbit import OrbitShot, render_orbit
from sketchpilot.dataset.store import CollectionWriter, read_collection
from sketchpilot.errors import ReconstructionError
from sketchpilot.geometry import BoxPx, Pose
from sketchpilot.sim.config import SimConfig
from sketchpilot.sim.engine import SimWorld
from sketchpilot.sim.gl import mujoco
from sketchpilot.web.gallery import Gallery
from sketchpilot.web.reconstruction import ReconstructionJobs

# Generous: the shared CI machine can be slow; these are liveness limits, not timings.
pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]
SHOT = OrbitShot(count=20, span_deg=180.0, start_deg=-60.0)
OPTIONS = ReconstructOptions(threads=2, max_features=2048, seed=3)


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, ReconstructionReport]:
    root = tmp_path_factory.mktemp("orbit")
    directory = render_orbit(root, "ball-orbit", SHOT)
    return directory, reconstruct(directory, OPTIONS)


def _truth_camera_centers(directory: Path) -> dict[str, np.ndarray]:
    mount = np.array(SimConfig().camera_info.mount_m)
    out = {}
    for s in read_collection(directory).samples:
        p = s.truth_pose
        assert p is not None
        r = body_rotation(p.roll_rad, p.pitch_rad, p.yaw_rad)
        out[s.image_file] = np.array([p.x_m, p.y_m, p.z_m]) + r @ mount
    return out


def test_the_orbit_registers_and_is_placed_in_metres(
    built: tuple[Path, ReconstructionReport],
) -> None:
    directory, result = built
    report = json.loads((directory / "reconstruction" / "report.json").read_text())
    assert report["registered_share"] >= 0.95
    assert report["registered"] == result.registered_count
    assert [p["registered"] for p in report["photos"]] == list(result.registered)
    assert report["points"] > 200 and report["mean_reprojection_error_px"] < 1.5
    assert report["intrinsics"] == "saved" and report["metric"] is True
    assert report["fit"]["positions"] == "ground truth"
    assert report["fit"]["residual_rms_m"] < 0.05
    assert report["fit"]["scale"] == pytest.approx(1.0, abs=0.1)  # priors: already metric


def test_transforms_json_holds_the_ground_truth_camera_poses(
    built: tuple[Path, ReconstructionReport],
) -> None:
    directory, _ = built
    out = directory / "reconstruction"
    transforms = json.loads((out / "transforms.json").read_text())
    camera = SimConfig().camera_info
    assert transforms["fl_x"] == pytest.approx(camera.focal_px)
    assert (transforms["w"], transforms["h"]) == (camera.width_px, camera.height_px)
    truth = _truth_camera_centers(directory)
    samples = {s.index: s for s in read_collection(directory).samples}
    errors = []
    assert len(transforms["frames"]) >= 19
    for frame in transforms["frames"]:
        image = (out / frame["file_path"]).resolve()
        assert image.is_file()
        name = f"images/{image.name}"
        c2w = np.array(frame["transform_matrix"])
        assert c2w.shape == (4, 4) and np.allclose(c2w[3], [0, 0, 0, 1])
        errors.append(np.linalg.norm(c2w[:3, 3] - truth[name]))
        sample = samples[frame["sample_index"]]
        assert sample.truth_pose is not None
        yaw = sample.truth_pose.yaw_rad
        # OpenGL camera axes: it looks down -z, with +y up and +x to its right.
        assert np.dot(-c2w[:3, 2], [math.cos(yaw), math.sin(yaw), 0]) > math.cos(math.radians(1))
        assert np.dot(c2w[:3, 1], [0, 0, 1]) > math.cos(math.radians(1))
        assert np.dot(c2w[:3, 0], [math.sin(yaw), -math.cos(yaw), 0]) > math.cos(math.radians(1))
        assert BoxPx(*frame["box_px"]) == sample.box_px
    assert math.sqrt(np.mean(np.square(errors))) < 0.05


def test_the_model_and_points_are_read_by_colmap_and_plyfile(
    built: tuple[Path, ReconstructionReport],
) -> None:
    directory, result = built
    out = directory / "reconstruction"
    binary = pycolmap.Reconstruction(str(out / "sparse" / "0"))
    text = pycolmap.Reconstruction(str(out / "text"))
    assert binary.num_reg_images() == text.num_reg_images() == result.registered_count
    assert binary.num_points3D() == result.points
    ply = PlyData.read(str(out / "points.ply"))
    vertex = ply["vertex"]
    assert vertex.count == result.points
    colours = np.stack([vertex["red"], vertex["green"], vertex["blue"]], axis=1)
    assert colours.std() > 5  # real colours, not one flat value
    xyz = np.stack([vertex["x"], vertex["y"], vertex["z"]], axis=1)
    lx, ly, lz = SimConfig().world.size_m
    inside = (np.abs(xyz[:, 0]) < lx / 2 + 0.2) & (np.abs(xyz[:, 1]) < ly / 2 + 0.2)
    inside &= (xyz[:, 2] > -0.2) & (xyz[:, 2] < lz + 0.2)
    assert inside.mean() > 0.75  # in metres, most in the room (far ones triangulate badly)
    ball = np.array(SimConfig().world.object("ball").center_m)
    assert (np.linalg.norm(xyz - ball, axis=1) < 0.3).sum() >= 30  # the object itself
    assert (out / "preview.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_camera_centre_is_the_drone_centre_plus_the_turned_mount() -> None:
    cfg = SimConfig(render=False)
    world = SimWorld(cfg)
    try:
        pose = Pose(1.0, 0.5, 1.2, 0.7, roll_rad=0.1, pitch_rad=-0.15)
        world.place(pose)
        cam_id = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_CAMERA, "front")
        actual = np.array(world.data.cam_xpos[cam_id])
        pose = world.pose
    finally:
        world.close()
    r = body_rotation(pose.roll_rad, pose.pitch_rad, pose.yaw_rad)
    expected = np.array([pose.x_m, pose.y_m, pose.z_m]) + r @ np.array(cfg.camera_info.mount_m)
    assert np.allclose(actual, expected, atol=1e-6)


def _snapshot(directory: Path) -> dict[str, tuple[int, int]]:
    return {
        str(p.relative_to(directory)): (p.stat().st_size, p.stat().st_mtime_ns)
        for p in sorted(directory.rglob("*"))
    }


def _write(root: Path, name: str, images: list[np.ndarray]) -> Path:
    with CollectionWriter(root, name) as writer:
        for i, image in enumerate(images):
            writer.add(
                image, box_px=BoxPx(2, 2, 20, 20), psr=20.0, capture_time_s=float(i),
                frame_id=i, label="wall", truth_pose=Pose(0.1 * i, 0.0, 1.0, 0.0),
            )  # fmt: skip
    return writer.directory


def test_bad_collections_get_a_clear_message_and_are_left_unchanged(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rng = np.random.default_rng(0)
    tiny = _write(tmp_path, "tiny", [rng.integers(0, 255, (120, 160, 3), np.uint8)] * 3)
    empty = _write(tmp_path, "empty", [])
    grey = np.full((120, 160, 3), 128, np.uint8)
    wall = _write(tmp_path, "wall", [grey] * 10)
    before = {d: _snapshot(d) for d in (tiny, empty, wall)}
    with pytest.raises(ReconstructionError, match="has 3 photos: a 3D model needs at least 8"):
        reconstruct(tiny, OPTIONS)
    with pytest.raises(ReconstructionError, match="has 0 photos"):
        reconstruct(empty, OPTIONS)
    with pytest.raises(ReconstructionError, match="no 3D model could be built"):
        reconstruct(wall, OPTIONS)
    assert main(["dataset", "reconstruct", str(tiny), "--threads", "1"]) == 1
    assert "needs at least 8 overlapping photos" in capsys.readouterr().err
    for directory, files in before.items():
        assert _snapshot(directory) == files


def test_a_collection_being_written_is_refused(built: tuple[Path, ReconstructionReport]) -> None:
    directory, _ = built
    before = _snapshot(directory)
    with (
        CollectionWriter(directory.parent, directory.name),
        pytest.raises(ReconstructionError, match="still being collected"),
    ):
        reconstruct(directory, OPTIONS)
    assert _snapshot(directory) == before


def test_stats_show_registration_beside_coverage(
    built: tuple[Path, ReconstructionReport], capsys: pytest.CaptureFixture[str]
) -> None:
    directory, result = built
    assert main(["dataset", "stats", str(directory), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    registration = out["registration"]
    assert registration["registered"] == result.registered_count
    assert registration["images"] == 20 and registration["covered_bins"] <= out["covered_bins"]
    missing = [i for i, r in zip(result.sample_indices, result.registered, strict=True) if not r]
    assert registration["not_registered"] == missing
    assert main(["dataset", "stats", str(directory)]) == 0
    assert f"{result.registered_count} of 20 photos registered" in capsys.readouterr().out


def test_the_page_builds_shows_and_zips_the_model(
    built: tuple[Path, ReconstructionReport], tmp_path: Path
) -> None:
    directory, result = built
    rng = np.random.default_rng(1)
    _write(directory.parent, "few", [rng.integers(0, 255, (90, 160, 3), np.uint8)] * 4)

    async def run() -> None:
        app = web.Application()
        Gallery(directory.parent, ReconstructionJobs(threads=1)).add_routes(app)
        async with TestClient(TestServer(app, host="127.0.0.1", port=0)) as client:
            listing = await (await client.get(f"/api/collections/{directory.name}")).json()
            flags = {s["index"]: s["registered"] for s in listing["samples"]}
            assert flags == dict(zip(result.sample_indices, result.registered, strict=True))
            base = f"/api/collections/{directory.name}/reconstruction"
            status = await (await client.get(base)).json()
            assert status["state"] == "done"
            assert status["report"]["registered"] == result.registered_count
            png = await client.get(f"/api/collections/{directory.name}/reconstruction/preview.png")
            assert (await png.read())[:4] == b"\x89PNG"
            response = await client.get(f"/api/collections/{directory.name}/reconstruction/zip")
            archive = zipfile.ZipFile(io.BytesIO(await response.read()))
            names = set(archive.namelist())
            root = f"{directory.name}/reconstruction"
            transforms = json.loads(archive.read(f"{root}/transforms.json"))
            for frame in transforms["frames"]:  # every ../images/ path resolves in the zip
                assert f"{directory.name}/{frame['file_path'][3:]}" in names
            assert f"{root}/sparse/0/cameras.bin" in names and f"{root}/points.ply" in names
            # A build of a collection too small runs in its own process and says why.
            assert (await client.post("/api/collections/few/reconstruction")).status == 202
            busy = await client.post(f"/api/collections/{directory.name}/reconstruction")
            assert busy.status == 409
            for _ in range(600):
                status = await (await client.get("/api/collections/few/reconstruction")).json()
                if status["state"] != "running":
                    break
                await asyncio.sleep(0.1)
            assert status["state"] == "failed"
            assert "needs at least 8 overlapping photos" in status["message"]
            none = await client.get("/api/collections/few/reconstruction/preview.png")
            assert none.status == 404

    asyncio.run(run())


def test_without_ground_truth_the_path_is_dead_reckoned_from_telemetry(
    built: tuple[Path, ReconstructionReport], tmp_path: Path
) -> None:
    directory, _ = built
    copy = tmp_path / "no-truth"
    (copy / "images").mkdir(parents=True)
    lines = []
    for line in (directory / "samples.jsonl").read_text().splitlines():
        value = json.loads(line)
        value["truth_pose"] = value["target_bearing_rad"] = None
        lines.append(json.dumps(value) + "\n")
        name = value["image_file"]
        (copy / name).write_bytes((directory / name).read_bytes())
    (copy / "samples.jsonl").write_text("".join(lines))
    (copy / "camera.json").write_bytes((directory / "camera.json").read_bytes())
    result = reconstruct(copy, OPTIONS)
    report = json.loads((copy / "reconstruction" / "report.json").read_text())
    assert report["intrinsics"] == "saved" and report["fit"]["positions"] == "telemetry"
    assert result.registered_share >= 0.9
    # Dead reckoning starts at (0, 0): compare the shape of the path with the truth's.
    truth = _truth_camera_centers(directory)
    frames = json.loads((copy / "reconstruction" / "transforms.json").read_text())["frames"]
    found = np.array([np.array(f["transform_matrix"])[:3, 3] for f in frames])
    wanted = np.array([truth[f"images/{Path(f['file_path']).name}"] for f in frames])
    placed = umeyama(found, wanted)
    assert rms_m(placed.apply(found), wanted) < 0.05
    assert placed.scale == pytest.approx(1.0, abs=0.05)  # metres from the telemetry
    assert report["fit"]["residual_rms_m"] < 0.1
