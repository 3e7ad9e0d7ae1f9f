"""Bad input, by class, at the command line: each case exits 2 with one line on stderr that
names the problem, no traceback, and leaves no partial output (issue 18)."""

import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from actor_drake.cli import main
from actor_drake.pointcloud import read_ply, sample_surface, write_ply

REPO = Path(__file__).resolve().parents[1]
DIAGRAMS = REPO / "diagrams"


def one_line_error(capsys, argv, needle):
    """Run ``actor-drake argv``; it must exit 2 with one stderr line containing ``needle``."""
    assert main([str(a) for a in argv]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "Meshcat listening" not in line]
    assert len(err) == 1 and needle in err[0] and "Traceback" not in err[0], err
    return err[0]


def files_in(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


@pytest.fixture
def cloud(tmp_path):
    """An 80-point cloud of a 20 cm cylinder standing on z = 0, as a PLY file."""
    mesh = trimesh.creation.cylinder(radius=0.035, height=0.2, sections=48)
    mesh.apply_translation([0.0, 0.0, 0.1])
    path = tmp_path / "in.ply"
    write_ply(path, sample_surface(mesh, 80, seed=0))
    return path


# --- OS errors on user paths, checked before any work ---------------------------------------------

def test_output_paths_are_checked_before_the_work_and_leave_nothing(tmp_path, capsys, cloud, tiny_weights):
    folder = tmp_path / "folder"
    folder.mkdir()
    reconstruct = ["reconstruct", cloud, "--weights", tiny_weights]
    before = files_in(tmp_path)
    one_line_error(capsys, reconstruct + ["--out", tmp_path / "dense.ply", "--surface", folder],
                   f"--surface {folder} is a folder")
    one_line_error(capsys, reconstruct + ["--out", folder], "is a folder; a file name is expected")
    one_line_error(capsys, reconstruct + ["--out", cloud / "dense.ply"], f"{cloud} is a file, not a folder")
    one_line_error(capsys, reconstruct + ["--out", tmp_path / "same.ply", "--surface", tmp_path / "same.ply"],
                   "same file")
    (tmp_path / "made.obj").mkdir()
    one_line_error(capsys, ["objects", "make", "--name", "can", "--out", tmp_path / "made.obj"], "is a folder")
    one_line_error(capsys, ["objects", "check", "--out", cloud], "is a file; a folder is expected")
    one_line_error(capsys, ["diagram", "--scenario", DIAGRAMS / "actor_bottle.yaml", "--out", folder], "is a folder")
    one_line_error(capsys, ["simulate", "--scenario", DIAGRAMS / "press_pad.yaml", "--html", folder], "--html")
    one_line_error(capsys, ["evaluate", "--quick", "--out", cloud], "is a file; a folder is expected")
    one_line_error(capsys, ["estimate-pose", "--scene", cloud, "--model", cloud, "--init", folder], "--init")
    one_line_error(capsys, ["metrics", folder, cloud], "is a folder, not a file")
    one_line_error(capsys, ["reconstruct", tmp_path / "missing.ply", "--out", tmp_path / "x.ply"], "no such file")
    assert files_in(tmp_path) == before | {"made.obj"}


def test_unwritable_folders_are_named(tmp_path, capsys, cloud):
    if Path("/proc").is_dir():  # not writable even for root
        one_line_error(capsys, ["reconstruct", cloud, "--out", "/proc/actor-drake/x.ply"], "cannot write in /proc")
    if os.geteuid() != 0:  # root ignores permissions
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        one_line_error(capsys, ["objects", "check", "--out", locked / "run"], "cannot write in")
        locked.chmod(0o700)


def test_explore_out_is_checked_before_the_simulation(tmp_path, capsys, monkeypatch):
    import actor_drake.pipeline.explore as explore

    def no_simulation(*args, **kwargs):
        raise AssertionError("explore must not start with a bad --out")

    monkeypatch.setattr(explore, "run_explore", no_simulation)
    (tmp_path / "file").write_text("x")
    one_line_error(capsys, ["explore", "--object", "can", "--out", tmp_path / "file"], "is a file; a folder")
    one_line_error(capsys, ["explore", "--object", "can", "--out", tmp_path / "file" / "run"], "is a file, not a folder")


# --- undecodable input -----------------------------------------------------------------------------

def test_binary_and_malformed_text_inputs_are_named(tmp_path, capsys, cloud):
    binary = tmp_path / "binary.bin"
    binary.write_bytes(bytes(range(128, 256)) * 4)
    one_line_error(capsys, ["simulate", "--scenario", binary], "is not a text file")
    one_line_error(capsys, ["explore", "--scenario", binary, "--out", tmp_path / "run"], "is not a text file")
    one_line_error(capsys, ["diagram", "--scenario", binary, "--out", tmp_path / "d.svg"], "is not a text file")
    one_line_error(capsys, ["estimate-pose", "--scene", cloud, "--model", cloud, "--init", binary],
                   "--init")
    ascii_header = b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
    (tmp_path / "binary_body.ply").write_bytes(ascii_header + b"end_header\n" + bytes(range(128, 256)))
    one_line_error(capsys, ["metrics", tmp_path / "binary_body.ply", cloud], "non-text data")
    one_line_error(capsys, ["metrics", binary, cloud], "is not a PLY file")
    broken = tmp_path / "broken.yaml"
    broken.write_text("object: {name: [can\n")
    one_line_error(capsys, ["simulate", "--scenario", broken], "not valid YAML")
    assert not (tmp_path / "run").exists() and not (tmp_path / "d.svg").exists()


# --- PLY headers that lie --------------------------------------------------------------------------

HEADER = "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nend_header\n"


@pytest.mark.parametrize("count, rows, message", [
    ("abc", 3, "needs a non-negative element count"),
    ("-3", 3, "needs a non-negative element count"),
    ("2", 3, "its header says 2 rows (2 vertices), but 3 follow"),
    ("5", 3, "is truncated: its header says 5 vertices, 3 rows follow"),
])
def test_ascii_ply_headers_that_disagree_with_the_rows(tmp_path, capsys, count, rows, message):
    path = tmp_path / "lies.ply"
    path.write_text(HEADER.format(count) + "".join(f"{i} 0 {i}\n" for i in range(rows)))
    one_line_error(capsys, ["metrics", path, path], message)


def test_binary_ply_with_more_rows_than_its_header(tmp_path, capsys):
    path = tmp_path / "lies.ply"
    write_ply(path, np.random.default_rng(0).random((10, 3)))
    path.write_bytes(path.read_bytes().replace(b"element vertex 10", b"element vertex 8"))
    one_line_error(capsys, ["metrics", path, path], "its header says 8 vertices, but the data holds 10")


# --- values ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("strategies, message", [
    ("uniform,random", "strategies must include nbt"),
    ("nbt,greedy", "unknown strategy 'greedy'; choose one of nbt, uniform, random, learned, or name your own class"),
    ("nbt,nbt", "strategies listed twice: nbt, nbt"),
    (",", "strategies must include nbt"),
])
def test_evaluate_refuses_bad_strategies(tmp_path, capsys, strategies, message):
    run = tmp_path / "run"
    one_line_error(capsys, ["evaluate", "--quick", "--strategies", strategies, "--out", run], message)
    assert not run.exists()


def test_negative_seeds_are_refused_everywhere(tmp_path, capsys):
    run = tmp_path / "run"
    one_line_error(capsys, ["explore", "--object", "can", "--seed", "-1", "--out", run], "argument --seed")
    one_line_error(capsys, ["evaluate", "--quick", "--seed", "-1", "--out", run], "argument --seed")
    one_line_error(capsys, ["objects", "make", "--category", "can", "--seed", "-1", "--out", tmp_path / "x.obj"],
                   "argument --seed")
    world = tmp_path / "world.yaml"
    world.write_text("object: {name: cup, seed: -1}\n")
    one_line_error(capsys, ["simulate", "--scenario", world], "object.seed must be a non-negative integer")
    actor = tmp_path / "actor.yaml"
    actor.write_text("world: {object: {name: can}}\nexplore: {seed: -1}\n")
    one_line_error(capsys, ["explore", "--scenario", actor, "--out", run], "explore.seed must be a non-negative")
    assert not run.exists() and not (tmp_path / "x.obj").exists()


@pytest.mark.slow
def test_a_large_cloud_is_voxel_subsampled_with_a_warning(tmp_path, tiny_weights):
    mesh = trimesh.creation.cylinder(radius=0.035, height=0.2, sections=48)
    write_ply(tmp_path / "scan.ply", sample_surface(mesh, 200_000, seed=0))
    completed = subprocess.run([sys.executable, "-m", "actor_drake", "reconstruct", str(tmp_path / "scan.ply"),
                                "--out", str(tmp_path / "dense.ply"), "--weights", str(tiny_weights)],
                               capture_output=True, text=True, timeout=120,
                               env=dict(os.environ, OMP_NUM_THREADS="1"))
    assert completed.returncode == 0, completed.stderr
    assert completed.stderr.strip() == ("actor-drake reconstruct: warning: input point cloud has 200000 points; "
                                        "voxel-grid subsampled to 2048 (the most the network takes)")
    assert read_ply(tmp_path / "dense.ply").shape == (256, 3)
    peak_gib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 2**20  # KiB on Linux
    assert peak_gib < 3.0  # the whole cloud through the attention layer would need 160 GB


def test_gpis_subsamples_a_large_cloud_and_its_normals_together():
    from actor_drake.errors import InputWarning
    from actor_drake.reconstruction.gpis import GpisConfig, gpis_surface

    mesh = trimesh.creation.cylinder(radius=0.035, height=0.1, sections=48)
    points, normals = sample_surface(mesh, 5000, seed=0, return_normals=True)
    with pytest.warns(InputWarning, match="5000 points; voxel-grid subsampled to 100"):
        surface = gpis_surface(points, normals, GpisConfig(max_points=100, grid_cells=24))
    assert np.abs(surface.vertices).max() < 0.1


# --- wrong answers that used to exit 0 ----------------------------------------------------------------

def test_a_non_finite_height_makes_no_obj(tmp_path, capsys):
    source = tmp_path / "box.obj"
    trimesh.creation.box(extents=(0.05, 0.05, 0.1)).export(source)
    for value in ("inf", "nan", "-0.1", "0"):
        one_line_error(capsys, ["objects", "make", "--mesh", source, "--height-m", value, "--out", tmp_path / "o.obj"],
                       "argument --height-m")
    assert not (tmp_path / "o.obj").exists()

    from actor_drake.errors import MeshError
    from actor_drake.objects import write_obj

    with pytest.raises(MeshError, match="non-finite"):
        write_obj(trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]], [[0, 1, 2]], process=False),
                  tmp_path / "nan.obj")
    assert not list(tmp_path.glob("*nan.obj*"))


def test_a_floor_far_below_or_above_the_cloud_is_an_error(tmp_path, capsys, cloud, tiny_weights):
    out = tmp_path / "dense.ply"
    base = ["reconstruct", cloud, "--out", out, "--weights", tiny_weights]
    one_line_error(capsys, base + ["--floor-z", "-10"], "floor height -10 m is 10 m below the cloud")
    one_line_error(capsys, base + ["--floor-z", "5"], "floor height 5 m is above 80 of the 80 points")
    one_line_error(capsys, base + ["--floor-z", "nan"], "argument --floor-z")
    one_line_error(capsys, base + ["--floor-z", "0", "--method", "gpis"], "--floor-z, --weights apply to --method actor")
    assert not out.exists()
    assert main([str(a) for a in base + ["--floor-z", "-0.01"]]) == 0 and out.exists()  # a floor just below


@pytest.mark.parametrize("method", ["actor", "gpis"])
@pytest.mark.parametrize("points", [np.outer(np.linspace(0.0, 0.2, 40), [1.0, 0.5, 0.2]), np.full((40, 3), 0.1)],
                         ids=["collinear", "coincident"])
def test_degenerate_clouds_are_refused_by_every_command(tmp_path, capsys, tiny_weights, method, points):
    write_ply(tmp_path / "line.ply", points)
    weights = ["--weights", tiny_weights] if method == "actor" else []
    one_line_error(capsys, ["reconstruct", tmp_path / "line.ply", "--out", tmp_path / "x.ply", "--method", method]
                   + weights, "is degenerate: its 40 points are collinear (or coincident)")
    one_line_error(capsys, ["estimate-pose", "--scene", tmp_path / "line.ply", "--model", tmp_path / "line.ply"],
                   "collinear (or coincident)")
    assert not (tmp_path / "x.ply").exists()


def test_an_exploration_scenario_given_to_simulate_names_explore(capsys):
    line = one_line_error(capsys, ["simulate", "--scenario", DIAGRAMS / "actor_bottle.yaml"],
                          "is an exploration scenario")
    assert "actor-drake explore --scenario" in line


@pytest.mark.slow
def test_a_robot_that_starts_in_collision_is_an_error(tmp_path, capsys):
    path = tmp_path / "inside.yaml"
    path.write_text("object: {name: can}\nkeyframes:\n  - {time_s: 0.0, position_m: [0, 0, 0.05]}\n")
    one_line_error(capsys, ["simulate", "--scenario", path], "the robot starts in collision (gripper_base touches object")


@pytest.mark.slow
@pytest.mark.parametrize("text", ["robot: rig\nobject: {name: bottle_2}\n", "robot: ur5\nobject: {name: bottle_2}\n", ""],
                         ids=["rig", "ur5", "empty file"])
def test_without_keyframes_the_robot_holds_home_and_the_object_rests(text):
    from actor_drake.world.scenario import loads_scenario
    from actor_drake.world.simulation import run_scenario

    summary = run_scenario(loads_scenario(text), duration_s=1.0)
    assert summary.object_displacement_m < 1e-3 and summary.max_taxels_in_contact == 0


# --- odd inputs of issue 47 ---------------------------------------------------------------------------

def test_a_scene_in_millimetres_is_named_not_a_singular_matrix(tmp_path, capsys, cloud):
    """The scene in millimetres, the model in metres: used to end in numpy's LinAlgError
    from the TIQF's Kalman update."""
    write_ply(tmp_path / "scene_mm.ply", read_ply(cloud) * 1000.0)
    for method in ("tiqf", "icp", "sparse-icp"):
        line = one_line_error(capsys, ["estimate-pose", "--scene", tmp_path / "scene_mm.ply", "--model", cloud,
                                       "--scale", "--method", method], "the clouds are in different units")
        assert "is the scene in millimetres?" in line and "give both in metres" in line


@pytest.mark.parametrize("method", ["actor", "gpis"])
def test_a_cloud_a_million_metres_out_is_reconstructed_as_at_the_origin(tmp_path, cloud, tiny_weights, method):
    """Used to exit 0 with 11 distinct points (float32 PLYs: a 6 cm grid there); GPIS's and
    ball pivoting's normals lost every digit in Open3D that far out."""
    offset = np.array([1e6, -2e6, 0.0])
    write_ply(tmp_path / "far.ply", read_ply(cloud) + offset)
    weights = ["--weights", tiny_weights] if method == "actor" else []
    results = {}
    for name, source in (("near", cloud), ("far", tmp_path / "far.ply")):
        out, surface = tmp_path / f"{name}_dense.ply", tmp_path / f"{name}_surface.ply"
        assert main([str(a) for a in ["reconstruct", source, "--out", out, "--surface", surface, "--method", method]
                     + weights]) == 0
        results[name] = (read_ply(out), trimesh.load(surface, process=False))
    (near, near_surface), (far, far_surface) = results["near"], results["far"]
    assert len(np.unique(far, axis=0)) == len(far) == len(near)
    np.testing.assert_allclose(far - offset, near, atol=1e-5)
    np.testing.assert_allclose(np.asarray(far_surface.vertices) - offset, near_surface.vertices, atol=1e-5)
