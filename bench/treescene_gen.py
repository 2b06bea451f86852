#!/usr/bin/env python3
"""Regenerate scenes/treescene.json and scenes/treescene/*.obj (see glrender/treescene.py).

python bench/treescene_gen.py [--out scenes] [--seed N]
"""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from glrender.treescene import main

if __name__ == "__main__":
    sys.exit(main(default_out=ROOT / "scenes"))
