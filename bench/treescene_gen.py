#!/usr/bin/env python3
"""Regenerate scenes/treescene.json and scenes/treescene/*.obj (see glrender/treescene.py).

python bench/treescene_gen.py [--out scenes] [--seed N]
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the checkout's glrender, before importing it

from glrender.treescene import main

ROOT = Path(__file__).resolve().parent.parent

if __name__ == "__main__":
    sys.exit(main(default_out=ROOT / "scenes"))
