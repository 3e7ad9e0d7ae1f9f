"""Object generation: the vectorised lathe against trimesh's own ``creation.revolve`` on the
same profiles (a baseline measured in the same run), and the cost of one training instance
per category (profile, revolve, unions, checks) and of loading a mesh with repair."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import trimesh

from actor_drake.objects import CATEGORIES, TEST_PARAMETERS, load_mesh, make_object, profiles, write_obj
from actor_drake.objects.cup import SEGMENTS as CUP_SEGMENTS
from actor_drake.objects.cup import cup_profile
from benchmarks import best_of_s


def main() -> None:
    profile = cup_profile(TEST_PARAMETERS["cup_3"])
    ours = profiles.revolve(profile, CUP_SEGMENTS)
    theirs = trimesh.creation.revolve(profile, sections=CUP_SEGMENTS)
    rows = [
        ("revolve cup_3 profile (actor_drake lathe)", best_of_s(lambda: profiles.revolve(profile, CUP_SEGMENTS), 50)),
        ("baseline: trimesh.creation.revolve", best_of_s(lambda: trimesh.creation.revolve(profile, sections=CUP_SEGMENTS), 50)),
    ]
    base = rows[1][1]
    print(f"{'operation':46s} {'time ms':>9s} {'x baseline':>11s}  faces  watertight")
    for (name, seconds), mesh in zip(rows, (ours, theirs)):
        print(f"{name:46s} {seconds * 1e3:9.3f} {seconds / base:11.2f}  {len(mesh.faces):5d}  {mesh.is_watertight}")

    print(f"\n{'make_object, one training instance':46s} {'time ms':>9s}  faces (seeds 0-9)")
    for category in CATEGORIES:
        seconds = best_of_s(lambda: [make_object(category, seed) for seed in range(10)], 2) / 10
        faces = [len(make_object(category, seed).faces) for seed in range(10)]
        print(f"{category:46s} {seconds * 1e3:9.2f}  {min(faces)}-{max(faces)}")

    with tempfile.TemporaryDirectory() as folder:
        mesh = make_object("detergent", 0)
        soup = trimesh.Trimesh(mesh.vertices[mesh.faces].reshape(-1, 3), np.arange(3 * len(mesh.faces)).reshape(-1, 3),
                               process=False)
        path = write_obj(soup, Path(folder) / "soup.obj")
        seconds = best_of_s(lambda: load_mesh(path), 5)
    print(f"\nload_mesh + repair of a {len(mesh.faces)}-face triangle soup (OBJ): {seconds * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
