"""Write models/reconstruction/MODEL_CARD.md from a training run, the exported weights and the
reconstruction benchmark's JSON (``python -m benchmarks.bench_reconstruction --json``).

    python scripts/make_model_card.py --run runs/actor_net_families --weights models/reconstruction/actor_net.pt \
        --bench runs/actor_net_families/bench_reconstruction.json --out models/reconstruction/MODEL_CARD.md

Besides reading those files it measures two things: the validation Chamfer of the exported
file itself on the instance and held-out family splits (BN statistics recalibrated, as
shipped; the run's log validates with the running statistics), and the sampling floor of the
test objects (Chamfer between two independent 2048-point samples of the same surface: what a
perfect reconstruction would score).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
from pathlib import Path

import numpy as np

PAPER_IMPROVEMENT_PERCENT = {"chamfer": 45.0, "hausdorff": 23.5, "emd": 28.0}
GROUP_TITLES = {"test/robot": "Test objects, clouds from the robot's reach (above 35 mm)",
                "test/base": "Test objects, clouds reaching the base (above 5 mm)",
                "families/robot": "Held-out generator families, clouds from the robot's reach (above 35 mm)",
                "families/base": "Held-out generator families, clouds reaching the base (above 5 mm)",
                "test/top": "Test objects, clouds of the top half only (above half the height)",
                "families/top": "Held-out generator families, clouds of the top half only (above half the height)",
                "test/patches": "Test objects, 3 to 8 contact patches from the robot's reach (above 35 mm)",
                "families/patches": "Held-out generator families, 3 to 8 contact patches from the robot's reach "
                                    "(above 35 mm)",
                "explored/robot": "Test objects, the explore job's final clouds (NBT, 20 actions, seed 0)"}


def _mm(value_m) -> str:
    return "-" if value_m is None else f"{1e3 * value_m:.2f}"


def _cells(values: dict, keys) -> str:
    """Table cells of ``values[k]`` (metres) for ``keys``, the lowest in bold."""
    best = min(values[k] for k in keys)
    return " | ".join(f"**{_mm(values[k])}**" if values[k] == best else _mm(values[k]) for k in keys)


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def shipped_validation(weights: Path, train_config) -> dict:
    """Validation Chamfer (metres) of the weights file on the run's validation instances and,
    when the run had them, its held-out family instances."""
    from actor_drake.reconstruction.dataset import family_validation_clouds, train_and_validation_clouds
    from actor_drake.reconstruction.inference import load_model
    from actor_drake.reconstruction.train import validate, validation_batches

    net = load_model(weights).net
    _, val_clouds = train_and_validation_clouds(train_config.dataset)
    result = validate(net, validation_batches(val_clouds, train_config.dataset), val_clouds.categories, "cpu")
    families = family_validation_clouds(train_config.dataset)
    if families is not None:
        result["held_out_families"] = validate(net, validation_batches(families, train_config.dataset),
                                               families.categories, "cpu")
    return result


def sampling_floor() -> dict:
    """Chamfer (metres) between two independent 2048-point surface samples of each test object."""
    from actor_drake.metrics import chamfer
    from actor_drake.objects import TEST_OBJECTS, make_test_object
    from actor_drake.pointcloud import sample_surface

    return {name: chamfer(sample_surface(make_test_object(name), 2048, seed=101),
                          sample_surface(make_test_object(name), 2048, seed=202)) for name in TEST_OBJECTS}


def _families_table() -> list[str]:
    from actor_drake.objects import CATEGORIES
    from actor_drake.objects.families import FREEFORM_FAMILIES, HELD_OUT_FAMILIES, training_families

    lines = ["| category | training families (share of draws) | held-out family (validation only) |", "|---|---|---|"]
    for category in CATEGORIES:
        shares = ", ".join(f"{name} {100 * p:.0f} %" for name, p in training_families(category).items())
        held = HELD_OUT_FAMILIES[category]
        doc = (FREEFORM_FAMILIES[category][held][0].__doc__ or "").strip().split(":", 1)[-1].strip().rstrip(".")
        lines.append(f"| {category} | {shares} | {held}: {doc} |")
    return lines


def _validation_tables(val_log: list[dict], shipped: dict, categories, start: dict | None = None) -> list[str]:
    lines = []
    for key, title in ((None, "instance split (training families, unseen seeds)"),
                       ("held_out_families", "held-out family split (families never trained on)")):
        logs = [r.get(key) if key else r for r in val_log[-3:]]
        logs = [(r["step"], v) for r, v in zip(val_log[-3:], logs) if v]
        final = shipped.get(key) if key else shipped
        if final is None:
            continue
        before = (start.get(key) if key else start) if start else None
        def row(label, cells):
            return "| " + " | ".join([label, *cells]) + " |"

        lines += ["", f"**{title}**", "", row("category", [f"log step {s}" for s, _ in logs] + ["shipped"]
                                                + (["started from"] if before else [])),
                  "|---|" + "---:|" * (len(logs) + 1 + bool(before))]
        for category in categories:
            lines.append(row(category, [_mm(v["chamfer_m"][category]) for _, v in logs]
                             + [_mm(final["chamfer_m"][category])]
                             + ([_mm(before["chamfer_m"][category])] if before else [])))
        lines.append(row("**mean**", [_mm(v["chamfer_m_mean"]) for _, v in logs]
                         + [f"**{_mm(final['chamfer_m_mean'])}**"] + ([_mm(before["chamfer_m_mean"])] if before else [])))
        lines.append(row("tactile-like only", [_mm(v["chamfer_m_tactile"]) for _, v in logs]
                         + [_mm(final["chamfer_m_tactile"])] + ([_mm(before["chamfer_m_tactile"])] if before else [])))
    return lines


def _bench_tables(bench: dict, floor: dict) -> list[str]:
    groups = bench["summary"]["groups"]
    emd_kind = "exact (assignment)" if bench["exact_emd"] else "approximate"
    lines = []
    for group, entry in groups.items():
        per_object, overall = entry["per_object"], entry["overall"]
        cd_methods = [m for m in ("actor", "actor+input", "gpis", "hull", "input") if m in overall]
        lines += ["", f"### {GROUP_TITLES.get(group, group)}", "",
                  "| object | " + " | ".join(f"CD {m}" for m in cd_methods) + " | EMD actor | EMD gpis | EMD hull "
                  "| HD actor | HD gpis |" + (" CD floor |" if group.startswith("test") else ""),
                  "|---|" + "---:|" * (len(cd_methods) + 5 + group.startswith("test"))]
        for obj, values in list(per_object.items()) + [("**mean**", overall)]:
            cd = {m: values[m]["chamfer"] for m in cd_methods}
            emd = {m: values[m]["emd"] for m in ("actor", "gpis", "hull")}
            hd = {m: values[m]["hausdorff"] for m in ("actor", "gpis")}
            row = f"| {obj} | {_cells(cd, cd_methods)} | {_cells(emd, emd)} | {_cells(hd, hd)} |"
            if group.startswith("test"):
                row += f" {_mm(floor.get(obj, float(np.mean(list(floor.values())))))} |"
            lines.append(row)
        lines += ["", "| reduction (mean of objects; worst object) | vs GPIS | vs hull |", "|---|---:|---:|"]
        for actor in ("actor", "actor+input"):
            for metric in ("chamfer", "hausdorff", "emd"):
                cells = [f"{entry[f'{actor}_vs_{b}_percent'][metric]:.1f} %; "
                         f"{entry[f'{actor}_vs_{b}_worst_object_percent'][metric]:.1f} %" for b in ("gpis", "hull")]
                lines.append(f"| {actor} {metric} | " + " | ".join(cells) + " |")
    lines += ["", f"EMD {emd_kind}. Bold: the lowest of a row's group of columns."]
    return lines


def benchmark_section(bench: dict, floor: dict, total_steps: int) -> list[str]:
    """The card's lines from its benchmark on: the tables, the issue's targets, the refinement's
    gain, the timings and the known limits (``total_steps``: the weights' training steps)."""
    from actor_drake import __version__

    groups = bench["summary"]["groups"]
    shipped = bench.get("targets_method", "actor")
    lines = [
        "",
        f"## Benchmark: ACTOR vs GPIS, the convex hull of the input and the input ({bench['n_clouds']} clouds of "
        "100-120 points per object and reach)",
        f"`python -m benchmarks.bench_reconstruction --json ...` (actor-drake {__version__}): tactile-like clouds (reachable surface above the "
        "given height, at random yaw); ACTOR is given the table's height, GPIS the points; the hull is sampled "
        "with 2048 points on its surface; `actor` is the network's output alone"
        + (f" (for the cloud canonicalised, as `reconstruct` does by default: turned to its section's principal "
           f"axes and stretched into its category's trained proportions, {bench.get('yaw_hypotheses', 1)} turn(s), "
           "the answer mapped back)" if bench.get("canonical_aspect") else " (no canonicalisation)")
        + ", `actor+input` what `reconstruct` "
        "returns by default: that output spread more evenly within its tangent planes, its points near the measured "
        "ones snapped onto their planes and the input points swapped in for the output points they are matched to; metrics against 2048 surface points. CD floor = Chamfer between two "
        "independent 2048-point samples of the true surface (a perfect reconstruction's score). Held-out family "
        "objects: one instance per category of the family no training draw comes from.",
        *_bench_tables(bench, floor),
        "",
        f"## The issue's targets (`{bench.get('targets_method', 'actor')}`: what `reconstruct` returns by default)",
        "",
        "| target | measured | needed | |",
        "|---|---:|---:|---|",
    ]
    for label, measured, required, met in bench["targets"]:
        lines.append(f"| {label} | {measured:.1f} % | >= {required:.0f} % | {'met' if met else '**missed**'} |")
    test_robot = groups.get("test/robot")
    if test_robot:
        lines += ["", f"Against the paper (test objects, robot reach, `{shipped}`; the paper gives only mean "
                      "reductions):", "",
                  "| reduction vs GPIS | measured here | paper |", "|---|---:|---:|"]
        for metric, label in (("chamfer", "Chamfer (CD)"), ("hausdorff", "Hausdorff (HD)"), ("emd", "EMD")):
            lines.append(f"| {label} | {test_robot[f'{shipped}_vs_gpis_percent'][metric]:.1f} % | "
                         f"{PAPER_IMPROVEMENT_PERCENT[metric]:.1f} % |")
    merge = {group: (1 - e["overall"]["actor+input"]["chamfer"] / e["overall"]["actor"]["chamfer"],
                     1 - e["overall"]["actor+input"]["emd"] / e["overall"]["actor"]["emd"]) for group, e in groups.items()}
    lines += ["", "**Refining the output (the spread, the snap and the merge)** (`actor+input` against `actor`; "
              "CD, EMD lower by): "
              + "; ".join(f"{g} {100 * cd:.1f} %, {100 * em:.1f} %" for g, (cd, em) in merge.items()) + "."]
    latency, training = bench["summary"].get("latency", {}), bench["summary"].get("training", {})
    if latency:
        lines += ["", f"CPU inference, 120 points: ACTOR {1e3 * latency['actor_median_s']:.0f} ms per cloud (median "
                      f"of 50, {latency.get('threads', 1)} torch thread(s), shared machine), GPIS {1e3 * latency['gpis_s']:.0f} ms. Training throughput "
                      f"(benchmark, batch 8, one thread): {training.get('kdtree_steps_per_s', float('nan')):.2f} "
                      f"steps/s with the KD-tree Chamfer, {training.get('kdtree+sliced_steps_per_s', float('nan')):.2f} "
                      "with the sliced-Wasserstein term."]
    per_object = test_robot["per_object"] if test_robot else {}
    losses = [o for o, v in per_object.items() if v[shipped]["chamfer"] >= v["gpis"]["chamfer"]]
    lines += [
        "",
        "## Known limits",
        "- Trained on procedural synthetic shapes only. The held-out families measure generalisation to styles "
        "the generator makes but training never saw; real objects (scans, CAD models from other sources) were not "
        "used for training, tuning or selection, and this card reports no number on them.",
        "- Tactile-like inputs are sampled from the true surface (reachable part, voxel grid, 0.5 mm noise), "
        "not from simulated contacts; clouds from the explore job are clustered along the actions and can hold "
        "outliers, which widen the input's bounding box and so shift the normalisation the network sees.",
        f"- {total_steps} steps in all, a small fraction of the paper's schedule; the loss was still falling.",
        f"- Test objects (robot reach) where GPIS has the lower Chamfer: {', '.join(losses) if losses else 'none'}.",
        "- Inputs far outside 40-120 points, or objects not standing upright on the table (z up), are outside "
        "the training distribution.",
        "",
    ]
    return lines


def card(run: Path, weights: Path, bench: dict, val_shipped: dict, floor: dict, notes=(), init_weights=None,
         earlier: tuple[int, float, str] | None = None, val_start: dict | None = None) -> str:
    """``earlier``: ``(steps, minutes, what)`` of the training before this run, where the
    weights it started from do not say (they record their own run only); ``val_start``: the
    validation of the weights the run started from, on the same sets (a column beside the
    shipped file's)."""
    import torch

    from actor_drake.objects import HELD_OUT_TOLERANCE, TEST_OBJECTS
    from actor_drake.reconstruction.network import ActorNet, NetworkConfig, count_parameters
    from actor_drake.reconstruction.train import TrainConfig

    payload = torch.load(weights, map_location="cpu", weights_only=False)
    config = TrainConfig.from_dict(payload["train_config"])
    default = TrainConfig()
    net_config = NetworkConfig.from_dict(payload["network"])
    meta = payload.get("metadata", {})
    step = payload["step"]
    elapsed_s = float(meta.get("train_elapsed_s") or 0.0)
    data = config.dataset
    categories = payload["categories"]
    records = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines() if line.strip()]
    val_log = [r for r in records if r["kind"] == "val"]
    train_log = [r for r in records if r["kind"] == "train"]
    sha = hashlib.sha256(weights.read_bytes()).hexdigest()
    size_mb = weights.stat().st_size / 1e6
    before = {}
    init_weights = init_weights or config.init_weights
    if init_weights and Path(init_weights).is_file():
        start = torch.load(init_weights, map_location="cpu", weights_only=False)
        before = {"step": start.get("step") or 0, "elapsed_s": float((start.get("metadata") or {}).get(
            "train_elapsed_s") or 0.0)}
    earlier_label = (f"on the parametric generator alone (`{init_weights}`, the weights shipped before the "
                     "generator families)")
    if earlier is not None:
        before = {"step": earlier[0], "elapsed_s": 60.0 * earlier[1]}
        earlier_label = earlier[2]
    total_steps = step + before.get("step", 0)
    total_h = (elapsed_s + before.get("elapsed_s", 0.0)) / 3600
    phase = "phase 3" if earlier is None else "the last phase"
    drop_flags = (f" --lr-drop-at {' '.join(map(str, config.lr_drop_steps))} --lr-drop-factor {config.lr_drop_factor:g}"
                  if config.lr_drop_steps else "")
    drops = (f", multiplied by {config.lr_drop_factor:g} at step{'s' if len(config.lr_drop_steps) > 1 else ''} "
             f"{', '.join(map(str, config.lr_drop_steps))}" if config.lr_drop_steps else "")
    coverage = []
    if config.sliced_wasserstein_weight:
        coverage.append(f"{config.loss_alpha:g} x {config.sliced_wasserstein_weight:g} x sliced 1-Wasserstein "
                        f"distance over {config.sliced_wasserstein_directions} random directions per step")
    if config.repulsion_weight:
        coverage.append(f"{config.repulsion_weight:g} x repulsion (radius {config.repulsion_radius:g})")
    loss = f"{config.loss_alpha:g} x Chamfer" + "".join(f" + {c}" for c in coverage)

    lines = [
        "# ACTOR reconstruction network: shipped weights",
        "",
        "Generated by `scripts/make_model_card.py` (run by `scripts/train_shipped_weights.sh`, which also",
        "reproduces the weights). All distances in millimetres. **Chamfer convention** (the paper's, used",
        "for the loss, validation and the benchmark): mean unsquared nearest-neighbour distance from A to B",
        "plus the same from B to A (summed, not halved, not squared), in metres in code.",
        "",
        "## File",
        f"- `{weights.name}`: {size_mb:.1f} MB, fp16 state dict + network config + training config "
        f"(format `{payload.get('format')}`), sha256 `{sha[:16]}...`",
        f"- Loaded by `actor_drake.reconstruction.inference.load_model` (default path; override with "
        f"`ACTOR_DRAKE_WEIGHTS`); trained on categories {', '.join(categories)} (one network for all, "
        + (f"told the category: a learned vector per category added to the global feature, code 0 'unknown' "
           f"shown for {100 * config.category_dropout:.0f} % of the training samples; `reconstruct(points, "
           f"category)` passes it, None is unknown)." if net_config.category_count else
           "not conditioned on the category)."),
        "",
        "## Architecture",
        f"ActorNet, {count_parameters(ActorNet(net_config)) / 1e6:.2f} M parameters, input `(B, N, 3)` in the",
        "sparse cloud's own unit cube (any N), output `(B, 2048, 3)`:",
        f"- encoder: shared 1x1 convolutions {' -> '.join(map(str, net_config.encoder_channels))} with BN + ReLU; "
        f"SAGAN-style self-attention on the 1024-channel per-point features (G, H with "
        f"{net_config.attention_channels} channels, K with 1024, `W = softmax(G^T H)`, output `W^T K + F`); "
        "max-pooled attention output + max-pooled PointNet feature = 1024-d global feature;",
        f"- decoder: FC {net_config.fc_width}, reshaped to {net_config.decoder_start_length} positions x "
        f"{net_config.fc_width // net_config.decoder_start_length} channels, five ConvTranspose1d (kernel "
        f"{net_config.decoder_kernel}, stride 2, padding 1) with channels "
        f"{', '.join(map(str, net_config.decoder_channels))} doubling the length to {net_config.n_out}; BN + ReLU "
        "after all but the linear output layer (kernel choice: see `reconstruction/network.py`).",
        "",
        "## Data",
        f"- Synthetic, procedural (`actor_drake.objects`), no mesh file from any other package or data set: "
        f"{data.train_instances_per_category} training instances per category (seeds "
        f"{data.train_seed_start}..{data.train_seed_start + data.train_instances_per_category - 1}, "
        f"{len(categories) * data.train_instances_per_category} meshes), generator `{data.generator}`. Each seed "
        "draws a family, then a shape of it (`objects.families`): the parametric generator (`classic`, the family "
        "of the test objects) or a freeform family (`objects.freeform`: profiles from random smooth curves with "
        "shoulders, necks, waists, tapers and bulges, beads, grooves and steps; elliptical and rounded-rectangle "
        "sections; off-centre necks; small dents; plain and two-tier caps, can lids, trigger heads, open rims "
        "with an inner wall, stemmed bowls; loop, ear and D handles of any span, reach and section).",
        "",
        *_families_table(),
        "",
        f"- Validation: {data.val_instances_per_category} instances per category of the training families "
        f"(seeds from {data.val_seed_start}: the instance split) and {data.family_val_instances_per_category} per "
        f"category of the held-out family (seeds from {data.family_val_seed_start}: the family split, never "
        "trained on). Nothing is selected on either: the shipped file is the run's last step.",
        f"- The nine test objects ({', '.join(TEST_OBJECTS)}) are hand-made parameter sets of the parametric "
        f"generator that no seed generates: training draws of any family within +-{100 * HELD_OUT_TOLERANCE:.0f} % "
        "of a test object's height AND radius (same category) are rejected and redrawn.",
        f"- Target: {data.n_points} surface points per instance. Inputs: {data.min_input_points} to "
        f"{data.max_input_points} points, {100 * data.tactile_fraction:.0f} % tactile-like (voxel-grid subsampling "
        f"of what a gripper reaches: above a height drawn from {1e3 * data.tactile_reach_floor_range_m[0]:.0f} to "
        f"{1e3 * data.tactile_reach_floor_range_m[1]:.0f} mm above the table, normal z >= "
        f"{data.tactile_min_normal_z}, visible from outside"
        + (f"; a {100 * data.tactile_top_only_fraction:.0f} % share of them only above {data.tactile_top_only_floor_range[0]:g} "
           f"to {data.tactile_top_only_floor_range[1]:g} of the object's height, as NBT's clouds of a wine glass are"
           if data.tactile_top_only_fraction else "")
        + (f"; a {100 * data.tactile_patch_fraction:.0f} % share of them from {data.tactile_patch_count_range[0]} to "
           f"{data.tactile_patch_count_range[1]} contact patches of {1e3 * data.tactile_patch_radius_range_m[0]:.0f} "
           f"to {1e3 * data.tactile_patch_radius_range_m[1]:.0f} mm radius, as the explore job's clouds are"
           if data.tactile_patch_fraction else "")
        + "), the rest uniform voxel-grid subsampling; "
        f"Gaussian noise {1e3 * data.input_noise_m:.1f} mm; random yaw; non-uniform scaling by "
        f"{data.anisotropic_scale_range[0]:g} to {data.anisotropic_scale_range[1]:g} along x, y and z and a tilt "
        f"of up to {np.degrees(data.max_tilt_rad):.1f} degrees; input and target normalised by the INPUT's "
        "bounding box" + (", extended down to the table the object rests on (the floor normalisation: pass "
                          "`floor_z_m`, the table's height, to `reconstruct`)" if data.floor_normalization else "") + ".",
        "",
        "## Training",
        f"- **{total_steps} steps of batch {config.batch_size} in all, {total_h:.1f} h of training wall time** on "
        f"{_cpu_name()}, 1 process x {config.num_threads} torch thread on a 2-core machine shared with other jobs "
        f"(so the steps per second vary with the load), torch {meta.get('torch', torch.__version__)}:",
        f"  - {'phases 1 and 2' if earlier is None else 'the earlier phases'}: {before.get('step', 0)} steps, "
        f"{before.get('elapsed_s', 0.0) / 60:.0f} min, {earlier_label};",
        f"  - {phase} (this run, `{run}`): {step} steps ({step * config.batch_size:,} samples), "
        f"{elapsed_s / 60:.0f} min ({step / max(elapsed_s, 1e-9):.2f} steps/s incl. validation), started from "
        f"`{init_weights}` on the data above.",
        f"- {phase[0].upper() + phase[1:]}, its last command (the earlier ones are in the note below): "
        f"`actor-drake train --out {run} "
        + ("--resume" if earlier is None else f"--init-weights {init_weights}") + f" --steps {step} "
        f"--lr {config.learning_rate:g}{drop_flags} --bn-decay-steps {config.bn_decay_steps} --seed {config.seed} "
        f"--threads {config.num_threads} --instances-per-category {data.train_instances_per_category} "
        f"--family-val-instances-per-category {data.family_val_instances_per_category} --scale-augmentation "
        f"{data.anisotropic_scale_range[0]:g} {data.anisotropic_scale_range[1]:g} --max-tilt {data.max_tilt_rad:g} "
        f"--sliced-wasserstein-weight {config.sliced_wasserstein_weight:g}"
        + (f" --tactile-top-only {data.tactile_top_only_fraction:g} {data.tactile_top_only_floor_range[0]:g} "
           f"{data.tactile_top_only_floor_range[1]:g}" if data.tactile_top_only_fraction else "")
        + (f" --tactile-patches {data.tactile_patch_fraction:g}" if data.tactile_patch_fraction else "")
        + (f" --category-conditioning --category-dropout {config.category_dropout:g} --category-lr-factor "
           f"{config.category_lr_factor:g}" if net_config.category_count else "")
        + f" --export {weights}` (`bash scripts/train_shipped_weights.sh` runs every phase).",
        f"- Adam (beta1 {config.adam_betas[0]}, beta2 {config.adam_betas[1]}), loss {loss} against the full "
        f"{data.n_points}-point cloud, learning rate {config.learning_rate:g}{drops}, BN decay (TF convention) "
        f"{config.bn_decay_start} -> {config.bn_decay_end} linearly over {config.bn_decay_steps} steps, seed "
        f"{config.seed}.",
        f"- Export: fp16; BN running statistics replaced by an exact average over "
        f"{meta.get('recalibration_batches', '?')} training batches (no learned parameter changes).",
        "",
        "**Deviations from the paper (and from `TrainConfig`'s defaults, which stay the paper's):** "
        f"the even-coverage term in the loss (the paper's is Chamfer only; `--sliced-wasserstein-weight 0` restores "
        f"it); learning rates and BN schedules of the phases instead of a constant {default.learning_rate:g} and BN "
        f"over {default.bn_decay_steps:.0e} steps; {total_steps} steps instead of about 2e5 (about 20 h at this "
        "machine's speed on one thread; a GPU run with the paper's schedule should do better); training data from "
        "the procedural families (the paper: ShapeNet); input augmentation (non-uniform scale, tilt).",
        *[f"{note}" for note in notes],
        "",
        "## Validation Chamfer per category (mm, 100-point inputs, each instance once tactile-like, once uniform)",
        "Log = the run's periodic validation (running BN statistics); shipped = the exported file "
        "(recalibrated BN), measured by the card generator on the same fixed validation sets"
        + (f"; started from = `{init_weights}`, the file the run started from, on the same sets (the sets "
           "follow the run's data settings, so a card of another run does not compare)." if val_start else "."),
        *_validation_tables(val_log, val_shipped, categories, val_start),
    ]
    if train_log:
        first, last = train_log[0], train_log[-1]
        lines += ["", f"Training loss (mean over {config.log_every_steps} steps, unit-cube units, Chamfer term "
                      f"alone): {first.get('terms', {}).get('chamfer', first['loss']):.2f} at step {first['step']}, "
                      f"{last.get('terms', {}).get('chamfer', last['loss']):.2f} at step {last['step']}. Full "
                      f"curve: `{run}/metrics.jsonl` (not committed)."]

    lines += benchmark_section(bench, floor, total_steps)
    return "\n".join(lines)


def _fail(message: str):
    """Exit with a one-line error (status 2), the project's rule for bad input."""
    import sys

    print(f"make_model_card: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def _read_bench(path: Path) -> dict:
    """``bench_reconstruction --json``'s file, or a one-line error."""
    try:
        bench = json.loads(path.read_text())
        bench["summary"]["groups"]
    except (OSError, ValueError, KeyError, TypeError) as error:
        _fail(f"--bench {path}: not a reconstruction benchmark's JSON ({type(error).__name__}: {error})")
    return bench


BENCHMARK_HEADING = "## Benchmark:"


def refresh_benchmark(card_path: Path, bench: dict, floor: dict) -> None:
    """Rewrite ``card_path`` from its benchmark heading on with :func:`benchmark_section` of
    ``bench`` (the training steps read from the card's own training section)."""
    import re

    try:
        text = card_path.read_text()
    except OSError as error:
        _fail(f"--out {card_path}: cannot read the card to refresh ({error.strerror or error})")
    head, found, _ = text.partition(BENCHMARK_HEADING)
    steps = re.search(r"\*\*(\d+) steps of batch", head)
    if not found or steps is None:
        _fail(f"{card_path}: no benchmark heading or training steps to refresh")
    card_path.write_text(head.rstrip("\n") + "\n\n" + "\n".join(benchmark_section(bench, floor, int(steps.group(1))))
                         .lstrip("\n"))


def readme_table(bench: dict) -> str:
    """The README's reconstruction table: mean Chamfer and EMD of every method per group."""
    method = bench.get("targets_method", "actor")
    lines = [f"| clouds | ACTOR CD | GPIS CD | hull CD | input CD | ACTOR EMD | GPIS EMD | hull EMD "
             "| ACTOR CD lower than GPIS / hull |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for group, entry in bench["summary"]["groups"].items():
        o = entry["overall"]
        lines.append(f"| {GROUP_TITLES.get(group, group)} | {_mm(o[method]['chamfer'])} | {_mm(o['gpis']['chamfer'])} "
                     f"| {_mm(o['hull']['chamfer'])} | {_mm(o['input']['chamfer'])} | {_mm(o[method]['emd'])} "
                     f"| {_mm(o['gpis']['emd'])} | {_mm(o['hull']['emd'])} "
                     f"| {entry[f'{method}_vs_gpis_percent']['chamfer']:.1f} % / "
                     f"{entry[f'{method}_vs_hull_percent']['chamfer']:.1f} % |")
    return "\n".join(lines)


def _start_validation(path: Path, weights: Path, train_config) -> dict | None:
    """:func:`shipped_validation` of the file a run started from, or None where it is gone or
    was trained on other categories than ``weights``."""
    from actor_drake.reconstruction.inference import load_model

    if not path.is_file() or load_model(path).categories != load_model(weights).categories:
        return None
    return shipped_validation(path, train_config)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--refresh-benchmark", action="store_true",
                        help="replace only the benchmark part of the card at --out (from its benchmark on) with "
                             "--bench's, keeping the training part (when the training run is not at hand)")
    parser.add_argument("--run", type=Path)
    parser.add_argument("--weights", type=Path)
    parser.add_argument("--bench", required=True, type=Path)
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--note", action="append", default=[], help="a remark added under the deviations")
    parser.add_argument("--init-weights", type=Path, default=None,
                        help="the weights the run started from (default: its config's init_weights)")
    parser.add_argument("--earlier", nargs=3, default=None, metavar=("STEPS", "MINUTES", "WHAT"),
                        help="the training before this run (when the weights it started from do not record it)")
    args = parser.parse_args(argv)
    bench = _read_bench(args.bench)
    if args.refresh_benchmark:
        refresh_benchmark(args.out, bench, sampling_floor())
        print(f"refreshed the benchmark of {args.out}\n\nREADME table:\n{readme_table(bench)}")
        return
    if args.run is None or args.weights is None:
        parser.error("--run and --weights are needed unless --refresh-benchmark")
    import torch

    from actor_drake.reconstruction.train import TrainConfig

    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "1")))
    config = TrainConfig.from_dict(torch.load(args.weights, map_location="cpu", weights_only=False)["train_config"])
    start = args.init_weights or config.init_weights
    val_start = _start_validation(Path(start), args.weights, config) if start else None
    text = card(args.run, args.weights, bench,
                shipped_validation(args.weights, config), sampling_floor(), args.note, args.init_weights,
                None if args.earlier is None else (int(args.earlier[0]), float(args.earlier[1]), args.earlier[2]),
                val_start)
    args.out.write_text(text)
    print(f"wrote {args.out}\n\nREADME table:\n{readme_table(bench)}")


if __name__ == "__main__":
    main()
