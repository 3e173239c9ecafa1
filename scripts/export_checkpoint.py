"""Ship a training checkpoint: copy it without the optimiser state into the package
and write its JSON card (configuration, epochs, losses, wall time, the command).

    .venv/bin/python scripts/export_checkpoint.py runs/fold0/model.pt \
        src/partialmatch/checkpoints/diffusionnet_shrec16_cuts_fold0.pt \
        --command "partialmatch train --dataset shrec16-cuts --fold 0 --seed 0 --out runs/fold0/model.pt ..."
"""

from __future__ import annotations

import argparse
import json
import sys

from partialmatch.training import export_checkpoint


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("src")
    ap.add_argument("dst")
    ap.add_argument("--command", required=True, help="the exact training command, recorded in the card")
    ap.add_argument("--note", default=None, help="free text for the card (machine, load, ...)")
    args = ap.parse_args(argv)
    notes = {"command": args.command}
    if args.note:
        notes["note"] = args.note
    dst, card = export_checkpoint(args.src, args.dst, notes)
    print(json.dumps({"checkpoint": str(dst), "card": str(card)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
