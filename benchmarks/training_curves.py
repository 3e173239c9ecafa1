"""Plot training curves (train and validation loss per epoch) from checkpoints'
``.log.jsonl`` files, or from the losses stored in shipped checkpoints.

    .venv/bin/python benchmarks/training_curves.py \
        src/partialmatch/checkpoints/diffusionnet_shrec16_cuts_fold*.pt --out docs/img/training_curves.png
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoints", nargs="+", help="checkpoint files (their stored losses are plotted)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)

    from partialmatch.training import load_checkpoint
    from partialmatch.viz import _pyplot, _save

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.6), dpi=120)
    for i, path in enumerate(args.checkpoints):
        losses = load_checkpoint(path).get("losses", [])
        ep = [r["epoch"] for r in losses]
        color = f"C{i}"
        name = Path(path).stem.removeprefix("diffusionnet_")
        ax.plot(ep, [r["train_loss"] for r in losses], color=color, lw=1.5, label=f"{name} train")
        val = [(r["epoch"], r["val_loss"]) for r in losses if r.get("val_loss") is not None]
        if val:
            ax.plot(*zip(*val), color=color, lw=1.5, ls="--", label=f"{name} held-out")
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss (spectral + matching)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    print(f"wrote {_save(fig, args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
