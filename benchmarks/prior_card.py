"""The motion prior's card numbers: fidelity/diversity on Bandai Namco dataset-1 clips it never saw.

    python benchmarks/prior_card.py --vae models/motion_prior_bandai_ds2.pt \
        --ds2 BANDAI/dataset/Bandai-Namco-Research-Motiondataset-2/data

The prior is trained on dataset-2 only (``examples/corpus_bandai_ds2.toml``), so every dataset-1
clip is unseen. The ``latent_scale`` (how far from the posterior mean copies are drawn) is
**chosen on the dataset-1 val split** (17 clips): the largest diversity d_pos whose error e_pos
stays within the paper's AMASS value (4.54 cm), or, when no scale reaches it, within 2 % of the
best e_pos (see ``choose``); the test split (18 clips) is only reported, for
every scale and at the chosen one, with and without stage 2. With ``--ds2``, the dataset-2 test
split (held-out, non-reserved clips of the contents the prior was trained on) is reported at the
chosen scale too: that is the kind of test the paper's AMASS numbers are. Writes
``benchmarks/results/motion_prior.json`` and ``motion_prior_sweep.png`` (e_pos against d_pos,
one point per scale, the paper's point marked).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO))

from poseaug_stream.utils.atomic import atomic_path, atomic_write_json, atomic_write_text  # noqa: E402
from poseaug_stream.utils.machine import cpu_model  # noqa: E402
from poseaug_stream.utils.markdown import replace_generated, table_lines  # noqa: E402

PAPER_AMASS = {"e_pos_cm": 4.54, "d_pos_cm": 0.77, "e_rot_deg": 10.86, "d_rot_deg": 1.29}  # PoseAugment Table 4
GOAL = {"e_pos_cm_max": 4.5, "d_pos_cm_min": 0.8}
SCALES = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0)


def build_corpus(folder: Path, work: Path, config: str):
    """``folder`` built with ``examples/<config>`` (its exclude rule and split) under ``work``."""
    from poseaug_stream.data.corpus import load_corpus_config
    from poseaug_stream.data.dataset import build_dataset

    corpus = load_corpus_config(REPO / "examples" / config)
    return build_dataset([folder], work / corpus.name, corpus.build_config(), workers=2, progress=False,
                         selection=corpus.selection)


def run_scale(vae, index, split: str, scale: float, out: Path, times: int, seed: int) -> dict:
    from poseaug_stream.augment.files import SourceClip, augment_clips
    from poseaug_stream.augment.generate import GenerationConfig

    config = GenerationConfig(times=times, latent_scale=scale, seed=seed)
    clips = [SourceClip(Path(f), split) for f in index.files(split)]
    report = augment_clips(vae.model, vae.fps, clips, out, config, progress=False)
    return {"split": split, "latent_scale": scale, "times": times, "clips": len(clips), **report.as_dict()}


def with_physics(sources: list[Path], out: Path) -> dict:
    """Stage 2 on the copies of ``sources`` in ``out``; fidelity/diversity recomputed on the optimised copies."""
    from poseaug_stream.augment.metrics import FidelityDiversity, fidelity_diversity
    from poseaug_stream.augment.physics.config import PhysicsConfig
    from poseaug_stream.augment.physics.executors import optimize_files
    from poseaug_stream.data.motion import load_motion

    copies = sorted(out.glob("*_aug*.npz"))
    phys_dir = out.parent / (out.name + "_physics")
    t0 = time.perf_counter()
    batch = optimize_files(copies, [phys_dir / p.name for p in copies], PhysicsConfig(), executor="process",
                           workers=2, progress=False).as_dict()
    items = []
    for src in sorted({p.name.rsplit("_aug", 1)[0] for p in copies}):
        source = load_motion(next(p for p in sources if p.stem == src))
        items.append(fidelity_diversity(source, [load_motion(p) for p in sorted(phys_dir.glob(f"{src}_aug*.npz"))]))
    fd = FidelityDiversity.combine(items).as_dict()
    return {**fd, "physics_seconds": round(time.perf_counter() - t0, 1), "fallback_frames": batch["fallback_frames"],
            "jitter_in_100m_s3": batch["jitter_in"], "jitter_out_100m_s3": batch["jitter_out"]}


# When no scale reaches the paper's error, e_pos is set by motion the prior has not seen rather
# than by the sampling spread (it barely moves with the scale): scales within this share of the
# best e_pos count as equally faithful, and the most diverse of them is taken.
FLAT_E_POS = 0.02


def choose(rows: list[dict]) -> dict:
    """On val: the largest d_pos among the scales with e_pos <= the paper's 4.54 cm, or, when none
    reaches it, among those within FLAT_E_POS of the best e_pos."""
    within = [r for r in rows if r["e_pos_cm"] <= PAPER_AMASS["e_pos_cm"]]
    if not within:
        best = min(r["e_pos_cm"] for r in rows)
        within = [r for r in rows if r["e_pos_cm"] <= best * (1.0 + FLAT_E_POS)]
    return max(within, key=lambda r: r["d_pos_cm"])


def plot(rows: list[dict], chosen: float, path: Path, title: str, in_corpus: dict | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 5.6))
    for split, style in (("val", "o--"), ("test", "s-")):
        pts = sorted((r for r in rows if r["split"] == split), key=lambda r: r["latent_scale"])
        ax.plot([r["d_pos_cm"] for r in pts], [r["e_pos_cm"] for r in pts], style,
                label=f"ds1 {split} split, 4x, stage 1 only")
        for r in pts:
            ax.annotate(f"{r['latent_scale']:g}", (r["d_pos_cm"], r["e_pos_cm"]), textcoords="offset points",
                        xytext=(4, -10 if split == "test" else 4), fontsize=7)
    ax.plot([PAPER_AMASS["d_pos_cm"]], [PAPER_AMASS["e_pos_cm"]], "r*", ms=13, label="paper, AMASS (4.54, 0.77)")
    if in_corpus is not None:
        ax.plot([in_corpus["d_pos_cm"]], [in_corpus["e_pos_cm"]], "D", color="tab:green", ms=8,
                label=f"ds2 test split (held-out clips of the trained contents), scale {chosen:g}")
    ax.axvline(GOAL["d_pos_cm_min"], color="tab:green", lw=0.8, ls=":")
    ax.axhline(GOAL["e_pos_cm_max"], color="tab:green", lw=0.8, ls=":",
               label=f"goal: e_pos <= {GOAL['e_pos_cm_max']} cm, d_pos >= {GOAL['d_pos_cm_min']} cm")
    ax.set_xlabel("diversity d_pos (cm): spread of the copies around their mean")
    ax.set_ylabel("fidelity error e_pos (cm): copies to source")
    ax.set_title(f"{title}\nlabels: latent_scale; chosen on val: {chosen:g}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)  # below: clear of the points
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)


def card_table(result: dict) -> str:
    """The card's measured table: the sweep on both ds1 splits, stage 2 at the chosen scale, ds2 test."""
    def cells(r: dict) -> list[str]:
        return [f"{r['e_pos_cm']:.2f}", f"{r['d_pos_cm']:.2f}", f"{r['e_rot_deg']:.2f}", f"{r['d_rot_deg']:.2f}"]

    chosen = result["chosen_latent_scale_on_val"]
    rows = []
    for r in sorted(result["sweep"], key=lambda r: (r["split"] != "val", r["latent_scale"])):
        mark = " (chosen on val)" if r["latent_scale"] == chosen else ""
        rows.append([f"ds1 {r['split']} ({r['clips']} clips)", f"{r['latent_scale']:g}{mark}", "stage 1", *cells(r)])
    rows.append([f"ds1 test", f"{chosen:g}", "stage 1 + stage 2", *cells(result["test_at_chosen_with_physics"])])
    ds2 = result.get("ds2_test_at_chosen")
    if ds2:
        rows.append([f"ds2 test split, non-reserved ({ds2['clips']} clips)", f"{chosen:g}", "stage 1", *cells(ds2)])
    paper = result["paper_amass"]
    rows.append(["paper, AMASS test (Table 4)", "1", "stage 1", f"{paper['e_pos_cm']:.2f}", f"{paper['d_pos_cm']:.2f}",
                 f"{paper['e_rot_deg']:.2f}", f"{paper['d_rot_deg']:.2f}"])
    return "\n".join(table_lines(["clips (4 copies each)", "latent_scale", "stages", "e_pos (cm)", "d_pos (cm)",
                                   "e_rot (°)", "d_rot (°)"], rows))


def main(argv: list[str] | None = None) -> int:
    import torch

    from poseaug_stream.augment.vae import load_vae

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vae", type=Path, default=REPO / "models" / "motion_prior_bandai_ds2.pt")
    parser.add_argument("--ds1", type=Path, default=REPO.parent / "shared" / "mocap" / "bandai_namco_ds1",
                        help="Bandai Namco dataset-1 BVH folder (default ../shared/mocap/bandai_namco_ds1)")
    parser.add_argument("--ds2", type=Path, default=None,
                        help="Bandai Namco dataset-2 data folder: also report its test split (non-reserved clips)")
    parser.add_argument("--scales", type=float, nargs="+", default=SCALES)
    parser.add_argument("--times", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--work", type=Path, default=None, help="scratch folder (default a temp folder)")
    parser.add_argument("-o", "--output", type=Path, default=HERE / "results" / "motion_prior.json")
    parser.add_argument("--plot", type=Path, default=HERE / "results" / "motion_prior_sweep.png")
    parser.add_argument("--update-card", type=Path, default=None, metavar="CARD.md",
                        help="rewrite the measured table of this model card (between its metrics markers)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    vae = load_vae(args.vae)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="poseaug_prior_") as tmp:
        work = args.work or Path(tmp)
        index = build_corpus(args.ds1, work, "corpus_bandai_ds1.toml")
        rows = []
        for split in ("val", "test"):
            for scale in args.scales:
                out = work / f"{split}_s{scale:g}"
                row = run_scale(vae, index, split, scale, out, args.times, args.seed)
                rows.append(row)
                print(f"{split} latent_scale {scale:g}: e_pos {row['e_pos_cm']:.2f} cm, d_pos {row['d_pos_cm']:.2f} cm, "
                      f"e_rot {row['e_rot_deg']:.2f} deg, d_rot {row['d_rot_deg']:.2f} deg", flush=True)
        chosen = choose([r for r in rows if r["split"] == "val"])["latent_scale"]
        test_row = next(r for r in rows if r["split"] == "test" and r["latent_scale"] == chosen)
        physics = with_physics(index.files("test"), work / f"test_s{chosen:g}")
        in_corpus = None
        if args.ds2 is not None:  # held-out clips of the contents it was trained on: the paper's kind of test
            ds2 = build_corpus(args.ds2, work, "corpus_bandai_ds2.toml")
            in_corpus = run_scale(vae, ds2, "test", chosen, work / f"ds2_test_s{chosen:g}", args.times, args.seed)
    result = {
        "command": "python benchmarks/prior_card.py", "vae": str(args.vae.name), "machine": cpu_model(),
        "paper_amass": PAPER_AMASS, "goal": GOAL, "chosen_latent_scale_on_val": chosen,
        "test_at_chosen": {k: test_row[k] for k in ("e_pos_cm", "d_pos_cm", "e_rot_deg", "d_rot_deg", "frames")},
        "test_at_chosen_with_physics": physics,
        "goal_met_on_test": bool(test_row["e_pos_cm"] <= GOAL["e_pos_cm_max"] and test_row["d_pos_cm"] >= GOAL["d_pos_cm_min"]),
        "ds2_test_at_chosen": None if in_corpus is None else
        {k: in_corpus[k] for k in ("clips", "e_pos_cm", "d_pos_cm", "e_rot_deg", "d_rot_deg", "frames")},
        "sweep": rows, "seconds": round(time.perf_counter() - t0, 1),
    }
    atomic_write_json(args.output, result)
    if args.update_card is not None:
        new = replace_generated(args.update_card.read_text(encoding="utf-8"), card_table(result))
        if new is None:
            print(f"{args.update_card}: no metrics markers; table not written", file=sys.stderr)
        else:
            atomic_write_text(args.update_card, new)
    plot(rows, chosen, args.plot, f"{args.vae.name} on Bandai Namco dataset-1 (never seen in training)", in_corpus)
    print(f"chosen on val: latent_scale {chosen:g}; test: e_pos {test_row['e_pos_cm']:.2f} cm, "
          f"d_pos {test_row['d_pos_cm']:.2f} cm; with stage 2: e_pos {physics['e_pos_cm']:.2f} cm, "
          f"d_pos {physics['d_pos_cm']:.2f} cm; goal met: {result['goal_met_on_test']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
