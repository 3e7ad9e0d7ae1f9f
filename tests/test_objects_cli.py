"""``actor-drake objects list | make | check`` through the CLI entry point."""

import json

import numpy as np
import pytest
import trimesh

from actor_drake.cli import main
from actor_drake.objects import TEST_OBJECTS, load_mesh, make_object


def test_list_shows_every_test_object(capsys):
    assert main(["objects", "list"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].split() == ["name", "category", "height_cm", "width_cm", "faces", "watertight"]
    rows = {line.split()[0]: line.split() for line in lines[1:1 + len(TEST_OBJECTS)]}
    assert set(rows) == set(TEST_OBJECTS)
    assert all(row[1] == TEST_OBJECTS[name] and row[-1] == "yes" for name, row in rows.items())
    assert 11.0 < float(rows["can"][2]) < 12.0
    assert "bottle     height 15.0-30.0 cm" in out


def test_make_category_and_name(tmp_path, capsys):
    out = tmp_path / "cup7.obj"
    assert main(["objects", "make", "--category", "cup", "--seed", "7", "--out", str(out)]) == 0
    assert "cup seed 7" in capsys.readouterr().out
    written, expected = load_mesh(out), make_object("cup", 7)
    assert written.is_volume and written.volume == pytest.approx(expected.volume, rel=1e-6)
    out = tmp_path / "glass.obj"
    assert main(["objects", "make", "--name", "wineglass", "--out", str(out)]) == 0
    assert trimesh.load(out).is_volume


@pytest.mark.parametrize("argv, message", [
    (["objects", "make", "--category", "teapot", "--out", "x.obj"], "unknown category 'teapot'"),
    (["objects", "make", "--name", "bottle_3", "--out", "x.obj"], "unknown test object"),
    (["objects", "make", "--category", "can", "--seed", "-2", "--out", "x.obj"], "seed"),
    (["objects", "make", "--category", "can", "--out", "x.stl"], ".obj"),
    (["objects", "check", "--points", "1"], "--points"),
    (["objects", "make", "--name", "can", "--seed", "3", "--out", "x.obj"], "--seed applies to --category"),
    (["objects", "make", "--name", "can", "--height-m", "0.1", "--out", "x.obj"], "apply to --mesh"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert message in captured.err and captured.err.count("\n") == 1 and "Traceback" not in captured.err
    assert not (tmp_path / "x.obj").exists()


def test_make_needs_exactly_one_source(capsys):
    assert main(["objects", "make", "--category", "can", "--name", "can", "--out", "x.obj"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not allowed with argument --category" in err


def test_check_writes_objects_and_metrics(tmp_path, capsys):
    out = tmp_path / "check"
    assert main(["objects", "check", "--out", str(out), "--points", "256"]) == 0
    printed = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == set(TEST_OBJECTS)
    for name, row in summary.items():
        assert (out / f"{name}.obj").is_file() and (out / f"{name}_samples.ply").is_file()
        assert row["watertight"]
        # Two samplings of one surface differ by sampling noise only: millimetres, not zero.
        assert 0.0 < row["chamfer"] < 0.03 and row["chamfer"] <= 2 * row["hausdorff"]
        assert 0.0 < row["emd"] < 0.03
        assert name in printed


def test_make_from_a_user_mesh_repairs_scales_and_places_it(tmp_path, capsys):
    box = trimesh.creation.box(extents=[60.0, 40.0, 120.0])  # millimetres, one triangle missing
    box.update_faces(np.arange(1, len(box.faces)))
    source = tmp_path / "box_mm.stl"
    box.export(source)
    out = tmp_path / "box.obj"
    assert main(["objects", "make", "--mesh", str(source), "--height-m", "0.12", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "watertight" in captured.out and "warning" not in captured.err  # hole closed, scale asked for
    placed = load_mesh(out)
    np.testing.assert_allclose(placed.bounds, [[-0.03, -0.02, 0.0], [0.03, 0.02, 0.12]], atol=1e-6)
    # y-up: the 40 mm side becomes the height.
    assert main(["objects", "make", "--mesh", str(source), "--y-up", "--height-m", "0.04", "--out", str(out)]) == 0
    np.testing.assert_allclose(load_mesh(out).extents, [0.06, 0.12, 0.04], atol=1e-6)
    # Without a target height a millimetre mesh is written as is, with a one-line warning.
    assert main(["objects", "make", "--mesh", str(source), "--out", str(out)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "millimetres" in err[0]


def test_make_from_an_unreadable_mesh_is_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.ply"
    bad.write_text("ply\nformat ascii 1.0\nelement vertex 3\nend_header\n1 2\n")
    assert main(["objects", "make", "--mesh", str(bad), "--out", str(tmp_path / "x.obj")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.ply" in err
